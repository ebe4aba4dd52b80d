"""Sub-pixel accuracy of the robust disparity at a reduced matching scale (phase averaging)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spectropol.stereo.disparity import disparity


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
