"""Post-matching steps of the ``robust`` disparity: speckles, arbitration, hole filling, upsampling.

All functions take disparity maps (px, float32, NaN = unknown) on one grid; ``d = x_left -
x_right``.  See :mod:`spectropol.stereo.disparity` for how the default method chains them.

* :func:`adopt` - photo-consistency arbitration: where a grey-level match differs by more than
  1 px from the kept estimate, keep the one whose right-image patch correlates better with the
  left one (ZNCC over a square window; ``|ZNCC|`` for the kept estimate, which may come from a
  sign-free pass), and only a candidate that correlates well in itself (``z_min``).
* :func:`fill_holes` - runs of unknown pixels along rows, then columns, filled linearly between
  two known ends that agree within ``tol + slope * run`` (a smooth or slanted surface), never
  across an occlusion jump.
* :func:`upsample_edges` - matching scale -> full resolution: bilinear on smooth surfaces; where
  the four neighbouring samples span a depth jump, the sample whose (matching-scale) intensity
  is closest to the full-resolution pixel's, so a jump stays a step at the image edge instead of
  a ramp across it.
"""

from __future__ import annotations

import cv2
import numba as nb
import numpy as np


def agrees(cand: np.ndarray, known: np.ndarray, tol: float, radius: int = 7) -> np.ndarray:
    """Mask of ``cand`` within ``tol`` px of the NaN-aware local mean of ``known``.

    The local mean is taken over a (2 ``radius`` + 1)^2 box and must rest on at least a quarter
    of the box's pixels.
    """
    k = (2 * radius + 1,) * 2
    have = np.isfinite(known).astype(np.float32)
    n = cv2.boxFilter(have, -1, k, normalize=True)
    mean = cv2.boxFilter(np.where(have > 0, known, 0).astype(np.float32), -1, k, normalize=True)
    mean = mean / np.maximum(n, 1e-6)
    return (n >= 0.25) & (np.abs(cand - mean) <= tol)


def filter_speckles(d: np.ndarray, max_size: int, max_diff: float) -> np.ndarray:
    """Remove connected blobs smaller than ``max_size`` px (OpenCV ``filterSpeckles``)."""
    fixed = np.where(np.isfinite(d), np.rint(d * 16), -32768).astype(np.int16)
    cv2.filterSpeckles(fixed, -32768, max_size, int(max_diff * 16))
    return np.where(fixed == -32768, np.nan, d).astype(np.float32)


