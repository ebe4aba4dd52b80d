"""A scene's reflectance: the stored 36-band cubes, and the others rebuilt from Stokes.

``spectropol.products.open_reflectance`` is :func:`open_reflectance` (here, in ``io``, so that
the ENVI export can use it).

Each reflectance source is M (36 x 6) times one six-channel quantity of ``stokes.zarr``:
``I``: r = M S0, ``U``: r' = M U, ``D``: r_d = M diffuse.  ``reflectance.zarr`` stores the
sources of config ``storage.reflectance_sources`` (default ``I``) as ``reflectance`` (source,
wavelength, y, x) and M itself as ``M`` (wavelength, channel), so every other source is one
product away: :func:`open_reflectance` returns any of them, stored or not, as the same labelled
lazy DataArray (plain xarray: ``xr.dot(refl.M, stokes.U, dim="channel")``).  Lazy without
dask: an xarray backend array (``_SourcesArray``) reads, for the rows and columns asked, the
stored cube or the Stokes variable and multiplies by M, so a viewer or an export that reads
row blocks holds one block at a time.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

from ..core.errors import InputError

SOURCE_STOKES: dict[str, str] = {"I": "S0", "U": "U", "D": "diffuse"}
"""The ``stokes.zarr`` variable (channel, y, x) each reflectance source is M times."""

SOURCE_DESCRIPTIONS: dict[str, str] = {
    "I": "r = M S0",
    "U": "r' = M U (polarization-filtered)",
    "D": "r_d = M D (diffuse part, separation)",
}

DEFAULT_STORED_SOURCES: tuple[str, ...] = ("I",)
"""Sources stored as 36-band cubes by default (config ``storage.reflectance_sources``)."""

DEFAULT_PUBLISHED_SOURCES: tuple[str, ...] = ()
"""The same in published mode (config ``storage.published_reflectance_sources``): none, every
source is M_s times the lossless Stokes on read (a stored r cube alone would be about the size
of the input TIFFs)."""


def stored_sources(value: Sequence[str] | None) -> tuple[str, ...]:
    """Config ``storage.reflectance_sources`` validated, in the order I, U, D.

    Parameters
    ----------
    value
        Source labels (``I``, ``U``, ``D``); None = ``DEFAULT_STORED_SOURCES``.

    Returns
    -------
    tuple of str
        The sources to store, in canonical order.

    Raises
    ------
    InputError
        An unknown label.

    Examples
    --------
    >>> stored_sources(["D", "I"]), stored_sources(None), stored_sources([])
    (('I', 'D'), ('I',), ())
    """
    if value is None:
        return DEFAULT_STORED_SOURCES
    unknown = sorted(set(map(str, value)) - set(SOURCE_STOKES))
    if unknown:
        raise InputError(
            f"unknown reflectance sources {unknown} in storage.reflectance_sources",
            fix=f"use a list of {list(SOURCE_STOKES)}",
        )
    return tuple(s for s in SOURCE_STOKES if s in set(map(str, value)))


def _scene_folder(path: str | Path) -> Path:
    path = Path(path)
    return path.parent if path.name == "reflectance.zarr" else path


def open_reflectance(
    scene_dir: str | Path, source: str | Sequence[str] | None = None
) -> xr.DataArray:
    """A scene's reflectance (source, wavelength, y, x), lazy, whichever sources are stored.

    Stored sources are read from ``reflectance.zarr``; the others are ``M`` (stored in
    ``reflectance.zarr``) times the matching ``stokes.zarr`` variable (``SOURCE_STOKES``),
    computed block by block on access (dask).  The coordinate ``stored`` (source) says which
    is which.

    Parameters
    ----------
    scene_dir
        ``results/products/<scene>`` (or its ``reflectance.zarr``).
    source
        One label, a list of labels, or None: every source the scene has (I, U, and D when
        ``stokes.zarr`` holds the separation).

    Returns
    -------
    xarray.DataArray
        ``reflectance`` (source, wavelength, y, x) float32, units 1; attrs of the stored
        variable plus the store's ``crop_origin`` when present.

    Raises
    ------
    InputError
        Missing or incomplete stores, or a source the scene cannot give.
    """
    from .zarrio import read_zarr

    folder = _scene_folder(scene_dir)
    refl = read_zarr(folder / "reflectance.zarr", load=False)
    stored = [str(s) for s in refl["source"].values] if "reflectance" in refl else []
    stokes = None
    if (folder / "stokes.zarr").is_dir() and (set(SOURCE_STOKES) - set(stored)):
        stokes = read_zarr(folder / "stokes.zarr", load=False)
    derivable = (
        [s for s, v in SOURCE_STOKES.items() if v in stokes] if stokes is not None and "M" in refl
        else []
    )  # fmt: skip
    have = [s for s in SOURCE_STOKES if s in stored or s in derivable]
    wanted = have if source is None else [source] if isinstance(source, str) else list(source)
    missing = [s for s in wanted if s not in have]
    if missing:
        raise InputError(
            f"reflectance sources {missing} are neither stored nor derivable here (has {have})",
            path=folder / "reflectance.zarr",
            fix=f"choose from {have}",
        )
    attrs = dict(refl["reflectance"].attrs) if stored else {
        "units": "1", "long_name": "spectral reflectance factor"
    }  # fmt: skip
    attrs.pop("stored_precision", None)  # stated per source (coordinate ``precision``)
    if "crop_origin" in refl.attrs:
        attrs["crop_origin"] = refl.attrs["crop_origin"]
    parts: list[tuple[xr.Variable, np.ndarray | None]] = []
    how = []
    for src in wanted:
        if src in stored:
            one = refl["reflectance"].sel(source=src, drop=True).transpose("wavelength", "y", "x")
            parts.append((one.variable, None))
            how.append(str(refl["reflectance"].attrs.get("stored_precision", "as computed")))
        else:
            var = stokes[SOURCE_STOKES[src]].transpose("channel", "y", "x")
            m = refl["M"].sel(channel=var["channel"].values).transpose("wavelength", "channel")
            parts.append((var.variable, np.asarray(m.values, np.float32)))
            how.append(f"not stored: M x stokes.zarr {SOURCE_STOKES[src]} (as stored there)")
    wavelengths = refl["wavelength"]
    shape = (len(wanted), wavelengths.size, refl.sizes["y"], refl.sizes["x"])
    lazy = indexing.LazilyIndexedArray(_SourcesArray(parts, shape))
    description = "; ".join(f"{s}: {SOURCE_DESCRIPTIONS[s]}" for s in wanted)
    out = xr.DataArray(
        xr.Variable(("source", "wavelength", "y", "x"), lazy),
        coords={
            "source": ("source", wanted, {"description": description}),
            "wavelength": wavelengths.variable,
            "y": refl["y"].variable,
            "x": refl["x"].variable,
            "stored": ("source", [s in stored for s in wanted]),
            "precision": ("source", how),
        },
    )
    out.name = "reflectance"
    out.attrs = attrs
    return out


class _SourcesArray(BackendArray):
    """(source, wavelength, y, x) float32 of stored cubes (wavelength, y, x) and of M times
    Stokes variables (channel, y, x), read for the region asked only (basic indexing)."""

    def __init__(self, parts: list[tuple[Any, np.ndarray | None]], shape: tuple[int, ...]):
        self.parts = parts
        self.shape = shape
        self.dtype = np.dtype(np.float32)

    def __getitem__(self, key: Any) -> np.ndarray:
        return indexing.explicit_indexing_adapter(
            key, self.shape, indexing.IndexingSupport.BASIC, self._read
        )

    def _read(self, key: tuple) -> np.ndarray:
        squeeze = [i for i, k in enumerate(key) if isinstance(k, (int, np.integer))]
        k_src, k_band, k_y, k_x = (
            slice(int(k), int(k) + 1) if isinstance(k, (int, np.integer)) else k for k in key
        )
        blocks = []
        for var, m in self.parts[k_src]:
            if m is None:
                block = np.asarray(var[k_band, k_y, k_x].values, np.float32)
            else:
                values = np.asarray(var[:, k_y, k_x].values, np.float32)
                mk = m[k_band]  # (bands, 6) @ (6, pixels): one BLAS product
                block = (mk @ values.reshape(len(values), -1)).reshape(len(mk), *values.shape[1:])
            blocks.append(block)
        bands = len(range(self.shape[1])[k_band])
        rows, cols = len(range(self.shape[2])[k_y]), len(range(self.shape[3])[k_x])
        out = np.stack(blocks) if blocks else np.empty((0, bands, rows, cols), np.float32)
        return out.squeeze(axis=tuple(squeeze)) if squeeze else out
