"""The zarr stores of a scene's products (stokes.zarr, reflectance.zarr), written tile by tile.

Both stores carry the source's fusion label ``fusion`` (uint8, CF ``flag_values`` /
``flag_meanings``) and ``confidence`` (0..1) per pixel, and its attrs (e.g. the fused cube's
``crop_origin``), so that each product can be read and located on its own.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..core.constants import CHANNELS, WAVELENGTHS_NM
from ..io.provenance import flag_attrs
from ..io.reflectance import SOURCE_DESCRIPTIONS
from ..io.zarrio import (
    AOLP_GRID,
    COMPLETE_ATTR,
    DOLP_GRID,
    FRACTION,
    INTENSITY,
    LOSSLESS,
    REFLECTANCE,
    S0_GRID,
    S12_GRID,
    Precision,
    compressors,
)
from .compute import Tile
from .fusion import CONFIDENCE_ATTRS, FUSION_ATTRS
from .polarimetry import AOLP_RANGE_DEG

STOKES_VARS: tuple[str, ...] = ("S0", "S1", "S2", "DoLP", "AoLP", "U")
SOURCES: tuple[str, ...] = ("I", "U")
"""Reflectance sources of a tile: ``I`` = r from S0, ``U`` = r' from the unpolarized part."""


STORE_PRECISION: dict[str, dict[str, Precision]] = {
    "stokes": {
        **{v: S0_GRID for v in ("S0", "U", "diffuse")},
        "S1": S12_GRID,
        "S2": S12_GRID,
        "specular": INTENSITY,
        "DoLP": DOLP_GRID,
        "AoLP": AOLP_GRID,
    },
    "reflectance": {"reflectance": REFLECTANCE, "reflectance_std": FRACTION},
}
"""Stored precision by store and variable (raw and synthetic sessions); every other variable
(labels, flags, the fusion's ``confidence``) is lossless.  Published mode stores everything
lossless (``store_precision``): users compare its values with the published recipe in float32."""


def store_precision(kind: str, source: str) -> dict[str, Precision]:
    """The :class:`~spectropol.io.zarrio.Precision` by variable of store ``kind`` (stokes,
    reflectance) in ``source`` mode (``published``: none, every value as computed)."""
    return {} if source == "published" else dict(STORE_PRECISION[kind])


CHUNK_PIXELS: dict[str, int] = {"stokes": 1 << 17, "reflectance": 1 << 16}
"""Image pixels (rows x columns) per zarr chunk: 3 MB Stokes (6 channels) and 9 MB reflectance
(36 bands) chunks whatever ``tile_rows`` is, as few chunks as rows allow."""


