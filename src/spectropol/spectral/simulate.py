"""A small spectral response model for tests and examples (not the full synthetic rig).

Channel sensitivities: a colour camera's RGB sensitivities (colour-science's
"Nikon 5100 (NPL)") times an approximated BG39 (band-pass, cut-off near 620 nm) or GG475
(long-pass, edge at 475 nm) transmittance, under CIE illuminant A.  A patch's intensity in
channel c is  I_c = sum_l S_c(l) r(l) / sum_l S_c(l)  (flat-field normalised: white = 1),
optionally with shot + read noise of a patch mean (relative to full scale).
"""

from __future__ import annotations

import colour
import numpy as np
from colour.quality import SDS_TCS, SDS_VS

from ..constants import WAVELENGTHS_NM


def _logistic(x: np.ndarray, edge: float, width: float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-(x - edge) / width))


def sensitivities() -> np.ndarray:
    """System matrix S (6, 36): R_bg G_bg B_bg R_y G_y B_y on 380..730 nm, each sum 1."""
    shape = colour.SpectralShape(380, 730, 10)
    cam = colour.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"].copy().align(shape).values
    light = colour.SDS_ILLUMINANTS["A"].copy().align(shape).values
    wl = WAVELENGTHS_NM.astype(np.float64)
    bg39 = 0.95 * _logistic(-wl, -615.0, 18.0) * _logistic(wl, 340.0, 20.0)
    gg475 = 0.92 * _logistic(wl, 478.0, 6.0)
    rows = [cam[:, c] * f * light for f in (bg39, gg475) for c in range(3)]
    s = np.array(rows)
    return s / s.sum(axis=1, keepdims=True)


def reflectances(name: str) -> tuple[np.ndarray, list[str]]:
    """Chart reflectances (36, N) and names: ``colorchecker`` (24, N Ohta) or ``tcs_vs``."""
    shape = colour.SpectralShape(380, 730, 10)
    if name == "colorchecker":
        sds = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    elif name == "tcs_vs":
        sds = {**SDS_TCS["CIE 1995"], **SDS_VS["NIST CQS 9.0"]}
    else:
        raise ValueError(f"unknown chart {name!r}")
    names = list(sds)
    refl = np.array([sds[n].copy().align(shape).values for n in names]).T
    return refl, names


def responses(
    refl: np.ndarray,
    s_mat: np.ndarray | None = None,
    noise: float = 0.0,
    exposure: float = 0.8,
    full_well: float = 10_000.0,
    read_noise: float = 3e-3,
    n_pixels: int = 100,
    seed: int = 0,
) -> np.ndarray:
    """Flat-field-normalised patch means (6, N) of reflectances (36, N).

    ``noise`` scales a shot + read noise model of a mean over ``n_pixels`` pixels at
    ``exposure`` (white level, fraction of full scale); 0 gives exact responses.
    """
    s_mat = sensitivities() if s_mat is None else s_mat
    clean = s_mat @ refl
    if noise <= 0:
        return clean
    rng = np.random.default_rng(seed)
    signal = clean * exposure
    var = signal / full_well + read_noise**2
    noisy = signal + noise * rng.standard_normal(clean.shape) * np.sqrt(var / n_pixels)
    return noisy / exposure
