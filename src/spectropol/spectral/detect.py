"""Automatic location of a rows x cols patch grid (e.g. the 4 x 6 ColorChecker) in a capture.

Algorithm (own implementation, OpenCV primitives only):

1. Work image: each channel of the (C, H, W) intensity stack scaled by its 99th percentile,
   downsampled (INTER_AREA) to at most ``work_px`` on the long side, blurred (sigma 1 px).
2. Flat regions: pixels whose largest per-channel gradient magnitude (Sobel) is below a
   threshold (a multiple of the median gradient) are eroded and split into connected
   components; components that are patch-like (fill of their minimum-area rectangle >= 0.7,
   aspect <= 2, not touching the border) and whose areas agree (the largest group within a
   factor 1.8) are patch candidates.
3. Lattice: the two lattice directions are the two clusters of nearest-neighbour displacement
   directions; integer grid coordinates are propagated breadth-first from the candidate nearest
   the centroid (one or two steps at a time, so mild perspective is tolerated), then refined by
   fitting a homography (grid -> image) and re-assigning every candidate.
4. The grid's extent must match rows x cols (either orientation); the homography predicts all
   centres, including patches that were not segmented (e.g. a black patch on a black board).

The result lists candidate labelings (rotations by 180 deg, and 90 deg for square or portrait
grids); ``labeling`` 0 starts nearest the image's top-left corner.  A failure raises
DetectionError (an InputError) saying what was found.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from ..core.errors import InputError


class DetectionError(InputError):
    """The patch grid could not be located.

    An ``InputError`` (same message contract); ``locate_patches`` adds the capture's path.

    Parameters
    ----------
    what : str
        What was not found.
    path : str or pathlib.Path, optional
        The capture.
    fix : str, optional
        What to do (e.g. give ``patches.csv``).
    """


@dataclass
class GridDetection:
    """Detected grid: candidate labelings of patch centres (rows*cols, 2) as (row, col).

    Parameters
    ----------
    labelings : list of numpy.ndarray
        Candidate orderings of the same centres, each (rows * cols, 2) (row, col) px at full
        resolution, row-major; the first is ``centres``.
    n_found : int
        Patch-like regions that fitted the grid.
    pitch_px : float
        Patch pitch, px.
    rms_px : float
        RMS distance of the found regions from the fitted grid, px.
    """

    labelings: list[np.ndarray]
    n_found: int
    pitch_px: float
    rms_px: float

    @property
    def centres(self) -> np.ndarray:
        """Default labeling: row-major from the patch nearest the image's top-left."""
        return self.labelings[0]


def _work_image(stack: np.ndarray, work_px: int) -> tuple[np.ndarray, float]:
    stack = np.asarray(stack, dtype=np.float32)
    if stack.ndim == 2:
        stack = stack[None]
    height, width = stack.shape[1:]
    scale = min(1.0, work_px / max(height, width))
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    chans = []
    for ch in stack:
        ch = np.nan_to_num(ch, nan=0.0, posinf=0.0, neginf=0.0)
        top = float(np.percentile(ch, 99))
        ch = ch / top if top > 0 else ch
        if scale < 1.0:
            ch = cv2.resize(ch, size, interpolation=cv2.INTER_AREA)
        chans.append(cv2.GaussianBlur(ch, (0, 0), 1.0))
    return np.stack(chans), scale


