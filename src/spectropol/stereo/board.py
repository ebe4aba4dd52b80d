"""Checkerboard geometry and corner detection with a camera-independent corner order.

The board has ``columns x rows`` inner corners spaced ``square_mm``; object point ``k`` is
``(k % columns, k // columns, 0) * square_mm``.  Detection runs OpenCV's sector-based detector
(``findChessboardCornersSB``, accurate to a small fraction of a pixel) on an 8-bit stretch of a
grey image (falling back to the classic detector), then refined by ``cornerSubPix`` on the
slightly blurred float image.  Corners are checked against a RANSAC homography
of the board: outliers are re-seeded at the homography prediction, and a board that stays
inconsistent is reported as not found.

A detector may return the grid starting from either end, or mirrored.  Both cameras must label
the same physical corner with the same index, so the order is made canonical from the image:

1. handedness: the column step times the row step (2-D cross product) must be positive in image
   coordinates, otherwise the row order is reversed;
2. colour: the outer board square diagonally beyond corner 0 must be darker than its neighbour
   beyond corner 1's side, otherwise the whole order is reversed (a 180 deg turn of the grid).

Rule 2 is unambiguous whenever one board dimension is odd and the other even (e.g. 9 x 6), which
:func:`board_from_rig` requires.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

from ..core.errors import InputError
from ..core.rig import Board

REFINE_SIGMA_PX = 1.5
"""Gaussian blur (px) applied before the final sub-pixel corner refinement."""
MOSAIC_SIGMA_PX = 1.0
"""Gaussian blur (px) of a full-resolution image before detection when its coarse image fails."""
OUTLIER_PX = 4.0
"""A corner farther than this from the board homography is re-seeded (then the view dropped)."""


def board_from_rig(rig: Mapping[str, Any]) -> Board:
    """The rig's board (``rig['checkerboard']``); InputError if its order would be ambiguous.

    Parameters
    ----------
    rig : mapping
        Rig facts (``spectropol.io.load_rig``) with ``checkerboard``: ``columns``, ``rows``
        (inner corners) and ``square_mm`` (mm).

    Returns
    -------
    Board
        The board.

    Raises
    ------
    InputError
        If a key is missing or not a number, the corner counts are both odd or both even
        (the canonical order would be ambiguous), either is below 3, or ``square_mm <= 0``.

    Examples
    --------
    >>> board_from_rig({"checkerboard": {"columns": 9, "rows": 6, "square_mm": 20}})
    Board(columns=9, rows=6, square_mm=20.0)
    >>> try:
    ...     board_from_rig({"checkerboard": {"columns": 8, "rows": 6, "square_mm": 20}})
    ... except InputError as err:
    ...     print(err.what)
    checkerboard 8x6 inner corners cannot be oriented
    """
    spec = rig.get("checkerboard") or {}
    try:
        board = Board(int(spec["columns"]), int(spec["rows"]), float(spec["square_mm"]))
    except (KeyError, TypeError, ValueError):
        raise InputError(
            f"rig 'checkerboard' is {spec!r}",
            fix="give {columns: <inner corners>, rows: <inner corners>, square_mm: <size>}",
        ) from None
    if (board.columns + board.rows) % 2 == 0 or min(board.size) < 3 or board.square_mm <= 0:
        raise InputError(
            f"checkerboard {board.columns}x{board.rows} inner corners cannot be oriented",
            fix="use a board with one odd and one even inner-corner count (e.g. 9 x 6)",
        )
    return board


def _stretch(image: np.ndarray) -> np.ndarray:
    """Robust stretch of a grey image to 0..255 float32 (1st..99th percentile); NaN -> 0."""
    img = np.nan_to_num(np.asarray(image, np.float32), nan=0.0)
    lo, hi = np.percentile(
        img[:: max(1, img.shape[0] // 256), :: max(1, img.shape[1] // 256)], (1, 99)
    )
    scale = 255.0 / max(float(hi - lo), 1e-12)
    return np.clip((img - lo) * scale, 0, 255)


def _sample(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``img`` at (N, 2) points (x, y), clamped to the image."""
    h, w = img.shape
    x = np.clip(pts[:, 0], 0, w - 1).astype(np.float32)[None]
    y = np.clip(pts[:, 1], 0, h - 1).astype(np.float32)[None]
    return cv2.remap(img.astype(np.float32), x, y, cv2.INTER_LINEAR).ravel()


def canonical_order(corners: np.ndarray, image: np.ndarray, board: Board) -> np.ndarray:
    """Reorder detected corners (N, 2) into the camera-independent order (see module doc)."""
    grid = corners.reshape(board.rows, board.columns, 2).astype(np.float64)
    col_step = grid[0, 1] - grid[0, 0]
    row_step = grid[1, 0] - grid[0, 0]
    if col_step[0] * row_step[1] - col_step[1] * row_step[0] < 0:
        grid = grid[::-1]
    c0, c1, r1 = grid[0, 0], grid[0, 1], grid[1, 0]
    outer = c0 - 0.5 * (c1 - c0) - 0.5 * (r1 - c0)  # square diagonally beyond corner 0
    beside = outer + (c1 - c0)  # its neighbour along the first row (opposite colour)
    blurred = cv2.GaussianBlur(image.astype(np.float32), (0, 0), 2.0)
    dark, light = _sample(blurred, np.stack([outer, beside]))
    if dark > light:
        grid = grid[::-1, ::-1]
    return np.ascontiguousarray(grid.reshape(-1, 2), dtype=np.float32)