def warp_right(right: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``right`` sampled at (x - d, y) (bilinear, border replicated): the right view on the left
    grid; NaN ``d`` samples far outside (replicated border)."""
    h, w = d.shape
    xs = (np.arange(w, dtype=np.float32)[None, :] - np.nan_to_num(d, nan=-1e4)).astype(np.float32)
    ys = np.ascontiguousarray(np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w)))
    return cv2.remap(right, xs, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def zncc(a: np.ndarray, b: np.ndarray, window: int) -> np.ndarray:
    """ZNCC of two float32 images over ``window`` x ``window`` boxes (-1..1)."""
    k = (window, window)
    am, bm = cv2.boxFilter(a, -1, k), cv2.boxFilter(b, -1, k)
    av = np.maximum(cv2.boxFilter(a * a, -1, k) - am * am, 1e-12)
    bv = np.maximum(cv2.boxFilter(b * b, -1, k) - bm * bm, 1e-12)
    return (cv2.boxFilter(a * b, -1, k) - am * bm) / np.sqrt(av * bv)


def abs_zncc(a: np.ndarray, b: np.ndarray, window: int) -> np.ndarray:
    """``|ZNCC|`` (0..1): an edge whose contrast flips between the images still scores 1."""
    return np.abs(zncc(a, b, window))


def adopt(
    d: np.ndarray,
    cand: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    where: np.ndarray,
    window: int = 7,
    z_min: float = 0.95,
) -> np.ndarray:
    """``d`` with pixels in ``where`` replaced by a grey-level match ``cand`` that explains the
    pair better.

    The candidate is scored by its ZNCC (:func:`zncc` of ``left`` and the warped ``right``;
    signed: a grey-level match assumes the same contrast in both views), the kept value by
    ``|ZNCC|`` (it may come from a sign-free pass).  A candidate differing by more than 1 px is
    taken where its score is at least ``z_min`` and higher than the kept one's (or ``d`` is
    unknown).  ``left``, ``right``: float32 grey images on the grid of ``d``; the scores use the
    whole ``cand`` map, ``where`` only restricts the change.
    """
    have = np.isfinite(d)
    z_d = np.where(have, abs_zncc(left, warp_right(right, d), window), -1.0)
    z_c = zncc(left, warp_right(right, cand), window)
    take = where & np.isfinite(cand) & (z_c >= z_min) & (z_c > z_d)
    take &= ~(np.abs(cand - d) <= 1.0)
    return np.where(take, cand, d).astype(np.float32)


def _fill_runs_1d(d: np.ndarray, max_len: int, tol: float, slope: float) -> np.ndarray:
    """Fill NaN runs along axis 1 between agreeing valid ends (module doc)."""
    h, w = d.shape
    valid = np.isfinite(d)
    idx = np.where(valid, np.arange(w)[None, :], -1)
    left_i = np.maximum.accumulate(idx, axis=1)
    idx_r = np.where(valid, np.arange(w)[None, :], w)
    right_i = np.minimum.accumulate(idx_r[:, ::-1], axis=1)[:, ::-1]
    run = right_i - left_i - 1
    ok = (~valid) & (left_i >= 0) & (right_i < w) & (run <= max_len)
    li, ri = np.clip(left_i, 0, w - 1), np.clip(right_i, 0, w - 1)
    dl = np.take_along_axis(d, li, axis=1)
    dr = np.take_along_axis(d, ri, axis=1)
    ok &= np.abs(dl - dr) <= tol + slope * run
    t = (np.arange(w)[None, :] - li) / np.maximum(ri - li, 1)
    out = d.copy()
    out[ok] = (dl + (dr - dl) * t)[ok]
    return out


def fill_holes(d: np.ndarray, max_len: int, tol: float, slope: float = 0.05) -> np.ndarray:
    """Confidence-aware hole filling along rows, then columns (module doc)."""
    out = _fill_runs_1d(d, max_len, tol, slope)
    return _fill_runs_1d(out.T, max_len, tol, slope).T


def _taps(n_out: int, n_in: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """The two source indices of each output index of a bilinear ``s`` upscale (cv2 centres)."""
    u0 = np.floor((np.arange(n_out) + 0.5) / s - 0.5).astype(np.int64)
    return np.clip(u0, 0, n_in - 1), np.clip(u0 + 1, 0, n_in - 1)


def upsample_edges(
    d: np.ndarray, guide: np.ndarray, guide_small: np.ndarray, s: int, jump: float = 2.0
) -> np.ndarray:
    """Disparity at the matching scale -> full resolution ``guide.shape`` (values times ``s``).

    Bilinear over the known neighbours; where the four neighbours span more than ``jump`` px
    (matching scale), the neighbour whose ``guide_small`` intensity is closest to the
    full-resolution ``guide`` (lightly smoothed) is taken.  NaN where the nearest matching-scale
    pixel is unknown (the coverage of :func:`spectropol.stereo.disparity.upsample`).
    """
    if s == 1 and d.shape == guide.shape:
        return d.astype(np.float32)
    big_h, big_w = guide.shape
    h, w = d.shape
    known = np.isfinite(d)
    size = (big_w, big_h)
    acc = cv2.resize(np.where(known, d, 0).astype(np.float32), size, interpolation=cv2.INTER_LINEAR)
    wsum = cv2.resize(known.astype(np.float32), size, interpolation=cv2.INTER_LINEAR)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = acc / wsum
    # depth jumps: the 2 x 2 cell anchored at (i, j) spans more than ``jump`` px
    k = np.ones((2, 2), np.uint8)
    big = np.float32(1e6)  # "unknown" sentinel of the min / max filters
    hi = cv2.dilate(np.where(known, d, -big).astype(np.float32), k, anchor=(0, 0))
    lo = cv2.erode(np.where(known, d, big).astype(np.float32), k, anchor=(0, 0))
    (y0, y1), (x0, x1) = _taps(big_h, h, s), _taps(big_w, w, s)
    cell = (hi > -big) & (lo < big) & (hi - lo > jump)
    ys, xs = np.nonzero(cell[np.ix_(y0, x0)])
    if len(ys):
        g = cv2.GaussianBlur(np.nan_to_num(guide).astype(np.float32), (0, 0), 1.0)[ys, xs]
        small = np.nan_to_num(guide_small).astype(np.float32)
        best = np.full(len(ys), np.inf, np.float32)
        pick = np.full(len(ys), np.nan, np.float32)
        for yi in (y0[ys], y1[ys]):
            for xi in (x0[xs], x1[xs]):
                dv = d[yi, xi]
                cost = np.where(np.isfinite(dv), np.abs(small[yi, xi] - g), np.inf)
                better = cost < best
                pick[better], best[better] = dv[better], cost[better]
        out[ys, xs] = pick
    near = cv2.resize(known.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
    return np.where(near, out * s, np.nan).astype(np.float32)


def background_fill(d: np.ndarray, holes: np.ndarray, min_run: int = 0) -> np.ndarray:
    """Occlusion fill: each ``holes`` pixel takes the smaller (background-side) of the nearest
    known disparities to its left and right along the row (the only known one at a border).

    Known = finite and not ``holes``; rows with no known pixel stay NaN, and so do runs of
    fewer than ``min_run`` hole pixels between two known ones.
    """
    h, w = d.shape
    known = np.isfinite(d) & ~holes
    cols = np.arange(w)[None, :].repeat(h, 0)
    left_idx = np.maximum.accumulate(np.where(known, cols, -1), axis=1)
    right_idx = np.minimum.accumulate(np.where(known, cols, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    lv = np.where(left_idx >= 0, d[rows, np.clip(left_idx, 0, w - 1)], np.inf)
    rv = np.where(right_idx < w, d[rows, np.clip(right_idx, 0, w - 1)], np.inf)
    fill = np.minimum(lv, rv)
    fill = np.where(np.isfinite(fill), fill, np.nan)
    if min_run > 0:
        short = (left_idx >= 0) & (right_idx < w) & (right_idx - left_idx - 1 < min_run)
        fill = np.where(short, np.nan, fill)
    return np.where(holes, fill, d).astype(np.float32)


MIN_RUN = 3
"""Hole runs shorter than this (px, between two known pixels of a row) are left to the harmonic
fill in :func:`epipolar_fill`: a gap of a pixel or two is a rejected match, not an occlusion
(neutral on the bench scenes at the small size: dense within 0.05 of ``MIN_RUN`` = 0)."""

FILL_GUIDE_STEP = 16.0
"""Guide unit of :func:`fill_guide` (local noise levels): a colour step of this size weighs a
neighbour ``1/e`` in the harmonic fill (measured at the small size: 4 / 16 / 64 gave depths
57.2 / 59.5 / 57.0 % dense)."""


def fill_guide(cube: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Guide (H, W, colours) float32 for :func:`harmonic_fill`: each colour's mean over the
    angles of a rectified cube (H, W, colours, angles), in units of ``FILL_GUIDE_STEP`` local
    noise levels (the median 3 x 3 std of the signal-free ``residual`` (H, W),
    :func:`spectropol.stereo.disparity.polarization_residual`); NaN -> 0."""
    k = (3, 3)
    r = np.nan_to_num(np.asarray(residual, np.float32))
    mean = cv2.boxFilter(r, cv2.CV_32F, k)
    noise = float(np.median(np.sqrt(np.maximum(cv2.boxFilter(r * r, cv2.CV_32F, k) - mean**2, 0))))
    grey = np.nan_to_num(np.asarray(cube, np.float32).mean(-1))
    return (grey / (FILL_GUIDE_STEP * (noise + 1e-12))).astype(np.float32)