def _candidates(work: np.ndarray, rows: int, cols: int) -> np.ndarray:
    grad = np.zeros(work.shape[1:], dtype=np.float32)
    for ch in work:
        gx = cv2.Sobel(ch, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(ch, cv2.CV_32F, 0, 1, ksize=3)
        grad = np.maximum(grad, np.hypot(gx, gy))
    height, width = grad.shape
    max_area = height * width / (rows * cols)
    best: np.ndarray = np.empty((0, 2))
    for factor in (3.0, 5.0, 8.0):
        thr = max(factor * float(np.median(grad)), 0.02)
        flat = (grad < thr).astype(np.uint8)
        flat = cv2.erode(flat, np.ones((3, 3), np.uint8), iterations=2)
        n, labels, stats, cents = cv2.connectedComponentsWithStats(flat, connectivity=4)
        keep, areas = [], []
        for k in range(1, n):
            x, y, w, h, area = stats[k]
            if area < 20 or area > max_area or x == 0 or y == 0:
                continue
            if x + w >= width or y + h >= height:
                continue
            pts = np.column_stack(np.nonzero(labels[y : y + h, x : x + w] == k))[:, ::-1]
            (_, _), (rw, rh), _ = cv2.minAreaRect(pts.astype(np.float32))
            if rw * rh <= 0 or area / (rw * rh) < 0.7 or max(rw, rh) / min(rw, rh) > 2.0:
                continue
            keep.append(cents[k])
            areas.append(area)
        if not keep:
            continue
        areas_arr = np.array(areas, dtype=np.float64)
        votes = [(np.sum((areas_arr > a / 1.8) & (areas_arr < a * 1.8)), a) for a in areas_arr]
        _, ref = max(votes)
        sel = np.array(keep)[(areas_arr > ref / 1.8) & (areas_arr < ref * 1.8)]
        if len(sel) > len(best):
            best = sel
        if len(best) >= rows * cols:
            break
    return best


def _lattice_vectors(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nn = float(np.median(d.min(axis=1)))
    vecs = []
    for i in range(len(pts)):
        for j in np.nonzero(d[i] < 1.35 * nn)[0]:
            vecs.append(pts[j] - pts[i])
    vecs_arr = np.array(vecs, dtype=np.float64)
    ang = np.arctan2(vecs_arr[:, 1], vecs_arr[:, 0])
    doubled = np.column_stack([np.cos(2 * ang), np.sin(2 * ang)]).astype(np.float32)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    _, lab, _ = cv2.kmeans(doubled, 2, None, crit, 5, cv2.KMEANS_PP_CENTERS)
    axes = []
    for c in (0, 1):
        v = vecs_arr[lab.ravel() == c]
        lead = v[np.argmax(np.linalg.norm(v, axis=1))]
        v = np.where((v @ lead < 0)[:, None], -v, v)
        axes.append(np.median(v, axis=0))
    a, b = sorted(axes, key=lambda v: -abs(v[0]) / np.linalg.norm(v))  # a: the more horizontal
    a = a if a[0] >= 0 else -a
    b = b if b[1] >= 0 else -b
    return a, b, nn


def _propagate(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> dict[int, tuple[int, int]]:
    basis_inv = np.linalg.inv(np.column_stack([a, b]))
    step = min(np.linalg.norm(a), np.linalg.norm(b))
    start = int(np.argmin(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    coords = {start: (0, 0)}
    queue = deque([start])
    while queue:
        i = queue.popleft()
        for j in range(len(pts)):
            if j in coords:
                continue
            d = pts[j] - pts[i]
            if np.linalg.norm(d) > 2.6 * step:
                continue
            m, n = np.rint(basis_inv @ d).astype(int)
            if np.linalg.norm(d - (m * a + n * b)) < 0.3 * step and abs(m) + abs(n) <= 2:
                coords[j] = (coords[i][0] + int(m), coords[i][1] + int(n))
                queue.append(j)
    return coords


def _fit(pts: np.ndarray, coords: dict[int, tuple[int, int]]) -> np.ndarray:
    idx = np.array(sorted(coords))
    grid = np.array([coords[i] for i in idx], dtype=np.float64)
    if len(idx) >= 4:
        hom, _ = cv2.findHomography(grid, pts[idx], 0)
        if hom is not None:
            return hom
    affine = np.linalg.lstsq(np.column_stack([grid, np.ones(len(grid))]), pts[idx], rcond=None)[0]
    return np.vstack([affine.T, [0.0, 0.0, 1.0]])


def _project(hom: np.ndarray, grid: np.ndarray) -> np.ndarray:
    return cv2.perspectiveTransform(grid.reshape(-1, 1, 2).astype(np.float64), hom).reshape(-1, 2)


def detect_grid(
    stack: np.ndarray, rows: int = 4, cols: int = 6, work_px: int = 800, free_shape: bool = False
) -> GridDetection:
    """Locate a rows x cols grid of uniform patches in an intensity image (H, W) or (C, H, W).

    ``free_shape``: accept any grid of rows * cols patches (its rows then run along the
    image's more horizontal lattice direction).  Returns centres in full-resolution
    (row, col) pixel coordinates; raises DetectionError.

    Parameters
    ----------
    stack : numpy.ndarray
        Intensity image (H, W) or channels (C, H, W), any scale.
    rows, cols : int
        Grid shape, patches.
    work_px : int
        Longest side of the reduced image the detection runs on, px.
    free_shape : bool
        Accept any rows * cols grid orientation.

    Returns
    -------
    GridDetection
        Candidate labelings (row, col) px and fit statistics.

    Raises
    ------
    DetectionError
        Too few patch-like regions, or too few on a consistent grid.

    Examples
    --------
    A drawn 4 x 6 chart of 30-px patches at a 45-px pitch:

    >>> image = np.full((200, 300), 0.2, np.float32)
    >>> for r in range(4):
    ...     for c in range(6):
    ...         image[20 + 45 * r : 50 + 45 * r, 20 + 45 * c : 50 + 45 * c] = 0.3 + 0.1 * (c % 5)
    >>> grid = detect_grid(image, rows=4, cols=6)
    >>> grid.n_found, round(grid.pitch_px, 1), grid.centres[:2].round(1).tolist()
    (24, 45.0, [[34.5, 34.5], [34.5, 79.5]])
    """
    work, scale = _work_image(stack, work_px)
    pts = _candidates(work, rows, cols)
    need = max(6, (rows * cols + 1) // 2)
    if len(pts) < need:
        raise DetectionError(
            f"patch detection found {len(pts)} patch-like regions, need >= {need} of {rows * cols}",
            fix="give patches.csv (name,u,v) and set spectral.patches: csv",
        )
    a, b, _ = _lattice_vectors(pts)
    coords = _propagate(pts, a, b)
    for _ in range(3):
        hom = _fit(pts, coords)
        inv = np.linalg.inv(hom)
        back = _project(inv, pts)
        near = np.rint(back)
        ok = np.linalg.norm(back - near, axis=1) < 0.3
        coords = {i: (int(near[i, 0]), int(near[i, 1])) for i in np.nonzero(ok)[0]}
    grid_pts = np.array(list(coords.values()))
    if len(coords) < need:
        raise DetectionError(
            f"only {len(coords)} patches fit one lattice (need >= {need})",
            fix="give patches.csv and set spectral.patches: csv",
        )
    lo = grid_pts.min(axis=0)
    span = grid_pts.max(axis=0) - lo + 1  # (along a = columns, along b = rows)
    if free_shape and span[0] * span[1] == rows * cols:
        rows, cols = int(span[1]), int(span[0])
    shapes = [(cols, rows), (rows, cols)] if rows != cols else [(cols, rows)]
    fits = [s for s in shapes if span[0] == s[0] and span[1] == s[1]]
    if not fits:
        want = f"{rows * cols} patches" if free_shape else f"{rows} x {cols}"
        raise DetectionError(
            f"detected patches span {span[1]} x {span[0]} grid cells, expected {want}",
            fix="give patches.csv and set spectral.patches: csv",
        )
    idx = np.array(sorted(coords))
    found = np.array([coords[i] for i in idx], dtype=np.float64)
    hom = _fit(pts, coords)
    rms = float(np.sqrt(np.mean(np.sum((_project(hom, found) - pts[idx]) ** 2, axis=1))))
    n_a, n_b = fits[0]
    ga, gb = np.meshgrid(np.arange(n_a) + lo[0], np.arange(n_b) + lo[1])  # (n_b, n_a)
    xy = _project(hom, np.column_stack([ga.ravel(), gb.ravel()])).reshape(n_b, n_a, 2)
    labelings = _labelings(xy, rows, cols)
    labelings = [lab[..., ::-1] / scale + (0.5 / scale - 0.5) for lab in labelings]
    labelings.sort(key=lambda c: float(c[0].sum()))
    pitch = float(np.median(np.linalg.norm(np.diff(xy, axis=1), axis=2))) / scale
    return GridDetection([lab.reshape(-1, 2) for lab in labelings], len(coords), pitch, rms / scale)


def _labelings(xy: np.ndarray, rows: int, cols: int) -> list[np.ndarray]:
    """Row-major (rows, cols, 2) arrangements of the image grid ``xy`` that keep handedness."""
    out = []
    for k in range(4):
        rot = np.rot90(xy, k, axes=(0, 1))
        if rot.shape[:2] == (rows, cols):
            out.append(rot)
    return out
