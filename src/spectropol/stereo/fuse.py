"""Fusion of the two cameras' 12-channel cubes into one 24-channel cube on the left grid.

1. The left cube is rectified (R1/P1).  The ``census`` method matches the rectified pair of
   whole cubes (all 12 channels each, :mod:`spectropol.stereo.dense`) and returns a complete
   disparity with a label and a confidence; ``robust`` (default) / ``sgbm`` match the G 0 deg
   images, their unknown pixels are filled from the background side along the epipolar row
   (:func:`spectropol.stereo.fill.epipolar_fill`) and labelled *interpolated*
   (``complete=False`` keeps them unknown, as the baseline bench does).
2. The right cube is resampled *once* onto the left rectified grid: the right rectification map
   is composed with the disparity shift (rectified-left pixel (x, y) <- rectified-right
   (x - d, y) <- raw right pixel), so no image is interpolated twice.
3. The right camera is rectified onto a grid widened by ``right_margin`` columns on the left
   (x - d < 0): a verged right camera sees left of the rectified frame, so the left band of the
   cube keeps right-camera data (before: the cube was cropped to the right coverage shifted by
   the median disparity, which cut 7-10 % of the pixels the bench scores on every scene).  The
   result is cropped only to the left coverage (the largest rectangle inside it, greedy shrink
   of the bounding box); a pixel the right camera cannot see is labelled *outside*.
4. ``fusion`` (uint8, :data:`FUSION_FLAGS`): matched / interpolated / occluded from the method,
   *outside* where x - d leaves the right camera's image (no right-camera data by geometry);
   ``disparity`` and ``intensity`` are finite on every other pixel (a NaN left by a masked
   flat-field pixel is replaced by its neighbours); ``confidence`` in [0, 1] (0 outside);
   ``valid`` = both cameras' flat-field masks good at the pixel.

The channel order is always CHANNELS (R_bg G_bg B_bg R_y G_y B_y); the camera roles only choose
the reference grid.  Each camera's 12 channels are resampled in one ``cv2.remap`` call; peak
memory is about six full-size cubes (input pair, rectified left and right, warped right, output).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
import xarray as xr

from ..core.constants import ANGLES_DEG, CHANNELS, COLOURS, channel_labels
from ..core.errors import InputError
from .disparity import (
    DEFAULT_METHOD,
    MULTICHANNEL,
    dense,
    disparity_and_matched,
    fill_nan,
    polarization_residual,
)
from .fill import epipolar_fill, fill_guide
from .params import StereoParams, load_params
from .rectify import rectify, rectify_maps, remap, right_margin, search_range

Cube = xr.Dataset | xr.DataArray | np.ndarray

FUSION_FLAGS = ("matched", "interpolated", "occluded", "outside")
"""Meanings of the fused cube's ``fusion`` label; index = flag value."""

FILLED_CONFIDENCE = 0.6
"""Confidence of a ``robust`` disparity filled along a row or column between two matched ends
that agree (a smooth surface; labelled *interpolated*); matched pixels have 1, pixels filled by
``epipolar_fill`` 0.  Measured (``bench_stereo``'s scenes, small size): such fills are within
2 px on 83-91 % of their pixels on depths / flip / texture (matched pixels: 79-95 %), 15 % on
the specular scene's backdrop; ``epipolar_fill`` pixels 3-64 %."""


def _in_order(da: xr.DataArray, labels: Mapping[str, list]) -> xr.DataArray:
    """``da`` with its ``labels`` coordinates in that order (selected only when they differ)."""
    wrong = {dim: want for dim, want in labels.items() if list(da[dim].values) != want}
    return da.sel(wrong) if wrong else da


def cube_arrays(cube: Cube, name: str = "cube") -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3, 4) float32 intensity and (H, W) bool valid of a per-camera cube."""
    valid = None
    if isinstance(cube, xr.Dataset):
        if "intensity" not in cube:
            raise InputError(f"{name} has no 'intensity' variable", fix="rerun preprocessing")
        valid = cube["valid"].values.astype(bool) if "valid" in cube else None
        cube = cube["intensity"]
    if isinstance(cube, xr.DataArray):
        cube = _in_order(cube, {"colour": list(COLOURS), "angle": list(ANGLES_DEG)})
        # loaded in the stored (colour, angle, y, x) layout, then one transposed copy: indexing
        # a lazily opened store in another layout costs several times the array
        stored = cube.transpose("colour", "angle", "y", "x").values
        cube = np.ascontiguousarray(np.moveaxis(stored, (0, 1), (2, 3)), dtype=np.float32)
        del stored
    arr = np.asarray(cube, np.float32)
    if arr.ndim != 4 or arr.shape[2:] != (3, 4):
        raise InputError(f"{name} has shape {arr.shape}, expected (y, x, 3 colours, 4 angles)")
    finite = np.isfinite(arr).all(axis=(2, 3))
    return arr, finite if valid is None else (valid & finite)


def _shifted_maps(
    params: StereoParams, d: np.ndarray, pad: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Raw-right source coordinates of rectified-left pixels via x - d (NaN d -> outside);
    the right maps reach ``pad`` columns left of the rectified frame (``right_margin``)."""
    h, w = d.shape
    mx, my = rectify_maps(params, "right", pad)
    xs = np.arange(pad, w + pad, dtype=np.float32)[None, :] - np.nan_to_num(d, nan=-1e6)
    ys = np.ascontiguousarray(np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)))
    xs = xs.astype(np.float32)
    cmx = cv2.remap(mx, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1e6)
    cmy = cv2.remap(my, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1e6)
    return cmx, cmy


