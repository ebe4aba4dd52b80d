"""Sub-pixel accuracy of the robust disparity at a reduced matching scale (phase averaging)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spectropol.stereo.disparity import (
    disparity,
    local_noise,
    noise_sigma,
    polarization_residual,
)


def shifted_pair(shape, d_true, sigma=6.0, noise=0.003, seed=0):
    """Textured left image and a right image with x_right = x_left - ``d_true`` (sub-pixel)."""
    rng = np.random.default_rng(seed)
    pad = 128
    big = rng.random((shape[0], shape[1] + 2 * pad)).astype(np.float32)
    big = cv2.GaussianBlur(big, (0, 0), sigma)
    big = 0.5 + 0.1 * (big - big.mean()) / big.std()
    xs = (np.arange(shape[1], dtype=np.float32) + pad + d_true)[None, :].repeat(shape[0], 0)
    ys = np.arange(shape[0], dtype=np.float32)[:, None].repeat(shape[1], 1)
    right = cv2.remap(big, xs, ys, cv2.INTER_CUBIC)
    left = big[:, pad : pad + shape[1]]
    return (
        left + noise * rng.standard_normal(shape).astype(np.float32),
        right + noise * rng.standard_normal(shape).astype(np.float32),
    )


@pytest.mark.parametrize("d_true", [81.0, 83.0])
def test_phase_averaging_cancels_pixel_locking(d_true):
    """At scale 4 a quarter matching pixel is 1 px: SGBM's sub-pixel values lock towards whole
    matching pixels; averaging with the match against the right view shifted by half a
    matching pixel cancels that bias."""
    left, right = shifted_pair((256, 800), d_true)
    err = {}
    for phases in (1, 2):
        d = disparity(left, right, "robust", search=(40.0, 120.0), scale=4, phases=phases)
        e = (d - d_true)[:, 200:]
        assert np.isfinite(e).mean() > 0.95
        err[phases] = float(np.nanmean(np.abs(e)))
    assert err[1] > 0.5
    assert err[2] < 0.3


def test_polarization_residual_is_zero_for_any_light():
    rng = np.random.default_rng(1)
    s0 = rng.uniform(0.1, 1.0, (32, 32, 3))
    dolp, aolp = rng.uniform(0, 1, (32, 32, 3)), rng.uniform(0, np.pi, (32, 32, 3))
    s1, s2 = s0 * dolp * np.cos(2 * aolp), s0 * dolp * np.sin(2 * aolp)
    theta = np.deg2rad([0, 45, 90, 135])
    cube = 0.5 * (
        s0[..., None] + s1[..., None] * np.cos(2 * theta) + s2[..., None] * np.sin(2 * theta)
    )
    assert np.abs(polarization_residual(cube.astype(np.float32), 1)).max() < 1e-6


def correlated_noise(shape, sigma, rng):
    """White noise blurred like demosaicking (sigma 1 px), rescaled to std ``sigma``."""
    n = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 1.0)
    return sigma * n / n.std()


def test_texture_test_rejects_flat_regions_at_the_residual_noise_level():
    """A flat half with demosaic-like (correlated) noise: the Laplacian MAD sees a fraction of
    that noise, the residual all of it, so with ``noise`` the flat half stays unknown while the
    textured half is matched."""
    rng = np.random.default_rng(4)
    shape, d_true, sigma = (160, 400), 40.0, 0.004
    left, right = shifted_pair(shape, d_true, noise=0.0)
    flat = np.s_[:, 220:]
    left[flat], right[flat] = 0.5, 0.5
    left = left + correlated_noise(shape, sigma, rng)
    right = right + correlated_noise(shape, sigma, rng)
    residual = correlated_noise(shape, sigma, rng)
    level = local_noise(residual, 1)
    assert 0.5 * sigma < level < 1.2 * sigma
    assert noise_sigma(left[flat]) < 0.5 * level  # the Laplacian misses correlated noise
    d = disparity(left, right, "robust", search=(20.0, 60.0), scale=1, noise=residual)
    textured = np.s_[:, 80:180]
    assert np.mean(np.abs(d[textured] - d_true) <= 1) > 0.9
    assert np.mean(np.isfinite(d[:, 260:])) < 0.1
