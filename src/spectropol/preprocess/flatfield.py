"""Dark/white flat-field of demosaicked cubes (the method's Eq. 1).

Masters are built from the *averaged* raw dark and white frames of one camera, demosaicked with
the same method and layout as the captures.  The dark's fixed pattern (hot pixels, DSNU, column
offsets: the averaged raw dark minus its median, the *pedestal*) is removed from every raw frame
before demosaicking (``demosaic_frame``), so that a hot pixel is not spread by the (non-linear)
interpolation; the master dark is then the demosaicked pedestal.  A capture cube ``rho`` is
corrected per pixel and channel (colour, angle) as

    rho' = (mean(w) - mean(d)) * (rho - d) / (w - d),

where ``d`` and ``w`` are the master dark and white and the means run over all valid pixels of
that channel, so a corrected white reads ``mean(w) - mean(d)`` everywhere (vignetting and
pixel-gain differences removed, overall level kept).  A pixel is invalid - NaN in every channel
and ``valid`` False, never inf - where ``w - d <= 0`` in any channel, or where the white is
saturated: any demosaicked channel, or any raw white sample in its 3x3 neighbourhood, at or
above ``white_saturation`` (fraction of full scale).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np
import xarray as xr

from ..core.constants import CUBE_DIMS
from ..core.errors import InputError
from ..core.layouts import DEFAULT_LAYOUT, Layout, check_layout
from ..io import read_raw_frame
from ..io.provenance import file_sha256
from .demosaic import demosaic, layout_of

log = logging.getLogger(__name__)


def average_frames(frames: np.ndarray, path: str | None = None) -> np.ndarray:
    """Mean (H, W) float32 of a stack (N, H, W) of raw frames, in DN."""
    frames = np.asarray(frames)
    if frames.ndim != 3 or frames.shape[0] == 0:
        raise InputError(f"expected a stack (N, H, W) of frames, got {frames.shape}", path=path)
    acc = np.zeros(frames.shape[1:], dtype=np.float64)
    for frame in frames:
        acc += frame
    return (acc / frames.shape[0]).astype(np.float32)


def _pixel_major(da: xr.DataArray) -> np.ndarray:
    """(H, W, 3, 4) numpy view of a (colour, angle, y, x) cube, the per-pixel kernels' order.

    A view, not a copy: the cube's memory stays band-major.
    """
    return da.transpose("y", "x", "colour", "angle").values


def _pattern(master: xr.Dataset) -> np.ndarray:
    """The dark's fixed pattern (H, W) in DN: averaged raw dark minus its pedestal."""
    return master["dark_raw"].values - np.float32(master.attrs["dark_pedestal_dn"])


def master_dark(
    frames: np.ndarray,
    method: str | None = None,
    layout: str | Mapping | Layout = DEFAULT_LAYOUT,
    bit_depth: int = 12,
) -> xr.Dataset:
    """Master dark from one camera's dark frames.

    Parameters
    ----------
    frames : numpy.ndarray
        Dark frames (N, H, W) in DN.
    method : str, optional
        Demosaic method (default ``eari``), the one the captures use.
    layout : str, mapping or Layout
        Mosaic layout, default the IMX250MYR's.
    bit_depth : int
        ADC bit depth.

    Returns
    -------
    xarray.Dataset
        ``dark_raw`` (y, x), the averaged raw dark in DN, and ``dark`` (colour, angle, y, x),
        the demosaicked pattern-free dark (full scale); attrs record the demosaic method,
        layout, bit depth, ``n_frames`` and ``dark_pedestal_dn``.

    Examples
    --------
    >>> dark = master_dark(np.full((2, 16, 16), 60, np.uint16), "bilinear")
    >>> dark.attrs["dark_pedestal_dn"], dark["dark"].dims, dark["dark_raw"].shape
    (60.0, ('colour', 'angle', 'y', 'x'), (16, 16))
    """
    raw_mean = average_frames(frames)
    pedestal = float(np.median(raw_mean))
    dark = demosaic(np.full_like(raw_mean, pedestal), method, layout, bit_depth)
    attrs = dict(dark.attrs, n_frames=int(len(frames)), dark_pedestal_dn=pedestal)
    return xr.Dataset(
        {"dark": dark.rename("dark"), "dark_raw": (("y", "x"), raw_mean, {"units": "DN"})},
        attrs=attrs,
    )


