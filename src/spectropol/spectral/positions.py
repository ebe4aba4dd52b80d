"""Patch centres of a chart capture, in the capture's pixel grid, as (row, col).

Sources (config ``spectral.patches``):

* ``csv``: the chart's ``patches.csv`` (``u`` = column, ``v`` = row, LEFT camera raw pixels).
  For a per-camera cube of the left camera these are used as they are; for a fused cube they
  are mapped into rectified-left pixels minus the cube's ``crop_origin`` by the stereo stage's
  ``spectropol.stereo.raw_to_fused`` (undistort with K1 D1, rectify with R1 P1).
* ``truth``: the synthetic rig's ground truth ``<truth>/charts/<chart>.zarr`` (``patch_u``,
  ``patch_v``: left raw pixels, mapped like csv; for the right camera's per-camera cube, the
  truth's ``right_x``/``right_y`` at those pixels).
* ``detect``: ``detect.detect_grid`` on the capture; the labeling (180 deg / 90 deg ambiguity)
  is chosen by the rank correlation of measured brightness with the reference's mean
  reflectance when a reference is given.
* ``auto``: csv if the file exists and applies (not to the right camera's own cube), else
  truth if given, else detect.

``role`` says which grid the capture is in: ``fused``, ``left`` or ``right`` (per-camera).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ..core.errors import InputError
from ..io import read_zarr
from .detect import DetectionError, detect_grid
from .patches import ChartCapture, grey_image, measure_capture
from .reference import read_patch_centres

if TYPE_CHECKING:
    from ..stereo.params import StereoParams

LOG = logging.getLogger(__name__)
SOURCES: tuple[str, ...] = ("auto", "csv", "truth", "detect")


def raw_to_fused(
    uv: np.ndarray, stereo_json: str | Path | StereoParams, crop_origin: Sequence[int]
) -> np.ndarray:
    """Left-camera raw pixels (N, 2) as (u=col, v=row) -> fused-cube (row, col).

    ``spectropol.stereo.raw_to_fused`` with its (x, y) output swapped to (row, col).

    Parameters
    ----------
    uv : array_like
        (N, 2) left-camera raw pixel coordinates (u = column, v = row), px.
    stereo_json : str, pathlib.Path or StereoParams
        The stereo calibration record (or the loaded calibration).
    crop_origin : sequence of int
        The fused cube's ``crop_origin`` [row, col], rectified-left px.

    Returns
    -------
    numpy.ndarray
        (N, 2) float64 (row, col) px in the fused cube.
    """
    from ..stereo import raw_to_fused as stereo_raw_to_fused  # noqa: PLC0415 - fused input only

    params = str(stereo_json) if isinstance(stereo_json, (str, Path)) else stereo_json
    xy = np.asarray(stereo_raw_to_fused(uv, params, list(crop_origin)))
    return xy[:, ::-1].astype(np.float64)


ROLES: tuple[str, ...] = ("fused", "left", "right")


def is_fused(capture: ChartCapture) -> bool:
    """True for a fused (six-channel) cube, False for a per-camera cube."""
    return len(capture.channels) == 6


def _left_raw_to_capture(
    uv: np.ndarray,
    capture: ChartCapture,
    role: str,
    stereo_json: str | Path | None,
    path: str | Path,
) -> np.ndarray:
    if role == "left":
        return uv[:, ::-1].copy()
    if role != "fused":
        raise InputError(
            "left-camera raw centres do not apply to the right camera's cube",
            path=path,
            fix="use truth or detect for the right camera",
        )
    if stereo_json is None:
        raise InputError(
            "patch centres are in raw left-camera pixels but no stereo calibration "
            "was given to map them into the fused cube",
            path=path,
            fix="pass results/calibration/stereo.json",
        )
    from ..io.validate import centres_outside  # noqa: PLC0415 - the parse-time test too
    from ..stereo import load_params  # noqa: PLC0415 - fused input only

    width, height = load_params(stereo_json).image_size
    outside = centres_outside(uv, width, height, path)
    if outside is not None:
        raise outside
    return raw_to_fused(uv, stereo_json, capture.crop_origin)


def csv_centres(
    capture: ChartCapture,
    patches_csv: str | Path,
    names: list[str],
    stereo_json: str | Path | None = None,
    role: str = "fused",
) -> np.ndarray:
    """Centres (N, 2) (row, col) from patches.csv, mapped into the capture's grid."""
    uv = read_patch_centres(patches_csv, names)[["u", "v"]].to_numpy()
    return _left_raw_to_capture(uv, capture, role, stereo_json, patches_csv)