def epipolar_fill(d: np.ndarray, holes: np.ndarray, guide: np.ndarray) -> np.ndarray:
    """Fill of a matcher's unknown pixels: :func:`background_fill` (the smaller of the nearest
    known disparities left and right along the rectified row: an unknown run next to a depth
    jump is background seen by one camera or a textureless region bounded by nearer objects
    more often than it is foreground), then the edge-aware :func:`harmonic_fill` (``guide``,
    :func:`fill_guide`) for rows with no known pixel.

    Hole runs shorter than :data:`MIN_RUN` go to the harmonic fill too.  Measured (``robust``
    with the residual-noise texture test, small size, /tmp scripts on the bench's scenes):
    dense specular / depths / flip / texture 12.6 / 62.0 / 72.5 / 87.5 % against 11.7 / 59.5 /
    70.1 / 87.4 with the harmonic fill alone (same guide), 11.6 / 55.4 / 69.6 / 87.1 with the
    unguided harmonic fill (the landed one), and 12.2 / 60.3 / 69.2 / 87.4 taking the left
    (background by occlusion geometry) side only where it is the smaller.  Tried: a plane per
    flat guide segment fitted to the matches on its border (depths -4 dense at the small
    size, -2 at full size).
    """
    out = background_fill(d, holes, MIN_RUN)
    rest = ~np.isfinite(out)
    if rest.any() and not rest.all():
        out = harmonic_fill(out, rest, guide, 1.0)
    return out.astype(np.float32)


