"""Linear Stokes parameters, DoLP, AoLP and the unpolarized part from four polarizer angles.

For intensities ``I0, I45, I90, I135`` behind ideal linear polarizers at 0/45/90/135 deg:

* ``S0`` is the total intensity, selectable: ``half_sum`` = (I0 + I45 + I90 + I135) / 2 (the
  method's text) or ``i0_i90`` = I0 + I90 (the published scripts). Both agree for ideal
  polarizers.
* ``S1 = I0 - I90``, ``S2 = I45 - I135``, ``P = sqrt(S1^2 + S2^2)`` (the polarized part; float32
  as the published scripts compute it, with ``hypot`` where the squares would overflow).
* ``DoLP = P / S0`` (dimensionless) as measured, **not clipped**: noise and demosaicking can put
  it slightly above 1 where the light is strongly polarized.
* ``AoLP = 0.5 * atan2(S2, S1)`` in degrees, wrapped to **[-90, 90)** (0 = the 0-deg polarizer
  axis, positive towards 45 deg). Unpolarized pixels (S1 = S2 = 0) get AoLP 0.
* ``U = S0 - P``: the unpolarized part, the light left after removing the linearly polarized
  component (the "polarization-filtered" intensity; not clipped).

NaN policy (the noise floor): where ``S0 <= min_s0`` or any input is not finite, DoLP and AoLP
are NaN and the boolean mask ``defined`` is False; no floating-point warnings are emitted.
``min_s0`` (intensity units, default 0) is the floor under which P is noise: with read noise
sigma per sample, S1 and S2 have sigma_S = sqrt(2) sigma and, for unpolarized light, P is
Rayleigh distributed, P(P > t) = exp(-t^2 / (2 sigma_S^2)), so a floor of k sigma_S keeps the
chance of a noise DoLP above 1 at the floor to exp(-k^2 / 2). S0, S1, S2 and U are always the
plain formulas (NaN only where an input is NaN).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INTENSITY_MODES: tuple[str, ...] = ("half_sum", "i0_i90")
"""Definitions of S0: ``half_sum`` = (I0+I45+I90+I135)/2, ``i0_i90`` = I0+I90."""

AOLP_RANGE_DEG: tuple[float, float] = (-90.0, 90.0)
"""AoLP is wrapped to the half-open interval [-90, 90) deg."""

_NAN = np.float32(np.nan)
_HALF_ATAN2_DEG = np.float32(90.0 / np.pi)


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

    @classmethod
    def empty(cls, shape: tuple[int, ...]) -> Stokes:
        """Uninitialised arrays of ``shape`` (float32, ``defined`` bool) to compute into."""
        planes = (np.empty(shape, np.float32) for _ in range(6))
        return cls(*planes, np.empty(shape, bool))


def total_intensity(
    i0: np.ndarray, i45: np.ndarray, i90: np.ndarray, i135: np.ndarray, mode: str = "half_sum"
) -> np.ndarray:
    """S0 by ``mode`` (see ``INTENSITY_MODES``), float32.

    Parameters
    ----------
    i0, i45, i90, i135
        Intensities behind the 0, 45, 90, 135 deg polarizers (any units, same shape).
    mode
        ``half_sum``: (I0 + I45 + I90 + I135) / 2; ``i0_i90``: I0 + I90.

    Returns
    -------
    numpy.ndarray
        S0 in the units of the inputs, float32.

    Examples
    --------
    >>> i = [np.array([v], np.float32) for v in (1.0, 0.5, 0.0, 0.5)]
    >>> total_intensity(*i).tolist(), total_intensity(*i, mode="i0_i90").tolist()
    ([1.0], [1.0])
    """
    if mode == "half_sum":
        return ((i0 + i45 + i90 + i135) * np.float32(0.5)).astype(np.float32, copy=False)
    if mode == "i0_i90":
        return (i0 + i90).astype(np.float32, copy=False)
    raise ValueError(f"unknown intensity mode {mode!r}; expected one of {INTENSITY_MODES}")


def dolp_aolp(
    s0: np.ndarray, s1: np.ndarray, s2: np.ndarray, min_s0: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """DoLP and AoLP from Stokes S0, S1, S2.

    Parameters
    ----------
    s0, s1, s2
        Stokes parameters (same shape, intensity units).
    min_s0
        Noise floor: where S0 <= ``min_s0`` (or is not finite) DoLP and AoLP are NaN.

    Returns
    -------
    dolp, aolp, defined
        DoLP (1, float32), AoLP (deg in [-90, 90), float32) and the mask where both are defined.

    Examples
    --------
    >>> dolp, aolp, ok = dolp_aolp([1.0, 0.0], [0.0, 0.0], [0.5, 0.0])
    >>> dolp.tolist()[0], aolp.tolist()[0], ok.tolist()
    (0.5, 45.0, [True, False])
    """
    s0, s1, s2 = (np.asarray(a, dtype=np.float32) for a in (s0, s1, s2))
    out = Stokes.empty(s0.shape)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        np.copyto(out.s0, s0)
        _polarization(out, s1, s2, min_s0)
    return out.dolp, out.aolp, out.defined


def _polarization(out: Stokes, s1: np.ndarray, s2: np.ndarray, min_s0: float) -> None:
    """DoLP, AoLP, U and ``defined`` of ``out`` from ``out.s0`` and S1, S2, in place."""
    s0, dolp, aolp, u, defined = out.s0, out.dolp, out.aolp, out.u, out.defined
    np.multiply(s1, s1, out=dolp)  # dolp and aolp hold P^2 terms until P is known
    np.multiply(s2, s2, out=aolp)
    np.add(dolp, aolp, out=dolp)
    np.sqrt(dolp, out=dolp)  # P
    np.subtract(s0, dolp, out=u)  # finite exactly where S0 and P are finite
    np.divide(dolp, s0, out=dolp)
    np.arctan2(s2, s1, out=aolp)
    np.multiply(aolp, _HALF_ATAN2_DEG, out=aolp)  # 0.5 * atan2 in deg
    np.greater_equal(aolp, np.float32(AOLP_RANGE_DEG[1]), out=defined)  # atan2 = +pi: -90
    np.subtract(aolp, np.float32(180.0), out=aolp, where=defined)
    np.greater(s0, np.float32(min_s0), out=defined)
    defined &= np.isfinite(u)
    if defined.all():
        return
    overflow = np.isinf(u) & np.isfinite(s0) & np.isfinite(s1) & np.isfinite(s2)
    if overflow.any():  # S1^2 + S2^2 beyond float32: P from hypot
        pol = np.hypot(s1[overflow], s2[overflow])
        u[overflow] = s0[overflow] - pol
        dolp[overflow] = pol / s0[overflow]
        defined[overflow] = (s0[overflow] > min_s0) & np.isfinite(u[overflow])
    undefined = ~defined
    np.copyto(dolp, _NAN, where=undefined)
    np.copyto(aolp, _NAN, where=undefined)


def stokes_from_angles(
    i0: np.ndarray,
    i45: np.ndarray,
    i90: np.ndarray,
    i135: np.ndarray,
    mode: str = "half_sum",
    min_s0: float = 0.0,
    out: Stokes | None = None,
) -> Stokes:
    """All polarization quantities from the four polarizer-angle intensities (same shape).

    ``min_s0`` is the noise floor of the NaN policy (module docstring). ``out`` (optional) holds
    float32 arrays of the inputs' shape that are computed into and returned (no temporaries
    of that size are allocated).
    """
    i0, i45, i90, i135 = (np.asarray(a, dtype=np.float32) for a in (i0, i45, i90, i135))
    if mode not in INTENSITY_MODES:
        raise ValueError(f"unknown intensity mode {mode!r}; expected one of {INTENSITY_MODES}")
    if out is None:
        out = Stokes.empty(np.broadcast_shapes(i0.shape, i45.shape, i90.shape, i135.shape))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # inf/NaN propagate
        s0 = out.s0
        if mode == "i0_i90":
            np.add(i0, i90, out=s0)
        else:
            np.add(i0, i45, out=s0)
            np.add(s0, i90, out=s0)
            np.add(s0, i135, out=s0)
            np.multiply(s0, np.float32(0.5), out=s0)
        np.subtract(i0, i90, out=out.s1)
        np.subtract(i45, i135, out=out.s2)
        _polarization(out, out.s1, out.s2, min_s0)
    return out


def stokes(
    intensity: np.ndarray, mode: str = "half_sum", angle_axis: int = 1, min_s0: float = 0.0
) -> Stokes:
    """Stokes quantities of a cube whose ``angle_axis`` holds angles 0, 45, 90, 135 deg.

    For a fused cube (channel, angle, y, x) the default axis 1 gives (channel, y, x) outputs.

    Parameters
    ----------
    intensity
        Cube with the four polarizer angles on ``angle_axis``.
    mode
        S0 definition (``total_intensity``).
    angle_axis
        Axis holding the angles 0, 45, 90, 135 deg.
    min_s0
        Noise floor of DoLP/AoLP (``dolp_aolp``).

    Returns
    -------
    Stokes
        S0, S1, S2, DoLP, AoLP, U and ``defined``, each the cube's shape without ``angle_axis``.

    Examples
    --------
    >>> st = stokes(np.array([[1.0, 0.5, 0.0, 0.5]]))  # fully polarized at 0 deg
    >>> float(st.s0[0]), float(st.dolp[0]), float(st.aolp[0])
    (1.0, 1.0, 0.0)
    """
    cube = np.asarray(intensity)
    if cube.shape[angle_axis] != 4:
        raise ValueError(f"angle axis {angle_axis} has length {cube.shape[angle_axis]}, expected 4")
    i0, i45, i90, i135 = np.moveaxis(cube, angle_axis, 0)
    return stokes_from_angles(i0, i45, i90, i135, mode, min_s0)
