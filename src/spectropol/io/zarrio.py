"""Labelled zarr stores: atomic writes, validated reads, storage at the data's precision.

Every store is zarr 3 with one fast compressor (``compressors``: Blosc zstd level 1 with bit
shuffle, which keeps up with two cores and packs the zero low bits of rounded floats).
A variable can be stored at a stated precision (:class:`Precision`): rounded to multiples of
a power of two (an absolute error bound) and / or in a narrower dtype (``float16``); its attrs
then say so (``stored_precision``).  Which variable of which store gets which precision is
stated where the store is written (``FUSED_PRECISION`` below, ``products.stores``) and
documented in config/README.md.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..core.errors import InputError
from .atomic import atomic_path

COMPLETE_ATTR = "spectropol_complete"


def compressors() -> tuple:
    """The zarr 3 compressors of every store: Blosc zstd level 1, bit shuffle."""
    from zarr.codecs import BloscCodec

    return (BloscCodec(cname="zstd", clevel=1, shuffle="bitshuffle"),)


@dataclass(frozen=True)
class Precision:
    """How one variable is stored: rounded to multiples of 2^-``bits`` and / or cast to ``dtype``.

    The rounding is numcodecs ``Quantize``'s (values rounded to a power-of-two grid, an absolute
    error bound; NaN stays NaN), done with numpy before writing so the stores stay plain zarr 3
    (no numcodecs filter in the metadata: every zarr implementation reads them); the zero low
    mantissa bits it leaves are what the bit-shuffling compressor packs.

    Parameters
    ----------
    bits
        Fraction bits kept: the stored value is within 2^-(bits+1) of the computed one
        (units of the variable). None = not rounded.
    dtype
        Stored dtype (e.g. ``"float16"``: relative error <= 2^-11, read back in that dtype);
        None = the computed dtype.
    """

    bits: int | None = None
    dtype: str | None = None

    @property
    def step(self) -> float | None:
        """Spacing of the stored values (units of the variable), None when not rounded."""
        return None if self.bits is None else 2.0**-self.bits

    @property
    def lossless(self) -> bool:
        """True when the stored values are the computed ones."""
        return self.bits is None and self.dtype is None

    def round(self, values: np.ndarray) -> np.ndarray:
        """``values`` as stored: rounded to the grid (floats only), in the stored dtype."""
        values = np.asarray(values)
        if self.bits is not None and values.dtype.kind == "f":
            scale = values.dtype.type(2.0**self.bits)  # a power of two: exact in any float
            values = np.round(values * scale) / scale
        return values if self.dtype is None else values.astype(self.dtype)

    def describe(self, units: str = "") -> str:
        """The kept precision in words, for the ``stored_precision`` attr."""
        unit = f" {units}" if units and units != "1" else ""
        parts = []
        if self.step is not None:
            parts.append(
                f"rounded to multiples of 2^-{self.bits} (abs error <= {self.step / 2:.3g}{unit})"
            )
        if self.dtype is not None:
            eps = float(np.finfo(self.dtype).eps) / 2 if self.dtype.startswith("float") else 0
            parts.append(f"stored as {self.dtype}" + (f" (rel error <= {eps:.3g})" if eps else ""))
        return "; ".join(parts) or "lossless (as computed)"

    def apply(self, var: xr.DataArray) -> xr.DataArray:
        """``var`` as stored, with the ``stored_precision`` attr (unchanged when lossless or
        not floating point)."""
        if self.lossless or var.dtype.kind != "f":
            return var
        out = var.copy(data=self.round(var.values))
        out.attrs["stored_precision"] = self.describe(var.attrs.get("units", ""))
        return out


LOSSLESS = Precision()
INTENSITY = Precision(bits=13)
"""Intensities (flat-fielded, Stokes; white ~ 1; flat-field white masters in full-scale units):
step 2^-13 = 1.2e-4, error <= 6.1e-5 = 1/4 of a 12-bit DN; the rounding noise (std 3.5e-5 =
0.14 DN) adds 1.9 % to the variance of the read noise alone (1.05 DN), the darkest pixels'
noise; shot noise makes it less elsewhere."""
REFLECTANCE = Precision(bits=9)
"""Reflectance factor: step 2^-9, error <= 9.8e-4 (the issue's goal: 1e-3); the rounding noise
(std 5.6e-4) adds <= 2 % to the variance of a pixel's own noise (robust pixel-to-pixel std
4.1e-3 on the synthetic rig's flip_02, texture included); the chain's per-pixel error is ~0.04."""
FRACTION = Precision(bits=12)
"""Dimensionless 0..1 quantities (DoLP, reflectance_std): error <= 1.2e-4; the rounding noise
(std 7e-5) adds 0.4 % to the variance of a pixel's DoLP noise (robust pixel-to-pixel std 1.2e-3
on the synthetic rig); kept float32 rather than float16 so that readers get the dtype the
products always had."""
ANGLE_DEG = Precision(bits=7)
"""Angles in degrees (AoLP): step 2^-7 deg, error <= 0.0039 deg."""
LENGTH_MM = Precision(bits=8)
"""Lengths in mm (depth X, Y, Z): step 2^-8 mm, error <= 0.002 mm."""

FUSED_PRECISION: dict[str, Precision] = {
    "intensity": INTENSITY,
    "diffuse": INTENSITY,
    "specular": INTENSITY,
}
"""Fused cube (``cubes/<kind>/<name>.zarr``); ``disparity``, ``confidence`` and labels
lossless (the fusion's own outputs, read back by the products as computed)."""

MASTER_WHITE_PRECISION: dict[str, Precision] = {"white": INTENSITY}
"""Flat-field master (``calibration/flatfield/<camera>.zarr``): the demosaicked white
(full-scale units) on the intensity grid, error <= 6.1e-5 = 1/4 DN, against the master's own
per-pixel noise of ~11 DN (shot noise of the mean of 4 synthetic white frames at ~0.33 of full
scale); darks, means and masks lossless."""


def write_zarr(
    obj: xr.Dataset | xr.DataArray,
    path: str | Path,
    chunks: dict[str, int] | None = None,
    name: str = "data",
    precision: Mapping[str, Precision] | None = None,
) -> None:
    """Write a Dataset (or named DataArray) to a zarr store atomically.

    The store is marked complete in its attrs only after every variable is written.  Zarr
    format 3, consolidated metadata, ``compressors()`` (Blosc zstd level 1, bit shuffle);
    string coordinates are stored as object (variable-length) strings.  The store is written
    through ``atomic_path``, replacing any earlier one.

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
    precision : dict of str to Precision, optional
        :class:`Precision` by variable name (default: every variable lossless); a variable
        stored lossy gets a ``stored_precision`` attr.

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
    encoding = {}
    for var in ds.data_vars:
        enc: dict = {"compressors": compressors()}
        ds[var] = (precision or {}).get(str(var), LOSSLESS).apply(ds[var])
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
