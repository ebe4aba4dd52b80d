"""Spectral model of the rig: sensor QE, Schott filters, illuminants, camera responses.

Everything is sampled on ``FINE_NM`` (380..730 nm, 5 nm) and integrated by Riemann sums.

* **Sensor QE** (Sony IMX250-class colour CMOS with IR-cut): no numeric curve is public, so each
  colour is a sum of Gaussians (main lobe plus the secondary lobes real Bayer dyes show:
  R leaks in the blue, B has a long green tail, G leaks both ways), times a silicon envelope, times
  a UV edge near 390 nm and an IR-cut edge near 670 nm (logistic).  Peaks: B ~460, G ~530,
  R ~600 nm.
* **Filters**: Schott BG39 (1 mm) and GG475 (3 mm) internal transmittance datasheet samples,
  interpolated by PCHIP on log10 transmittance (smooth, monotone between samples, never negative)
  and multiplied by the reflection factor 0.91 (two air-glass surfaces).
* **Illuminant**: CIE A (halogen, default) or D65 from colour-science, normalised to 1 at 560 nm.

A camera's *response* (3 colours x wavelengths) is ``QE * filter * illuminant * dlambda`` scaled
by the camera's exposure; a Lambertian surface of reflectance ``r`` under unit irradiance gives
the unpolarized channel value ``S0 = response @ r`` in units of full scale.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..core.constants import WAVELENGTHS_NM
from ..core.errors import InputError
from ..core.illuminants import illuminant_spd

FINE_NM: np.ndarray = np.arange(380, 731, 5, dtype=np.float64)
ILLUMINANT_UNIT_NM = 560.0
"""The rig's illuminant spectra are 1 at this wavelength (``core.illuminants.illuminant_spd``)."""
"""Internal wavelength grid (nm): 380..730 step 5."""

REFLECTION_FACTOR = 0.91
"""Filter surface reflection losses (transmittance factor)."""

BG39_1MM: dict[float, float] = {
    380: 0.818, 400: 0.867, 440: 0.929, 480: 0.963, 500: 0.970, 520: 0.967,
    560: 0.874, 600: 0.575, 640: 0.207, 680: 0.034, 700: 0.010, 720: 0.003,
}  # fmt: skip
"""Schott BG39, 1 mm, internal transmittance (datasheet samples)."""

GG475_3MM: dict[float, float] = {
    440: 1e-5, 450: 1e-4, 460: 0.010, 470: 0.261, 475: 0.509, 480: 0.713, 490: 0.902,
    500: 0.952, 540: 0.985, 600: 0.987, 700: 0.977, 740: 0.977,
}  # fmt: skip
"""Schott GG475, 3 mm, internal transmittance (datasheet samples; ~0 below 460 nm)."""


# (centre nm, sigma nm, weight) per colour: main lobe first.
_QE_LOBES: dict[str, list[tuple[float, float, float]]] = {
    "R": [(600.0, 30.0, 1.00), (640.0, 40.0, 0.55), (445.0, 25.0, 0.05)],
    "G": [(530.0, 38.0, 1.00), (480.0, 25.0, 0.18), (600.0, 30.0, 0.12)],
    "B": [(455.0, 30.0, 1.00), (505.0, 30.0, 0.35), (420.0, 20.0, 0.25)],
}
_QE_PEAK = {"R": 0.48, "G": 0.62, "B": 0.55}


def _logistic(x: np.ndarray, edge: float, width: float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-(x - edge) / width))


def sensor_qe(wl: np.ndarray = FINE_NM) -> np.ndarray:
    """Approximate IMX250 colour QE with IR-cut, shape (3, len(wl)) in R, G, B order (0..1)."""
    wl = np.asarray(wl, dtype=np.float64)
    silicon = 0.55 + 0.45 * np.exp(-0.5 * ((wl - 540.0) / 140.0) ** 2)
    edges = _logistic(wl, 392.0, 6.0) * (1.0 - _logistic(wl, 668.0, 7.0))
    out = []
    for colour in ("R", "G", "B"):
        lobes = sum(w * np.exp(-0.5 * ((wl - c) / s) ** 2) for c, s, w in _QE_LOBES[colour])
        curve = lobes * silicon * edges
        out.append(_QE_PEAK[colour] * curve / curve.max())
    return np.stack(out)


def _pchip_log(samples: dict[float, float], wl: np.ndarray) -> np.ndarray:
    x = np.array(sorted(samples), dtype=np.float64)
    y = np.log10(np.array([samples[k] for k in sorted(samples)], dtype=np.float64))
    interp = PchipInterpolator(x, y, extrapolate=True)
    inside = np.clip(wl, x[0], x[-1])
    logt = interp(inside)
    # beyond the samples, continue the end slope of log transmittance
    lo_slope = (y[1] - y[0]) / (x[1] - x[0])
    hi_slope = (y[-1] - y[-2]) / (x[-1] - x[-2])
    logt = np.where(wl < x[0], y[0] + lo_slope * (wl - x[0]), logt)
    logt = np.where(wl > x[-1], y[-1] + hi_slope * (wl - x[-1]), logt)
    return np.clip(10.0**logt, 0.0, 1.0)


def filter_transmittance(name: str, wl: np.ndarray = FINE_NM) -> np.ndarray:
    """External transmittance (internal x 0.91) of a Schott filter ``BG39`` or ``GG475``."""
    wl = np.asarray(wl, dtype=np.float64)
    if name == "BG39":
        internal = _pchip_log(BG39_1MM, wl)
    elif name == "GG475":
        internal = _pchip_log(GG475_3MM, wl)
        internal = np.where(wl < 440, 0.0, internal)
    else:
        raise InputError(f"unknown filter {name!r}", fix="use BG39 or GG475")
    return REFLECTION_FACTOR * internal


def fine_to_coarse_matrix(fine: np.ndarray = FINE_NM) -> np.ndarray:
    """Linear-interpolation matrix (len(fine), 36): reflectance on WAVELENGTHS_NM -> fine grid.

    ``response_coarse = response_fine @ matrix`` gives exactly the same channel values for
    reflectances that are linear between the 10 nm samples.
    """
    coarse = WAVELENGTHS_NM.astype(np.float64)
    eye = np.eye(len(coarse))
    return np.stack([np.interp(fine, coarse, eye[i]) for i in range(len(coarse))], axis=1)


def camera_response(filter_name: str, illuminant: str, wl: np.ndarray = FINE_NM) -> np.ndarray:
    """Unscaled response (3, len(wl)): QE x filter x illuminant x dlambda (per nm grid step)."""
    step = float(np.mean(np.diff(wl)))
    return (
        sensor_qe(wl)
        * filter_transmittance(filter_name, wl)
        * illuminant_spd(illuminant, wl, normalise_nm=ILLUMINANT_UNIT_NM)
        * step
    )