def _separated_parts(
    cubes: Mapping[str, Cube],
    p: StereoParams,
    crop: tuple[slice, slice],
    maps: tuple[np.ndarray, np.ndarray],
    outside: np.ndarray,
) -> dict[str, Any]:
    """``diffuse`` (channel, y, x) and ``specular`` (camera, y, x) of cubes that carry them
    (``spectropol.preprocess.separation.add_separation``), warped like the intensities.

    The left camera's parts are rectified, the right camera's resampled with the composed maps
    ``maps`` (mx, my) of the intensities, both cropped to ``crop``; NaNs off ``outside`` (H, W)
    are filled from their neighbours, as the intensities are.  Returns nothing unless both
    cubes carry both parts.
    """
    cams = (p.left, p.right)
    if not all(
        isinstance(cubes[c], xr.Dataset) and {"diffuse", "specular"} <= set(cubes[c].data_vars)
        for c in cams
    ):
        return {}
    rows, cols = crop
    h, w = rows.stop - rows.start, cols.stop - cols.start
    diffuse = np.empty((len(CHANNELS), h, w), np.float32)
    specular = np.empty((len(cams), h, w), np.float32)
    for k, cam in enumerate(cams):
        ds = cubes[cam]
        diffuse_cam = _in_order(ds["diffuse"], {"colour": list(COLOURS)})
        stored = diffuse_cam.transpose("colour", "y", "x").values  # the stored layout
        parts = np.empty(stored.shape[1:] + (len(COLOURS) + 1,), np.float32)
        parts[..., : len(COLOURS)] = np.moveaxis(stored, 0, -1)
        del stored
        parts[..., len(COLOURS)] = ds["specular"].transpose("y", "x").values
        warped = rectify(parts, p, "left") if k == 0 else remap(parts, *maps)
        sub = np.ascontiguousarray(warped[crop])
        sub = _fill_channels(sub, ~np.isfinite(sub).all(-1) & ~outside[crop])
        first = CHANNELS.index(channel_labels(cam)[0])
        diffuse[first : first + len(COLOURS)] = np.moveaxis(sub[..., : len(COLOURS)], -1, 0)
        specular[k] = sub[..., len(COLOURS)]
    attrs = {k: dict(cubes[p.left][k].attrs) for k in ("diffuse", "specular")}
    return {
        "diffuse": (("channel", "y", "x"), diffuse, attrs["diffuse"]),
        "specular": (("camera", "y", "x"), specular, attrs["specular"]),
    }


def _pad_left(img: np.ndarray, pad: int) -> np.ndarray:
    """``img`` (H, W, ...) with ``pad`` columns of its first column added on the left: the left
    view on the right view's widened grid (flat there; those columns are dropped after)."""
    if not pad:
        return img
    widths = [(0, 0), (pad, 0)] + [(0, 0)] * (img.ndim - 2)
    return np.pad(img, widths, mode="edge")


