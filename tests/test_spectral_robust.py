"""``robust``: Wiener estimation robust to a relative gain error between the two cameras."""

from __future__ import annotations

import numpy as np
import pytest

from spectropol.core.errors import InputError
from spectropol.spectral import DEFAULT_METHOD, fit_matrix, reconstruct
from spectropol.spectral.estimators import (
    GAIN_SIGMA,
    _markov_prior,
    camera_signs,
    fit_robust,
    fit_sensitivities,
    fit_wiener,
    gain_covariance,
)
from spectropol.spectral.metrics import rmse


def _second_gain(intensities: np.ndarray, gain: float) -> np.ndarray:
    """The intensities with the second camera's channels (R_y G_y B_y) times ``gain``."""
    out = intensities.copy()
    out[3:] *= gain
    return out


def test_camera_signs_and_gain_covariance_formula():
    np.testing.assert_array_equal(camera_signs(6), [-1, -1, -1, 1, 1, 1])
    np.testing.assert_array_equal(camera_signs(3), [0, 0, 0])  # one camera: nothing to undo
    rng = np.random.default_rng(3)
    s_mat = rng.uniform(0, 1, (6, 36))
    k_r = _markov_prior(36)
    d = np.diag(camera_signs(6))
    expect = 0.03**2 / 4 * d @ s_mat @ k_r @ s_mat.T @ d
    np.testing.assert_allclose(gain_covariance(s_mat, k_r, 0.03), expect, rtol=1e-12)
    # it is the covariance of the error I(g) - I of a relative gain g ~ N(0, 0.03^2), the two
    # cameras scaled by 1 -+ g / 2, for intensities I = S r with E[r r^T] = K
    r = np.linalg.cholesky(k_r + 1e-12 * np.eye(36)) @ rng.standard_normal((36, 200_000))
    g = 0.03 * rng.standard_normal(r.shape[1])
    err = (s_mat @ r) * (0.5 * g * camera_signs(6)[:, None])
    np.testing.assert_allclose(err @ err.T / r.shape[1], expect, rtol=0.03, atol=1e-9)


def test_robust_is_wiener_plus_the_gain_term(charts):
    i_tr, r_tr, _, _ = charts
    wiener = fit_wiener(i_tr, r_tr)
    np.testing.assert_allclose(fit_robust(i_tr, r_tr, gain_sigma=0.0).matrix, wiener.matrix,
                               rtol=1e-10, atol=1e-12)  # fmt: skip
    beta, noise = wiener.params["beta"], wiener.params["noise"]
    robust = fit_robust(i_tr, r_tr, gain_sigma=0.02)
    assert (robust.params["beta"], robust.params["noise"]) == (beta, noise)
    s_mat, _ = fit_sensitivities(i_tr, r_tr)
    r_mean = r_tr.mean(axis=1)
    var = max(float(np.mean(r_tr.var(axis=1))), 1e-6)
    k_r = (1 - beta) * r_tr @ r_tr.T / r_tr.shape[1] + beta * (
        var * _markov_prior(36) + np.outer(r_mean, r_mean)
    )
    gram = s_mat @ k_r @ s_mat.T + noise * np.eye(6) + gain_covariance(s_mat, k_r, 0.02)
    np.testing.assert_allclose(robust.matrix @ gram, k_r @ s_mat.T, rtol=1e-8, atol=1e-10)


def test_robust_tolerates_a_known_camera_gain_mismatch(charts):
    """Scene intensities whose second camera reads 2 % high or low (the flat field of one white
    plane at other depths): robust's error grows far less than wiener's and pinv's, and it
    costs almost nothing without the mismatch."""
    i_tr, r_tr, i_te, r_te = charts
    fits = {m: fit_matrix(i_tr, r_tr, m).values for m in ("pinv", "wiener", "robust")}

    def err(method: str, gain: float) -> float:
        return float(rmse(r_te, reconstruct(fits[method], _second_gain(i_te, gain))).mean())

    for gain in (0.98, 1.02):
        growth = {m: err(m, gain) - err(m, 1.0) for m in fits}
        assert growth["robust"] < 0.6 * growth["wiener"], growth
        assert growth["robust"] < 0.5 * growth["pinv"], growth
    assert err("robust", 1.0) < 1.1 * err("wiener", 1.0)


def test_default_and_keyword_api(charts):
    i_tr, r_tr, i_te, _ = charts
    assert DEFAULT_METHOD == "robust"
    m = fit_matrix(i_tr, r_tr, method=None)
    assert m.attrs["method"] == "robust" and m.attrs["gain_sigma"] == GAIN_SIGMA
    assert reconstruct(m, i_te).shape == (36, i_te.shape[1])
    loose = fit_matrix(i_tr, r_tr, "robust", gain_sigma=0.05)
    assert loose.attrs["gain_sigma"] == 0.05
    # more assumed gain error -> a smaller reflectance change per unit relative gain, M D I
    d = camera_signs(6)[:, None]
    assert np.linalg.norm(loose.values @ (d * i_te)) < np.linalg.norm(m.values @ (d * i_te))
    # a single camera (K = 3): no relative gain, robust is wiener
    np.testing.assert_allclose(fit_matrix(i_tr[:3], r_tr, "robust").values,
                               fit_matrix(i_tr[:3], r_tr, "wiener").values, rtol=1e-10)  # fmt: skip
    with pytest.raises(InputError, match="gain_sigma"):
        fit_matrix(i_tr, r_tr, "robust", gain_sigma=-0.1)