def demosaic_frame(
    raw: np.ndarray,
    master: xr.Dataset,
    method: str | None = None,
    layout: str | Mapping | Layout | None = None,
) -> xr.DataArray:
    """Demosaic a raw frame (H, W) in DN as the master was made: dark pattern removed first.

    ``method`` and ``layout`` default to the master's.

    Parameters
    ----------
    raw : numpy.ndarray
        The mosaic (H, W) in DN, the master's size.
    master : xarray.Dataset
        A master from ``master_dark`` or ``master_white`` (``dark_raw``, ``dark_pedestal_dn``
        and the demosaic attrs).
    method : str, optional
        Demosaic method; default the master's ``method``.
    layout : str, mapping or Layout, optional
        Mosaic layout; default the master's.

    Returns
    -------
    xarray.DataArray
        ``demosaic`` of ``raw`` minus the dark's fixed pattern (averaged raw dark minus its
        pedestal): (colour, angle, y, x) float32, full scale, at the master's bit depth.

    Examples
    --------
    A hot pixel (+840 DN) of the dark is removed before interpolation, not spread by it:

    >>> darks = np.full((2, 16, 16), 60, np.uint16)
    >>> darks[:, 5, 5] = 900
    >>> dark = master_dark(darks, "bilinear")
    >>> raw = np.full((16, 16), 2095, np.uint16)
    >>> raw[5, 5] += 840
    >>> cube = demosaic_frame(raw, dark)
    >>> round(float(cube.min()), 4), round(float(cube.max()), 4)  # 2095 / 4095
    (0.5116, 0.5116)
    """
    clean = raw.astype(np.float32) - _pattern(master)
    return demosaic(
        clean,
        method or master.attrs["method"],
        layout or layout_of(master.attrs),
        int(master.attrs["bit_depth"]),
    )


def _saturated(raw_mean: np.ndarray, white: np.ndarray, level: float, full: float) -> np.ndarray:
    raw_sat = (raw_mean >= level * full).astype(np.uint8)
    raw_sat = cv2.dilate(raw_sat, np.ones((3, 3), np.uint8)).astype(bool)
    return raw_sat | (white >= level).any(axis=(2, 3))


