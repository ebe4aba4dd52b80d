"""Small self-contained synthetic stereo data for tests: checkerboard views and textured pairs.

Checkerboard views are ray-traced per pixel: each pixel is undistorted (``cv2.undistortPoints``),
its ray is intersected with the board plane, and the board coordinate ``(u, v)`` (in squares,
inner corner ``k`` at ``(k % columns, k // columns)``) is shaded with an anti-aliased product of
two ramps, ``0.5 - 0.5 g(u) g(v)``, ``g(u) = clip(sin(pi u) / (pi a), -1, 1)``, ``a`` about one
pixel in board units.  The square diagonally beyond corner 0 is dark.  Corners therefore sit
exactly at the projections of the object points.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..core.rig import Board

UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
"""Iterations of ``cv2.undistortPoints`` (its default of 5 leaves ~0.05 px errors)."""


@dataclass
class PinholeCamera:
    """A pinhole camera with OpenCV distortion and pose (world -> camera, mm)."""

    K: np.ndarray
    D: np.ndarray
    R: np.ndarray
    t: np.ndarray


def make_pinhole_rig(
    shape: tuple[int, int] = (512, 612),
    pixel_um: float = 13.8,
    focal_mm: float = 12.0,
    baseline_mm: float = 80.0,
    vergence_deg: float = 2.0,
) -> tuple[PinholeCamera, PinholeCamera]:
    """A two-camera rig: left at the origin, right at +x, both toed in by vergence / 2."""
    h, w = shape
    f = focal_mm / (pixel_um * 1e-3)
    k1 = np.array([[f, 0, w / 2 - 3.5], [0, f * 1.0005, h / 2 + 2.25], [0, 0, 1]])
    k2 = np.array([[f * 1.002, 0, w / 2 + 4.0], [0, f * 1.0025, h / 2 - 1.5], [0, 0, 1]])
    d1 = np.array([-0.08, 0.12, 0.0, 0.0, 0.0])
    d2 = np.array([-0.07, 0.10, 0.0, 0.0, 0.0])
    half = np.deg2rad(vergence_deg / 2)
    r_left = cv2.Rodrigues(np.array([0.0, half, 0.0]))[0]
    r_right = cv2.Rodrigues(np.array([0.002, -half, 0.001]))[0]
    centre_right = np.array([baseline_mm, 0.0, 0.0])
    left = PinholeCamera(k1, d1, r_left, np.zeros(3))
    return left, PinholeCamera(k2, d2, r_right, -r_right @ centre_right)


def relative_pose(left: PinholeCamera, right: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
    """R, T (mm) mapping left-camera coordinates into the right camera."""
    rot = right.R @ left.R.T
    return rot, right.t - rot @ left.t


def _project(cam: PinholeCamera, world: np.ndarray) -> np.ndarray:
    pts, _ = cv2.projectPoints(world, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.D)
    return pts.reshape(-1, 2)


def board_world_points(board: Board, rot: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """World coordinates (N, 3) mm of the board's inner corners for a pose (rot, centre)."""
    offset = np.array([(board.columns - 1) / 2, (board.rows - 1) / 2, 0]) * board.square_mm
    return (board.object_points() - offset) @ rot.T + centre


