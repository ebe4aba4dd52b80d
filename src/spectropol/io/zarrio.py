"""Labelled zarr stores: atomic writes, validated reads, storage at the data's precision.

Every store is zarr 3 with one fast compressor (``compressors``: Blosc zstd level 1 with bit
shuffle, which keeps up with two cores and packs the zero low bits of rounded floats).
A variable can be stored at a stated precision (:class:`Precision`): rounded to multiples of
a power of two (an absolute error bound), to a noise-matched power-of-two grid
(:class:`NoiseGrid`: the rounding a fixed fraction of the pixel's noise) and / or in a narrower
dtype (``float16``); its attrs then say so (``stored_precision``).  Which variable of which
store gets which precision is stated where the store is written (``FUSED_PRECISION`` below,
``products.stores``) and documented in config/README.md.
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
class NoiseGrid:
    """Noise-matched rounding: a power-of-two step that follows the pixel's noise.

    The step at a value is the largest power of two <= ``sqrt(12) * fraction * sigma``, with
    sigma the temporal noise of the stored quantity at that pixel, so the rounding (uniform,
    std ``step / sqrt(12)``) has a std of at most ``fraction`` of the noise everywhere: an
    absolute grid where read noise dominates, a grid growing as sqrt(signal) where shot noise
    does (FITS tile compression's quantisation at a fraction of sigma).  The intensity noise is
    ``s^2 = read^2 + shot * max(signal, 0)``, ``signal`` the value itself or the first
    ``reference`` (S1 and S2 have the noise of their pixel's S0); ``quantity`` ``dolp``:
    sigma = s(S0) / S0, ``aolp``: sigma = (90 / pi) s(S0) / (DoLP S0) degrees (references S0,
    DoLP; the noise of the polarized part over the part).  Where ``|value| <= 1`` the step is at
    most 2^-``cap_bits`` (absolute error <= 2^-(cap_bits+1)) and everywhere at most
    ``max_step``.  The stored values are plain float32 with few significant bits (the zero low
    bits are what the bit-shuffling compressor packs).

    Parameters
    ----------
    read
        Intensity noise std at zero signal (intensity units).
    shot
        Intensity noise variance per unit of signal.
    reference
        Variables whose values at the pixel give the noise (``()``: the value itself).
    fraction
        Largest rounding std as a fraction of the noise std.
    cap_bits
        Step <= 2^-cap_bits wherever ``|value| <= 1`` (None: no such cap).
    max_step
        Largest step anywhere (units of the variable; None: no limit).
    quantity
        ``value`` (an intensity), ``dolp`` or ``aolp`` (degrees).
    """

    read: float
    shot: float
    reference: tuple[str, ...] = ()
    fraction: float = 0.25
    cap_bits: int | None = 9
    max_step: float | None = None
    quantity: str = "value"

    def sigma(self, values: np.ndarray, *signals: np.ndarray) -> np.ndarray:
        """Noise std (float32) of ``values`` given the ``reference`` variables' values
        (negative or NaN intensities count as 0; no polarized part: infinite AoLP noise)."""
        source = np.asarray(signals[0] if signals else values, np.float32)
        s = np.sqrt(
            np.float32(self.read**2) + np.float32(self.shot) * np.fmax(source, np.float32(0))
        )
        if self.quantity == "dolp":
            return s / np.fmax(source, np.float32(1e-30))
        if self.quantity == "aolp":
            pol = np.fmax(np.abs(np.asarray(signals[1], np.float32)) * source, np.float32(1e-30))
            return np.float32(90 / np.pi) * s / pol
        return s

    def steps(self, values: np.ndarray, *signals: np.ndarray) -> np.ndarray:
        """Rounding step (float32 powers of two) of each of ``values`` (``signals``: the
        ``reference`` variables' values, same shape)."""
        values = np.asarray(values, np.float32)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            sigma = self.sigma(values, *signals)
            exponent = np.floor(np.log2(np.float32(np.sqrt(12.0) * self.fraction) * sigma))
        step = np.exp2(np.minimum(exponent, 60)).astype(np.float32)
        if self.max_step is not None:
            step = np.minimum(step, np.float32(self.max_step))
        if self.cap_bits is not None:
            cap = np.float32(2.0**-self.cap_bits)
            step = np.where(np.abs(values) <= 1, np.minimum(step, cap), step)
        return step

    def round(self, values: np.ndarray, *signals: np.ndarray) -> np.ndarray:
        """``values`` (float32) rounded to their steps; NaN stays NaN."""
        values = np.asarray(values, np.float32)
        if len(signals) < len(self.reference):
            raise ValueError(f"noise-matched rounding needs the {self.reference} values")
        step = self.steps(values, *signals)
        out = np.round(values / step) * step  # powers of two: exact in float32
        if self.quantity == "aolp":  # back into [-90, 90) deg: the error bound holds mod 180
            out = np.where(out >= 90, out - np.float32(180), out)
            out = np.where(out < -90, out + np.float32(180), out)
        return out

    def describe(self, units: str = "") -> str:
        """The kept precision in words."""
        unit = f" {units}" if units and units != "1" else ""
        noise = f"s^2 = {self.read:.3g}^2 + {self.shot:.3g} x " + (
            f"{self.reference[0]}" if self.reference else "value"
        )
        sigma = {"value": "s", "dolp": "s / S0", "aolp": "(90/pi) s / (DoLP S0) deg"}[self.quantity]
        out = (
            f"noise-matched: rounded to a power-of-two step <= sqrt(12) x {self.fraction:g} x "
            f"sigma, sigma = {sigma}, {noise} (the temporal noise of the processed "
            f"intensities at the pixel), so the rounding std is <= {self.fraction:g} sigma"
        )
        if self.cap_bits is not None:
            out += f"; abs error <= {2.0 ** -(self.cap_bits + 1):.3g}{unit} where |value| <= 1"
        if self.max_step is not None:
            out += f"; abs error <= {self.max_step / 2:.3g}{unit} everywhere"
        return out


ROUND_BLOCK = 1 << 22
"""Values rounded at a time by a noise-matched :class:`Precision` (16 MB of float32)."""


@dataclass(frozen=True)
class Precision:
    """How one variable is stored: rounded to multiples of 2^-``bits`` or to a noise-matched
    grid (``noise``), and / or cast to ``dtype``.

    The rounding is numcodecs ``Quantize``'s (values rounded to a power-of-two grid, an absolute
    error bound; NaN stays NaN) or a :class:`NoiseGrid`, done with numpy before writing so the
    stores stay plain zarr 3 (no numcodecs filter in the metadata: every zarr implementation
    reads them); the zero low mantissa bits it leaves are what the bit-shuffling compressor
    packs.

    Parameters
    ----------
    bits
        Fraction bits kept: the stored value is within 2^-(bits+1) of the computed one
        (units of the variable). None = not rounded.
    dtype
        Stored dtype (e.g. ``"float16"``: relative error <= 2^-11, read back in that dtype);
        None = the computed dtype.
    noise
        Noise-matched rounding instead of ``bits`` (:class:`NoiseGrid`).
    """

    bits: int | None = None
    dtype: str | None = None
    noise: NoiseGrid | None = None

    @property
    def step(self) -> float | None:
        """Spacing of the stored values (units of the variable), None when not on one
        absolute grid."""
        return None if self.bits is None else 2.0**-self.bits

    @property
    def reference(self) -> tuple[str, ...]:
        """The variables whose values set the rounding (``NoiseGrid.reference``; () if none)."""
        return () if self.noise is None else self.noise.reference

    @property
    def lossless(self) -> bool:
        """True when the stored values are the computed ones."""
        return self.bits is None and self.dtype is None and self.noise is None

    def round(self, values: np.ndarray, *signals: np.ndarray, in_place: bool = False) -> np.ndarray:
        """``values`` as stored: rounded (floats only), in the stored dtype. ``signals``: the
        ``reference`` variables' values (noise-matched rounding of S1, S2, DoLP, AoLP).
        ``in_place``: round into ``values``' own buffer when it is a writeable C-contiguous
        array and the dtype is kept (no second copy of a large cube); else a new array."""
        values = np.asarray(values)
        if values.dtype.kind != "f" or (self.noise is None and self.bits is None):
            return values if self.dtype is None else values.astype(self.dtype)
        own = (
            in_place
            and self.dtype in (None, values.dtype.name)
            and values.flags.c_contiguous
            and values.flags.writeable
        )
        out = values if own else np.empty_like(values, order="C")
        if self.noise is not None:
            self._noise_round(values, signals, out)
        else:
            scale = values.dtype.type(2.0**self.bits)  # a power of two: exact in any float
            np.multiply(values, scale, out=out)
            np.round(out, out=out)
            np.divide(out, scale, out=out)
        return out if self.dtype is None else out.astype(self.dtype, copy=False)

    def _noise_round(
        self, values: np.ndarray, signals: tuple[np.ndarray, ...], out: np.ndarray
    ) -> None:
        """:meth:`NoiseGrid.round` into ``out`` (C-contiguous, ``values``' shape; may be
        ``values`` itself) in blocks of ``ROUND_BLOCK`` values, so that its float32 temporaries
        stay a few tens of MB for a 5-MP, 24-channel cube."""
        flat = np.ascontiguousarray(values).reshape(-1)
        refs = [np.ascontiguousarray(np.broadcast_to(s, values.shape)).reshape(-1) for s in signals]
        target = out.reshape(-1)
        for start in range(0, flat.size, ROUND_BLOCK):
            part = slice(start, start + ROUND_BLOCK)
            target[part] = self.noise.round(flat[part], *(r[part] for r in refs))

    def error_bound(self, values: np.ndarray, *signals: np.ndarray) -> np.ndarray:
        """Largest |stored - computed| at each of ``values`` (float32; units of the variable):
        half the rounding step (0 when not rounded; a ``dtype`` cast is not counted)."""
        values = np.asarray(values, np.float32)
        if self.noise is not None:
            return self.noise.steps(values, *signals) / np.float32(2)
        half = 0.0 if self.bits is None else 2.0 ** -(self.bits + 1)
        return np.full(values.shape, half, np.float32)

    def describe(self, units: str = "") -> str:
        """The kept precision in words, for the ``stored_precision`` attr."""
        unit = f" {units}" if units and units != "1" else ""
        parts = []
        if self.noise is not None:
            parts.append(self.noise.describe(units))
        if self.step is not None:
            parts.append(
                f"rounded to multiples of 2^-{self.bits} (abs error <= {self.step / 2:.3g}{unit})"
            )
        if self.dtype is not None:
            eps = float(np.finfo(self.dtype).eps) / 2 if self.dtype.startswith("float") else 0
            parts.append(f"stored as {self.dtype}" + (f" (rel error <= {eps:.3g})" if eps else ""))
        return "; ".join(parts) or "lossless (as computed)"

    def apply(
        self, var: xr.DataArray, *signals: xr.DataArray, in_place: bool = False
    ) -> xr.DataArray:
        """``var`` as stored, with the ``stored_precision`` attr (unchanged when lossless or
        not floating point); ``signals``: the ``reference`` variables; ``in_place``: as
        :meth:`round` (``var``'s own array then holds the stored values)."""
        if self.lossless or var.dtype.kind != "f":
            return var
        refs = [s.broadcast_like(var).transpose(*var.dims).values for s in signals]
        out = var.copy(data=self.round(var.values, *refs, in_place=in_place))
        out.attrs["stored_precision"] = self.describe(var.attrs.get("units", ""))
        return out


LOSSLESS = Precision()
INTENSITY = Precision(bits=13)
"""Intensities on an absolute grid (the specular parts; flat-field white masters in full-scale
units): step 2^-13 = 1.2e-4, error <= 6.1e-5 = 1/4 of a 12-bit DN."""
INTENSITY_NOISE = NoiseGrid(read=6.0e-5, shot=8.0e-6)
"""Temporal noise of one per-angle intensity of the fused cube (flat-fielded, demosaicked;
units of the cube): the smallest over the 24 channels of the synthetic session's processed
dark and white frames (std 6.2e-5 at zero signal, variance 8.2e-6 per unit;
``python benchmarks/bench_storage.py BUILD --noise``).  The rig's raw samples are 4-5 x
noisier (read 2.4 e-, full well 10500 e-, 2.6 e-/DN: 25 DN at 2000 DN), but the demosaicking
averages neighbours, so the raw figures would overstate what the stored values hold."""
S0_NOISE = NoiseGrid(read=1.05e-4, shot=1.25e-5)
"""Temporal noise of S0 = (I0 + I45 + I90 + I135) / 2 (also U and the diffuse part): the
smallest over the six channels (std 1.08e-4 at zero, 1.26e-5 per unit; the spectral
calibration's own ``noise_read`` / ``noise_shot`` of ``M.zarr`` agree)."""
S12_NOISE = NoiseGrid(read=3.7e-5, shot=1.5e-6, reference=("S0",))
"""Temporal noise of S1 = I0 - I90 and S2 = I45 - I135 at their pixel's S0 (the angle
differences cancel most of the demosaicked noise: std 3.8e-5 at zero, 1.5e-6 per unit S0)."""
INTENSITY_GRID = Precision(noise=INTENSITY_NOISE)
"""Fused per-angle intensities: rounding std <= 1/4 of their noise, abs error <= 9.8e-4 where
|I| <= 1 (<= 1.5e-5 at zero)."""
S0_GRID = Precision(noise=S0_NOISE)
"""S0, U, diffuse parts: rounding std <= 1/4 of S0's noise, abs error <= 9.8e-4 where
|value| <= 1 (<= 3.1e-5 at zero)."""
S12_GRID = Precision(noise=S12_NOISE)
"""S1, S2: rounding std <= 1/4 of their noise at the pixel's S0, abs error <= 9.8e-4 where
|value| <= 1 (<= 1.5e-5 where S0 = 0)."""
DOLP_GRID = Precision(
    noise=NoiseGrid(read=3.7e-5, shot=1.5e-6, reference=("S0",), quantity="dolp", cap_bits=None,
                    max_step=2.0**-9)
)  # fmt: skip
"""DoLP = sqrt(S1^2 + S2^2) / S0: rounding std <= 1/4 of s(S0) / S0 (the S1/S2 noise over S0,
a lower bound of the DoLP noise), abs error <= 9.8e-4 everywhere."""
AOLP_GRID = Precision(
    noise=NoiseGrid(read=3.7e-5, shot=1.5e-6, reference=("S0", "DoLP"), quantity="aolp",
                    cap_bits=None, max_step=16.0)
)  # fmt: skip
"""AoLP (deg): rounding std <= 1/4 of (90/pi) s(S0) / (DoLP S0), the angle noise of the
polarized part; abs error <= 8 deg where the angle is noise (DoLP S0 near the noise: std
>= 30 deg), <= 0.004 deg where the light is strongly polarized."""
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
    "intensity": INTENSITY_GRID,
    "diffuse": S0_GRID,
    "specular": INTENSITY,
}
"""Fused cube (``cubes/<kind>/<name>.zarr``): intensities and the diffuse part noise-matched,
the specular part (camera, y, x; illuminant units) on the 2^-13 grid; ``disparity``,
``confidence`` and labels lossless (the fusion's own outputs, read back by the products as
computed)."""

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
    in_place: bool = False,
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
    in_place : bool
        Round ``obj``'s own float arrays (``Precision.round``) instead of copies, so a large
        cube is not held twice while it is written: ``obj`` then holds the stored values.
        Variables that set another's rounding (``Precision.reference``) keep their computed
        values in any case.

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
    # the references (S0 of S1, S2, ...) as computed, not as stored; only those are kept
    needed = {ref for kept in (precision or {}).values() for ref in kept.reference}
    computed = {ref: ds[ref] for ref in needed if ref in ds}
    encoding = {}
    for var in ds.data_vars:
        enc: dict = {"compressors": compressors()}
        kept = (precision or {}).get(str(var), LOSSLESS)
        own = in_place and str(var) not in needed
        ds[var] = kept.apply(ds[var], *(computed[r] for r in kept.reference), in_place=own)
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
