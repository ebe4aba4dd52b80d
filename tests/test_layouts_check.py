"""Layouts: round trips through mosaic/demosaic and detection of a wrong declared layout."""

from __future__ import annotations

import numpy as np
import pytest

from spectropol.core.constants import ANGLES_DEG
from spectropol.core.errors import InputError
from spectropol.core.layouts import LAYOUTS, check_layout, get_layout, mosaic
from spectropol.preprocess.demosaic import demosaic

FULL = 4095.0
ANG = np.deg2rad(np.array(ANGLES_DEG, dtype=np.float64))
RGB_BG = np.array([0.15, 0.6, 0.7])  # behind the BG39: blue brighter than red


def _target(aolp_deg: float, dolp: float, layout: str | dict = "IMX250MYR", seed: int = 0):
    """Raw frame of a uniform target (with mild texture and noise) under ``layout``."""
    rng = np.random.default_rng(seed)
    shading = 1 + 0.1 * rng.standard_normal((64, 64))
    mod = 1 + dolp * np.cos(2 * (ANG - np.deg2rad(aolp_deg)))
    cube = 0.5 * shading[..., None, None] * RGB_BG[:, None] * mod
    raw = mosaic(cube.astype(np.float32), layout) * FULL + rng.normal(0, 3, (64, 64))
    return np.clip(np.round(raw), 0, FULL).astype(np.uint16)


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_round_trip_per_layout(name):
    """mosaic -> demosaic recovers a constant cube under each layout, and mixing them does not."""
    values = np.round(np.linspace(0.1, 0.9, 12).reshape(3, 4) * FULL) / FULL
    cube = np.broadcast_to(values, (32, 32, 3, 4)).astype(np.float32)
    raw = np.round(mosaic(cube, name) * FULL).astype(np.uint16)
    np.testing.assert_allclose(
        demosaic(raw, "bilinear", name).transpose("y", "x", "colour", "angle").values,
        cube,
        atol=1e-6,
    )
    other = next(n for n in LAYOUTS if n != name)
    assert (
        np.abs(
            demosaic(raw, "bilinear", other).transpose("y", "x", "colour", "angle").values - cube
        ).max()
        > 0.05
    )


@pytest.mark.parametrize("aolp", [0.0, 15.0, 100.0, 170.0])
def test_correct_layout_passes(aolp):
    report = check_layout(_target(aolp, 0.8), "IMX250MYR", aolp_deg=aolp, expect_brighter="B")
    assert report["aolp_error_deg"] < 2.0 and report["pairing_error"] < 0.02


@pytest.mark.parametrize("aolp", [20.0, 70.0, 120.0])
def test_swapped_0_90_detected_on_polarized_target(aolp):
    """Data from a 0/90-swapped sensor declared as IMX250MYR: AoLP is mirrored, caught."""
    raw = _target(aolp, 0.8, "IMX250MYR_SWAP090")
    with pytest.raises(InputError, match="IMX250MYR_SWAP090") as err:
        check_layout(raw, "IMX250MYR", aolp_deg=aolp)
    assert "AoLP" in str(err.value)


def test_non_orthogonal_pairs_detected_without_known_aolp():
    """A declared cell whose diagonal pairs are not orthogonal fails I0+I90 = I45+I135."""
    wrong = {
        "name": "adjacent",
        "angles": [[0, 90], [45, 135]],
        "colours": [["R", "G"], ["G", "B"]],
    }
    with pytest.raises(InputError, match="orthogonal"):
        check_layout(_target(30.0, 0.8), wrong)


def test_shifted_colour_pattern_detected_on_white():
    gr = {"name": "GRBG", "angles": [[90, 45], [135, 0]], "colours": [["G", "R"], ["B", "G"]]}
    with pytest.raises(InputError, match="G cells"):
        check_layout(_target(0.0, 0.0), gr)


def test_exchanged_red_blue_detected_when_known():
    bggr = {"name": "BGGR", "angles": [[90, 45], [135, 0]], "colours": [["B", "G"], ["G", "R"]]}
    check_layout(_target(0.0, 0.0), "IMX250MYR", expect_brighter="B")
    with pytest.raises(InputError, match="exchanged"):
        check_layout(_target(0.0, 0.0), bggr, expect_brighter="B")


def test_unpolarized_target_cannot_check_angles():
    with pytest.raises(InputError, match="too weak"):
        check_layout(_target(0.0, 0.0), "IMX250MYR", aolp_deg=45.0)


def test_ambiguous_target_angle_refused():
    """At AoLP 45 deg a 0/90 swap is invisible; the check says so instead of passing."""
    with pytest.raises(InputError, match="near 45 or 135"):
        check_layout(_target(45.0, 0.8), "IMX250MYR", aolp_deg=45.0)


def test_declared_mapping_resolves():
    lay = get_layout(
        {"name": "x", "angles": [[0, 45], [135, 90]], "colours": [["R", "G"], ["G", "B"]]}
    )
    assert lay.angles == LAYOUTS["IMX250MYR_SWAP090"].angles
