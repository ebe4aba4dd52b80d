"""Demosaicking: exactness on constant images, labels, and accuracy against ground truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spectropol.core.constants import ANGLES_DEG, COLOURS
from spectropol.core.errors import InputError
from spectropol.core.layouts import LAYOUTS, mosaic
from spectropol.preprocess.demosaic import METHODS, demosaic

FULL = 4095.0
ANG = np.deg2rad(np.array(ANGLES_DEG, dtype=np.float64))


def _stokes_cube(rgb: np.ndarray, dolp: np.ndarray, aolp: np.ndarray) -> np.ndarray:
    """Malus-law cube (H, W, 3, 4) from S0/2 per colour, DoLP and AoLP (rad)."""
    mod = 1 + dolp[..., None, None] * np.cos(2 * (ANG - aolp[..., None, None]))
    return (0.5 * rgb[..., None] * mod).astype(np.float32)


def _textured_scene(shape=(160, 192), seed=3) -> np.ndarray:
    """Natural-ish scene: smooth shading and texture, coloured discs, per-object polarization."""
    rng = np.random.default_rng(seed)
    h, w = shape
    noise = cv2.GaussianBlur(rng.normal(size=shape).astype(np.float32), (0, 0), 2.0)
    shade = (
        0.5 + 0.25 * np.sin(np.linspace(0, 3, w))[None, :] * np.cos(np.linspace(0, 2, h))[:, None]
    )
    rgb = np.stack([shade * k for k in (0.8, 1.0, 0.6)], axis=-1) * (1 + 2 * noise[..., None])
    dolp = np.full(shape, 0.05)
    aolp = np.full(shape, 0.3)
    yy, xx = np.mgrid[:h, :w]
    for _ in range(8):
        cy, cx, r = rng.integers(0, h), rng.integers(0, w), rng.integers(10, 40)
        disc = (yy - cy) ** 2 + (xx - cx) ** 2 < r**2
        rgb[disc] = rng.uniform(0.1, 0.9, 3) * (1 + 2 * noise[disc, None])
        dolp[disc] = rng.uniform(0.2, 0.6)
        aolp[disc] = rng.uniform(0, np.pi)
    rgb = cv2.GaussianBlur(np.clip(rgb, 0.02, 0.9).astype(np.float32), (0, 0), 0.7)
    return _stokes_cube(rgb, dolp, aolp)


def _quantise(cube: np.ndarray, layout: str = "IMX250MYR") -> np.ndarray:
    return np.round(mosaic(cube, layout) * FULL).astype(np.uint16)


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_constant_image_is_exact(method, layout):
    """Mosaic of a constant image (any channel values, even non-Malus) demosaics exactly (in DN)."""
    rng = np.random.default_rng(0)
    values = np.round(rng.uniform(0.05, 0.95, (3, 4)) * FULL) / FULL
    cube = np.broadcast_to(values, (64, 80, 3, 4)).astype(np.float32)
    out = demosaic(_quantise(cube, layout), method, layout)
    np.testing.assert_array_equal(
        np.round(out.transpose("y", "x", "colour", "angle").values * FULL), np.round(cube * FULL)
    )


def test_labels_and_attrs():
    raw = _quantise(_textured_scene((64, 64)))
    out = demosaic(raw, bit_depth=12)
    assert out.dims == ("colour", "angle", "y", "x")
    assert out.dtype == np.float32 and out.shape == (3, 4, 64, 64)
    assert list(out.colour.values) == list(COLOURS)
    assert list(out.angle.values) == list(ANGLES_DEG)
    assert out.attrs["method"] == "eari" and out.attrs["layout"] == "IMX250MYR"
    assert out.attrs["bit_depth"] == 12 and "full scale" in out.attrs["units"]


def test_samples_kept_by_bilinear():
    """Bilinear reproduces every raw sample in its own channel."""
    raw = _quantise(_textured_scene((64, 64)))
    out = demosaic(raw, "bilinear").transpose("y", "x", "colour", "angle").values
    masks = LAYOUTS["IMX250MYR"].masks(raw.shape)
    np.testing.assert_allclose(out[masks], (raw / FULL)[masks.any(axis=(2, 3))], atol=1e-6)


def _errors(est: np.ndarray, truth: np.ndarray, border: int = 8) -> dict[str, float]:
    e = est[border:-border, border:-border].astype(np.float64)
    t = truth[border:-border, border:-border].astype(np.float64)

    def stokes(c):
        return c.sum(-1) / 2, c[..., 0] - c[..., 2], c[..., 1] - c[..., 3]

    (e0, e1, e2), (t0, t1, t2) = stokes(e), stokes(t)
    dolp_e, dolp_t = np.hypot(e1, e2) / e0, np.hypot(t1, t2) / t0
    aolp_err = np.abs(
        (0.5 * (np.arctan2(e2, e1) - np.arctan2(t2, t1)) + np.pi / 2) % np.pi - np.pi / 2
    )
    return {
        "cpsnr": float(10 * np.log10(1 / np.mean((e - t) ** 2))),
        "dolp_rmse": float(np.sqrt(np.mean((dolp_e - dolp_t) ** 2))),
        "aolp_deg": float(np.degrees(aolp_err[dolp_t > 0.1].mean())),
    }


def test_eari_beats_bilinear_on_noisy_texture():
    """A dim, noisy textured scene: EARI is clearly closer to the truth than bilinear."""
    truth = 0.3 * _textured_scene()
    rng = np.random.default_rng(1)
    electrons = rng.poisson(mosaic(truth) * 1000.0)  # shot noise, 1000 e- full well
    raw = np.clip(np.round(electrons / 1000.0 * FULL), 0, FULL).astype(np.uint16)
    bil = _errors(demosaic(raw, "bilinear").transpose("y", "x", "colour", "angle").values, truth)
    ear = _errors(demosaic(raw, "eari").transpose("y", "x", "colour", "angle").values, truth)
    assert ear["cpsnr"] > bil["cpsnr"] + 1.5, (bil, ear)
    assert ear["dolp_rmse"] < 0.85 * bil["dolp_rmse"], (bil, ear)
    assert ear["aolp_deg"] < bil["aolp_deg"] - 1.0, (bil, ear)
    assert ear["dolp_rmse"] < 0.08 and ear["aolp_deg"] < 6.0  # absolute bounds vs the truth


def test_float_input_and_bit_depth():
    """Averaged (float) frames and other bit depths scale to full scale the same way."""
    cube = np.full((32, 32, 3, 4), 0.25, np.float32)
    raw10 = mosaic(cube) * 1023.0
    out = demosaic(raw10.astype(np.float32), "bilinear", bit_depth=10)
    np.testing.assert_allclose(out.values, 0.25, atol=1e-6)


@pytest.mark.parametrize(
    "raw, method", [(np.zeros((8, 10), np.uint16), None), (np.zeros((8, 8), np.uint16), "vng")]
)
def test_bad_input(raw, method):
    with pytest.raises(InputError):
        demosaic(raw, method)
