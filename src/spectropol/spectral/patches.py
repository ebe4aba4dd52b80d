"""Patch measurement: the mean of six intensities over a square window at each patch centre.

Per pixel and channel the intensity is ``I_s = (I0 + I45 + I90 + I135) / 2`` (``half_sum``,
the method's text) or ``I0 + I90`` (``i0_i90``); both equal the Stokes S0 for ideal polarizers.
A pixel is excluded from a window when any of its channel/angle values is non-finite, when it
is masked (``valid`` False) or flagged saturated, so every channel mean of a patch comes from
the same pixels.  A window of ``w`` px covers rows ``floor(v - (w - 1) / 2 + 0.5)`` onward
(``w`` rows) and likewise for columns; a window that leaves the image is an InputError, or
(``outside="nan"``, used for the fused cube, whose crop keeps only what both cameras see) a
patch without a measurement.

Captures are read lazily (only the windows are loaded), from either

* a fused cube ``results/cubes/charts/<chart>.zarr``: ``intensity`` (channel, angle, y, x) with
  channels R_bg..B_y, and ``valid`` (y, x); or
* a per-camera cube ``results/cubes/charts/<chart>/<camera>.zarr``: ``intensity``
  (colour, angle, y, x), giving that camera's three channels.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..core.constants import ANGLES_DEG, CHANNELS
from ..core.errors import InputError
from ..io import read_zarr

LOG = logging.getLogger(__name__)

INTENSITY_MODES: tuple[str, ...] = ("half_sum", "i0_i90")
SATURATION_VARS: tuple[str, ...] = ("saturated", "saturation")


def combine_angles(per_angle: np.ndarray, mode: str = "half_sum", axis: int = 1) -> np.ndarray:
    """Total intensity from per-angle samples (angle axis ``axis`` in order 0 45 90 135 deg).

    Parameters
    ----------
    per_angle : array_like
        Intensities with 4 samples along ``axis`` (0, 45, 90, 135 deg), any unit.
    mode : str
        ``half_sum``: (I0 + I45 + I90 + I135) / 2; ``i0_i90``: I0 + I90.
    axis : int
        The angle axis.

    Returns
    -------
    numpy.ndarray
        float32, ``per_angle``'s shape without ``axis``, same unit.

    Raises
    ------
    InputError
        If the axis does not hold 4 samples or ``mode`` is unknown.

    Examples
    --------
    >>> combine_angles([[1.0, 0.5, 0.0, 0.5]], axis=1).tolist()
    [1.0]
    >>> combine_angles([[1.0, 0.5, 0.0, 0.5]], "i0_i90", axis=1).tolist()
    [1.0]
    """
    arr = np.moveaxis(np.asarray(per_angle, dtype=np.float32), axis, 0)
    if arr.shape[0] != len(ANGLES_DEG):
        raise InputError(f"angle axis has {arr.shape[0]} samples, expected 4 (0 45 90 135)")
    if mode == "half_sum":
        return 0.5 * (arr[0] + arr[1] + arr[2] + arr[3])
    if mode == "i0_i90":
        return arr[0] + arr[2]
    raise InputError(
        f"unknown intensity mode {mode!r}",
        fix=f"set spectral.intensity to one of {INTENSITY_MODES}",
    )


@dataclass
class ChartCapture:
    """A chart capture opened lazily: per-angle intensity (channel, angle, y, x) and masks.

    Made by ``open_capture``.

    Parameters
    ----------
    intensity : xarray.DataArray
        (channel, angle, y, x), channels labelled e.g. R_bg .. B_y, angles 0 45 90 135 deg;
        normalised intensity (flat-fielded, full scale), lazy.
    valid : xarray.DataArray or None
        (y, x) True where usable.
    saturated : xarray.DataArray or None
        (..., y, x) True where saturated (``saturated`` or ``saturation`` variable).
    path : pathlib.Path
        The store.
    crop_origin : tuple of int
        [row, col] of the cube's pixel (0, 0) in rectified-left px (fused cubes).
    """

    intensity: xr.DataArray
    valid: xr.DataArray | None
    saturated: xr.DataArray | None
    path: Path
    crop_origin: tuple[int, int] = (0, 0)

    @property
    def channels(self) -> list[str]:
        """Channel labels, e.g. R_bg .. B_y."""
        return [str(c) for c in self.intensity["channel"].values]

    @property
    def shape(self) -> tuple[int, int]:
        """Image size (rows, columns)."""
        return int(self.intensity.sizes["y"]), int(self.intensity.sizes["x"])


def open_capture(path: str | Path, camera: str | None = None) -> ChartCapture:
    """Open a fused cube, or a per-camera cube (``camera`` labels its channels).

    Parameters
    ----------
    path : str or pathlib.Path
        A complete zarr store with ``intensity`` (channel, angle, y, x) or (colour, angle, y, x).
    camera : str, optional
        Camera of a per-camera cube: channels become ``<colour>_<camera>``; default the
        store's stem (``bg.zarr`` -> ``bg``).

    Returns
    -------
    ChartCapture
        Lazy intensity in (channel, angle, y, x) order, angles 0 45 90 135, ``valid`` and
        saturation masks if stored, and the attr ``crop_origin`` (default (0, 0)).

    Raises
    ------
    InputError
        If the store is missing or incomplete, or its intensity has other dims.

    Examples
    --------
    >>> import tempfile
    >>> from spectropol.io import write_zarr
    >>> from spectropol.preprocess.demosaic import demosaic
    >>> cube = demosaic(np.full((16, 16), 2047, np.uint16), "bilinear")  # half scale
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_zarr(cube.to_dataset(name="intensity"), f"{folder}/bg.zarr")
    ...     capture = open_capture(f"{folder}/bg.zarr")
    ...     print(capture.channels, capture.shape, capture.crop_origin, capture.valid)
    ['R_bg', 'G_bg', 'B_bg'] (16, 16) (0, 0) None
    """
    path = Path(path)
    ds = read_zarr(path, ("intensity",), load=False)
    da = ds["intensity"]
    if set(da.dims) == {"channel", "angle", "y", "x"}:
        da = da.transpose("channel", "angle", "y", "x")
    elif set(da.dims) == {"colour", "angle", "y", "x"}:
        if camera is None:
            camera = path.stem
        labels = np.array([f"{c}_{camera}" for c in da["colour"].values], dtype=object)
        da = da.transpose("colour", "angle", "y", "x").rename(colour="channel")
        da = da.assign_coords(channel=labels)
    else:
        raise InputError(
            f"intensity has dims {da.dims}",
            path=path,
            fix="expected (channel, angle, y, x) or (colour, angle, y, x)",
        )
    angles = [int(a) for a in da["angle"].values]
    if angles != list(ANGLES_DEG):
        da = da.sel(angle=list(ANGLES_DEG))
    valid = ds["valid"] if "valid" in ds else None
    sat = next((ds[v] for v in SATURATION_VARS if v in ds), None)
    origin = tuple(int(v) for v in ds.attrs.get("crop_origin", (0, 0)))
    return ChartCapture(da, valid, sat, path, origin)  # type: ignore[arg-type]


def window_bounds(centre: float, window: int) -> tuple[int, int]:
    """Start (inclusive) and stop (exclusive) pixel index of a ``window``-px span at ``centre``."""
    start = int(np.floor(centre - (window - 1) / 2 + 0.5))
    return start, start + window


def _mask_window(mask: xr.DataArray | np.ndarray | None, rs: slice, cs: slice) -> np.ndarray:
    if mask is None:
        return np.zeros((rs.stop - rs.start, cs.stop - cs.start), dtype=bool)
    arr = np.asarray(mask[..., rs, cs]).astype(bool)
    return arr.reshape(-1, *arr.shape[-2:]).any(axis=0)


def window_leaves(
    name: str,
    centre_rc: tuple[float, float],
    window: int,
    shape: tuple[int, int],
    path: str | Path | None = None,
) -> InputError:
    """The error of a patch window leaving an image: patch ``name`` at ``centre_rc`` (row, col)
    px with a ``window``-px window in a ``shape`` (rows, columns) image; one source for the
    message of ``measure_patches`` and of ``spectropol check``."""
    (row, col), (height, width) = centre_rc, shape
    return InputError(
        f"patch {name!r} at (row {row:.1f}, col {col:.1f}) with a {window}-px window "
        f"leaves the {height}x{width} image",
        path=path,
        fix="check the patch centres (patches.csv, u=column v=row) or the window size",
    )


def window_outside(
    name: str, centre_rc: tuple[float, float], shape: tuple[int, int], path: str | Path | None
) -> str:
    """The warning of a patch window leaving a fused cube (the patch is dropped): one source
    for ``measure_patches`` and ``spectropol check``."""
    (row, col), (height, width) = centre_rc, shape
    where = f"patch {name!r} at (row {row:.1f}, col {col:.1f})"
    return f"{where} is outside the {height}x{width} cube {path or ''}"


def windows_inside(centres_rc: np.ndarray, window: int, shape: tuple[int, int]) -> np.ndarray:
    """(N,) bool: the ``window``-px window at each centre (N, 2) (row, col) px lies inside a
    ``shape`` (rows, columns) image (the bounds of :func:`window_bounds`)."""
    centres = np.asarray(centres_rc, dtype=np.float64).reshape(-1, 2)
    inside = np.ones(len(centres), bool)
    for k, centre in enumerate(centres):
        for value, size in zip(centre, shape, strict=True):
            start, stop = window_bounds(value, window)
            inside[k] &= start >= 0 and stop <= size
    return inside


def measure_patches(
    per_angle: np.ndarray | xr.DataArray,
    centres_rc: np.ndarray,
    window: int = 10,
    mode: str = "half_sum",
    valid: np.ndarray | xr.DataArray | None = None,
    saturated: np.ndarray | xr.DataArray | None = None,
    names: list[str] | None = None,
    path: str | Path | None = None,
    outside: str = "error",
) -> tuple[np.ndarray, np.ndarray]:
    """Window means (C, N) of the combined intensity and the pixel count used per patch (N,).

    ``per_angle`` (C, 4, H, W) (numpy or lazy xarray), ``centres_rc`` (N, 2) as (row, col)
    in its pixel grid, ``valid`` (H, W) True = usable, ``saturated`` (H, W) or (..., H, W)
    True = saturated.  Patches without a usable pixel get NaN and count 0; so do windows
    leaving the image when ``outside="nan"`` (default ``"error"``: InputError).  Windows and
    exclusions are the module docstring's.

    Parameters
    ----------
    per_angle : numpy.ndarray or xarray.DataArray
        (C, 4, H, W) intensities, angles 0 45 90 135 deg.
    centres_rc : array_like
        (N, 2) patch centres (row, col), px.
    window : int
        Window side, px (>= 1).
    mode : str
        ``combine_angles`` mode.
    valid : array_like, optional
        (H, W) True = usable.
    saturated : array_like, optional
        (H, W) or (..., H, W) True = saturated.
    names : list of str, optional
        Patch names for messages.
    path : str or pathlib.Path, optional
        Named by errors.
    outside : str
        ``"error"`` or ``"nan"`` for windows leaving the image.

    Returns
    -------
    means : numpy.ndarray
        (C, N) float64 window means of the combined intensity.
    counts : numpy.ndarray
        (N,) int64 pixels used.

    Raises
    ------
    InputError
        ``window < 1``, or a window leaving the image with ``outside="error"``.

    Examples
    --------
    >>> cube = np.ones((2, 4, 8, 8), np.float32)
    >>> cube[1] *= 2
    >>> cube[0, 0, 1, 1] = np.nan  # excluded in every channel
    >>> means, counts = measure_patches(cube, [[2.0, 2.0], [5.5, 5.5]], window=4)
    >>> means.tolist(), counts.tolist()
    ([[2.0, 2.0], [4.0, 4.0]], [15, 16])
    """
    centres = np.asarray(centres_rc, dtype=np.float64).reshape(-1, 2)
    n_ch, _, height, width = per_angle.shape
    if window < 1:
        raise InputError(f"window of {window} px", fix="set spectral.window_px >= 1")
    means = np.full((n_ch, centres.shape[0]), np.nan)
    counts = np.zeros(centres.shape[0], dtype=np.int64)
    inside = windows_inside(centres, window, (height, width))
    for k, (row, col) in enumerate(centres):
        r0, r1 = window_bounds(row, window)
        c0, c1 = window_bounds(col, window)
        if not inside[k]:
            label = names[k] if names else str(k)
            if outside == "nan":
                LOG.warning("%s", window_outside(label, (row, col), (height, width), path))
                continue
            raise window_leaves(label, (row, col), window, (height, width), path)
        rs, cs = slice(r0, r1), slice(c0, c1)
        block = np.asarray(per_angle[:, :, rs, cs], dtype=np.float32)
        good = np.all(np.isfinite(block), axis=(0, 1))
        good &= ~_mask_window(saturated, rs, cs)
        if valid is not None:
            good &= np.asarray(valid[rs, cs]).astype(bool)
        counts[k] = int(good.sum())
        if counts[k]:
            combined = combine_angles(block, mode, axis=1)  # (C, w, w)
            means[:, k] = combined[:, good].mean(axis=1, dtype=np.float64)
    return means, counts


def measure_capture(
    capture: ChartCapture,
    centres_rc: np.ndarray,
    window: int = 10,
    mode: str = "half_sum",
    names: list[str] | None = None,
    outside: str = "error",
) -> tuple[np.ndarray, np.ndarray]:
    """``measure_patches`` on an opened capture (centres in the capture's pixel grid).

    Parameters
    ----------
    capture : ChartCapture
        From ``open_capture``; its ``valid`` and saturation masks are applied.
    centres_rc : array_like
        (N, 2) patch centres (row, col), px in the capture's grid.
    window : int
        Window side, px.
    mode : str
        ``combine_angles`` mode.
    names : list of str, optional
        Patch names for messages.
    outside : str
        ``"error"`` or ``"nan"`` for windows leaving the image.

    Returns
    -------
    means : numpy.ndarray
        (C, N) window means, channels in ``capture.channels`` order.
    counts : numpy.ndarray
        (N,) pixels used.

    Examples
    --------
    >>> import tempfile
    >>> from spectropol.io import write_zarr
    >>> from spectropol.preprocess.demosaic import demosaic
    >>> cube = demosaic(np.full((16, 16), 2047, np.uint16), "bilinear")  # half scale
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_zarr(cube.to_dataset(name="intensity"), f"{folder}/bg.zarr")
    ...     capture = open_capture(f"{folder}/bg.zarr")
    ...     means, counts = measure_capture(capture, [[8.0, 8.0]], window=4)
    >>> means.round(4).tolist(), counts.tolist()  # (I0 + I45 + I90 + I135) / 2
    ([[0.9998], [0.9998], [0.9998]], [16])
    """
    return measure_patches(
        capture.intensity,
        centres_rc,
        window,
        mode,
        capture.valid,
        capture.saturated,
        names,
        capture.path,
        outside,
    )


def grey_image(capture: ChartCapture, step: int = 1, block_rows: int = 256) -> np.ndarray:
    """Mean over channels and angles (ceil(H / step), ceil(W / step)), float32, in row blocks.

    Pixels that are non-finite in every channel come out NaN.
    """
    block = max(step, block_rows // step * step)  # keeps the subsampling phase across blocks
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)  # all-NaN pixels
        for r0 in range(0, capture.shape[0], block):
            sub = np.asarray(
                capture.intensity[:, :, r0 : r0 + block : step, ::step], dtype=np.float32
            )
            rows.append(np.nanmean(sub, axis=(0, 1)))
    return np.concatenate(rows, axis=0)


def order_channels(means: np.ndarray, labels: list[str]) -> np.ndarray:
    """Rows of ``means`` reordered to CHANNELS (labels must include all six)."""
    missing = [c for c in CHANNELS if c not in labels]
    if missing:
        raise InputError(f"capture lacks channels {missing}", fix="use the fused cube")
    return means[[labels.index(c) for c in CHANNELS]]
