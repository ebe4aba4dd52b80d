"""Estimators of the reconstruction matrix M (reflectance = M @ intensities).

Training data: intensities ``I`` (K, N) -- K channels (6: R_bg G_bg B_bg R_y G_y B_y, flat-field
normalised so a white patch reads ~1) of N chart patches -- and their reference reflectances
``R`` (36, N) on 380..730 nm step 10, 0..1.  Every method returns a linear map M (36, K):

``pinv``
    The method's estimator, exactly ``M = R pinv(I)`` (minimum-norm least squares).
``ridge``
    Tikhonov regression ``M = R I^T (I I^T + lambda E)^-1``.  lambda is chosen on a log grid
    (relative to ``trace(I I^T) / K``) by minimising the leave-one-out reflectance error of the
    training patches, computed in closed form from the hat matrix
    ``H = I^T (I I^T + lambda E)^-1 I``: LOO residual_i = residual_i / (1 - H_ii).
``wiener``
    Wiener estimation ``M = K_r S^T (S K_r S^T + sigma^2 E)^-1``.  The system matrix S (K, 36),
    i.e. the rig's effective spectral sensitivities, is fitted to the training chart with a
    second-difference smoothness penalty (its weight by closed-form LOO on the intensities);
    the prior second-moment matrix K_r blends the training reflectances with a first-order
    Markov (smooth-spectrum) prior, ``K_r = (1 - beta) R R^T / N + beta Q``; beta and the noise
    level sigma^2 are chosen by leave-one-out reflectance error on the training patches.

The default before issue 13 (``wiener``), by measurement on the independent test charts of two
sources (mean over patches; ``benchmarks/bench_spectral.py``: synthetic rig ``small``, 3
sessions, sensor noise, EARI + flat-field, 10 px windows; and the independent sample session
through the workflow, fused cubes):

================  ===========  ===========  ===========  ==============
test chart        pinv         ridge        wiener       (RMSE / dE00)
================  ===========  ===========  ===========  ==============
synthetic rig     0.0303/0.47  0.0297/0.57  0.0293/0.58
sample session    0.1345/7.27  0.0971/6.41  0.0972/6.38
================  ===========  ===========  ===========  ==============

wiener has the lowest RMSE on the synthetic test chart and by leave-one-out on both sources,
and ties ridge on the sample session (where chart lighting differs from the white field and
pinv's noise and collinearity gain hurt most: -28 % RMSE).  On the synthetic rig the error is
model-limited, not noise-limited: pinv on noiseless captures is only 5.9 % better, and the best
linear M there is (least squares on the test chart itself) only 15.6 % better than pinv, so no
estimator of a linear M trained on the ColorChecker can cut the test RMSE by 30 % on that rig;
a degree-2 root-polynomial ridge regression reaches 3.5 % (bench "bounds" line).

``robust`` (the default)
    ``wiener`` made robust to a relative gain error between the two cameras: the flat field
    normalises each camera by its own white frame, taken of one plane, so at scene depths off
    that plane (and with any exposure drift between captures) the two cameras' channels carry
    a common relative gain error that the chart (in the white plane) never shows, and a chart-
    trained M, which reads spectral detail from the small differences between the BG39 and
    GG475 channels, amplifies it.  ``M = K S^T (S K S^T + sigma^2 E + (g^2 / 4) D S K S^T D)^-1``
    with S, K, sigma^2 as ``wiener`` chose them and ``D = diag(-1, -1, -1, +1, +1, +1)`` (the
    first and second camera's channels): the expected intensity error of a relative gain
    (second camera / first) with standard deviation ``g = gain_sigma`` (default
    ``GAIN_SIGMA``).  Measured on the synthetic rig's scene pixels
    (``benchmarks/bench_reflectance.py``): the flat-fielded y / bg ratio moves by
    -1.7 % .. +1.6 % between the nearest and farthest scene surfaces about its value on the
    chart plane; a 2 % relative gain error raises the training chart's own RMSE from 0.022
    to 0.027 (``wiener``) and 0.033 (``pinv``).

``bayes``
    Wiener estimation with a prior of 190 natural reflectances independent of every chart
    (``prior.natural_reflectances``, pooled with the training chart) and N = the sensitivity
    model's misfit on the chart plus the session's per-pixel noise (``noise_model=``, from its
    dark and white frames, ``spectral.noise``).  Measured worse than ``wiener`` on the rig's
    scene pixels (``benchmarks/bench_reflectance.py``): the natural prior fits the rig's
    materials less well than the chart's, so it is an option, not the default.

Per-pixel uncertainty: ``calibrate_uncertainty`` (from the chart, leave-one-out) and
``posterior_std`` (that model error plus the propagated sensor noise).

``fit_matrix`` / ``reconstruct`` are the public entry points; ``loo_predict`` gives honest
leave-one-out predictions (hyper-parameters re-selected inside every fold).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from ..core.constants import CHANNELS, WAVELENGTHS_NM
from ..core.errors import InputError
from .noise import NoiseModel
from .prior import natural_reflectances, second_moment

METHODS: tuple[str, ...] = ("pinv", "ridge", "wiener", "robust", "bayes")
"""Estimators selectable as ``spectral.method``."""

DEFAULT_METHOD = "robust"
"""The project default (chosen by measurement on the synthetic rig's scene pixels, see the
module docstring; ``wiener`` before issue 13)."""

GAIN_SIGMA = 0.02
"""``robust``'s default standard deviation of the relative gain between the two cameras'
flat-fielded intensities (fraction): the +-1.7 % the flat field of one white plane leaves
between the cameras over the rig's scene depths (420-830 mm, white plane 600 mm), rounded up."""

