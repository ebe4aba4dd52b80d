"""Post-matching steps of the robust disparity (spectropol.stereo.fill) on known answers."""

from __future__ import annotations

import cv2
import numpy as np

from spectropol.stereo.fill import (
    abs_zncc,
    adopt,
    background_fill,
    drop_impossible_blobs,
    epipolar_fill,
    fill_guide,
    fill_holes,
    harmonic_fill,
    upsample_edges,
    warp_right,
)


def textured_pair(shape=(120, 200), d_true=12.0, seed=0):
    """Left = smooth random texture; right = left shifted by ``d_true`` px (x_r = x_l - d)."""
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.random((shape[0], shape[1] + 64)).astype(np.float32), (0, 0), 1.5)
    left = big[:, 32 : 32 + shape[1]]
    xs = (np.arange(shape[1], dtype=np.float32) + 32 + d_true)[None, :].repeat(shape[0], 0)
    ys = np.arange(shape[0], dtype=np.float32)[:, None].repeat(shape[1], 1)
    right = cv2.remap(big, xs, ys, cv2.INTER_LINEAR)  # right(x) = left(x + d)
    return np.ascontiguousarray(left), right


def test_warp_right_with_true_disparity_reproduces_left():
    left, right = textured_pair()
    warped = warp_right(right, np.full(left.shape, 12.0, np.float32))
    inner = (slice(None), slice(20, -20))
    assert abs_zncc(left, warped, 7)[inner].min() > 0.99


def test_adopt_takes_the_photo_consistent_candidate_only():
    left, right = textured_pair()
    h, w = left.shape
    good, bad = np.full((h, w), 12.0, np.float32), np.full((h, w), 17.0, np.float32)
    d = good.copy()
    d[:, 100:] = 17.0  # wrong on the right half
    d[:10] = np.nan  # unknown rows
    cand = np.where(np.arange(w)[None, :] < 100, bad, good)
    out = adopt(d, cand, left, right, np.ones((h, w), bool))
    # right half: the correct candidate replaces the wrong value; left half: the wrong
    # candidate is refused (away from the windows that straddle column 100); unknown pixels
    # take a candidate only where it correlates (right half)
    for cols in (slice(20, 93), slice(107, -20)):
        np.testing.assert_array_equal(out[20:-20, cols], good[20:-20, cols])
    np.testing.assert_array_equal(out[4:10, 107:-20], good[4:10, 107:-20])
    assert np.isnan(out[:10, 20:93]).all()
    # the mask restricts the change
    none = adopt(d, good, left, right, np.zeros((h, w), bool))
    np.testing.assert_array_equal(np.isnan(none), np.isnan(d))


def test_adopt_keeps_values_within_one_px():
    left, right = textured_pair()
    d = np.full(left.shape, 12.0, np.float32)
    out = adopt(d, d + 0.8, left, right, np.ones(d.shape, bool))
    np.testing.assert_array_equal(out, d)


def test_fill_holes_fills_a_slanted_plane_exactly_but_not_across_a_jump():
    h, w = 60, 80
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    plane = 20 + 0.1 * xx + 0.05 * yy
    d = plane.copy()
    d[20:30, 30:50] = np.nan
    out = fill_holes(d, 40, 1.0)
    np.testing.assert_allclose(out[20:30, 30:50], plane[20:30, 30:50], atol=1e-4)
    step = np.where(xx < 40, 20.0, 60.0).astype(np.float32)  # occlusion jump of 40 px
    step[:, 35:45] = np.nan
    assert np.isnan(fill_holes(step, 40, 1.0)[:, 35:45]).all()


