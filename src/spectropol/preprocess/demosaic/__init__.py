"""Demosaicking of the colour-polarization (CPFA) mosaic into labelled 12-channel cubes.

``demosaic(raw)`` turns one raw 2-D mosaic into a float32 DataArray with dims
``(colour, angle, y, x)`` (band-major, like the fused cube) in units of full scale
(1.0 = 2^bit_depth - 1).  Methods:

* ``eari`` (default) - edge-aware residual interpolation with an intensity guide and a
  polarization-aware Stokes step; see :mod:`spectropol.demosaic.eari` for the algorithm.
* ``bilinear`` - per-channel bilinear interpolation (the baseline).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import xarray as xr

from ...core.constants import ANGLES_DEG, COLOURS, CUBE_DIMS
from ...core.errors import InputError
from ...core.layouts import DEFAULT_LAYOUT, Layout, get_layout
from .bilinear import bilinear as _bilinear
from .eari import eari as _eari

DEFAULT_METHOD = "eari"
METHODS: dict[str, Callable[[np.ndarray, Layout], np.ndarray]] = {
    "eari": _eari,
    "bilinear": _bilinear,
}


def demosaic_array(
    raw: np.ndarray,
    method: str | None = None,
    layout: str | Mapping | Layout = DEFAULT_LAYOUT,
    bit_depth: int = 12,
) -> np.ndarray:
    """Demosaic ``raw`` (H, W) in DN into a plain float32 array (H, W, 3, 4), full-scale units.

    The numpy kernels' order; ``demosaic`` labels the same memory ``(colour, angle, y, x)``.
    The returned array is a view of a band-major buffer, so it is not C-contiguous.

    Parameters
    ----------
    raw : numpy.ndarray
        The 2-D mosaic (H, W) in DN; H and W multiples of 4 and at least 8.
    method : str, optional
        A key of ``METHODS`` (``eari`` when None).
    layout : str, mapping or Layout
        The mosaic's layout, default the IMX250MYR's.
    bit_depth : int
        ADC bit depth: 1.0 in the output is 2^bit_depth - 1 DN.

    Returns
    -------
    numpy.ndarray
        (H, W, 3, 4) float32, colour R G B and angle 0 45 90 135 deg, full-scale units.

    Raises
    ------
    InputError
        Unknown method, or a raw frame that is not 2-D or not a multiple of 4 (>= 8).

    Examples
    --------
    >>> raw = np.full((8, 8), 4095, np.uint16)
    >>> cube = demosaic_array(raw, "bilinear")
    >>> cube.shape, cube.dtype, float(cube.min()), float(cube.max())
    ((8, 8, 3, 4), dtype('float32'), 1.0, 1.0)
    """
    name = method or DEFAULT_METHOD
    if name not in METHODS:
        raise InputError(
            f"unknown demosaic method {name!r}",
            fix=f"use one of {sorted(METHODS)} (config demosaic.method)",
        )
    lay = get_layout(layout)
    raw = np.asarray(raw)
    if raw.ndim != 2:
        raise InputError(f"raw mosaic must be 2-D, got shape {raw.shape}")
    if raw.shape[0] % 4 or raw.shape[1] % 4 or min(raw.shape) < 8:
        raise InputError(
            f"raw mosaic size {raw.shape} is not a multiple of the 4x4 super-pixel (>= 8)",
            fix="crop to multiples of 4",
        )
    scaled = raw.astype(np.float32) * np.float32(1.0 / ((1 << int(bit_depth)) - 1))
    return METHODS[name](scaled, lay)


def demosaic(
    raw: np.ndarray,
    method: str | None = None,
    layout: str | Mapping | Layout = DEFAULT_LAYOUT,
    bit_depth: int = 12,
) -> xr.DataArray:
    """Demosaic a raw mosaic (H, W) in DN into a labelled cube.

    Parameters
    ----------
    raw : numpy.ndarray
        The 2-D mosaic (H, W) in DN (integers, or float averages of frames); H and W multiples
        of 4 and at least 8.
    method : str, optional
        ``eari`` (the default when None) or ``bilinear``.
    layout : str, mapping or Layout
        The mosaic's layout (``spectropol.core.layouts``), default the IMX250MYR's.
    bit_depth : int
        ADC bit depth: 1.0 in the output is 2^bit_depth - 1 DN.

    Returns
    -------
    xarray.DataArray
        ``intensity``, float32, dims ``(colour, angle, y, x)`` (C-contiguous), colour coords
        R G B, angle coords 0 45 90 135 (deg), in units of full scale; attrs ``units``,
        ``method``, ``layout`` (name; its cells in ``layout_angles``, ``layout_colours``),
        ``bit_depth``.

    Raises
    ------
    InputError
        Unknown method, a raw frame that is not 2-D or not a multiple of the 4x4 super-pixel.

    Examples
    --------
    >>> cube = demosaic(np.full((8, 8), 4095, np.uint16), "bilinear")
    >>> cube.dims, cube.shape
    (('colour', 'angle', 'y', 'x'), (3, 4, 8, 8))
    >>> float(cube.sel(colour="G", angle=45).mean())
    1.0
    """
    lay = get_layout(layout)
    # the kernels fill a (3, 4, H, W) buffer and return its (H, W, 3, 4) view: moving the axes
    # back is a view of that contiguous buffer, no copy
    cube = np.moveaxis(demosaic_array(raw, method, lay, bit_depth), (2, 3), (0, 1))
    return xr.DataArray(
        cube,
        dims=CUBE_DIMS,
        coords={
            "colour": np.array(COLOURS, dtype=object),
            "angle": np.array(ANGLES_DEG, dtype=np.int64),
        },
        name="intensity",
        attrs={
            "units": f"full scale (1.0 = 2^{int(bit_depth)} - 1 DN)",
            "method": method or DEFAULT_METHOD,
            "layout": lay.name,
            "layout_angles": [list(r) for r in lay.angles],
            "layout_colours": [list(r) for r in lay.colours],
            "bit_depth": int(bit_depth),
        },
    )


def layout_of(attrs: Mapping) -> Layout:
    """The layout recorded in a cube's (or master's) attrs.

    The explicit cells (``layout_angles``, ``layout_colours``, as ``demosaic`` writes them) win;
    older attrs with only the ``layout`` name are looked up in ``LAYOUTS``.

    Parameters
    ----------
    attrs : mapping
        The attrs of a cube or master (``layout`` and, usually, its cells).

    Returns
    -------
    Layout
        The mosaic layout.

    Raises
    ------
    InputError
        If the name is unknown or the cells are not a valid layout (``get_layout``).

    Examples
    --------
    >>> cube = demosaic(np.zeros((8, 8), np.uint16), "bilinear")
    >>> layout_of(cube.attrs).name
    'IMX250MYR'
    >>> layout_of({"layout": "IMX250MYR"}).angles
    ((90, 45), (135, 0))
    """
    if "layout_angles" in attrs:
        return get_layout(
            {
                "name": attrs["layout"],
                "angles": attrs["layout_angles"],
                "colours": attrs["layout_colours"],
            }
        )
    return get_layout(attrs["layout"])


__all__ = ["CUBE_DIMS", "DEFAULT_METHOD", "METHODS", "demosaic", "demosaic_array", "layout_of"]
