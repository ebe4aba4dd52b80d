"""Estimators of M: exact pinv, closed-form ridge LOO, Wiener, labelled API, errors."""

from __future__ import annotations

import numpy as np
import pytest

from spectropol.core.constants import CHANNELS, WAVELENGTHS_NM
from spectropol.core.errors import InputError
from spectropol.spectral import estimate, fit_matrix, loo_predict, reconstruct
from spectropol.spectral import simulate as sm
from spectropol.spectral.estimators import (
    RIDGE_GRID,
    _markov_prior,
    _wiener_matrix,
    fit_ridge,
    fit_sensitivities,
    fit_wiener,
    ridge_loo_errors,
)
from spectropol.spectral.metrics import rmse


def test_pinv_recovers_known_linear_map():
    rng = np.random.default_rng(3)
    intens = rng.uniform(0.05, 1.0, (6, 24))
    m_true = rng.normal(0.0, 0.3, (36, 6))
    refl = m_true @ intens  # noiseless, exactly linear
    m = fit_matrix(intens, refl, "pinv")
    np.testing.assert_allclose(np.asarray(m), m_true, atol=1e-10)
    np.testing.assert_array_equal(np.asarray(m), refl @ np.linalg.pinv(intens))
    assert m.dims == ("wavelength", "channel")
    assert list(m["channel"].values) == list(CHANNELS)
    np.testing.assert_array_equal(m["wavelength"].values, WAVELENGTHS_NM)
    assert m.attrs["method"] == "pinv"
    np.testing.assert_allclose(reconstruct(m, intens), refl, atol=1e-10)


def test_ridge_closed_form_loo_matches_refits():
    rng = np.random.default_rng(4)
    intens = rng.uniform(0.05, 1.0, (6, 20))
    refl = rng.uniform(0, 1, (36, 6)) @ intens + rng.normal(0, 0.02, (36, 20))
    lam = 0.05
    brute = []
    for i in range(20):
        keep = np.arange(20) != i
        m = fit_ridge(intens[:, keep], refl[:, keep], lam=lam).matrix
        brute.append(np.mean((m @ intens[:, i] - refl[:, i]) ** 2))
    closed = ridge_loo_errors(intens, refl, np.array([lam]))[0]
    assert closed == pytest.approx(np.mean(brute), rel=1e-9)


def test_ridge_selects_lambda_that_minimises_loo(charts):
    i_tr, r_tr, _, _ = charts
    noisy = i_tr * (1 + 0.02 * np.random.default_rng(5).standard_normal(i_tr.shape))
    est = fit_ridge(noisy, r_tr)
    scale = np.trace(noisy @ noisy.T) / 6
    errs = ridge_loo_errors(noisy, r_tr, RIDGE_GRID * scale)
    assert est.params["lambda"] == pytest.approx(RIDGE_GRID[np.argmin(errs)] * scale)
    assert est.params["lambda"] > 0
    # ridge's LOO error can be no worse than the (numerically) unregularised fit's
    assert errs.min() <= errs[0] + 1e-15


def test_loo_predict_pinv_is_refit_per_patch(charts):
    i_tr, r_tr, _, _ = charts
    pred = loo_predict(i_tr, r_tr, "pinv")
    i = 7
    keep = np.arange(i_tr.shape[1]) != i
    expect = r_tr[:, keep] @ np.linalg.pinv(i_tr[:, keep]) @ i_tr[:, i]
    np.testing.assert_allclose(pred[:, i], expect, atol=1e-12)


def test_sensitivity_fit_recovers_smooth_system(charts):
    i_tr, r_tr, _, _ = charts
    s_hat, alpha = fit_sensitivities(i_tr, r_tr)
    s_true = sm.sensitivities()
    # 24 patches cannot pin down 36 samples, but the fitted system must predict the responses
    assert np.abs(s_hat @ r_tr - i_tr).max() < 0.01
    assert alpha > 0
    assert np.corrcoef(s_hat.ravel(), s_true.ravel())[0, 1] > 0.8


def test_wiener_matrix_formula():
    rng = np.random.default_rng(6)
    s_mat = rng.uniform(0, 1, (6, 36))
    k_r = _markov_prior(36)
    w = _wiener_matrix(s_mat, k_r, 0.01)
    expect = k_r @ s_mat.T @ np.linalg.inv(s_mat @ k_r @ s_mat.T + 0.01 * np.eye(6))
    np.testing.assert_allclose(w, expect, rtol=1e-9, atol=1e-12)
    # noise-free Wiener with an exact system reproduces the measurements it is given
    np.testing.assert_allclose(s_mat @ _wiener_matrix(s_mat, k_r, 0.0), np.eye(6), atol=1e-8)


def test_estimators_generalise_to_test_chart(charts):
    i_tr, r_tr, i_te, r_te = charts
    for method in ("pinv", "ridge", "wiener"):
        m = fit_matrix(i_tr, r_tr, method)
        err = rmse(r_te, reconstruct(m, i_te)).mean()
        assert err < 0.04, (method, err)
    est = fit_wiener(i_tr, r_tr)
    assert 0.0 <= est.params["beta"] <= 1.0


def test_regularisation_beats_pinv_under_noise(charts):
    i_tr, r_tr, i_te, r_te = charts
    rng = np.random.default_rng(7)
    errs = {m: [] for m in ("pinv", "ridge", "wiener")}
    for _ in range(4):
        n_tr = i_tr * (1 + 0.01 * rng.standard_normal(i_tr.shape))
        n_te = i_te * (1 + 0.01 * rng.standard_normal(i_te.shape))
        for method in errs:
            errs[method].append(rmse(r_te, estimate(n_tr, r_tr, method).matrix @ n_te).mean())
    means = {k: np.mean(v) for k, v in errs.items()}
    assert means["ridge"] < means["pinv"]
    assert means["wiener"] < means["pinv"]


def test_three_channel_fit_and_labels(charts):
    i_tr, r_tr, _, _ = charts
    m = fit_matrix(i_tr[:3], r_tr, "ridge")
    assert m.shape == (36, 3)
    assert list(m["channel"].values) == ["R_bg", "G_bg", "B_bg"]


def test_bad_inputs_raise_input_error(charts):
    i_tr, r_tr, _, _ = charts
    with pytest.raises(InputError, match="unknown spectral method"):
        fit_matrix(i_tr, r_tr, "magic")
    with pytest.raises(InputError, match="must be"):
        fit_matrix(i_tr[:, :10], r_tr)
    with pytest.raises(InputError, match="36"):
        fit_matrix(i_tr, r_tr[:30])
    bad = i_tr.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        fit_matrix(bad, r_tr)
    with pytest.raises(InputError, match="does not match"):
        reconstruct(np.zeros((36, 6)), np.zeros((3, 4)))
