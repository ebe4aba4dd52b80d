"""Linear Stokes parameters, DoLP, AoLP and the unpolarized part from four polarizer angles.

For intensities ``I0, I45, I90, I135`` behind ideal linear polarizers at 0/45/90/135 deg:

* ``S0`` is the total intensity, selectable: ``half_sum`` = (I0 + I45 + I90 + I135) / 2 (the
  method's text) or ``i0_i90`` = I0 + I90 (the published scripts). Both agree for ideal
  polarizers.
* ``S1 = I0 - I90``, ``S2 = I45 - I135``.
* ``DoLP = sqrt(S1^2 + S2^2) / S0`` (dimensionless, not clipped: noise can push it above 1).
* ``AoLP = 0.5 * atan2(S2, S1)`` in degrees, wrapped to **[-90, 90)** (0 = the 0-deg polarizer
  axis, positive towards 45 deg). Unpolarized pixels (S1 = S2 = 0) get AoLP 0.
* ``U = S0 - sqrt(S1^2 + S2^2)``: the unpolarized part, the light left after removing the
  linearly polarized component (the "polarization-filtered" intensity; not clipped).

NaN policy: where ``S0 <= 0`` or any input is not finite, DoLP and AoLP are NaN and the
boolean mask ``defined`` is False; no floating-point warnings are emitted. S0, S1, S2 and U are
always the plain formulas (NaN only where an input is NaN).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INTENSITY_MODES: tuple[str, ...] = ("half_sum", "i0_i90")
"""Definitions of S0: ``half_sum`` = (I0+I45+I90+I135)/2, ``i0_i90`` = I0+I90."""

AOLP_RANGE_DEG: tuple[float, float] = (-90.0, 90.0)
"""AoLP is wrapped to the half-open interval [-90, 90) deg."""


@dataclass(frozen=True)
class Stokes:
    """Per-pixel polarization quantities, all float32 arrays of one shape.

    ``s0``, ``s1``, ``s2``, ``u`` in the units of the input intensities; ``dolp`` in 1;
    ``aolp`` in deg in [-90, 90); ``defined`` (bool) is where DoLP/AoLP are defined.
    """

    s0: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    dolp: np.ndarray
    aolp: np.ndarray
    u: np.ndarray
    defined: np.ndarray


def total_intensity(
    i0: np.ndarray, i45: np.ndarray, i90: np.ndarray, i135: np.ndarray, mode: str = "half_sum"
) -> np.ndarray:
    """S0 by ``mode`` (see ``INTENSITY_MODES``), float32."""
    if mode == "half_sum":
        return ((i0 + i45 + i90 + i135) * np.float32(0.5)).astype(np.float32, copy=False)
    if mode == "i0_i90":
        return (i0 + i90).astype(np.float32, copy=False)
    raise ValueError(f"unknown intensity mode {mode!r}; expected one of {INTENSITY_MODES}")


def dolp_aolp(
    s0: np.ndarray, s1: np.ndarray, s2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(DoLP in 1, AoLP in deg in [-90, 90), defined mask); NaN where S0 <= 0 or not finite."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        return _dolp_aolp(s0, s1, s2, np.hypot(s1, s2))


def _dolp_aolp(
    s0: np.ndarray, s1: np.ndarray, s2: np.ndarray, pol: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    defined = np.asarray(s0 > 0)
    defined &= np.isfinite(s0 + pol)  # both finite
    undefined = ~defined
    dolp = np.asarray(pol / s0, dtype=np.float32)
    np.copyto(dolp, np.float32(np.nan), where=undefined)
    aolp = np.asarray(np.arctan2(s2, s1), dtype=np.float32)
    aolp *= np.float32(90.0 / np.pi)  # 0.5 * atan2 in deg
    aolp[aolp >= AOLP_RANGE_DEG[1]] -= np.float32(180.0)  # atan2 = +pi maps to -90
    np.copyto(aolp, np.float32(np.nan), where=undefined)
    return dolp, aolp, defined


def stokes_from_angles(
    i0: np.ndarray, i45: np.ndarray, i90: np.ndarray, i135: np.ndarray, mode: str = "half_sum"
) -> Stokes:
    """All polarization quantities from the four polarizer-angle intensities (same shape)."""
    i0, i45, i90, i135 = (np.asarray(a, dtype=np.float32) for a in (i0, i45, i90, i135))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # inf/NaN propagate
        s0 = total_intensity(i0, i45, i90, i135, mode)
        s1 = i0 - i90
        s2 = i45 - i135
        pol = np.hypot(s1, s2)
        dolp, aolp, defined = _dolp_aolp(s0, s1, s2, pol)
        u = s0 - pol
    return Stokes(s0, s1, s2, dolp, aolp, u, defined)


def stokes(intensity: np.ndarray, mode: str = "half_sum", angle_axis: int = 1) -> Stokes:
    """Stokes quantities of a cube whose ``angle_axis`` holds angles 0, 45, 90, 135 deg.

    For a fused cube (channel, angle, y, x) the default axis 1 gives (channel, y, x) outputs.
    """
    cube = np.asarray(intensity)
    if cube.shape[angle_axis] != 4:
        raise ValueError(f"angle axis {angle_axis} has length {cube.shape[angle_axis]}, expected 4")
    i0, i45, i90, i135 = np.moveaxis(cube, angle_axis, 0)
    return stokes_from_angles(i0, i45, i90, i135, mode)
