"""The checkerboard's grey image from one raw frame: the mosaic flat-fielded pixel by pixel.

Corner detection needs one grey image, not the 12 channels.  Instead of demosaicking the frame
(EARI) and flat-fielding the cube, every raw pixel is flat-fielded with the master of its own
(colour, angle) channel at that pixel (the method's Eq. 1, without the level factor):

    g = (raw / F - p / F - d) / (w - d),

``F`` the full scale (2**bit_depth - 1), ``p`` the dark's fixed pattern in DN (averaged raw dark
minus its pedestal, removed as ``preprocess.flatfield.demosaic_frame`` removes it), ``d`` and
``w`` the master dark and white (``master_white``) of the pixel's channel at the pixel.  ``g`` is
the board's reflectance relative to the white target (1 = the white) in every colour and angle
alike, so the mosaic is already a grey image at full resolution, with no interpolation: no
demosaic phase error shifts the corners.  The board's sheen is slightly polarized, which
modulates the four angles of a cell a little; the refinement's blur
(``board.REFINE_SIGMA_PX``) averages it.  A pixel is NaN where the master is invalid.

:func:`board_flat` reduces a camera's master (two 12-channel cubes) once to the two (H, W)
planes ``offset = p / F + d`` and ``gain = 1 / (w - d)``; :func:`board_image` is then one
multiply-add per pixel: ``g = (raw / F - offset) * gain``.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..core.constants import ANGLES_DEG, COLOURS
from ..core.errors import InputError
from ..core.layouts import Layout

BOARD_FLAT_VARIABLES = ("offset", "gain")
"""Variables of a board flat (:func:`board_flat`)."""


def own_channel(cube: np.ndarray, layout: Layout) -> np.ndarray:
    """Each pixel's value in its own (colour, angle) channel: (3, 4, H, W) -> mosaic (H, W).

    Parameters
    ----------
    cube : numpy.ndarray
        A demosaicked cube (colour, angle, y, x), H and W multiples of 4.
    layout : Layout
        The mosaic layout the cube was demosaicked with.

    Returns
    -------
    numpy.ndarray
        (H, W) float32: ``cube[colour(y, x), angle(y, x), y, x]``.

    Examples
    --------
    >>> from spectropol.core.layouts import get_layout, mosaic
    >>> cube = np.random.default_rng(0).random((3, 4, 8, 8), dtype=np.float32)
    >>> layout = get_layout("IMX250MYR")
    >>> bool((own_channel(cube, layout) == mosaic(cube.transpose(2, 3, 0, 1), layout)).all())
    True
    """
    out = np.empty(cube.shape[2:], np.float32)
    for ci, colour in enumerate(COLOURS):
        for ai, angle in enumerate(ANGLES_DEG):
            for dy, dx in layout.offsets(colour, angle):
                out[dy::4, dx::4] = cube[ci, ai, dy::4, dx::4]
    return out


def board_flat(master: xr.Dataset) -> xr.Dataset:
    """A camera's flat-field master reduced to the two planes :func:`board_image` uses.

    Parameters
    ----------
    master : xarray.Dataset
        The camera's flat-field master (``preprocess.flatfield.master_white``: ``dark``,
        ``white`` (colour, angle, y, x), ``dark_raw``, ``valid`` (y, x) and its attrs).

    Returns
    -------
    xarray.Dataset
        ``offset`` (y, x) float32, ``p / F + d`` in full scale, and ``gain`` (y, x) float32,
        ``1 / (w - d)`` per full scale, NaN where the master is invalid (module doc); attrs
        ``bit_depth``, ``layout``, ``method`` and ``dark_pedestal_dn`` of the master.

    Examples
    --------
    A white target read at its own level gives 1, half-way to the dark 0.5:

    >>> from spectropol.core.layouts import mosaic
    >>> from spectropol.preprocess.flatfield import master_dark, master_white
    >>> dark = master_dark(np.full((2, 16, 16), 60, np.uint16), "bilinear")
    >>> scene = np.full((16, 16, 3, 4), 2000, np.float32)
    >>> scene[:, :8] *= 0.8
    >>> white = mosaic(scene).astype(np.uint16)
    >>> flat = board_flat(master_white(np.stack([white] * 2), dark))
    >>> half = (60 + (white - 60) // 2).astype(np.uint16)
    >>> board_image(white, flat).round(3).min(), board_image(half, flat).round(3).max()
    (np.float32(1.0), np.float32(0.5))
    """
    from ..preprocess.demosaic import layout_of  # the demosaic package only here

    full = float((1 << int(master.attrs["bit_depth"])) - 1)
    layout = layout_of(master.attrs)
    dims = ("colour", "angle", "y", "x")
    dark = own_channel(master["dark"].transpose(*dims).values, layout)
    white = own_channel(master["white"].transpose(*dims).values, layout)
    pattern = master["dark_raw"].values - np.float32(master.attrs["dark_pedestal_dn"])
    offset = (pattern / np.float32(full) + dark).astype(np.float32)
    span = white - dark
    ok = master["valid"].values & (span > 0)
    gain = np.divide(1.0, span, out=np.full(span.shape, np.nan, np.float32), where=ok)
    attrs = {k: master.attrs[k] for k in ("bit_depth", "layout", "method", "dark_pedestal_dn")}
    return xr.Dataset(
        {
            "offset": (("y", "x"), offset, {"units": "1 (full scale)"}),
            "gain": (("y", "x"), gain, {"units": "1 / full scale", "long_name": "1 / (w - d)"}),
        },
        attrs=attrs
        | {"board_image": "g = (raw / (2**bit_depth - 1) - offset) * gain (1 = the white)"},
    )


def board_image(raw: np.ndarray, flat: xr.Dataset, path: str | None = None) -> np.ndarray:
    """Grey checkerboard image (H, W) float32 of one raw mosaic (module doc).

    Parameters
    ----------
    raw : numpy.ndarray
        The raw mosaic (H, W) in DN, the flat's size.
    flat : xarray.Dataset
        The camera's :func:`board_flat`.
    path : str, optional
        Named in an error.

    Returns
    -------
    numpy.ndarray
        (H, W) float32 reflectance relative to the white target (1 = the white); NaN where the
        master is invalid.

    Raises
    ------
    InputError
        The frame and the flat differ in size.
    """
    offset, gain = flat["offset"].values, flat["gain"].values
    if raw.shape != offset.shape:
        raise InputError(
            f"frame is {raw.shape}, the flat-field master {offset.shape}",
            path=path,
            fix="use the flat-field master of the same camera and size",
        )
    scale = np.float32(1.0 / ((1 << int(flat.attrs["bit_depth"])) - 1))
    out = raw.astype(np.float32)
    out *= scale
    out -= offset
    out *= gain
    return out