RIDGE_GRID = np.logspace(-8, 0, 49)
"""Ridge lambda candidates, relative to trace(I I^T) / K."""

WIENER_BETAS = np.array([0.0, 0.01, 0.03, 0.1, 0.3, 0.6, 0.9])
WIENER_NOISE = np.logspace(-8, -1, 29)
SMOOTH_GRID = np.logspace(-6, 2, 33)
MARKOV_RHO = 0.98


@dataclass
class Estimate:
    """A fitted matrix M (wavelength, channel) and the hyper-parameters the method chose."""

    matrix: np.ndarray
    method: str
    params: dict[str, float] = field(default_factory=dict)


def _check(intensities: np.ndarray, reflectances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i_arr = np.asarray(intensities, dtype=np.float64)
    r_arr = np.asarray(reflectances, dtype=np.float64)
    if i_arr.ndim != 2 or r_arr.ndim != 2 or i_arr.shape[1] != r_arr.shape[1]:
        raise InputError(
            f"intensities {i_arr.shape} and reflectances {r_arr.shape} must be (K, N) and (36, N)",
            fix="give channels x patches and wavelengths x patches with the same N",
        )
    if r_arr.shape[0] != WAVELENGTHS_NM.size:
        raise InputError(
            f"reflectances have {r_arr.shape[0]} wavelengths, expected 36",
            fix="resample to 380..730 nm step 10 (spectral.reference)",
        )
    if not (np.all(np.isfinite(i_arr)) and np.all(np.isfinite(r_arr))):
        raise InputError(
            "intensities or reflectances hold NaN/inf", fix="drop patches whose measurement failed"
        )
    return i_arr, r_arr


def fit_pinv(i_arr: np.ndarray, r_arr: np.ndarray, **_: object) -> Estimate:
    """The method's estimator: M = R pinv(I)."""
    return Estimate(r_arr @ np.linalg.pinv(i_arr), "pinv")


def ridge_loo_errors(i_arr: np.ndarray, r_arr: np.ndarray, lambdas: np.ndarray) -> np.ndarray:
    """Mean squared leave-one-out reflectance error for each absolute lambda (closed form)."""
    x = i_arr.T  # (N, K) design, one regression per wavelength sharing it
    y = r_arr.T  # (N, 36)
    u, s, vt = np.linalg.svd(x, full_matrices=False)
    uy = u.T @ y
    out = np.empty(lambdas.size)
    for j, lam in enumerate(lambdas):
        shrink = s**2 / (s**2 + lam)
        fitted = u @ (shrink[:, None] * uy)
        hat_diag = np.einsum("nk,k,nk->n", u, shrink, u)
        loo = (y - fitted) / np.maximum(1.0 - hat_diag, 1e-12)[:, None]
        out[j] = np.mean(loo**2)
    return out


def fit_ridge(
    i_arr: np.ndarray, r_arr: np.ndarray, lam: float | None = None, **_: object
) -> Estimate:
    """Tikhonov estimator; lambda (absolute) by closed-form LOO unless given."""
    k = i_arr.shape[0]
    scale = np.trace(i_arr @ i_arr.T) / k
    if lam is None:
        lambdas = RIDGE_GRID * scale
        lam = float(lambdas[np.argmin(ridge_loo_errors(i_arr, r_arr, lambdas))])
    gram = i_arr @ i_arr.T + lam * np.eye(k)
    m = np.linalg.solve(gram, i_arr @ r_arr.T).T
    return Estimate(m, "ridge", {"lambda": lam, "lambda_rel": lam / scale})


def _second_difference(n: int) -> np.ndarray:
    d = np.zeros((n - 2, n))
    idx = np.arange(n - 2)
    d[idx, idx], d[idx, idx + 1], d[idx, idx + 2] = 1.0, -2.0, 1.0
    return d


def fit_sensitivities(i_arr: np.ndarray, r_arr: np.ndarray) -> tuple[np.ndarray, float]:
    """Smooth system matrix S (K, 36) with I ~ S R, and its smoothness weight alpha (LOO)."""
    dtd = _second_difference(r_arr.shape[0])
    dtd = dtd.T @ dtd
    rrt = r_arr @ r_arr.T
    alphas = SMOOTH_GRID * np.trace(rrt) / r_arr.shape[0]
    a_inv = np.linalg.inv(rrt[None] + alphas[:, None, None] * dtd[None])  # (G, 36, 36)
    hat = r_arr.T[None] @ a_inv @ r_arr[None]  # (G, N, N), symmetric
    resid = i_arr[None] - i_arr[None] @ hat
    diag = np.diagonal(hat, axis1=1, axis2=2)
    loo = resid / np.maximum(1.0 - diag, 1e-12)[:, None, :]
    best = int(np.argmin(np.mean(loo**2, axis=(1, 2))))
    return i_arr @ r_arr.T @ a_inv[best], float(alphas[best])


def _markov_prior(n: int, rho: float = MARKOV_RHO) -> np.ndarray:
    idx = np.arange(n)
    return rho ** np.abs(idx[:, None] - idx[None, :])


def _wiener_matrix(s_mat: np.ndarray, k_r: np.ndarray, noise: float) -> np.ndarray:
    sk = s_mat @ k_r  # (K, 36)
    gram = sk @ s_mat.T + noise * np.eye(s_mat.shape[0])
    return np.linalg.solve(gram, sk).T


def _wiener_predictions(
    s_mat: np.ndarray, k_r: np.ndarray, noises: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Wiener estimates (36, len(noises)) of one measurement ``x`` (K,) for each noise level."""
    lam, u = np.linalg.eigh(s_mat @ k_r @ s_mat.T)
    coef = (u.T @ x)[:, None] / (lam[:, None] + noises[None, :])
    return (k_r @ s_mat.T @ u) @ coef


def _wiener_priors(r_arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Training second moment and a Markov prior scaled to the same trace and mean level."""
    train = r_arr @ r_arr.T / r_arr.shape[1]
    mean = r_arr.mean(axis=1)
    var = max(float(np.mean(r_arr.var(axis=1))), 1e-6)
    smooth = var * _markov_prior(r_arr.shape[0]) + np.outer(mean, mean)
    return train, smooth


def fit_wiener(
    i_arr: np.ndarray,
    r_arr: np.ndarray,
    beta: float | None = None,
    noise: float | None = None,
    **_: object,
) -> Estimate:
    """Wiener estimator; beta and noise by LOO on the training patches unless both given."""
    s_mat, alpha = fit_sensitivities(i_arr, r_arr)
    train, smooth = _wiener_priors(r_arr)
    level = float(np.mean(i_arr**2))
    if beta is None or noise is None:
        betas = WIENER_BETAS if beta is None else np.array([beta])
        noises = WIENER_NOISE * level if noise is None else np.array([noise])
        errs = np.zeros((betas.size, noises.size))
        n = r_arr.shape[1]
        for i in range(n):
            keep = np.arange(n) != i
            s_i, _ = fit_sensitivities(i_arr[:, keep], r_arr[:, keep])
            tr_i, sm_i = _wiener_priors(r_arr[:, keep])
            for b, bb in enumerate(betas):
                preds = _wiener_predictions(s_i, (1 - bb) * tr_i + bb * sm_i, noises, i_arr[:, i])
                errs[b] += np.mean((preds - r_arr[:, i, None]) ** 2, axis=0)
        b, j = np.unravel_index(np.argmin(errs), errs.shape)
        beta, noise = float(betas[b]), float(noises[j])
    k_r = (1 - beta) * train + beta * smooth
    m = _wiener_matrix(s_mat, k_r, noise)
    return Estimate(
        m,
        "wiener",
        {"beta": beta, "noise": noise, "noise_rel": noise / level, "smooth_alpha": alpha},
    )


def camera_signs(k: int) -> np.ndarray:
    """Signs (K,) of the relative camera gain: -1 for the first camera's channels, +1 for the
    second's (K = 6: R_bg G_bg B_bg | R_y G_y B_y); zeros when K is odd (one camera: a gain
    error only scales r and no M can undo it)."""
    if k % 2:
        return np.zeros(k)
    return np.repeat([-1.0, 1.0], k // 2)


def gain_covariance(s_mat: np.ndarray, k_r: np.ndarray, gain_sigma: float) -> np.ndarray:
    """Expected intensity error covariance (K, K) of a relative camera gain with std
    ``gain_sigma``: ``(g^2 / 4) D S K S^T D``, ``D = diag(camera_signs(K))``."""
    d = camera_signs(s_mat.shape[0])
    return (gain_sigma**2 / 4.0) * np.outer(d, d) * (s_mat @ k_r @ s_mat.T)


def fit_robust(
    i_arr: np.ndarray,
    r_arr: np.ndarray,
    gain_sigma: float | None = None,
    beta: float | None = None,
    noise: float | None = None,
    **_: object,
) -> Estimate:
    """``wiener`` robust to a relative gain error between the cameras (module docstring).

    S, the prior K and sigma^2 are ``fit_wiener``'s (beta and noise by its leave-one-out
    unless given); ``gain_sigma`` (fraction, default ``GAIN_SIGMA``; 0 gives ``wiener``'s M)
    adds ``gain_covariance`` to the noise term.
    """
    g = GAIN_SIGMA if gain_sigma is None else float(gain_sigma)
    if not (np.isfinite(g) and 0.0 <= g < 1.0):
        raise InputError(f"gain_sigma {g} is not a fraction in [0, 1)", fix="use e.g. 0.02")
    base = fit_wiener(i_arr, r_arr, beta, noise)
    beta, noise = float(base.params["beta"]), float(base.params["noise"])
    s_mat, _ = fit_sensitivities(i_arr, r_arr)
    train, smooth = _wiener_priors(r_arr)
    k_r = (1 - beta) * train + beta * smooth
    sk = s_mat @ k_r
    gram = sk @ s_mat.T + noise * np.eye(s_mat.shape[0]) + gain_covariance(s_mat, k_r, g)
    m = np.linalg.solve(gram, sk).T
    return Estimate(m, "robust", {**base.params, "gain_sigma": g})


def sensitivity_residual(i_arr: np.ndarray, r_arr: np.ndarray, s_mat: np.ndarray) -> np.ndarray:
    """Per-channel variance (K,) of the linear model's misfit ``I - S R`` on the training chart
    (the part of the intensities the fitted sensitivities do not explain), scaled by
    ``N / (N - 36 / 6)`` for the fitted degrees of freedom (at least 1)."""
    n = i_arr.shape[1]
    resid = i_arr - s_mat @ r_arr
    return np.mean(resid**2, axis=1) * n / max(n - 6.0, 1.0)


def fit_bayes(
    i_arr: np.ndarray,
    r_arr: np.ndarray,
    noise_model: NoiseModel | None = None,
    prior: np.ndarray | None = None,
    **_: object,
) -> Estimate:
    """Bayesian (Wiener) estimator with a natural-reflectance prior and the session's noise.

    ``M = K S^T (S K S^T + N)^-1``: S (K, 36) the smooth sensitivities fitted on the chart
    (``fit_sensitivities``); K the second moment of ``prior`` (36, P) reflectances, default
    ``prior.natural_reflectances()`` (190 natural spectra independent of every chart), pooled with
    the training chart's; N = diag(model misfit of S on the chart + per-pixel sensor noise at
    the prior's mean intensity from ``noise_model``).  Without a noise model the sensor term is
    0 (patch means: noise averaged out).
    """
    s_mat, alpha = fit_sensitivities(i_arr, r_arr)
    refl = natural_reflectances() if prior is None else np.asarray(prior, np.float64)
    pooled = np.concatenate([refl, r_arr], axis=1)
    k_r = second_moment(pooled)
    misfit = sensitivity_residual(i_arr, r_arr, s_mat)
    level = s_mat @ pooled.mean(axis=1)
    sensor = noise_model.variance(level) if noise_model is not None else np.zeros(len(level))
    m = _wiener_matrix_diag(s_mat, k_r, misfit + sensor)
    params: dict[str, object] = {"smooth_alpha": alpha}
    if noise_model is not None:
        params.update(noise_model.to_attrs())
    return Estimate(m, "bayes", params)


def _wiener_matrix_diag(s_mat: np.ndarray, k_r: np.ndarray, noise: np.ndarray) -> np.ndarray:
    sk = s_mat @ k_r
    gram = sk @ s_mat.T + np.diag(noise)
    return np.linalg.solve(gram, sk).T


UNCERTAINTY_QUANTILE = 0.9
"""Share of the training chart's leave-one-out patches whose error the 2-sigma band holds.

0.9 (not 0.95): the 24 patches' error per unit intensity energy is heavy-tailed (the black and
the most saturated patches), and on the synthetic rig's scene pixels 0.9 put 94-97 % of the
pixels of every material kind within 2 sigma where 0.95 put 95-99 % (small-size
``benchmarks/bench_reflectance.py``, where the value was chosen); at full size the chain's
pixels are at 90.1 % (matte), 97.9 % (textured) and 99.1 % (glossy: over the 98 % band)."""


def calibrate_uncertainty(
    intensities: np.ndarray, reflectances: np.ndarray, method: str | None = None, **kwargs: object
) -> float:
    """The prior-error coefficient ``b`` of ``posterior_std`` from the training chart.

    ``b = q(e_i^2 / ||I_i||^2) / 4`` with ``e_i`` the leave-one-out RMS error (over the 36
    wavelengths) of patch i, ``I_i`` its intensities and q the ``UNCERTAINTY_QUANTILE``
    quantile: that share of the chart's held-out patches lies within 2 sigma.  Uses only the
    training data (plain arrays as ``fit_matrix``).
    """
    i_arr, r_arr = _check(intensities, reflectances)
    loo = loo_predict(i_arr, r_arr, method, **kwargs)
    ratio = np.mean((loo - r_arr) ** 2, axis=0) / np.maximum(np.sum(i_arr**2, axis=0), 1e-12)
    return float(np.quantile(ratio, UNCERTAINTY_QUANTILE) / 4.0)


def posterior_std(
    matrix: np.ndarray | xr.DataArray,
    intensities: np.ndarray,
    bias_per_energy: float,
    noise_model: NoiseModel | None = None,
) -> np.ndarray:
    """Per-pixel standard deviation (N,) of ``r = M I`` (RMS over the 36 wavelengths).

    ``sigma^2 = b ||I||^2 + sum_k w_k var(I_k)``: ``b`` = ``bias_per_energy`` (the estimator's
    model error per unit intensity energy, ``calibrate_uncertainty``: a dark pixel has a small
    reflectance and a small error), ``w_k`` = the mean over wavelengths of ``M[:, k]^2`` and
    ``var`` the per-pixel noise of ``noise_model`` (None: no noise term).  ``intensities``
    (K, N) as for ``reconstruct``; NaN intensities give NaN.
    """
    m = np.asarray(matrix, np.float64)
    i_arr = np.asarray(intensities, np.float64)
    if i_arr.ndim != 2 or i_arr.shape[0] != m.shape[1]:
        raise InputError(f"M {m.shape} does not match intensities {i_arr.shape}")
    var = float(bias_per_energy) * np.sum(i_arr**2, axis=0)
    if noise_model is not None:
        var = var + np.mean(m**2, axis=0) @ noise_model.variance(i_arr)
    return np.sqrt(var)


FITTERS: dict[str, Callable[..., Estimate]] = {
    "pinv": fit_pinv,
    "ridge": fit_ridge,
    "wiener": fit_wiener,
    "robust": fit_robust,
    "bayes": fit_bayes,
}


def resolve_method(method: str | None) -> str:
    """``None`` -> the project default; InputError for an unknown name."""
    name = DEFAULT_METHOD if method is None else str(method)
    if name not in FITTERS:
        raise InputError(
            f"unknown spectral method {name!r}",
            fix=f"set spectral.method to one of {METHODS} (or null)",
        )
    return name


def estimate(
    intensities: np.ndarray, reflectances: np.ndarray, method: str | None = None, **kwargs: object
) -> Estimate:
    """Fit M with ``method`` (plain arrays, see module docstring); returns an Estimate.

    ``kwargs`` go to the method (``robust``: ``gain_sigma``; ``bayes``: ``noise_model``,
    ``prior``); others ignore them.

    Parameters
    ----------
    intensities : array_like
        (K, N) flat-field normalised channel means of the training patches (white ~ 1).
    reflectances : array_like
        (36, N) reference reflectances, 0..1, on 380..730 nm step 10.
    method : str, optional
        One of ``METHODS``; None = ``DEFAULT_METHOD``.
    **kwargs
        Passed to the method.

    Returns
    -------
    Estimate
        ``matrix`` M (36, K), ``method`` and the chosen hyper-parameters ``params``.

    Raises
    ------
    InputError
        Unknown method, shapes that do not match, a wavelength count other than 36, or
        NaN/inf values.

    Examples
    --------
    >>> intensities = np.array([[1.0, 0.2, 0.5, 0.9, 0.1],
    ...                         [0.3, 1.0, 0.4, 0.2, 0.8],
    ...                         [0.1, 0.3, 1.0, 0.6, 0.5]])
    >>> m_true = np.linspace(0.0, 0.3, 108).reshape(36, 3)
    >>> reflectances = m_true @ intensities
    >>> fit = estimate(intensities, reflectances, "pinv")
    >>> fit.method, fit.matrix.shape, bool(np.allclose(fit.matrix, m_true))
    ('pinv', (36, 3), True)
    """
    i_arr, r_arr = _check(intensities, reflectances)
    return FITTERS[resolve_method(method)](i_arr, r_arr, **kwargs)


def fit_matrix(
    intensities: np.ndarray,
    reflectances: np.ndarray,
    method: str | None = None,
    channels: Sequence[str] | None = None,
    **kwargs: object,
) -> xr.DataArray:
    """Reconstruction matrix M (wavelength: 36, channel: K) from training patches.

    ``intensities`` (K, N): flat-field normalised channel means (white ~ 1), channel order
    R_bg G_bg B_bg R_y G_y B_y for K = 6 (or the first K of ``channels``); ``reflectances``
    (36, N): reference reflectance 0..1 at 380..730 nm step 10; ``method``: one of METHODS,
    None = DEFAULT_METHOD.  Hyper-parameters are in ``M.attrs``.  Keyword arguments go to the
    method: ``robust`` takes ``gain_sigma`` (the relative camera gain std, default
    ``GAIN_SIGMA``); ``bayes`` takes ``noise_model`` (``spectral.noise.NoiseModel``, the session's
    per-pixel noise from its dark and white frames) and ``prior`` (36, P reflectances).

    Parameters
    ----------
    intensities : array_like
        (K, N) normalised channel means of the training patches.
    reflectances : array_like
        (36, N) reference reflectances, 0..1.
    method : str, optional
        One of ``METHODS``; None = ``DEFAULT_METHOD``.
    channels : sequence of str, optional
        K channel labels (default the first K of ``CHANNELS``).
    **kwargs
        Passed to the method (``estimate``).

    Returns
    -------
    xarray.DataArray
        ``M`` float64 (wavelength: 36 nm coords, channel: K labels); attrs ``method``,
        ``units`` (reflectance per unit intensity), ``long_name`` and the hyper-parameters.

    Raises
    ------
    InputError
        As ``estimate``, or a label count other than K.

    Examples
    --------
    Noise-free linear data: the minimum-norm least-squares fit recovers the true M.

    >>> intensities = np.array([[1.0, 0.2, 0.5, 0.9, 0.1],
    ...                         [0.3, 1.0, 0.4, 0.2, 0.8],
    ...                         [0.1, 0.3, 1.0, 0.6, 0.5]])
    >>> m_true = np.linspace(0.0, 0.3, 108).reshape(36, 3)
    >>> reflectances = m_true @ intensities
    >>> M = fit_matrix(intensities, reflectances, "pinv", channels=["R_bg", "G_bg", "B_bg"])
    >>> M.dims, M.shape, bool(np.allclose(M.values, m_true))
    (('wavelength', 'channel'), (36, 3), True)
    >>> M.wavelength.values[[0, -1]].tolist(), M.attrs["method"]
    ([380, 730], 'pinv')
    """
    est = estimate(intensities, reflectances, method, **kwargs)
    k = est.matrix.shape[1]
    labels = list(channels) if channels is not None else list(CHANNELS[:k])
    if len(labels) != k:
        raise InputError(f"{len(labels)} channel labels for {k} channels")
    attrs: dict[str, object] = {
        "method": est.method,
        "units": "reflectance per unit intensity",
        "long_name": "reconstruction matrix M",
    }
    attrs.update(est.params)
    return xr.DataArray(
        est.matrix.astype(np.float64),
        dims=("wavelength", "channel"),
        coords={"wavelength": WAVELENGTHS_NM, "channel": np.array(labels, dtype=object)},
        attrs=attrs,
        name="M",
    )


def reconstruct(matrix: np.ndarray | xr.DataArray, intensities: np.ndarray) -> np.ndarray:
    """Reflectance (36, N) = M (36, K) @ intensities (K, N); a (K,) vector gives (36,).

    Parameters
    ----------
    matrix : numpy.ndarray or xarray.DataArray
        M (36, K), in reflectance per unit intensity (``fit_matrix``), channel order of the
        intensities.
    intensities : array_like
        (K, N) or (K,) normalised intensities.

    Returns
    -------
    numpy.ndarray
        Reflectance (36, N) or (36,) float64, 0..1 scale (not clipped).

    Raises
    ------
    InputError
        If M is not 2-D or K does not match.

    Examples
    --------
    >>> M = np.full((36, 2), 0.25)
    >>> reconstruct(M, [1.0, 1.0]).shape, float(reconstruct(M, [1.0, 1.0])[0])
    ((36,), 0.5)
    >>> reconstruct(M, np.ones((2, 5))).shape
    (36, 5)
    """
    m = np.asarray(matrix, dtype=np.float64)
    i_arr = np.asarray(intensities, dtype=np.float64)
    if m.ndim != 2 or i_arr.shape[0] != m.shape[1]:
        raise InputError(
            f"M {m.shape} does not match intensities {i_arr.shape}",
            fix="intensities must be (K, N) with K = M's channel count",
        )
    return m @ i_arr


def loo_predict(
    intensities: np.ndarray, reflectances: np.ndarray, method: str | None = None, **kwargs: object
) -> np.ndarray:
    """Leave-one-out reconstructions (36, N): patch i predicted by M fitted on the others.

    The method's hyper-parameters are re-selected inside every fold.

    Parameters
    ----------
    intensities : array_like
        (K, N) normalised channel means.
    reflectances : array_like
        (36, N) reference reflectances, 0..1.
    method : str, optional
        One of ``METHODS``; None = ``DEFAULT_METHOD``.
    **kwargs
        Passed to the method.

    Returns
    -------
    numpy.ndarray
        (36, N) float64 predictions.

    Raises
    ------
    InputError
        As ``estimate``.

    Examples
    --------
    >>> intensities = np.array([[1.0, 0.2, 0.5, 0.9, 0.1],
    ...                         [0.3, 1.0, 0.4, 0.2, 0.8],
    ...                         [0.1, 0.3, 1.0, 0.6, 0.5]])
    >>> m_true = np.linspace(0.0, 0.3, 108).reshape(36, 3)
    >>> reflectances = m_true @ intensities
    >>> loo = loo_predict(intensities, reflectances, "pinv")
    >>> loo.shape, bool(np.allclose(loo, reflectances))
    ((36, 5), True)
    """
    i_arr, r_arr = _check(intensities, reflectances)
    fitter = FITTERS[resolve_method(method)]
    n = i_arr.shape[1]
    out = np.empty_like(r_arr)
    for i in range(n):
        keep = np.arange(n) != i
        out[:, i] = fitter(i_arr[:, keep], r_arr[:, keep], **kwargs).matrix @ i_arr[:, i]
    return out
