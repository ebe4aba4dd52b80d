"""The checkerboard's grey image from the raw mosaic, and corners detected at half resolution."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spectropol.core.errors import InputError
from spectropol.core.layouts import mosaic
from spectropol.preprocess.flatfield import master_dark, master_white
from spectropol.stereo import Board, find_corners
from spectropol.stereo.board_image import board_flat, board_image
from spectropol.synth.stereo_toy import board_poses, board_world_points, render_board
from spectropol.synth.stereo_toy import make_pinhole_rig as make_rig

SHAPE = (64, 80)
DARK_DN = 60.0


def drawn_board(shape, square_px, origin_px, board, low=0.1, high=0.8):
    """A fronto-parallel board of ``square_px`` squares from ``origin_px``, its first square
    dark, and its inner corners (x, y) px (pixel centres at integers)."""
    image = np.full(shape, high, np.float32)
    for r in range(board.rows + 1):
        for c in range(board.columns + 1):
            if (r + c) % 2 == 0:
                y0, x0 = origin_px + square_px * r, origin_px + square_px * c
                image[y0 : y0 + square_px, x0 : x0 + square_px] = low
    jj, ii = np.mgrid[1 : board.rows + 1, 1 : board.columns + 1]
    corners = np.stack([ii, jj], -1).reshape(-1, 2) * square_px + origin_px - 0.5
    return image, corners.astype(np.float32)


@pytest.fixture(scope="module", params=["eari", "bilinear"])
def camera(request):
    """A camera's light (H, W, 3, 4) DN above the dark: vignetting times unequal channel gains,
    its dark frames with a fixed pattern, and its master (EARI, the workflow's, or bilinear)."""
    h, w = SHAPE
    yy, xx = np.mgrid[0:h, 0:w]
    vignetting = 1 - 0.4 * (((yy - h / 2) / h) ** 2 + ((xx - w / 2) / w) ** 2)
    gains = np.array([[0.5, 0.55, 0.45, 0.5], [1.0, 0.9, 1.1, 1.0], [0.3, 0.35, 0.3, 0.25]])
    light = (2500 * vignetting[..., None, None] * gains).astype(np.float32)
    rng = np.random.default_rng(4)
    pattern = rng.normal(0, 3, SHAPE).astype(np.float32)
    pattern[10, 13] += 400  # a hot pixel
    darks = np.stack([np.rint(DARK_DN + pattern)] * 2).astype(np.uint16)
    white = np.rint(DARK_DN + pattern + mosaic(light)).astype(np.uint16)
    master = master_white(np.stack([white] * 2), master_dark(darks, request.param))
    return light, pattern, master


def test_board_image_is_the_reflectance_in_every_channel(camera):
    """Vignetting, channel gains and the dark's pattern are removed pixel by pixel: a board of
    reflectance 0.1 / 0.8 (relative to the white) reads 0.1 / 0.8 at every pixel."""
    light, pattern, master = camera
    board = Board(5, 4, 20.0)
    reflectance, _ = drawn_board(SHAPE, 8, 8, board)
    raw = np.rint(DARK_DN + pattern + reflectance * mosaic(light)).astype(np.uint16)
    grey = board_image(raw, board_flat(master))
    valid = master["valid"].values
    assert grey.dtype == np.float32 and valid.mean() > 0.95
    assert np.isnan(grey[~valid]).all()
    # the white is demosaicked, then read back at each pixel's own channel: bilinear keeps the
    # samples (DN rounding only), EARI reproduces them within 1 % (angle gains 10 % apart); a
    # pixel read with another channel's white would be off by 10-300 %
    tol = 2e-3 if master.attrs["method"] == "bilinear" else 1e-2
    np.testing.assert_allclose(grey[valid], reflectance[valid], atol=tol)


def test_board_image_refuses_another_size(camera):
    with pytest.raises(InputError, match="frame is"):
        board_image(np.zeros((32, 32), np.uint16), board_flat(camera[2]))


def test_coarse_detection_is_as_accurate_as_full_resolution():
    """Corners detected at half resolution and refined at full agree with the true projections
    as closely as detection at full resolution (rendered views of a known camera)."""
    shape, board = (512, 612), Board(9, 6, 25.0)
    rig = make_rig(shape)
    rng = np.random.default_rng(7)
    errors = {False: [], True: []}
    for rot, centre in board_poses(6, rig, shape, board, seed=3):
        image = render_board(rig[0], rot, centre, board, shape, rng=rng)
        world = board_world_points(board, rot, centre)
        cam = rig[0]
        proj, _ = cv2.projectPoints(world, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.D)
        for coarse in errors:
            found = find_corners(image, board, coarse=coarse)
            errors[coarse].append(np.linalg.norm(found - proj.reshape(-1, 2), axis=1))
    rms = {k: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for k, v in errors.items()}
    assert rms[True] < 0.1, rms
    assert rms[True] < 1.1 * rms[False], rms
    # the half-pixel offset of the 2 x 2 blocks: no mean shift
    assert np.abs(np.concatenate(errors[True])).max() < 0.3


def test_coarse_detection_falls_back_to_full_resolution():
    """Squares too small for the half-resolution detector: found at full resolution."""
    board = Board(5, 4, 20.0)
    image, truth = drawn_board((60, 72), 7, 8, board)
    blocks = image.reshape(30, 2, 36, 2).mean(axis=(1, 3))
    assert find_corners(blocks, board) is None  # the coarse image alone does not show it
    found = find_corners(image, board, coarse=True)
    assert found is not None
    np.testing.assert_allclose(found, truth, atol=0.1)
