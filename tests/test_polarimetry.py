"""Stokes, DoLP, AoLP and U against hand-computed values; the NaN policy; the AoLP interval."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spectropol.products.polarimetry import (
    Stokes,
    dolp_aolp,
    stokes,
    stokes_from_angles,
    total_intensity,
)

F = np.float32


def test_hand_computed_pixel():
    # I0=0.8, I45=0.5, I90=0.2, I135=0.5: S1=0.6, S2=0, |pol|=0.6
    s = stokes_from_angles(F(0.8), F(0.5), F(0.2), F(0.5), mode="half_sum")
    assert s.s0 == pytest.approx(1.0)  # (0.8+0.5+0.2+0.5)/2
    assert s.s1 == pytest.approx(0.6)
    assert s.s2 == pytest.approx(0.0)
    assert s.dolp == pytest.approx(0.6)
    assert s.aolp == pytest.approx(0.0)
    assert s.u == pytest.approx(0.4)


def test_intensity_modes_differ_for_non_ideal_data():
    i0, i45, i90, i135 = F(0.9), F(0.7), F(0.3), F(0.1)
    assert total_intensity(i0, i45, i90, i135, "half_sum") == pytest.approx(1.0)
    assert total_intensity(i0, i45, i90, i135, "i0_i90") == pytest.approx(1.2)
    s = stokes_from_angles(i0, i45, i90, i135, mode="i0_i90")
    # S1 = 0.6, S2 = 0.6 -> |pol| = 0.6*sqrt(2); DoLP = 0.8485/1.2; AoLP = 22.5 deg
    assert s.dolp == pytest.approx(0.6 * np.sqrt(2) / 1.2, rel=1e-6)
    assert s.aolp == pytest.approx(22.5, abs=1e-5)
    assert s.u == pytest.approx(1.2 - 0.6 * np.sqrt(2), rel=1e-6)
    with pytest.raises(ValueError, match="intensity mode"):
        total_intensity(i0, i45, i90, i135, "mean")


@pytest.mark.parametrize(
    ("i0", "i45", "i90", "i135", "aolp"),
    [
        (1.0, 0.5, 0.0, 0.5, 0.0),  # S1 > 0
        (0.5, 1.0, 0.5, 0.0, 45.0),  # S2 > 0
        (0.5, 0.0, 0.5, 1.0, -45.0),  # S2 < 0
        (0.0, 0.5, 1.0, 0.5, -90.0),  # S1 < 0, S2 = 0: the interval is [-90, 90)
        (0.0, 0.4, 1.0, 0.6, -84.3450),  # just past -90 from below: 0.5*atan2(-0.2,-1)
        (0.0, 0.6, 1.0, 0.4, 84.3450),
        (0.5, 0.5, 0.5, 0.5, 0.0),  # unpolarized: AoLP 0 by convention, DoLP 0
    ],
)
def test_aolp_values_and_interval(i0, i45, i90, i135, aolp):
    s = stokes_from_angles(F(i0), F(i45), F(i90), F(i135), mode="half_sum")
    assert s.aolp == pytest.approx(aolp, abs=1e-3)
    assert -90.0 <= s.aolp < 90.0


def test_nan_policy_without_warnings():
    i0 = np.array([0.0, -0.2, np.nan, np.inf, 0.3], F)
    i90 = np.array([0.0, 0.0, 0.1, 0.0, 0.1], F)
    i45 = np.array([0.0, 0.1, 0.1, 0.0, 0.2], F)
    i135 = np.array([0.0, 0.0, 0.1, 0.0, 0.2], F)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = stokes_from_angles(i0, i45, i90, i135, mode="i0_i90")
    np.testing.assert_array_equal(s.defined, [False, False, False, False, True])
    assert np.isnan(s.dolp[:4]).all() and np.isnan(s.aolp[:4]).all()
    assert s.dolp[4] == pytest.approx(0.2 / 0.4)
    # S0 and U stay the plain formulas where the inputs are finite
    assert s.s0[0] == 0.0 and s.s0[1] == pytest.approx(-0.2)
    assert s.u[1] == pytest.approx(-0.2 - np.sqrt(0.2**2 + 0.1**2))  # S1 = -0.2, S2 = 0.1
    assert all(a.dtype == np.float32 for a in (s.s0, s.s1, s.s2, s.dolp, s.aolp, s.u))


def test_cube_axis_and_shapes():
    rng = np.random.default_rng(0)
    cube = rng.random((6, 4, 5, 7), dtype=F)
    s = stokes(cube, "half_sum")
    assert s.s0.shape == (6, 5, 7)
    np.testing.assert_allclose(s.s1, cube[:, 0] - cube[:, 2], rtol=1e-6)
    np.testing.assert_allclose(s.s2, cube[:, 1] - cube[:, 3], rtol=1e-6)
    moved = stokes(np.moveaxis(cube, 1, -1), "half_sum", angle_axis=-1)
    np.testing.assert_array_equal(moved.dolp, s.dolp)
    with pytest.raises(ValueError, match="angle axis"):
        stokes(cube[:, :3])
    d, a, ok = dolp_aolp(s.s0, s.s1, s.s2)
    np.testing.assert_array_equal(d, s.dolp)
    np.testing.assert_array_equal(a, s.aolp)


@settings(max_examples=200, deadline=None)
@given(
    total=st.floats(0.05, 10.0),
    dolp=st.floats(0.0, 1.0),
    aolp=st.floats(-89.9, 89.9),
)
def test_malus_law_round_trip(total, dolp, aolp):
    """Ideal polarizers: I(theta) = S0/2 (1 + DoLP cos(2 (theta - AoLP))) is recovered."""
    theta = np.radians([0, 45, 90, 135])
    i = total / 2 * (1 + dolp * np.cos(2 * (theta - np.radians(aolp))))
    for mode in ("half_sum", "i0_i90"):
        s = stokes_from_angles(*i.astype(F), mode=mode)
        assert s.s0 == pytest.approx(total, rel=1e-5)
        assert s.dolp == pytest.approx(dolp, abs=1e-5)
        assert s.u == pytest.approx(total * (1 - dolp), abs=1e-5 * total)
        if dolp > 1e-3:
            assert s.aolp == pytest.approx(aolp, abs=2e-3 / dolp)


def test_noise_floor_masks_dolp_aolp_only():
    """S0 at or under min_s0: DoLP/AoLP NaN and not defined; above: the formulas, unclipped."""
    # i0_i90: S0 = I0 + I90; pixel 0: S0 = 0.001 (under the floor), pixel 1: S0 = 0.002 (at),
    # pixel 2: S0 = 0.004 with |pol| = 0.005 > S0 (noise): DoLP 1.25 reported as is
    i0 = np.array([0.0006, 0.0012, 0.0020], F)
    i90 = np.array([0.0004, 0.0008, 0.0020], F)
    i45 = np.array([0.0005, 0.0010, 0.0045], F)
    i135 = np.array([0.0005, 0.0010, -0.0005], F)
    s = stokes_from_angles(i0, i45, i90, i135, mode="i0_i90", min_s0=0.002)
    np.testing.assert_array_equal(s.defined, [False, False, True])
    assert np.isnan(s.dolp[:2]).all() and np.isnan(s.aolp[:2]).all()
    assert s.dolp[2] == pytest.approx(0.005 / 0.004, rel=1e-5)  # not clipped to 1
    assert s.aolp[2] == pytest.approx(45.0, abs=1e-4)  # S1 = 0, S2 > 0
    # S0, S1, S2 and U stay the formulas under the floor
    assert s.s0[0] == pytest.approx(0.001) and s.s1[0] == pytest.approx(0.0002)
    assert s.u[0] == pytest.approx(0.001 - 0.0002, rel=1e-5)
    d, a, ok = dolp_aolp(s.s0, s.s1, s.s2, min_s0=0.002)
    np.testing.assert_array_equal(ok, s.defined)
    np.testing.assert_array_equal(d, s.dolp)
    np.testing.assert_array_equal(a, s.aolp)


def test_in_place_output_and_overflowing_squares():
    rng = np.random.default_rng(1)
    cube = rng.random((4, 3, 50), dtype=F)
    cube[0, 0, :3] = [3e19, -3e19, 3e19]  # S1^2 overflows float32; P comes from hypot
    cube[2, 0, :3] = [0.0, 0.0, 0.0]
    cube[1, 0, 3] = np.nan
    fresh = stokes_from_angles(*cube, mode="half_sum")
    out = Stokes.empty(cube.shape[1:])
    same = stokes_from_angles(*cube, mode="half_sum", out=out)
    assert same is out
    for name in ("s0", "s1", "s2", "dolp", "aolp", "u", "defined"):
        np.testing.assert_array_equal(getattr(out, name), getattr(fresh, name), err_msg=name)
    i = cube.astype(np.float64)
    s0, s1, s2 = i.sum(axis=0) / 2, i[0] - i[2], i[1] - i[3]
    pol = np.hypot(s1, s2)
    ok = (s0 > 0) & np.isfinite(pol)
    np.testing.assert_array_equal(fresh.defined, ok)
    np.testing.assert_allclose(fresh.dolp[ok], (pol / s0)[ok], rtol=1e-6)
    np.testing.assert_allclose(fresh.u[ok], (s0 - pol)[ok], rtol=1e-6, atol=1e-6)
    assert fresh.defined[0, 0] and fresh.dolp[0, 0] == pytest.approx(2.0, rel=1e-6)  # 3e19 / 1.5e19