def store_chunks(kind: str, tile_rows: int, width: int) -> dict[str, int]:
    """Chunk sizes by dimension of store ``kind`` (stokes, reflectance): one tile of rows, and
    columns for about ``CHUNK_PIXELS[kind]`` pixels."""
    x = min(width, max(256, CHUNK_PIXELS[kind] // tile_rows))
    if kind == "stokes":
        return {"channel": len(CHANNELS), "y": tile_rows, "x": x}
    return {"source": 1, "wavelength": len(WAVELENGTHS_NM), "y": tile_rows, "x": x}


class TiledZarr:
    """A zarr store of ``height`` rows written tile by tile (one chunk row per tile).

    ``precision``: :class:`~spectropol.io.zarrio.Precision` by variable (default lossless),
    applied to every tile.

    xarray writes the first tile (labels, attrs, encodings) and the arrays are then resized to
    the full height; later tiles go straight into the zarr arrays' row ranges. Every chunk is
    written (``write_empty_chunks``: no test for all-NaN chunks, a quarter of the write time).

    Parameters
    ----------
    path : pathlib.Path
        The store to write.
    chunks : dict of str to int
        Chunk size per dimension (``store_chunks``); ``y`` is the tile height.
    height : int
        Rows of the full image.
    """

    def __init__(
        self,
        path: Path,
        chunks: dict[str, int],
        height: int,
        precision: dict[str, Precision] | None = None,
    ):
        self.path = path
        self.chunks = chunks
        self.height = height
        self.precision = precision or {}
        self._group: Any = None
        self._arrays: dict[str, Any] = {}

    def write(self, ds: xr.Dataset) -> None:
        """Write one row tile (``ds`` with a ``y`` coordinate of consecutive rows)."""
        if self._group is None:
            self._create(ds)
        y0 = int(ds["y"].values[0])
        rows = slice(y0, y0 + ds.sizes["y"])
        for name, var in ds.data_vars.items():
            index = tuple(rows if d == "y" else slice(None) for d in var.dims)
            kept = self.precision.get(name, LOSSLESS)
            refs = [ds[r].values for r in kept.reference]
            self._arrays[name][index] = kept.round(var.values, *refs)

    def _create(self, ds: xr.Dataset) -> None:
        import zarr

        computed, ds = ds, ds.copy()
        enc = {}
        for v in ds.data_vars:
            enc[v] = {
                "compressors": compressors(),
                "chunks": tuple(self.chunks.get(d, ds[v].sizes[d]) for d in ds[v].dims),
            }
            kept = self.precision.get(str(v), LOSSLESS)
            ds[v] = kept.apply(ds[v], *(computed[r] for r in kept.reference))
            if kept.dtype is not None:
                enc[v]["dtype"] = kept.dtype
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            ds.to_zarr(self.path, mode="w", encoding=enc, consolidated=False, zarr_format=3)
        self._group = zarr.open_group(self.path, mode="r+")
        for name in [*ds.data_vars, "y"]:
            dims = ds[name].dims
            shape = tuple(self.height if d == "y" else ds.sizes[d] for d in dims)
            self._group[name].resize(shape)
            self._arrays[name] = self._group[name].with_config({"write_empty_chunks": True})
        self._arrays["y"][:] = np.arange(self.height)

    def finish(self) -> None:
        """Mark the store complete and consolidate its metadata."""
        import zarr

        self._group.attrs[COMPLETE_ATTR] = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self.path)


def label_variables(
    tile: Tile, label_attrs: dict[str, dict[str, Any]] | None = None
) -> dict[str, xr.Variable]:
    """``fusion`` and ``confidence`` (y, x) of ``tile``, with ``label_attrs[name]`` attributes
    (default ``FUSION_ATTRS`` / ``CONFIDENCE_ATTRS``)."""
    label_attrs = label_attrs or {}
    return {
        "fusion": xr.Variable(
            ("y", "x"), tile.labels.fusion, label_attrs.get("fusion", FUSION_ATTRS)
        ),
        "confidence": xr.Variable(
            ("y", "x"), tile.labels.confidence, label_attrs.get("confidence", CONFIDENCE_ATTRS)
        ),
    }


def stokes_dataset(
    tile: Tile,
    width: int,
    attrs: dict[str, Any],
    min_s0: float,
    label_attrs: dict[str, dict[str, Any]] | None = None,
) -> xr.Dataset:
    """The stokes.zarr variables of ``tile``: S0 S1 S2 DoLP AoLP U, ``defined``, ``valid``,
    ``fusion``, ``confidence`` (``label_variables``)."""
    dims = ("channel", "y", "x")
    st = tile.stokes
    intensity = {"units": "1", "description": "normalised intensity (flat-field white ~ 1)"}
    var_attrs = {
        "S0": dict(intensity, long_name="total intensity S0"),
        "S1": dict(intensity, long_name="S1 = I0 - I90"),
        "S2": dict(intensity, long_name="S2 = I45 - I135"),
        "U": dict(intensity, long_name="unpolarized part U = S0 - sqrt(S1^2 + S2^2)"),
        "DoLP": {
            "units": "1",
            "long_name": "degree of linear polarization sqrt(S1^2 + S2^2) / S0",
            "clipped": "no: the measured value, noise can put it slightly above 1",
        },
        "AoLP": {
            "units": "deg",
            "long_name": "angle of linear polarization",
            "valid_range": list(AOLP_RANGE_DEG),
            "interval": "[-90, 90)",
        },
    }
    values = dict(zip(STOKES_VARS, (st.s0, st.s1, st.s2, st.dolp, st.aolp, st.u), strict=True))
    data = {k: xr.Variable(dims, v, var_attrs[k]) for k, v in values.items()}
    data["defined"] = xr.Variable(
        dims,
        st.defined,
        {
            "long_name": f"DoLP/AoLP defined (S0 > min_s0 = {min_s0:g}, finite)",
            **flag_attrs("defined", "undefined"),
        },
    )
    data["valid"] = xr.Variable(
        ("y", "x"),
        tile.labels.valid,
        {
            "long_name": "flat-field valid: both cameras' flat-field masks good at this pixel",
            **flag_attrs("valid", "invalid"),
        },
    )
    data |= label_variables(tile, label_attrs)
    return xr.Dataset(data, coords=_coords(tile, width), attrs=attrs)


def reflectance_dataset(
    tile: Tile,
    width: int,
    attrs: dict[str, Any],
    label_attrs: dict[str, dict[str, Any]] | None = None,
    sources: tuple[str, ...] = SOURCES,
    matrix: np.ndarray | None = None,
) -> xr.Dataset:
    """The reflectance.zarr variables of ``tile``: the ``sources`` of r and r' stored as
    cubes (source, wavelength, y, x; none: no ``reflectance``), ``M`` (wavelength, channel)
    when ``matrix`` is given, ``fusion`` and ``confidence`` (``label_variables``), and
    ``reflectance_std`` (y, x), the per-pixel std of r, when the tile has it."""
    coords = _coords(tile, width)
    kept = [k for k, s in enumerate(SOURCES) if s in sources]
    coords["wavelength"] = ("wavelength", WAVELENGTHS_NM, {"units": "nm"})
    data: dict[str, xr.Variable] = {}
    if kept:
        coords["source"] = (
            "source",
            np.array([SOURCES[k] for k in kept], dtype=object),
            {"description": "; ".join(SOURCE_DESCRIPTIONS[SOURCES[k]] for k in kept)},
        )
        data["reflectance"] = xr.Variable(
            ("source", "wavelength", "y", "x"),
            tile.reflectance[kept] if len(kept) < len(SOURCES) else tile.reflectance,
            {"units": "1", "long_name": "spectral reflectance factor"},
        )
    if matrix is None:
        del coords["channel"]
    else:
        data["M"] = xr.Variable(("wavelength", "channel"), np.asarray(matrix, np.float32), M_ATTRS)
    data |= label_variables(tile, label_attrs)
    if tile.reflectance_std is not None:
        data["reflectance_std"] = xr.Variable(
            ("y", "x"),
            tile.reflectance_std,
            {
                "units": "1",
                "long_name": "standard deviation of r (RMS over wavelength)",
                "model": "sigma^2 = bias ||S0||^2 + propagated sensor noise "
                "(spectropol.spectral.posterior_std; M.zarr attrs)",
            },
        )
    return xr.Dataset(data, coords=coords, attrs=attrs)


M_ATTRS: dict[str, str] = {
    "units": "1",
    "long_name": "reconstruction matrix M: reflectance per unit intensity (float32, as used)",
    "reconstruct": "reflectance of a source = xr.dot(M, stokes.zarr[var], dim='channel') "
    "with var S0 (I), U (U) or diffuse (D); spectropol.products.open_reflectance does it "
    "for the sources not stored here",
}


def _coords(tile: Tile, width: int) -> dict[str, Any]:
    return {
        "channel": ("channel", np.array(CHANNELS, dtype=object)),
        "y": ("y", np.arange(tile.rows.start, tile.rows.stop), {"units": "px"}),
        "x": ("x", np.arange(width), {"units": "px"}),
    }