def truth_centres(
    capture: ChartCapture,
    truth_zarr: str | Path,
    names: list[str],
    stereo_json: str | Path | None = None,
    role: str = "fused",
) -> np.ndarray:
    """Centres (N, 2) (row, col) from the synthetic truth of the chart capture."""
    truth = read_zarr(truth_zarr, ("patch_u", "patch_v"), load=False)
    have = [str(n) for n in truth["patch"].values]
    missing = [n for n in names if n not in have]
    if missing:
        raise InputError(f"truth lacks patches {missing}", path=truth_zarr)
    idx = [have.index(n) for n in names]
    uv = np.column_stack([truth["patch_u"].values[idx], truth["patch_v"].values[idx]])
    if role != "right":
        return _left_raw_to_capture(uv, capture, role, stereo_json, truth_zarr)
    rows = np.clip(np.rint(uv[:, 1]).astype(int), 0, truth.sizes["y"] - 1)
    cols = np.clip(np.rint(uv[:, 0]).astype(int), 0, truth.sizes["x"] - 1)
    right_x = truth["right_x"].values[rows, cols]
    right_y = truth["right_y"].values[rows, cols]
    return np.column_stack([right_y, right_x]).astype(np.float64)


def grid_shape(n: int) -> tuple[int, int]:
    """(rows, cols) of an n-patch chart: 24 -> 4 x 6; otherwise the most square factor pair."""
    if n == 24:
        return 4, 6
    rows = max(r for r in range(1, int(np.sqrt(n)) + 1) if n % r == 0)
    return rows, n // rows


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra = pd.Series(a).rank().to_numpy()
    rb = pd.Series(b).rank().to_numpy()
    return float(np.corrcoef(ra, rb)[0, 1])


def detect_centres(
    capture: ChartCapture, names: list[str], reference: np.ndarray | None = None, window: int = 10
) -> np.ndarray:
    """Centres (N, 2) located by grid detection; DetectionError (with path) if it fails."""
    rows, cols = grid_shape(len(names))
    height, width = capture.shape
    step = max(1, int(max(height, width) // 1600))
    stack = grey_image(capture, step=step)
    try:
        found = detect_grid(stack, rows, cols, free_shape=len(names) != 24)
    except DetectionError as exc:
        raise DetectionError(exc.what, path=capture.path, fix=exc.fix) from None
    labelings = [lab * step for lab in found.labelings]
    choice = 0
    if reference is not None and len(labelings) > 1:
        brightness = np.asarray(reference).mean(axis=0)
        scores = []
        for lab in labelings:
            means, _ = measure_capture(capture, lab, window)
            scores.append(_spearman(np.nanmean(means, axis=0), brightness))
        choice = int(np.argmax(scores))
        LOG.info(
            "detected grid labelings: rank correlation with reference %s, chose %d",
            np.round(scores, 3).tolist(),
            choice,
        )
    LOG.info(
        "detected %d of %d patches (pitch %.1f px, fit rms %.2f px) in %s",
        found.n_found,
        rows * cols,
        found.pitch_px,
        found.rms_px,
        capture.path,
    )
    return labelings[choice]


def locate_patches(
    capture: ChartCapture,
    names: list[str],
    mode: str = "auto",
    patches_csv: str | Path | None = None,
    stereo_json: str | Path | None = None,
    truth_zarr: str | Path | None = None,
    reference: np.ndarray | None = None,
    window: int = 10,
    role: str = "fused",
) -> tuple[np.ndarray, str]:
    """Centres (N, 2) (row, col) in the capture grid and the source used (csv/truth/detect).

    Sources and ``auto``'s choice are the module docstring's.

    Parameters
    ----------
    capture : ChartCapture
        The opened chart capture.
    names : list of str
        Patch names (the reference's), in the order of the returned rows.
    mode : str
        One of ``SOURCES`` (config ``spectral.patches``).
    patches_csv : str or pathlib.Path, optional
        The chart's ``patches.csv``.
    stereo_json : str or pathlib.Path, optional
        Stereo record, to map left raw pixels into a fused cube.
    truth_zarr : str or pathlib.Path, optional
        The synthetic chart truth store.
    reference : numpy.ndarray, optional
        (36, N) reference reflectances, to choose the detected grid's labeling.
    window : int
        Measurement window, px (used by the detection's labeling choice).
    role : str
        Grid of the capture: ``fused``, ``left`` or ``right``.

    Returns
    -------
    centres : numpy.ndarray
        (N, 2) (row, col) px in the capture's grid.
    source : str
        ``csv``, ``truth`` or ``detect``.

    Raises
    ------
    InputError
        Unknown mode, or ``csv``/``truth`` forced without its file; DetectionError when
        detection fails.
    ValueError
        Unknown ``role``.
    """
    if mode not in SOURCES:
        raise InputError(
            f"unknown patch source {mode!r}", fix=f"set spectral.patches to one of {SOURCES}"
        )
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    if mode == "auto":
        if role != "right" and patches_csv is not None and Path(patches_csv).is_file():
            mode = "csv"
        elif truth_zarr is not None and Path(truth_zarr).is_dir():
            mode = "truth"
        else:
            mode = "detect"
    if mode == "csv":
        if patches_csv is None:
            raise InputError(
                "spectral.patches is csv but no patches.csv was given",
                fix="add charts/<chart>/patches.csv or use detect",
            )
        return csv_centres(capture, patches_csv, names, stereo_json, role), "csv"
    if mode == "truth":
        if truth_zarr is None:
            raise InputError(
                "spectral.patches is truth but there is no synthetic truth",
                fix="use csv or detect for a real session",
            )
        return truth_centres(capture, truth_zarr, names, stereo_json, role), "truth"
    return detect_centres(capture, names, reference, window), "detect"