@nb.njit(cache=True)
def _relax(u, fixed, wx, wy, iters):  # pragma: no cover - numba
    """Gauss-Seidel sweeps of the weighted Laplace equation on the free pixels of ``u``."""
    h, w = u.shape
    for _ in range(iters):
        for y in range(h):
            for x in range(w):
                if fixed[y, x]:
                    continue
                num = 0.0
                den = 0.0
                if x > 0:
                    num += wx[y, x - 1] * u[y, x - 1]
                    den += wx[y, x - 1]
                if x < w - 1:
                    num += wx[y, x] * u[y, x + 1]
                    den += wx[y, x]
                if y > 0:
                    num += wy[y - 1, x] * u[y - 1, x]
                    den += wy[y - 1, x]
                if y < h - 1:
                    num += wy[y, x] * u[y + 1, x]
                    den += wy[y, x]
                if den > 0:
                    u[y, x] = num / den


MIN_EDGE_WEIGHT = 1e-4
"""Smallest neighbour weight of :func:`harmonic_fill` (a strong guide edge still passes a
little, so no pixel is cut off from every known one)."""


@nb.njit(cache=True, parallel=True)
def _edge_weight_planes(g, sigma, wx, wy):  # pragma: no cover - numba
    """wx[y, x] = w(x, x+1), wy[y, x] = w(y, y+1); 0 past the last column / row."""
    h, w, c = g.shape
    for y in nb.prange(h):
        for x in range(w):
            if x < w - 1:
                s = 0.0
                for k in range(c):
                    s += abs(np.float64(g[y, x + 1, k]) - np.float64(g[y, x, k]))
                wx[y, x] = max(np.exp(-s / sigma), MIN_EDGE_WEIGHT)
            else:
                wx[y, x] = 0.0
            if y < h - 1:
                s = 0.0
                for k in range(c):
                    s += abs(np.float64(g[y + 1, x, k]) - np.float64(g[y, x, k]))
                wy[y, x] = max(np.exp(-s / sigma), MIN_EDGE_WEIGHT)
            else:
                wy[y, x] = 0.0


