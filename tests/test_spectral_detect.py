"""Auto-detection of the patch grid on rendered charts seen in perspective."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from spectropol.spectral import DetectionError, detect_grid
from spectropol.spectral import simulate as sm
from spectropol.spectral.patches import ChartCapture
from spectropol.spectral.positions import detect_centres, locate_patches


def _chart_values(n: int, seed: int = 0) -> np.ndarray:
    """Six-channel patch values from real spectra; the last patch as dark as the board."""
    refl, _ = sm.reflectances("colorchecker")
    values = sm.responses(refl[:, :n] if n <= 24 else refl[:, np.arange(n) % 24])
    values = values * np.random.default_rng(seed).uniform(0.9, 1.1, values.shape[1])
    return values


def _capture(img: np.ndarray) -> ChartCapture:
    per_angle = np.repeat(img[:, None] / 2, 4, axis=1)  # half_sum gives img back
    da = xr.DataArray(per_angle, dims=("channel", "angle", "y", "x"),
                      coords={"channel": ["R_bg", "G_bg", "B_bg", "R_y", "G_y", "B_y"],
                              "angle": [0, 45, 90, 135]})  # fmt: skip
    return ChartCapture(da, None, None, Path("memory.zarr"))


@pytest.mark.parametrize(
    "corners",
    [
        [[150, 120], [520, 135], [505, 390], [160, 370]],  # keystone perspective
        [[130, 160], [470, 90], [520, 330], [180, 400]],  # rotated ~ -12 deg and skewed
    ],
)
def test_detects_colorchecker_in_perspective(corners):
    values = _chart_values(24)
    img, truth = sm.render_chart(values, 4, 6, (480, 640), np.array(corners), noise=0.01)
    found = detect_grid(img, 4, 6)
    assert found.n_found >= 22  # the black patch on the black board may be missed
    err = np.linalg.norm(found.centres - truth, axis=1)
    assert err.max() < 1.0, err
    assert found.pitch_px == pytest.approx(
        np.median(np.diff(truth.reshape(4, 6, 2)[..., 1])), rel=0.15
    )


def test_upside_down_chart_is_ordered_by_reference():
    refl, names = sm.reflectances("colorchecker")
    values = sm.responses(refl)
    corners = np.array([[500, 380], [130, 360], [145, 110], [490, 95]])  # rotated 180 deg
    img, truth = sm.render_chart(values, 4, 6, (480, 640), corners, noise=0.005)
    cap = _capture(img)
    centres = detect_centres(cap, names, reference=refl)
    np.testing.assert_allclose(centres, truth, atol=1.0)
    # without a reference the labelling starts at the image's top-left patch instead
    blind = detect_centres(cap, names)
    np.testing.assert_allclose(blind[0], truth[-1], atol=1.0)


def test_test_chart_grid_shape_and_auto_mode(tmp_path):
    values = _chart_values(30)
    img, truth = sm.render_chart(values, 5, 6, (600, 720), noise=0.01)
    names = [f"p{i}" for i in range(30)]
    centres, source = locate_patches(_capture(img), names, "auto", tmp_path / "none.csv")
    assert source == "detect"
    np.testing.assert_allclose(centres, truth, atol=1.0)


def test_detection_failure_is_reported():
    noise = np.random.default_rng(1).uniform(0, 1, (3, 300, 400)).astype(np.float32)
    with pytest.raises(DetectionError, match="patch detection found"):
        detect_grid(noise, 4, 6)
    flat = np.full((3, 300, 400), 0.5, dtype=np.float32)
    with pytest.raises(DetectionError, match="patches.csv"):
        detect_grid(flat, 4, 6)
