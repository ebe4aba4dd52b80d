"""Stereo calibration on self-rendered checkerboard views of a known rig."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from spectropol.core.errors import InputError
from spectropol.stereo import (
    Board,
    StereoParams,
    board_from_rig,
    calibrate,
    find_corners,
    load_params,
    rectify_points,
)
from spectropol.stereo.board import canonical_order
from spectropol.synth.stereo_toy import (
    board_poses,
    board_world_points,
    relative_pose,
    render_board,
)
from spectropol.synth.stereo_toy import make_pinhole_rig as make_rig

SHAPE = (512, 612)
BOARD = Board(9, 6, 25.0)


@pytest.fixture(scope="module")
def rig():
    return make_rig(SHAPE)


@pytest.fixture(scope="module")
def views(rig):
    left, right = rig
    rng = np.random.default_rng(7)
    li, ri = {}, {}
    for i, (rot, centre) in enumerate(board_poses(10, rig, SHAPE, BOARD, seed=3)):
        li[f"v{i:02d}"] = render_board(left, rot, centre, BOARD, SHAPE, rng=rng)
        ri[f"v{i:02d}"] = render_board(right, rot, centre, BOARD, SHAPE, rng=rng)
    return li, ri


@pytest.fixture(scope="module")
def params(views):
    li, ri = views
    return calibrate(li, ri, BOARD, min_views=8)


def test_recovers_true_rig(rig, params):
    left, right = rig
    rot, t = relative_pose(left, right)
    assert params.rms < 0.1
    for est, true in ((params.K1, left.K), (params.K2, right.K)):
        assert est[0, 0] == pytest.approx(true[0, 0], rel=2e-3)
        assert est[1, 1] == pytest.approx(true[1, 1], rel=2e-3)
        assert np.abs(est[:2, 2] - true[:2, 2]).max() < 2.0
    assert np.linalg.norm(params.T) == pytest.approx(np.linalg.norm(t), rel=2e-3)
    angle = np.rad2deg(np.linalg.norm(cv2.Rodrigues(params.R @ rot.T)[0]))
    assert angle < 0.05
    assert params.baseline_mm == pytest.approx(np.linalg.norm(t), rel=2e-3)
    assert params.extra["views_skipped"] == {}


def test_rectified_points_share_rows(rig, params):
    """Points over the image, projected by the TRUE rig, land on the same rectified row."""
    left, right = rig
    rng = np.random.default_rng(11)
    uv = rng.uniform([20, 20], [SHAPE[1] - 20, SHAPE[0] - 20], (400, 2))
    rays = cv2.undistortPoints(uv.reshape(-1, 1, 2), left.K, left.D).reshape(-1, 2)
    depth = rng.uniform(400, 900, len(uv))
    pts_left = np.column_stack([rays * depth[:, None], depth])
    rot, t = relative_pose(left, right)
    uv_r, _ = cv2.projectPoints(pts_left, cv2.Rodrigues(rot)[0], t, right.K, right.D)
    uv_r = uv_r.reshape(-1, 2)
    seen = ((uv_r >= 0) & (uv_r < [SHAPE[1], SHAPE[0]])).all(1)
    assert seen.sum() > 200
    rect_l = rectify_points(uv[seen], params, "left")
    rect_r = rectify_points(uv_r[seen], params, "right")
    err = np.abs(rect_l[:, 1] - rect_r[:, 1])
    assert np.percentile(err, 95) < 0.15
    z = params.focal_px * params.baseline_mm / (rect_l[:, 0] - rect_r[:, 0])
    assert np.abs(z / depth[seen] - 1).max() < 0.05  # the rectified depth axis tilts slightly


def test_corner_order_is_canonical(rig, views):
    """Reversed or mirrored detector output is put back into one order."""
    img = views[0]["v00"]
    corners = find_corners(img, BOARD)
    grid = corners.reshape(BOARD.rows, BOARD.columns, 2)
    for variant in (corners[::-1], grid[::-1].reshape(-1, 2), grid[:, ::-1].reshape(-1, 2)):
        np.testing.assert_allclose(canonical_order(variant, img, BOARD), corners)
    # the same physical corner in both cameras: the projections of object point 0 match
    left, right = rig
    world = board_world_points(BOARD, *board_poses(10, rig, SHAPE, BOARD, seed=3)[0])
    for cam, image in ((left, views[0]["v00"]), (right, views[1]["v00"])):
        proj, _ = cv2.projectPoints(world, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.D)
        found = find_corners(image, BOARD)
        assert np.abs(found - proj.reshape(-1, 2)).max() < 0.2


def test_skipped_views_and_min_views(views):
    li, ri = dict(views[0]), dict(views[1])
    blank = np.full(SHAPE, 0.5, np.float32)
    li["v03"], ri["v05"] = blank, blank
    params = calibrate(li, ri, BOARD, min_views=8)
    assert set(params.extra["views_skipped"]) == {"v03", "v05"}
    assert "v03" not in params.extra["views_used"]
    with pytest.raises(InputError, match=r"need stereo.min_views = 9.*v03"):
        calibrate(li, ri, BOARD, min_views=9)


def test_rms_policy(views):
    li, ri = views
    subset = {v: li[v] for v in list(li)[:8]}, {v: ri[v] for v in list(ri)[:8]}
    with pytest.raises(InputError, match="max_rms_px"):
        calibrate(*subset, BOARD, max_rms_px=1e-4, rms_policy="fail")
    params = calibrate(*subset, BOARD, max_rms_px=1e-4, rms_policy="warn")
    assert "exceeds" in params.extra["rms_warning"]


def test_swapped_roles_are_refused(views):
    li, ri = views
    with pytest.raises(InputError, match="rig.left"):
        calibrate(ri, li, BOARD, left="y", right="bg")


def test_json_round_trip(params, tmp_path):
    path = tmp_path / "stereo.json"
    path.write_text(json.dumps(params.to_dict()))
    back = load_params(path)
    assert isinstance(back, StereoParams)
    for key in ("K1", "D1", "R", "P2", "Q"):
        np.testing.assert_allclose(getattr(back, key), getattr(params, key))
    assert back.T.shape == (3, 1) and back.left == "bg" and back.right == "y"
    assert back.image_size == (SHAPE[1], SHAPE[0])
    assert json.loads(path.read_text())["units"]["T"].startswith("mm")


def test_board_from_rig_rejects_symmetric_board():
    with pytest.raises(InputError, match="cannot be oriented"):
        board_from_rig({"checkerboard": {"columns": 7, "rows": 5, "square_mm": 20}})
    assert board_from_rig({"checkerboard": {"columns": 9, "rows": 6, "square_mm": 25}}) == BOARD


def test_per_view_records_solve_to_the_one_process_calibration(views, params):
    """The workflow's split (one detect_view job per view, JSON, then one solve) gives the
    calibration of calibrate() exactly; a view without the board is listed as skipped."""
    import json

    from spectropol.stereo.calibrate import detect_view, solve

    li, ri = views
    records = {}
    for v in sorted(li):
        found = detect_view(li[v], ri[v], BOARD)
        corners = {c: None if a is None else a.tolist() for c, a in found["corners"].items()}
        records[v] = json.loads(json.dumps({**found, "corners": corners}))  # as on disk
    split = solve(records, BOARD, min_views=8)
    np.testing.assert_allclose(split.K1, params.K1, rtol=1e-6)
    np.testing.assert_allclose(split.T, params.T, rtol=1e-6)
    assert split.rms == pytest.approx(params.rms, rel=1e-6)
    blank = np.full(SHAPE, 0.5, np.float32)
    records["zz"] = json.loads(json.dumps(
        {**detect_view(blank, ri["v00"], BOARD), "corners": {"bg": None, "y": None}}
    ))  # fmt: skip
    assert solve(records, BOARD, min_views=8).extra["views_skipped"] == {
        "zz": "board not found in bg, y"
    }
