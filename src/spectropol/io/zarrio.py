"""Labelled zarr stores: atomic writes, validated reads."""

from __future__ import annotations

import warnings
from pathlib import Path

import xarray as xr

from ..core.errors import InputError
from .atomic import atomic_path

COMPLETE_ATTR = "spectropol_complete"


def write_zarr(
    obj: xr.Dataset | xr.DataArray,
    path: str | Path,
    chunks: dict[str, int] | None = None,
    name: str = "data",
) -> None:
    """Write a Dataset (or named DataArray) to a zarr store atomically, zstd-compressed.

    ``chunks`` maps dim names to chunk sizes (default: whole array). The store is marked
    complete in its attrs only after every variable is written.  Zarr format 3, consolidated
    metadata, Blosc zstd level 3 with byte shuffle; string coordinates are stored as object
    (variable-length) strings.  The store is written through ``atomic_path``, replacing any
    earlier one.

    Parameters
    ----------
    obj : xarray.Dataset or xarray.DataArray
        What to write; a DataArray becomes the one variable named ``obj.name`` (else ``name``).
    path : str or pathlib.Path
        Target store (a directory).
    chunks : dict of str to int, optional
        Chunk size per dimension name (clipped to the dimension's size); dimensions not
        named are one chunk.
    name : str
        Variable name of an unnamed DataArray.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np, xarray as xr
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     da = xr.DataArray(np.arange(6.0).reshape(2, 3), dims=("y", "x"), name="s0")
    ...     write_zarr(da, f"{folder}/a.zarr", chunks={"y": 1})
    ...     read_zarr(f"{folder}/a.zarr", ("s0",))["s0"].values.tolist()
    [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]
    """
    ds = obj.to_dataset(name=obj.name or name) if isinstance(obj, xr.DataArray) else obj
    ds = ds.copy()
    for coord in ds.coords:
        if ds[coord].dtype.kind == "U":  # store labels as object/str, not fixed width
            ds[coord] = ds[coord].astype(object)
    from zarr.codecs import BloscCodec

    encoding = {}
    for var in ds.data_vars:
        enc: dict = {"compressors": (BloscCodec(cname="zstd", clevel=3, shuffle="shuffle"),)}
        if chunks:
            enc["chunks"] = tuple(
                min(chunks.get(d, ds[var].sizes[d]), ds[var].sizes[d]) for d in ds[var].dims
            )
        encoding[var] = enc
    ds.attrs[COMPLETE_ATTR] = True
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        ds.to_zarr(tmp, mode="w", encoding=encoding, consolidated=True, zarr_format=3)


def validate_zarr(path: str | Path, variables: tuple[str, ...] = ()) -> None:
    """Raise InputError unless ``path`` is a complete store holding ``variables``.

    Complete means marked so by ``write_zarr`` (a store cut short by a killed job is not).

    Parameters
    ----------
    path : str or pathlib.Path
        The store.
    variables : tuple of str
        Data variables it must hold.

    Raises
    ------
    InputError
        If the store is missing, cannot be opened, is incomplete or lacks a variable.

    Examples
    --------
    >>> import tempfile
    >>> import xarray as xr
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_zarr(xr.DataArray([1.0, 2.0], dims="x", name="a"), f"{folder}/a.zarr")
    ...     validate_zarr(f"{folder}/a.zarr", ("a",))
    ...     try:
    ...         validate_zarr(f"{folder}/a.zarr", ("b",))
    ...     except InputError as err:
    ...         print(err.what)
    zarr store lacks variables ['b']
    """
    path = Path(path)
    if not path.is_dir():
        raise InputError("zarr store is missing", path=path, fix="rerun the rule that makes it")
    try:
        ds = xr.open_zarr(path, consolidated=None)
    except Exception as exc:
        raise InputError(
            f"zarr store cannot be opened ({type(exc).__name__}: {exc})",
            path=path,
            fix="delete it and rerun the rule that makes it",
        ) from None
    if not ds.attrs.get(COMPLETE_ATTR):
        raise InputError("zarr store is incomplete", path=path, fix="delete it and rerun")
    missing = [v for v in variables if v not in ds]
    if missing:
        raise InputError(f"zarr store lacks variables {missing}", path=path)


def read_zarr(path: str | Path, variables: tuple[str, ...] = (), load: bool = True) -> xr.Dataset:
    """Open a complete store written by ``write_zarr`` (validated); loaded by default.

    Parameters
    ----------
    path : str or pathlib.Path
        The store.
    variables : tuple of str
        Data variables it must hold (``validate_zarr``).
    load : bool
        Load every variable into memory (default); False keeps them lazy (dask).

    Returns
    -------
    xarray.Dataset
        The stored dataset with its attrs.

    Raises
    ------
    InputError
        As ``validate_zarr``.

    Examples
    --------
    >>> import tempfile
    >>> import xarray as xr
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_zarr(xr.DataArray([1.0, 2.0], dims="x", name="a", attrs={"units": "mm"}),
    ...                f"{folder}/a.zarr")
    ...     ds = read_zarr(f"{folder}/a.zarr", ("a",))
    >>> ds["a"].values.tolist(), ds["a"].attrs["units"]
    ([1.0, 2.0], 'mm')
    """
    validate_zarr(path, variables)
    ds = xr.open_zarr(Path(path), consolidated=None)
    return ds.load() if load else ds