def board_poses(
    n: int,
    cams: tuple[PinholeCamera, ...],
    shape: tuple[int, int],
    board: Board,
    seed: int = 0,
    distance_mm: tuple[float, float] = (550, 900),
) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` random board poses (rotation, centre mm) whole in every camera, spread over the image.

    Candidates are drawn until the board (with a one-square margin) projects inside every
    camera; successive poses favour image regions not yet covered.
    """
    rng = np.random.default_rng(seed)
    h, w = shape
    big = Board(board.columns + 2, board.rows + 2, board.square_mm)
    poses: list[tuple[np.ndarray, np.ndarray]] = []
    while len(poses) < n:
        angles = rng.uniform(-0.5, 0.5, 3) * np.array([1, 1, 0.4])
        rot = cv2.Rodrigues(angles)[0]
        z = rng.uniform(*distance_mm)
        centre = np.array([rng.uniform(-0.25, 0.25) * z + 40, rng.uniform(-0.2, 0.2) * z, z])
        ok = all(
            ((p >= 2) & (p <= [w - 3, h - 3])).all()
            for p in (_project(c, board_world_points(big, rot, centre)) for c in cams)
        )
        if ok:
            poses.append((rot, centre))
    return poses


def render_board(
    cam: PinholeCamera,
    board_rot: np.ndarray,
    board_centre: np.ndarray,
    board: Board,
    shape: tuple[int, int],
    noise: float = 0.004,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Grey image (H, W) float32 of the board (centred at ``board_centre``, world mm)."""
    h, w = shape
    grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1).reshape(-1, 1, 2)
    rays = cv2.undistortPoints(
        grid.astype(np.float64), cam.K, cam.D, criteria=UNDISTORT_CRITERIA
    ).reshape(-1, 2)
    rays = np.column_stack([rays, np.ones(len(rays))])
    # board frame: origin at corner 0; board -> world rotation board_rot
    offset = np.array([(board.columns - 1) / 2, (board.rows - 1) / 2, 0]) * board.square_mm
    rot = cam.R @ board_rot  # board -> camera
    origin = cam.R @ (board_centre - board_rot @ offset) + cam.t  # corner 0 in camera frame
    rays_b = rays @ rot  # rays in board axes
    o_b = rot.T @ origin
    lam = o_b[2] / rays_b[:, 2]
    pts = lam[:, None] * rays_b - o_b
    u = (pts[:, 0] / board.square_mm).reshape(h, w)
    v = (pts[:, 1] / board.square_mm).reshape(h, w)
    scale = np.hypot(*np.gradient(u)) + np.hypot(*np.gradient(v))
    ramp = np.pi * 0.6 * np.maximum(scale, 1e-6)
    g = np.clip(np.sin(np.pi * u) / ramp, -1, 1) * np.clip(np.sin(np.pi * v) / ramp, -1, 1)
    img = 0.45 - 0.35 * g
    inside = (u > -1) & (u < board.columns) & (v > -1) & (v < board.rows)
    margin = (u > -1.6) & (u < board.columns + 0.6) & (v > -1.6) & (v < board.rows + 0.6)
    img = np.where(inside, img, np.where(margin & (lam.reshape(h, w) > 0), 0.8, 0.3))
    if noise:
        rng = rng or np.random.default_rng(0)
        img = img + rng.normal(0, noise, img.shape)
    return img.astype(np.float32)


def texture(shape: tuple[int, int], seed: int = 0, sigma: float = 1.5) -> np.ndarray:
    """Band-limited random texture (H, W) float32 in about 0..1."""
    rng = np.random.default_rng(seed)
    noise = rng.random(shape).astype(np.float32)
    tex = cv2.GaussianBlur(noise, (0, 0), sigma) + 0.5 * cv2.GaussianBlur(noise, (0, 0), 4 * sigma)
    tex -= tex.min()
    return tex / tex.max()


def shifted_pair(image: np.ndarray, disparity_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Rectified (left, right) where ``right(x) = left(x + d)``: constant integer disparity d."""
    d = int(disparity_px)
    right = np.zeros_like(image)
    right[:, : image.shape[1] - d] = image[:, d:]
    return image, right


def patchwork(shape: tuple[int, int], seed: int = 0, patch_px: int = 24) -> np.ndarray:
    """Flat colour patches (random levels 0.1..0.9, ``patch_px`` squares) plus weak detail."""
    rng = np.random.default_rng(seed)
    h, w = shape
    levels = rng.uniform(0.1, 0.9, (h // patch_px + 1, w // patch_px + 1)).astype(np.float32)
    blocks = np.kron(levels, np.ones((patch_px, patch_px), np.float32))[:h, :w]
    blocks = cv2.GaussianBlur(blocks, (0, 0), 0.8)
    return blocks + 0.04 * (texture(shape, seed + 7) - 0.5)


def layered_pair(
    shape: tuple[int, int],
    d_back: float,
    d_front: float,
    flip: bool = True,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rectified pair of a background and a front rectangle of colour patches, with truth.

    When ``flip``, the front rectangle's patch levels are inverted in the right image (colour
    edges whose contrast flips between the two filters); the background changes only by a gain
    and offset.  Returns left, right, true left disparity (px) and the occlusion mask (left
    pixels not visible in the right image).
    """
    h, w = shape
    wide = (h, w + int(d_front) + 8)
    tex_b = patchwork(wide, seed)
    tex_f = patchwork(wide, seed + 1, patch_px=18)
    detail_f = 0.04 * (texture(wide, seed + 9) - 0.5)
    y0, y1, x0, x1 = h // 4, 3 * h // 4, int(w * 0.45), int(w * 0.8)
    xs = np.arange(w, dtype=np.float32)
    ys = np.ascontiguousarray(np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)))

    def sample(img: np.ndarray, shift: float) -> np.ndarray:
        xb = np.ascontiguousarray(np.broadcast_to(xs + shift, (h, w)))
        return cv2.remap(img, xb, ys, cv2.INTER_LINEAR)

    def view(shift_back: float, shift_front: float, inverted: bool) -> tuple:
        back = sample(tex_b, shift_back)
        base = sample(tex_f - detail_f, shift_front)
        front = (1 - base if inverted else base) + sample(detail_f, shift_front)
        xf = xs[None, :] + shift_front
        in_front = (xf >= x0) & (xf < x1) & (ys >= y0) & (ys < y1)
        return np.where(in_front, front, back).astype(np.float32), in_front

    left, front_l = view(0.0, 0.0, False)
    right, _ = view(d_back, d_front, flip)
    right = 0.7 * right + 0.1  # a gain and offset change between the filters
    truth = np.where(front_l, d_front, d_back).astype(np.float32)
    xr = xs[None, :] - truth  # right-image column of each left pixel
    rows = (np.arange(h)[:, None] >= y0) & (np.arange(h)[:, None] < y1)
    hidden = (xr + d_front >= x0) & (xr + d_front < x1) & ~front_l & rows
    occluded = hidden | (xr < 0)
    return left, right, truth, occluded
