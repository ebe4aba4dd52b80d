"""Reading a scene's reflectance: the stored 36-band cubes, and the others rebuilt from Stokes.

Each reflectance source is M (36 x 6) times one six-channel quantity of ``stokes.zarr``:
``I``: r = M S0, ``U``: r' = M U, ``D``: r_d = M diffuse.  ``reflectance.zarr`` stores the
sources of config ``storage.reflectance_sources`` (default ``I``) as ``reflectance`` (source,
wavelength, y, x) and M itself as ``M`` (wavelength, channel), so every other source is one
product away: :func:`open_reflectance` returns any of them, stored or not, as the same labelled
lazy DataArray (plain xarray: ``xr.dot(refl.M, stokes.U, dim="channel")``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..core.errors import InputError

if TYPE_CHECKING:
    import xarray as xr

SOURCE_STOKES: dict[str, str] = {"I": "S0", "U": "U", "D": "diffuse"}
"""The ``stokes.zarr`` variable (channel, y, x) each reflectance source is M times."""

SOURCE_DESCRIPTIONS: dict[str, str] = {
    "I": "r = M S0",
    "U": "r' = M U (polarization-filtered)",
    "D": "r_d = M D (diffuse part, separation)",
}

DEFAULT_STORED_SOURCES: tuple[str, ...] = ("I",)
"""Sources stored as 36-band cubes by default (config ``storage.reflectance_sources``)."""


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
    import xarray as xr

    from ..io import read_zarr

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
    attrs.pop("stored_precision", None)  # stated per source below
    if "crop_origin" in refl.attrs:
        attrs["crop_origin"] = refl.attrs["crop_origin"]
    parts = []
    for src in wanted:
        if src in stored:
            one = refl["reflectance"].sel(source=src, drop=True)
            how = refl["reflectance"].attrs.get("stored_precision", "as computed")
        else:
            m = refl["M"].astype("float32")
            one = xr.dot(m, stokes[SOURCE_STOKES[src]], dim="channel").transpose(
                "wavelength", "y", "x"
            )
            how = f"not stored: M x stokes.zarr {SOURCE_STOKES[src]} (as stored there)"
        one = one.drop_vars([c for c in one.coords if c not in ("wavelength", "y", "x")])
        parts.append(one.expand_dims(source=[src]).assign_coords(precision=("source", [how])))
    out = xr.concat(parts, dim="source", coords="minimal", compat="override")
    out = out.assign_coords(
        stored=("source", [s in stored for s in wanted]),
        source=("source", wanted, {"description": "; ".join(
            f"{s}: {SOURCE_DESCRIPTIONS[s]}" for s in wanted
        )}),
    )  # fmt: skip
    out.name = "reflectance"
    out.attrs = attrs
    return out.transpose("source", "wavelength", "y", "x")