def master_white(
    frames: np.ndarray,
    dark: xr.Dataset,
    white_saturation: float = 0.98,
    path: str | None = None,
) -> xr.Dataset:
    """Flat-field master from one camera's white frames and its master dark.

    Demosaicked like the dark (method, layout, bit depth, dark pattern removed); the layout's
    colour cells are checked on the white (``check_layout``).

    Parameters
    ----------
    frames : numpy.ndarray
        White frames (N, H, W) in DN.
    dark : xarray.Dataset
        The camera's master dark (``master_dark``).
    white_saturation : float
        Fraction of full scale in (0, 1] at or above which a white pixel is saturated.
    path : str, optional
        Named in error messages.

    Returns
    -------
    xarray.Dataset
        ``dark`` and ``white`` (colour, angle, y, x), ``dark_raw`` and ``valid`` (y, x) and the
        per-channel means ``dark_mean``, ``white_mean`` (colour, angle) over valid pixels;
        attrs count masked pixels.

    Raises
    ------
    InputError
        A bad ``white_saturation``, frames of another size than the dark's, or no usable pixel
        (naming ``path``).

    Examples
    --------
    A white target seen with 20 % fall-off on the left half of a 16 x 16 frame:

    >>> from spectropol.core.layouts import mosaic
    >>> dark = master_dark(np.full((2, 16, 16), 60, np.uint16), "bilinear")
    >>> scene = np.zeros((16, 16, 3, 4), np.float32)
    >>> scene[..., 0, :], scene[..., 1, :], scene[..., 2, :] = 1500, 2500, 1000  # R G B, DN
    >>> scene[:, :8] *= 0.8
    >>> master = master_white(np.stack([mosaic(scene).astype(np.uint16)] * 2), dark)
    >>> int(master["valid"].sum()), master["white_mean"].dims
    (256, ('colour', 'angle'))
    """
    if not 0 < white_saturation <= 1:
        raise InputError(
            f"flatfield.white_saturation is {white_saturation}",
            fix="give a fraction of full scale in (0, 1]",
        )
    attrs = dark.attrs
    raw_mean = average_frames(frames, path)
    if raw_mean.shape != dark["dark_raw"].shape:
        raise InputError(
            f"white frames are {raw_mean.shape}, master dark is {dark['dark_raw'].shape}",
            path=path,
            fix="use dark and white frames of the same camera and size",
        )
    layout = layout_of(attrs)
    check_layout(raw_mean, layout, path=path)  # colour cells on the white target
    white = demosaic_frame(raw_mean, dark)
    w, d = _pixel_major(white), _pixel_major(dark["dark"])
    full = float((1 << int(attrs["bit_depth"])) - 1)
    nonpositive = ((w - d) <= 0).any(axis=(2, 3))
    saturated = _saturated(raw_mean, w, white_saturation, full)
    valid = ~(nonpositive | saturated)
    n_valid = int(valid.sum())
    if n_valid == 0:
        if saturated.all():
            what, fix = "every white pixel is saturated", "lower the exposure of the white frames"
        elif nonpositive.mean() >= saturated.mean():
            what = "the white frames are no brighter than the dark frames (white - dark <= 0)"
            fix = "check the white frames were taken with light and the dark with the cap on"
        else:
            what, fix = "no white pixel is both lit and unsaturated", "retake the white frames"
        raise InputError(what, path=path, fix=fix)
    if n_valid < 0.5 * valid.size:
        log.warning("%s: only %.1f%% of white pixels are usable", path, 100 * n_valid / valid.size)
    d_mean = d[valid].mean(axis=0, dtype=np.float64).astype(np.float32)
    w_mean = w[valid].mean(axis=0, dtype=np.float64).astype(np.float32)
    labels = {"colour": white.colour, "angle": white.angle}
    ds = xr.Dataset(
        {
            "dark": dark["dark"].transpose(*CUBE_DIMS),
            "dark_raw": dark["dark_raw"],
            "white": white.rename("white"),
            "valid": (("y", "x"), valid),
            "dark_mean": (("colour", "angle"), d_mean),
            "white_mean": (("colour", "angle"), w_mean),
        },
        coords=labels,
    )
    ds.attrs.update(
        {
            "units": attrs["units"],
            "method": attrs["method"],
            "layout": attrs["layout"],
            "layout_angles": attrs["layout_angles"],
            "layout_colours": attrs["layout_colours"],
            "bit_depth": int(attrs["bit_depth"]),
            "white_saturation": float(white_saturation),
            "n_white_frames": int(len(frames)),
            "n_dark_frames": int(attrs.get("n_frames", 0)),
            "dark_pedestal_dn": float(attrs["dark_pedestal_dn"]),
            "n_masked": int(valid.size - n_valid),
            "n_masked_nonpositive": int(nonpositive.sum()),
            "n_masked_saturated": int(saturated.sum()),
        }
    )
    return ds


