"""Priors of natural reflectance for Bayesian (Wiener) estimation of M.

``natural_reflectances()``: the 190 training reflectances of the RAW to ACES v1 utility that
colour-science ships (``colour.characterisation.read_training_data_rawtoaces_v1``: Munsell
samples, natural objects, skin, paints), resampled to 380..730 nm step 10 and clipped to 0..1.
None of them is a ColorChecker, TCS, NIST CQS or PMC spectrum (the synthetic rig's materials and
test chart), so a prior built on them is independent of the bench's truth.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .reference import resample_reflectance


@lru_cache(maxsize=1)
def natural_reflectances() -> np.ndarray:
    """Natural reflectances (36, 190) float64, 0..1 (read-only)."""
    from colour.characterisation import read_training_data_rawtoaces_v1

    data = read_training_data_rawtoaces_v1()
    out = np.clip(resample_reflectance(data.wavelengths, data.values), 0.0, 1.0)
    out.flags.writeable = False
    return out


def second_moment(reflectances: np.ndarray) -> np.ndarray:
    """Second-moment matrix ``R R^T / N`` (36, 36) of reflectances (36, N)."""
    r = np.asarray(reflectances, np.float64)
    return r @ r.T / r.shape[1]