def inner_rectangle(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) of a rectangle with only True pixels (greedy shrink)."""
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    if not len(rows):
        raise InputError(
            "the two cameras share no rectified area",
            fix="check the calibration and stereo.depth_range_mm",
        )
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    while r1 > r0 and c1 > c0:
        bad = [
            (~mask[r0, c0:c1]).sum(),
            (~mask[r1 - 1, c0:c1]).sum(),
            (~mask[r0:r1, c0]).sum(),
            (~mask[r0:r1, c1 - 1]).sum(),
        ]
        if not any(bad):
            return int(r0), int(r1), int(c0), int(c1)
        side = int(
            np.argmax(
                [bad[0] / (c1 - c0), bad[1] / (c1 - c0), bad[2] / (r1 - r0), bad[3] / (r1 - r0)]
            )
        )
        r0, r1, c0, c1 = (r0 + (side == 0), r1 - (side == 1), c0 + (side == 2), c1 - (side == 3))
    raise InputError("no common rectified area", fix="check the calibration")


def fused_frame(
    params: StereoParams | Mapping[str, Any] | str,
) -> tuple[list[int], tuple[int, int]]:
    """Where the fused cube of finite per-camera cubes lies: its ``crop_origin`` [row, col]
    (rectified-left px) and shape (rows, columns), from the calibration alone (``fuse`` crops
    to the :func:`inner_rectangle` of the rectified left view's coverage).  ``spectropol check``
    places the chart patch windows with it before any cube exists."""
    p = load_params(params)
    covered = np.isfinite(rectify(np.ones(p.shape, np.float32), p, "left"))
    r0, r1, c0, c1 = inner_rectangle(covered)
    return [r0, c0], (r1 - r0, c1 - c0)


def _fill_channels(img: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """Replace NaN values at ``holes`` pixels (H, W) of (H, W, C) by nearby finite ones."""
    if not holes.any():
        return img
    ys, xs = np.nonzero(holes)
    r0, r1 = max(ys.min() - 8, 0), ys.max() + 9
    c0, c1 = max(xs.min() - 8, 0), xs.max() + 9
    sub = img[r0:r1, c0:c1]
    for c in range(sub.shape[2]):
        sub[..., c] = fill_nan(sub[..., c], 2.0)
    return img


def fuse(
    cubes: Mapping[str, Cube],
    params: StereoParams | Mapping[str, Any] | str,
    *,
    method: str | None = None,
    depth_range_mm: tuple[float, float] = (350.0, 1000.0),
    disparity_map: np.ndarray | None = None,
    complete: bool = True,
    **disparity_kw: Any,
) -> xr.Dataset:
    """Fuse per-camera cubes ``{camera: cube}`` into the 24-channel dataset (module doc).

    ``disparity_map`` (rectified-left px, full grid) skips matching, e.g. for known truth.
    ``complete`` = False keeps a method's unknown pixels NaN (``sgbm``/``robust`` as they were;
    the ``census`` method is always complete).
    Returns variables ``intensity`` (channel, angle, y, x), ``disparity`` (y, x) px, ``fusion``
    (y, x) uint8 label (:data:`FUSION_FLAGS`), ``confidence`` (y, x) [0, 1] and ``valid`` (y, x)
    (both flat-fields good); attrs ``crop_origin`` [row, col] in rectified-left px, ``units``,
    ``method``.  Cubes that carry ``diffuse``/``specular`` (``spectropol.preprocess.separation``)
    add them, warped alike: ``diffuse`` (channel, y, x) and ``specular`` (camera, y, x).

    Parameters
    ----------
    cubes : mapping of str to cube
        Both cameras' cubes keyed by camera name: a Dataset with ``intensity`` (and ``valid``),
        a DataArray with dims colour, angle, y, x, or a plain (H, W, 3, 4) array; full scale.
    params : StereoParams, mapping or str
        The rig (``load_params``); the cubes must be its image size.
    method : str, optional
        Disparity method (``METHODS``; ``robust`` when None).
    depth_range_mm : tuple of float
        Nearest and farthest scene depth, mm (``search_range``).
    disparity_map : numpy.ndarray, optional
        Known disparity (H, W), rectified-left px; skips matching (method ``given``).
    complete : bool
        Fill unknown disparities of single-estimate methods.
    **disparity_kw
        Options passed to ``disparity`` (or ``census``'s ``dense``).

    Returns
    -------
    xarray.Dataset
        The fused cube, variables and attrs as above.

    Raises
    ------
    InputError
        A camera's cube is missing, of the wrong shape, or not the calibration's size.
    """
    p = load_params(params)
    missing = [c for c in (p.left, p.right) if c not in cubes]
    if missing:
        raise InputError(f"no cube for camera(s) {missing}", fix="give both cameras' cubes")
    left, valid_l = cube_arrays(cubes[p.left], p.left)
    right, valid_r = cube_arrays(cubes[p.right], p.right)
    for cam, arr in ((p.left, left), (p.right, right)):
        if arr.shape[:2] != p.shape:
            raise InputError(
                f"cube of {cam!r} is {arr.shape[:2]}, calibration is {p.shape}",
                fix="calibrate with frames of the same size as the captures",
            )
    name = method or DEFAULT_METHOD
    g = COLOURS.index("G")
    h, w = p.shape
    search = search_range(p, depth_range_mm)
    pad = right_margin(p, search[1])
    rect_l = rectify(left, p, "left")
    del left
    cov_l = np.isfinite(rect_l[:, :, g]).all(-1)
    label = np.zeros((h, w), np.uint8)
    conf: np.ndarray | None = None
    if disparity_map is not None:
        d = np.asarray(disparity_map, np.float32)
        matched = np.isfinite(d)
        name = "given"
    elif name in MULTICHANNEL:
        rect_r = rectify(right, p, "right", pad)
        res = dense(_pad_left(rect_l, pad), rect_r, search=search, **disparity_kw)
        del rect_r
        d, label, conf = (a[:, pad:] for a in (res.disparity, res.label, res.confidence))
    else:
        rect_g_r = rectify(np.ascontiguousarray(right[:, :, g]), p, "right", pad)
        if name == "robust" and "noise" not in disparity_kw:
            noise = _pad_left(polarization_residual(rect_l, g), pad)
            disparity_kw = {**disparity_kw, "noise": noise}
        grey_l = _pad_left(rect_l[:, :, g, 0], pad)
        d, matched = (
            a[:, pad:]
            for a in disparity_and_matched(
                grey_l, rect_g_r[..., 0], name, search=search, **disparity_kw
            )
        )
        del rect_g_r
    if conf is None:  # single-estimate methods: matched where matched, the rest filled
        x_right = np.arange(w, dtype=np.float32)[None, :] - d
        known = np.isfinite(d) & (x_right >= -pad) & (x_right <= w - 1)  # not beyond the frame
        d = np.where(known, d, np.nan).astype(np.float32)
        matched &= known
        label = np.where(matched, 0, FUSION_FLAGS.index("interpolated")).astype(np.uint8)
        conf = np.where(matched, 1.0, np.where(known, FILLED_CONFIDENCE, 0.0)).astype(np.float32)
        if complete and (~known & cov_l).any() and known.any():
            # sources: not the left band that the right camera sees only at disparities
            # below the median (frame-occluded there, so a match is a guess)
            src = known & (np.arange(w)[None, :] >= np.median(d[known]) - pad)
            guide = fill_guide(rect_l, polarization_residual(rect_l, g))
            d = np.where(known, d, epipolar_fill(np.where(src, d, np.nan), ~known, guide))
    r0, r1, c0, c1 = inner_rectangle(cov_l)
    crop = (slice(r0, r1), slice(c0, c1))
    mx, my = _shifted_maps(p, d, pad)
    seen_r = np.isfinite(remap(np.ones(p.shape, np.float32), mx, my))
    outside = ~(seen_r & cov_l)
    label[outside] = FUSION_FLAGS.index("outside")
    conf = np.where(outside, 0, conf).astype(np.float32)
    valid = rectify(valid_l.astype(np.float32), p, "left") > 0.999
    valid &= remap(valid_r.astype(np.float32), mx, my) > 0.999
    out = np.empty((len(CHANNELS), len(ANGLES_DEG), r1 - r0, c1 - c0), np.float32)
    warped_r = remap(right.reshape(h, w, -1), mx, my)
    del right
    for cam, rect in ((p.left, rect_l), (p.right, warped_r)):
        sub = np.ascontiguousarray(rect[crop]).reshape(r1 - r0, c1 - c0, -1)
        holes = ~np.isfinite(sub).all(-1) & ~outside[crop]
        sub = _fill_channels(sub, holes).reshape(r1 - r0, c1 - c0, len(COLOURS), -1)
        first = CHANNELS.index(channel_labels(cam)[0])
        out[first : first + len(COLOURS)] = np.moveaxis(sub, (2, 3), (0, 1))
    del rect_l, warped_r, sub  # the separated parts below need neither
    separated = _separated_parts(cubes, p, crop, (mx, my), outside)
    d_crop, v_crop = d[crop], valid[crop]
    units = getattr(cubes[p.left], "attrs", {}).get("units", "flat-fielded, full scale")
    return xr.Dataset(
        {
            "intensity": (("channel", "angle", "y", "x"), out, {"units": units}),
            "disparity": (
                ("y", "x"),
                np.where(outside[crop], np.nan, d_crop).astype(np.float32),
                {"units": "px", "long_name": "x_left - x_right, rectified"},
            ),
            "fusion": (
                ("y", "x"),
                label[crop],
                {
                    "flag_values": list(range(len(FUSION_FLAGS))),
                    "flag_meanings": " ".join(FUSION_FLAGS),
                    "long_name": "fusion label",
                },
            ),
            "confidence": (
                ("y", "x"),
                conf[crop],
                {"units": "1", "long_name": "disparity confidence"},
            ),
            "valid": (("y", "x"), v_crop, {"long_name": "both flat-fields good"}),
            **separated,
        },
        coords={
            "channel": np.array(CHANNELS, dtype=object),
            "angle": np.array(ANGLES_DEG, dtype=np.int64),
            **({"camera": np.array([p.left, p.right], dtype=object)} if separated else {}),
        },
        attrs={
            "crop_origin": [int(r0), int(c0)],
            "units": units,
            "method": name,
            "left": p.left,
            "right": p.right,
            "search_px": [float(search[0]), float(search[1])],
            "depth_range_mm": [float(v) for v in depth_range_mm],
        },
    )