def correct(cube: xr.DataArray, master: xr.Dataset) -> xr.Dataset:
    """Flat-field a demosaicked cube with a master from ``master_white`` (Eq. 1).

    Parameters
    ----------
    cube : xarray.DataArray
        Demosaicked cube (colour, angle, y, x) in full scale, from ``demosaic_frame`` (dark
        pattern removed like the master's), demosaicked like the master (method, layout, bit
        depth).
    master : xarray.Dataset
        The camera's flat-field master (``master_white``).

    Returns
    -------
    xarray.Dataset
        ``intensity`` (colour, angle, y, x; float32, full scale, NaN where invalid) and
        ``valid`` (y, x, bool); attrs are the cube's plus ``flatfield`` and ``n_masked``.

    Raises
    ------
    InputError
        The cube was demosaicked differently from the master, or has another size.

    Examples
    --------
    A capture at half the white's level above the dark is flat after correction (the
    fall-off on the left half is removed):

    >>> from spectropol.core.layouts import mosaic
    >>> dark = master_dark(np.full((2, 16, 16), 60, np.uint16), "bilinear")
    >>> scene = np.zeros((16, 16, 3, 4), np.float32)
    >>> scene[..., 0, :], scene[..., 1, :], scene[..., 2, :] = 1500, 2500, 1000
    >>> scene[:, :8] *= 0.8
    >>> master = master_white(np.stack([mosaic(scene).astype(np.uint16)] * 2), dark)
    >>> capture = mosaic(60 + 0.5 * (scene - 60)).astype(np.uint16)
    >>> out = correct(demosaic_frame(capture, master), master)
    >>> g0 = out["intensity"].sel(colour="G", angle=0).values
    >>> round(float(g0.mean()), 4), bool(np.ptp(g0) < 1e-6), bool(out["valid"].all())
    (0.2653, True, True)
    """
    for key in ("method", "layout", "bit_depth"):
        if str(cube.attrs.get(key)) != str(master.attrs.get(key)):
            raise InputError(
                f"cube {key} {cube.attrs.get(key)!r} differs from the flat-field master's "
                f"{master.attrs.get(key)!r}",
                fix="demosaic captures and dark/white frames the same way (config demosaic)",
            )
    if dict(cube.sizes) != dict(master["white"].sizes):
        raise InputError(
            f"cube shape {dict(cube.sizes)} differs from the flat-field master's "
            f"{dict(master['white'].sizes)}",
            fix="use the master of the same camera",
        )
    band_major = ("colour", "angle", "y", "x")
    level = master["white_mean"] - master["dark_mean"]
    scale = level.transpose("colour", "angle").values.astype(np.float32)
    rho = cube.transpose(*band_major).values  # the demosaic's own (band-major) buffer
    valid = master["valid"].values & np.isfinite(rho).all(axis=(0, 1))
    dark, white = (master[v].transpose(*band_major) for v in ("dark", "white"))
    out_cayx = np.empty(rho.shape, dtype=np.float32)
    nan = np.float32(np.nan)
    # one band at a time: a lazily opened master is read one chunk (band) at a time, so the
    # job never holds the master's two 12-band cubes (issue 16)
    for c in range(rho.shape[0]):
        for a in range(rho.shape[1]):
            d = dark[c, a].values
            den = np.where(valid, white[c, a].values - d, np.float32(1))
            out_cayx[c, a] = np.where(valid, scale[c, a] * (rho[c, a] - d) / den, nan)
    attrs = dict(cube.attrs)
    attrs["flatfield"] = "rho' = (mean(w) - mean(d)) (rho - d) / (w - d)"
    attrs["n_masked"] = int(valid.size - valid.sum())
    return xr.Dataset(
        {
            "intensity": (CUBE_DIMS, out_cayx, {"units": cube.attrs.get("units", "")}),
            "valid": (("y", "x"), valid),
        },
        coords={"colour": cube.colour, "angle": cube.angle},
        attrs=attrs,
    )


def preprocess_frame(
    path: str | Path,
    master: xr.Dataset,
    method: str | None = None,
    layout: str | Mapping | Layout | None = None,
) -> xr.Dataset:
    """Read, demosaic and flat-field one raw frame into a per-camera cube.

    Parameters
    ----------
    path : str or Path
        The raw frame (TIFF) in DN.
    master : xarray.Dataset
        The camera's flat-field master (``master_white``).
    method, layout : optional
        Demosaic method and layout; default the master's, and must agree with it.

    Returns
    -------
    xarray.Dataset
        ``intensity`` (colour, angle, y, x; float32, full scale, NaN where invalid) and
        ``valid`` (y, x); attrs as ``correct`` plus ``source`` and ``source_sha256``.
    """
    raw = read_raw_frame(path, int(master.attrs["bit_depth"]), master["valid"].shape)
    out = correct(demosaic_frame(raw, master, method, layout), master)
    out.attrs["source"] = str(path)
    out.attrs["source_sha256"] = file_sha256(path)
    return out
