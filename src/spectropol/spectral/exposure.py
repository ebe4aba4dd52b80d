"""Exposure consistency between the chart capture and the flat-field white frames.

M is fitted on chart intensities normalised by the white frames; if the chart was exposed
``k`` times longer (or lit ``k`` times brighter) than the white frames and the scenes, every
scene reflectance comes out ``1 / k`` times too low, and nothing in the fit shows it.  The check:
the sensitivities fitted on the chart (``fit_sensitivities``) predict what the white target
(reflectance ``white_reflectance``, flat) reads; the measured flat-field white level divided by
that prediction is ``1 / k`` per channel.

``check_exposure`` is the calibration step's use of it (``spectral.exposure``: ``report``
logs and records a mismatch, ``correct`` also divides each camera's chart intensities by its
ratio before M is fitted, ``off`` skips the check); ``white_level`` reads the level from the
flat-field masters.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..core.constants import CAMERAS, CHANNELS, COLOURS
from ..core.errors import InputError
from .estimators import _check, fit_sensitivities
from .patches import combine_angles

EXPOSURE_POLICIES: tuple[str, ...] = ("report", "correct", "off")
"""``spectral.exposure``: what the calibration does about a chart / white exposure mismatch."""

EXPOSURE_TOLERANCE = 0.05
"""Relative deviation of the chart / white exposure ratio from 1 that counts as a mismatch."""


def exposure_ratio(
    intensities: np.ndarray,
    reflectances: np.ndarray,
    white_level: np.ndarray,
    white_reflectance: float | np.ndarray = 1.0,
) -> np.ndarray:
    """Chart-to-white exposure ratio ``k`` per channel (K,); 1 = consistent.

    Parameters
    ----------
    intensities, reflectances
        The training chart as for ``fit_matrix``: (K, N) flat-fielded intensities, (36, N).
    white_level
        (K,) the flat-fielded white target's intensity per channel (the master white's mean,
        combined over angles like the chart: ``half_sum`` of ``white_mean - dark_mean``).
    white_reflectance
        The white target's reflectance, scalar or (36,) (a calibrated diffuser's certificate).

    Returns
    -------
    numpy.ndarray
        ``k = S r_white / white_level``: the chart's exposure relative to the white frames'.
    """
    i_arr, r_arr = _check(intensities, reflectances)
    level = np.asarray(white_level, np.float64)
    if level.shape != (i_arr.shape[0],) or np.any(level <= 0):
        raise InputError(f"white level {level.shape} must be {i_arr.shape[0]} positive values")
    s_mat, _ = fit_sensitivities(i_arr, r_arr)
    r_white = np.broadcast_to(np.asarray(white_reflectance, np.float64), (r_arr.shape[0],))
    return s_mat @ r_white / level


def exposure_mismatch(ratio: np.ndarray, tolerance: float = EXPOSURE_TOLERANCE) -> bool:
    """True when the median exposure ratio differs from 1 by more than ``tolerance``."""
    return bool(abs(float(np.median(ratio)) - 1.0) > tolerance)


def white_level(masters: Mapping[str, xr.Dataset], mode: str = "half_sum") -> np.ndarray:
    """The flat-fielded white target's intensity per channel (6,), order ``CHANNELS``.

    Parameters
    ----------
    masters
        Camera name -> flat-field master (``preprocess.flatfield.master_white``: its
        ``white_mean`` and ``dark_mean`` (colour, angle), full scale).
    mode
        Angle combination of the chart intensities (``spectral.intensity``).

    Returns
    -------
    numpy.ndarray
        ``combine_angles(white_mean - dark_mean)``: what a flat-fielded white pixel reads.
    """
    missing = [cam for cam in CAMERAS if cam not in masters]
    if missing:
        raise InputError(f"flat-field masters of cameras {missing} are missing")
    levels = []
    for cam in CAMERAS:
        m = masters[cam]
        net = (m["white_mean"] - m["dark_mean"]).transpose("colour", "angle")
        levels.append(combine_angles(net.sel(colour=list(COLOURS)).values, mode, axis=1))
    return np.concatenate(levels).astype(np.float64)


@dataclass(frozen=True)
class ExposureCheck:
    """The outcome of ``check_exposure``.

    ``ratio`` (6,) per channel and ``camera_ratio`` (camera -> k, the median of its three
    channels): the chart's exposure relative to the white frames'; ``mismatch``: some camera's
    k differs from 1 by more than ``tolerance``; ``gain`` (6,): what the chart intensities were
    divided by (1 unless ``policy`` is ``correct`` and there is a mismatch).
    """

    ratio: np.ndarray
    camera_ratio: dict[str, float]
    mismatch: bool
    policy: str
    tolerance: float
    gain: np.ndarray

    def to_attrs(self) -> dict[str, object]:
        """Plain values for M.zarr attrs."""
        return {
            "exposure_ratio": self.ratio.tolist(),
            **{f"exposure_ratio_{cam}": k for cam, k in self.camera_ratio.items()},
            "exposure_mismatch": int(self.mismatch),
            "exposure_policy": self.policy,
            "exposure_tolerance": self.tolerance,
            "exposure_gain": self.gain.tolist(),
        }


def check_exposure(
    intensities: np.ndarray,
    reflectances: np.ndarray,
    level: np.ndarray,
    white_reflectance: float | np.ndarray = 1.0,
    policy: str = "report",
    tolerance: float = EXPOSURE_TOLERANCE,
) -> tuple[ExposureCheck, np.ndarray]:
    """Check (and with ``policy="correct"`` undo) a chart / white exposure mismatch.

    Parameters
    ----------
    intensities, reflectances
        The training chart (6, N) in ``CHANNELS`` order and (36, N), as for ``fit_matrix``.
    level
        (6,) the flat-fielded white level (``white_level``).
    white_reflectance
        Reflectance of the white target (scalar or (36,)), ``spectral.white_reflectance``.
    policy
        ``report`` or ``correct`` (see the module docstring).
    tolerance
        Relative deviation of a camera's ratio from 1 that counts as a mismatch.

    Returns
    -------
    ExposureCheck, numpy.ndarray
        The check and the chart intensities to fit M on (divided by each camera's ratio when
        corrected, else the input).
    """
    if policy not in ("report", "correct"):
        raise InputError(f"spectral.exposure is {policy!r}", fix=f"use one of {EXPOSURE_POLICIES}")
    i_arr, _ = _check(intensities, reflectances)
    if i_arr.shape[0] != len(CHANNELS):
        raise InputError(f"the exposure check needs the {len(CHANNELS)} channels {CHANNELS}")
    ratio = exposure_ratio(i_arr, reflectances, level, white_reflectance)
    per_cam = {
        cam: float(np.median(ratio[[CHANNELS.index(f"{c}_{cam}") for c in COLOURS]]))
        for cam in CAMERAS
    }
    mismatch = any(abs(k - 1.0) > tolerance for k in per_cam.values())
    gain = np.ones(len(CHANNELS))
    if mismatch and policy == "correct":
        gain = np.array([per_cam[ch.rsplit("_", 1)[1]] for ch in CHANNELS])
    check = ExposureCheck(ratio, per_cam, mismatch, policy, float(tolerance), gain)
    return check, i_arr / gain[:, None]