def test_upsample_edges_is_bilinear_on_a_plane():
    s, h, w = 4, 30, 40
    yy, xx = np.mgrid[0 : h * s, 0 : w * s].astype(np.float32)
    u, v = (xx + 0.5) / s - 0.5, (yy + 0.5) / s - 0.5
    small = (10 + 0.3 * np.arange(w)[None, :] + 0.2 * np.arange(h)[:, None]).astype(np.float32)
    guide = np.zeros((h * s, w * s), np.float32)
    out = upsample_edges(small, guide, np.zeros((h, w), np.float32), s)
    expect = s * (10 + 0.3 * u + 0.2 * v)
    inner = (slice(s, -s), slice(s, -s))
    np.testing.assert_allclose(out[inner], expect[inner], atol=1e-3)


def test_upsample_edges_keeps_a_depth_step_at_the_image_edge():
    s, h, w = 4, 16, 20
    edge_x = 41  # full-resolution column of the object's edge (inside matching pixel 10)
    guide = np.where(np.arange(w * s)[None, :] < edge_x, 0.2, 0.8).astype(np.float32)
    guide = np.repeat(guide, h * s, 0)
    small_guide = cv2.resize(guide, (w, h), interpolation=cv2.INTER_AREA)
    small = np.where(np.arange(w)[None, :] <= 9, 30.0, 50.0).astype(np.float32).repeat(h, 0)
    out = upsample_edges(small, guide, small_guide, s)
    row = out[h * s // 2]
    # no ramp: every pixel left of the edge has the far value, right of it the near value,
    # except within the one matching pixel that straddles the edge
    np.testing.assert_allclose(row[: edge_x - 2], 120.0)
    np.testing.assert_allclose(row[edge_x + s :], 200.0)
    assert set(np.unique(row)) <= {120.0, 200.0}


def test_upsample_edges_keeps_unknown_coverage():
    s = 2
    small = np.full((10, 12), 5.0, np.float32)
    small[3:6, 4:8] = np.nan
    out = upsample_edges(small, np.zeros((20, 24), np.float32), np.zeros((10, 12), np.float32), s)
    np.testing.assert_array_equal(np.isnan(out), np.kron(np.isnan(small), np.ones((s, s))) > 0)
    assert np.allclose(out[np.isfinite(out)], 10.0)


def test_background_fill_takes_the_far_side_of_an_occlusion():
    d = np.full((4, 30), 10.0, np.float32)
    d[:, 18:] = 25.0  # foreground on the right
    holes = np.zeros(d.shape, bool)
    holes[:, 12:18] = True  # the band the right camera cannot see, left of the foreground
    out = background_fill(d, holes)
    np.testing.assert_array_equal(out[:, 12:18], 10.0)
    holes[:, :5] = True  # at the image border only one side is known
    d[:, 18:] = 5.0
    out = background_fill(d, holes)
    np.testing.assert_array_equal(out[:, :5], 10.0)
    np.testing.assert_array_equal(out[:, 12:18], 5.0)


def test_harmonic_fill_is_exact_on_a_plane_and_stops_at_guide_edges():
    h, w = 80, 120
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    plane = 20 + 0.2 * xx - 0.1 * yy
    holes = np.zeros((h, w), bool)
    holes[15:65, 20:100] = True  # a large hole: 62 % of the plane
    out = harmonic_fill(np.where(holes, np.nan, plane), holes, np.zeros((h, w), np.float32), 1.0)
    np.testing.assert_allclose(out, plane, atol=0.05)
    # two surfaces separated by a strong guide edge: the fill of a hole on the left surface
    # follows the left surface, not the mean of both
    d = np.where(xx < 60, 10.0, 40.0).astype(np.float32)
    guide = np.where(xx < 60, 0.0, 50.0).astype(np.float32)
    holes = np.zeros((h, w), bool)
    holes[20:60, 40:60] = True
    out = harmonic_fill(np.where(holes, np.nan, d), holes, guide, 1.0)
    assert np.abs(out[holes] - 10.0).max() < 1.5  # 60 sweeps: measured 1.1 px of a 30 px jump


def test_epipolar_fill_takes_the_background_side_and_leaves_short_gaps_to_the_harmonic_fill():
    h, w = 40, 120
    d = np.full((h, w), 10.0, np.float32)
    d[:, 60:] = 30.0  # a near surface from column 60 on
    holes = np.zeros((h, w), bool)
    holes[:, 40:60] = True  # 20 px unknown left of the jump (occluded / textureless background)
    holes[5:35, 20] = True  # a one-px rejected match inside the far surface
    d[holes] = np.nan
    guide = np.zeros((h, w), np.float32)
    out = epipolar_fill(d, holes, guide)
    np.testing.assert_array_equal(out[:, 40:60], 10.0)  # far side, not a ramp to 30
    np.testing.assert_allclose(out[5:35, 20], 10.0, atol=1e-4)  # harmonic between equal ends
    assert np.isfinite(out).all()
    run = background_fill(d, holes, min_run=3)
    assert np.isnan(run[5:35, 20]).all() and (run[:, 40:60] == 10.0).all()


def test_fill_guide_is_in_units_of_the_residual_noise():
    rng = np.random.default_rng(3)
    sigma = 0.01
    cube = 0.5 + sigma * rng.standard_normal((64, 64, 3, 4)).astype(np.float32)
    cube[:, 32:] += 0.4  # a step of 40 noise sigmas in every colour
    residual = 0.5 * (cube[..., 1, 0] + cube[..., 1, 2] - cube[..., 1, 1] - cube[..., 1, 3])
    g = fill_guide(cube, residual)
    assert g.shape == (64, 64, 3)
    # 3x3 std of noise ~ sigma * 0.94 (8 degrees of freedom); the step spans 40 sigma
    step = float(np.median(g[:, 40:] - g[:, :24].mean()))
    assert 40 / 16 * 0.9 < step < 40 / 16 / 0.85


def test_impossible_blob_is_dropped_and_a_true_occluder_is_kept():
    """An island 30 px nearer than a background estimated everywhere hides 30 px of estimated
    background per row in the right view: a false (periodic-alias) match, dropped.  The same
    island with the 30 px it hides unknown (occluded, as a true occluder leaves them) stays."""
    d = np.full((20, 200), 40.0, np.float32)
    d += np.linspace(0, 0.5, 200, dtype=np.float32)[None, :]  # a slanted background
    d[:, 120:140] = 70.0
    out = drop_impossible_blobs(d)
    assert np.isnan(out[:, 120:140]).all()
    assert np.isfinite(out[:, :120]).all() and np.isfinite(out[:, 140:]).all()
    true_occluder = d.copy()
    true_occluder[:, 90:120] = np.nan  # background the island hides: no match there
    kept = drop_impossible_blobs(true_occluder)
    np.testing.assert_array_equal(np.isnan(kept), np.isnan(true_occluder))


def test_edge_weights_are_the_guide_formula_in_one_pass():
    """w = max(exp(-sum_c |dg| / sigma), 1e-4) between x and y neighbours, 0 past the last
    column / row, for a colour guide and a grey one (the numba pass against numpy)."""
    from spectropol.stereo.fill import MIN_EDGE_WEIGHT, _edge_weights

    rng = np.random.default_rng(3)
    for guide in (rng.normal(0, 3, (23, 31, 3)).astype(np.float32), rng.normal(0, 3, (17, 9))):
        g = np.asarray(guide, np.float64).reshape(*guide.shape[:2], -1)
        want_x = np.maximum(np.exp(-np.abs(np.diff(g, axis=1)).sum(-1) / 0.7), MIN_EDGE_WEIGHT)
        want_y = np.maximum(np.exp(-np.abs(np.diff(g, axis=0)).sum(-1) / 0.7), MIN_EDGE_WEIGHT)
        wx, wy = _edge_weights(guide, 0.7)
        np.testing.assert_allclose(wx[:, :-1], want_x, rtol=1e-14, atol=0)
        np.testing.assert_allclose(wy[:-1], want_y, rtol=1e-14, atol=0)
        assert (wx[:, -1] == 0).all() and (wy[-1] == 0).all()
        assert wx.min() == 0 and (wx[:, :-1] >= MIN_EDGE_WEIGHT).all()
