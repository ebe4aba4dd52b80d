"""Per-pixel noise model, reflectance uncertainty and exposure checks, with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from spectropol.core.errors import InputError
from spectropol.spectral import (
    NoiseModel,
    calibrate_uncertainty,
    fit_matrix,
    noise_model,
    posterior_std,
)
from spectropol.spectral import simulate as sm
from spectropol.spectral.exposure import exposure_mismatch, exposure_ratio
from spectropol.spectral.prior import natural_reflectances


def test_noise_model_recovers_read_and_shot_noise():
    rng = np.random.default_rng(1)
    read = np.array([1e-6, 2e-6, 4e-6])
    shot = np.array([1e-4, 2e-4, 5e-5])
    white = np.array([0.6, 0.9, 0.4])
    shape = (8, 3, 96, 96)
    fixed = rng.uniform(0.95, 1.05, shape[1:])  # a fixed pattern: must not count as noise
    dark = np.sqrt(read)[:, None, None] * rng.standard_normal(shape)
    sd_w = np.sqrt(read + shot * white)[:, None, None]
    whites = white[:, None, None] * fixed + sd_w * rng.standard_normal(shape)
    model = noise_model(dark, whites)
    np.testing.assert_allclose(model.read, read, rtol=0.05)
    np.testing.assert_allclose(model.shot, shot, rtol=0.05)
    np.testing.assert_allclose(model.variance(white), read + shot * white, rtol=0.05)
    with pytest.raises(InputError):
        noise_model(dark[:1], whites[:1])


def test_posterior_std_covers_gaussian_noise():
    """r = M I with Gaussian intensity noise of a known model: the propagated sigma is the true
    RMS error (mean of squares), and 2 sigma holds 95-99.9 % of the pixels (the RMS over
    wavelengths of a 6-D Gaussian is tighter than one Gaussian)."""
    rng = np.random.default_rng(2)
    m = rng.normal(0, 0.8, (36, 6))
    i_true = rng.uniform(0.05, 0.9, (6, 20000))
    model = NoiseModel(read=np.full(6, 2e-5), shot=np.linspace(1e-4, 4e-4, 6))
    noisy = i_true + np.sqrt(model.variance(i_true)) * rng.standard_normal(i_true.shape)
    err = np.sqrt(np.mean((m @ noisy - m @ i_true) ** 2, axis=0))
    sigma = posterior_std(m, noisy, 0.0, model)
    assert np.mean(err**2) == pytest.approx(np.mean(sigma**2), rel=0.03)
    inside = np.mean(err <= 2 * sigma)
    assert 0.95 <= inside <= 0.999, inside
    # a model that halves the noise must under-cover
    half = NoiseModel(model.read / 4, model.shot / 4)
    assert np.mean(err <= 2 * posterior_std(m, noisy, 0.0, half)) < 0.8


def test_calibrated_uncertainty_covers_held_out_patches():
    """Model error proportional to the intensity energy: b from the chart's LOO covers new
    patches of the same kind with the design share (0.9) within sampling error."""
    rng = np.random.default_rng(3)
    m0 = rng.normal(0, 0.5, (36, 6))

    def draw(n):
        i = rng.uniform(0.05, 0.9, (6, n))
        return i, m0 @ i + 0.02 * np.linalg.norm(i, axis=0) * rng.standard_normal((36, n))

    i_tr, r_tr = draw(200)
    b = calibrate_uncertainty(i_tr, r_tr, "pinv")
    i_te, r_te = draw(4000)
    m = fit_matrix(i_tr, r_tr, "pinv").values
    err = np.sqrt(np.mean((m @ i_te - r_te) ** 2, axis=0))
    inside = np.mean(err <= 2 * posterior_std(m, i_te, b))
    assert 0.85 <= inside <= 0.97, inside


def test_exposure_mismatch_detected():
    r_tr, _ = sm.reflectances("colorchecker")
    intens = sm.responses(r_tr)
    white = sm.responses(np.ones((36, 1)))[:, 0]  # the white frames' level, same exposure
    ok = exposure_ratio(intens, r_tr, white)
    np.testing.assert_allclose(ok, 1.0, atol=0.03)
    assert not exposure_mismatch(ok)
    longer = exposure_ratio(1.3 * intens, r_tr, white)  # chart exposed 1.3x longer
    np.testing.assert_allclose(longer, 1.3, atol=0.04)
    assert exposure_mismatch(longer)
    # correcting the chart by the measured ratio restores M (scene reflectance scale)
    fixed = fit_matrix(1.3 * intens / np.median(longer), r_tr, "pinv").values
    np.testing.assert_allclose(fixed @ intens, fit_matrix(intens, r_tr, "pinv").values @ intens,
                               atol=0.02)  # fmt: skip


def test_bayes_estimator_with_noise_kwargs():
    r_tr, _ = sm.reflectances("colorchecker")
    r_te, _ = sm.reflectances("tcs_vs")
    i_tr, i_te = sm.responses(r_tr), sm.responses(r_te)
    model = NoiseModel(read=np.full(6, 1e-6), shot=np.full(6, 1e-5))
    m = fit_matrix(i_tr, r_tr, "bayes", noise_model=model)
    assert m.attrs["method"] == "bayes" and len(m.attrs["noise_read"]) == 6
    err = np.sqrt(np.mean((m.values @ i_te - r_te) ** 2, axis=0)).mean()
    assert err < 0.05, err
    # plain arrays keep working; pinv ignores the keyword
    np.testing.assert_array_equal(
        fit_matrix(i_tr, r_tr, "pinv", noise_model=model).values, fit_matrix(i_tr, r_tr, "pinv")
    )
    prior = natural_reflectances()
    assert prior.shape == (36, 190) and prior.min() >= 0 and prior.max() <= 1


def test_session_noise_predicts_an_independent_grey_level():
    """Raw frames with Gaussian read noise (3 DN) and shot noise (variance = signal in DN):
    the model fitted on dark and white frames predicts the variance of flat-fielded grey
    frames (half the white's signal) processed the same way.  Bilinear demosaicking (linear in
    the raw): the edge-aware default is not, and there the linear model is only approximate
    (it over-predicts the mid-level variance by up to ~25 % in this flat case)."""
    from spectropol.preprocess.flatfield import master_dark, master_white
    from spectropol.spectral.noise import _crop_frames, _stack_stats, session_noise

    rng = np.random.default_rng(3)
    shape, pedestal = (128, 128), 64.0

    def frames(signal_dn, n):
        sd = np.sqrt(9.0 + signal_dn)
        raw = pedestal + signal_dn + sd * rng.standard_normal((n, *shape))
        return [f for f in np.clip(np.rint(raw), 0, 4095).astype(np.uint16)]

    masters, stacks = {}, {}
    for cam in ("bg", "y"):
        dark = master_dark(np.stack(frames(0.0, 8)), method="bilinear")
        masters[cam] = master_white(np.stack(frames(2000.0, 8)), dark)
        stacks[cam] = {"dark": frames(0.0, 6), "white": frames(2000.0, 6)}
    model = session_noise(stacks, masters, crop=128)
    assert model.read.shape == model.shot.shape == (6,)
    win = {"y": slice(0, 128), "x": slice(0, 128)}
    level, var = [], []
    for cam in ("bg", "y"):  # the grey frames' measured mean and temporal variance
        m, v = _stack_stats(_crop_frames(frames(1000.0, 6), masters[cam], win, "half_sum"))
        level.append(m)
        var.append(v)
    level, var = np.concatenate(level), np.concatenate(var)
    np.testing.assert_allclose(level, 2 * 1000.0 / 4095, rtol=0.02)  # half_sum of 4 angles
    predicted = model.variance(level[:, None])[:, 0]
    np.testing.assert_allclose(predicted, var, rtol=0.1)
    assert np.all(model.shot > 0) and np.all(predicted > 2 * model.read)