def refine_corners(image: np.ndarray, corners: np.ndarray, board: Board) -> np.ndarray:
    """Sub-pixel refinement (``cornerSubPix``) on a slightly blurred float image.

    The blur (sigma ``REFINE_SIGMA_PX``) removes the pull of sharp edges towards pixel centres;
    the search half-window is a quarter of the smallest corner spacing (3..11 px).
    """
    grid = corners.reshape(board.rows, board.columns, 2)
    spacing = min(
        float(np.linalg.norm(np.diff(grid, axis=0), axis=-1).min()),
        float(np.linalg.norm(np.diff(grid, axis=1), axis=-1).min()),
    )
    win = int(np.clip(0.25 * spacing, 3, 11))
    blurred = cv2.GaussianBlur(np.nan_to_num(image.astype(np.float32)), (0, 0), REFINE_SIGMA_PX)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    out = cv2.cornerSubPix(
        blurred, corners.reshape(-1, 1, 2).copy(), (win, win), (-1, -1), criteria
    )
    return out.reshape(-1, 2)


def find_corners(image: np.ndarray, board: Board, *, coarse: bool = False) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 2) float32 (x, y) in canonical order, or None if not found.

    Detection, refinement, the homography check and the canonical order are the module
    docstring's.  With ``coarse``, the board is detected (and ordered) on the image's 2 x 2
    block means, a quarter of the pixels, and the corners, mapped to full resolution
    (``x = 2 x' + 0.5``: a block's centre lies between its four pixels), are refined and checked
    on the full image; where the coarse image shows no board, detection runs on the full image
    blurred by ``MOSAIC_SIGMA_PX`` (a flat-fielded mosaic's pixel pattern), refinement on it.

    Parameters
    ----------
    image : numpy.ndarray
        Grey image (H, W), any real dtype and scale (stretched robustly; NaN read as 0); with
        ``coarse``, H and W even.
    board : Board
        The board to find (``board.size`` inner corners).
    coarse : bool
        Detect at half resolution first (for 5-MP frames: the detector's time falls about 4x).

    Returns
    -------
    numpy.ndarray or None
        (columns * rows, 2) float32 (x, y) px, index ``k`` being object point ``k`` of
        ``board.object_points()``; None if no detector finds the board or its corners stay
        inconsistent with a homography.

    Examples
    --------
    A drawn board of 6 x 5 squares of 16 px (5 x 4 inner corners), its first square dark:

    >>> board = Board(columns=5, rows=4, square_mm=20.0)
    >>> image = np.full((136, 152), 0.8, np.float32)
    >>> for r in range(5):
    ...     for c in range(6):
    ...         if (r + c) % 2 == 0:
    ...             image[20 + 16 * r : 36 + 16 * r, 20 + 16 * c : 36 + 16 * c] = 0.1
    >>> corners = find_corners(image, board)
    >>> corners.shape, corners[[0, 1, 5]].round(1).tolist()
    ((20, 2), [[35.5, 35.5], [51.5, 35.5], [35.5, 51.5]])
    >>> find_corners(np.zeros((64, 64), np.float32), board) is None
    True
    """
    stretched = _stretch(image)
    if coarse:
        h, w = stretched.shape
        blocks = stretched.reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
        found = find_corners(blocks, board)
        if found is not None:
            found = 2 * found + np.float32(0.5)
        else:  # the mosaic's pixel-to-pixel pattern blurred away for the detector
            found = find_corners(cv2.GaussianBlur(stretched, (0, 0), MOSAIC_SIGMA_PX), board)
        if found is None:
            return None
        return consistent_corners(stretched, refine_corners(stretched, found, board), board)
    img8 = stretched.astype(np.uint8)
    found, corners = cv2.findChessboardCornersSB(
        img8, board.size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found:
        flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
        found, corners = cv2.findChessboardCornersSB(img8, board.size, flags=flags)
    if not found:
        found, corners = cv2.findChessboardCorners(
            img8, board.size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if not found:
            return None
    corners = refine_corners(stretched, np.asarray(corners, np.float32).reshape(-1, 2), board)
    corners = consistent_corners(stretched, corners, board)
    return None if corners is None else canonical_order(corners, img8, board)


def consistent_corners(
    image: np.ndarray, corners: np.ndarray, board: Board, tol_px: float = OUTLIER_PX
) -> np.ndarray | None:
    """Check corners against a board homography (RANSAC); re-seed outliers, None if still off.

    A highlight or hot pixel can pull single corners several px away; lens distortion moves
    corners from the homography by much less than ``tol_px`` at this rig's distortion.
    """
    obj = board.object_points()[:, :2]
    hom, _ = cv2.findHomography(obj, corners, cv2.RANSAC, tol_px)
    if hom is None:
        return None
    pred = cv2.perspectiveTransform(obj.reshape(-1, 1, 2).astype(np.float64), hom).reshape(-1, 2)
    bad = np.linalg.norm(corners - pred, axis=1) > tol_px
    if not bad.any():
        return corners
    fixed = corners.copy()
    fixed[bad] = refine_corners(image, pred.astype(np.float32), board)[bad]
    if (np.linalg.norm(fixed - pred, axis=1) > tol_px).any():
        return None
    return fixed
