"""Exposure consistency between the chart capture and the flat-field white frames.

M is fitted on chart intensities normalised by the white frames; if the chart was exposed
``k`` times longer (or lit ``k`` times brighter) than the white frames and the scenes, every
scene reflectance comes out ``1 / k`` times too low, and nothing in the fit shows it.  The check:
the sensitivities fitted on the chart (``fit_sensitivities``) predict what the white target
(reflectance ``white_reflectance``, flat) reads; the measured flat-field white level divided by
that prediction is ``1 / k`` per channel.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .estimators import _check, fit_sensitivities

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