def _edge_weights(guide: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour weights max(exp(-sum_c |g_i - g_j| / sigma), ``MIN_EDGE_WEIGHT``) of a guide
    (H, W[, C]), float64 (H, W): along x (0 in the last column) and along y (0 in the last
    row).  One pass without temporaries (the guide of a 5-MP frame would otherwise take
    ~1 GB of float64 differences)."""
    g = np.asarray(guide)
    g = g if g.dtype in (np.float32, np.float64) else g.astype(np.float64)
    g = np.ascontiguousarray(g[..., None] if g.ndim == 2 else g)
    wx = np.empty(g.shape[:2], np.float64)
    wy = np.empty(g.shape[:2], np.float64)
    _edge_weight_planes(g, float(sigma), wx, wy)
    return wx, wy


def harmonic_fill(
    d: np.ndarray, holes: np.ndarray, guide: np.ndarray, sigma: float, iters: int = 60
) -> np.ndarray:
    """Edge-aware fill: ``holes`` pixels solve the guide-weighted Laplace equation with the
    known pixels fixed (a plane through its boundary is reproduced exactly where the guide is
    flat; weights ``exp(-|dg| / sigma)`` keep the fill from crossing guide edges).

    Coarse-to-fine: the holes of a 2x-reduced copy are solved first (recursively) and start the
    sweeps, so large holes converge in a few dozen sweeps.  NaN known pixels count as holes.
    """
    d = np.asarray(d, np.float32)
    holes = holes | ~np.isfinite(d)
    if not holes.any() or holes.all():
        return d.copy()
    h, w = d.shape
    if min(h, w) >= 16 and holes.mean() > 0.0:
        known = ~holes
        ks = cv2.resize(known.astype(np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        vs = cv2.resize(
            np.where(known, d, 0).astype(np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA
        )
        small = np.where(ks > 0.2, vs / np.maximum(ks, 1e-6), np.nan).astype(np.float32)
        gs = cv2.resize(
            np.asarray(guide, np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA
        )
        coarse = harmonic_fill(small, ~np.isfinite(small), gs, sigma, iters)
        start = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
    else:
        start = np.full((h, w), np.nanmean(np.where(holes, np.nan, d)), np.float32)
    u = np.where(holes, np.nan_to_num(start, nan=float(np.nanmean(d[~holes]))), d)
    u = u.astype(np.float64)
    wx, wy = _edge_weights(guide, sigma)
    _relax(u, np.ascontiguousarray(~holes), wx, wy, iters)
    return u.astype(np.float32)


@nb.njit(cache=True)
def _blobs(d, tol):  # pragma: no cover - numba
    """Labels (H, W) int64 of 4-connected blobs whose neighbours differ by <= ``tol`` px
    (-1 for NaN) and their sizes."""
    h, w = d.shape
    lab = np.full((h, w), -1, np.int64)
    sizes = np.zeros(h * w, np.int64)
    stack = np.empty((h * w, 2), np.int64)
    n = 0
    for y0 in range(h):
        for x0 in range(w):
            if lab[y0, x0] >= 0 or not np.isfinite(d[y0, x0]):
                continue
            lab[y0, x0] = n
            top = 0
            stack[0, 0], stack[0, 1] = y0, x0
            top = 1
            while top > 0:
                top -= 1
                y, x = stack[top, 0], stack[top, 1]
                sizes[n] += 1
                for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                    yy, xx = y + dy, x + dx
                    if 0 <= yy < h and 0 <= xx < w and lab[yy, xx] < 0:
                        v = d[yy, xx]
                        if np.isfinite(v) and abs(v - d[y, x]) <= tol:
                            lab[yy, xx] = n
                            stack[top, 0], stack[top, 1] = yy, xx
                            top += 1
            n += 1
    return lab, sizes[:n]


@nb.njit(cache=True)
def _hidden_by(d, lab, n_blobs, tol):  # pragma: no cover - numba
    """Per blob, the number of pixels of *other* blobs that it hides in the right view: a pixel
    (x, d) whose right pixel round(x - d) is also claimed by a pixel nearer by > ``tol`` px."""
    h, w = d.shape
    off = w  # right positions x - d reach left of the frame (widened right grid)
    best = np.full(3 * w, -1e30)
    owner = np.full(3 * w, -1, np.int64)
    hidden = np.zeros(n_blobs, np.int64)
    for y in range(h):
        best[:] = -1e30
        owner[:] = -1
        for x in range(w):
            v = d[y, x]
            if np.isfinite(v):
                xr = int(np.floor(x - v + 0.5)) + off
                if 0 <= xr < 3 * w and v > best[xr]:
                    best[xr] = v
                    owner[xr] = lab[y, x]
        for x in range(w):
            v = d[y, x]
            if np.isfinite(v):
                xr = int(np.floor(x - v + 0.5)) + off
                if 0 <= xr < 3 * w and best[xr] > v + tol and owner[xr] != lab[y, x]:
                    hidden[owner[xr]] += 1
    return hidden


def drop_impossible_blobs(
    d: np.ndarray, tol: float = 1.0, max_hidden: float = 0.5, min_size: int = 4
) -> np.ndarray:
    """Remove disparity blobs that would hide more of the surface around them than they hold.

    A surface at disparity ``d_f`` in front of one at ``d_b`` hides, in the right view, the
    ``d_f - d_b`` px of background to its left: those background pixels cannot have a match.
    A blob (4-connected, neighbours within ``tol`` px) whose right-view footprint is also
    claimed by more than ``max_hidden`` x its size of *estimated* farther pixels breaks that
    rule (uniqueness: one right pixel, one surface): it is a false match - typically a
    periodic texture matched one period off, which the left-right check cannot catch because
    the wrong match is consistent both ways - and becomes NaN (filled later from the
    background side).  A true foreground object passes: the background it hides has no match
    (occluded, rejected by the left-right check), so it hides few estimated pixels.

    Parameters
    ----------
    d : numpy.ndarray
        Disparity (H, W) px, NaN = unknown.
    tol : float
        Disparity step inside a blob and the margin of "nearer", px.
    max_hidden : float
        Hidden estimated pixels per blob pixel above which the blob is dropped.
    min_size : int
        Blobs smaller than this are left alone (speckle filtering handles them).

    Returns
    -------
    numpy.ndarray
        ``d`` with the dropped blobs NaN, float32.

    Examples
    --------
    >>> import numpy as np
    >>> d = np.full((4, 40), 10.0, np.float32)
    >>> d[:, 20:24] = 18.0  # an island nearer by 8 px, over a background matched everywhere
    >>> out = drop_impossible_blobs(d)
    >>> bool(np.isnan(out[:, 20:24]).all()), bool(np.isfinite(out[:, :20]).all())
    (True, True)
    """
    d = np.asarray(d, np.float32)
    lab, sizes = _blobs(d, float(tol))
    if not len(sizes):
        return d
    hidden = _hidden_by(d, lab, len(sizes), float(tol))
    drop = (hidden > max_hidden * sizes) & (sizes >= min_size)
    if not drop.any():
        return d
    return np.where((lab >= 0) & drop[np.maximum(lab, 0)], np.nan, d).astype(np.float32)
