"""Census matching cost and semi-global aggregation (numba) over a disparity band.

Costs are Hamming distances between packed census codes (:func:`census_codes`): each feature
channel contributes the 24 sign bits of its 5 x 5 neighbourhood against the centre, so the cost
is invariant to any monotone gain, offset or gamma of each channel - the radiometric difference
between the two filters.  The volume ``C[y, x, k]`` holds disparity ``d = d0[y, x] + k``
(``k`` < ``n``): ``d0`` is one number for a full search, or a per-pixel start for a band around a
coarser estimate.

:func:`aggregate` runs the 8-path semi-global recursion (Hirschmueller 2008)
``L(p, d) = C(p, d) + min(L(q, d), L(q, d +- 1) + P1, min L(q) + P2) - min L(q)`` (q the path's
previous pixel, d absolute, so bands of neighbouring pixels need not start at the same
disparity), with P2 divided by ``1 + |guide(p) - guide(q)|`` (depth edges follow intensity
edges).  It returns the summed cost ``S`` (uint16).
"""

from __future__ import annotations

import numba as nb
import numpy as np

CENSUS_RADIUS = 2
"""5 x 5 census window: 24 bits per feature channel."""

INF16 = 60000


def census_codes(features: np.ndarray, eps: np.ndarray, radius: int = CENSUS_RADIUS) -> np.ndarray:
    """Census codes (H, W, C) uint32 of float32 features (H, W, C), one word per channel.

    Bit ``j`` of channel ``c`` is set when neighbour ``j`` of the window is brighter than the
    centre by more than ``eps[c]`` (a few noise sigmas: flat regions give 0 bits in both views,
    so their cost is flat and the aggregation carries the surrounding disparities in, instead of
    matching noise).
    """
    f = np.ascontiguousarray(np.nan_to_num(features, nan=0.0), np.float32)
    if f.ndim == 2:
        f = f[..., None]
    return _census(f, np.ascontiguousarray(eps, np.float32).reshape(-1), radius)


@nb.njit(cache=True, parallel=True)
def _census(f, eps, radius):  # pragma: no cover - numba
    h, w, c = f.shape
    out = np.zeros((h, w, c), np.uint32)
    for y in nb.prange(h):
        for x in range(w):
            for ch in range(c):
                centre = f[y, x, ch] + eps[ch]
                code = 0
                bit = 0
                for dy in range(-radius, radius + 1):
                    yy = min(max(y + dy, 0), h - 1)
                    for dx in range(-radius, radius + 1):
                        if dy == 0 and dx == 0:
                            continue
                        xx = min(max(x + dx, 0), w - 1)
                        if f[yy, xx, ch] > centre:
                            code |= 1 << bit
                        bit += 1
                out[y, x, ch] = code
    return out


@nb.njit(inline="always")
def _popcount(v):  # pragma: no cover - numba
    v = v - ((v >> 1) & 0x55555555)
    v = (v & 0x33333333) + ((v >> 2) & 0x33333333)
    v = (v + (v >> 4)) & 0x0F0F0F0F
    return ((v * 0x01010101) & 0xFFFFFFFF) >> 24


@nb.njit(cache=True, parallel=True)
def hamming_volume(code_l, code_r, d0, n, outside_cost, bits, flip_penalty):  # pragma: no cover
    """Cost volume (H, W, n) uint16 of left(x) against right(x - d0 - k).

    Per channel ``min(h, bits - h + flip_penalty)`` (``h`` the Hamming distance): a channel
    whose contrast is inverted between the views matches at a penalty instead of not at all.
    """
    h, w, c = code_l.shape
    vol = np.empty((h, w, n), np.uint16)
    for y in nb.prange(h):
        for x in range(w):
            base = d0[y, x]
            for k in range(n):
                xr = x - base - k
                if xr < 0 or xr >= w:
                    vol[y, x, k] = outside_cost
                    continue
                s = 0
                for j in range(c):
                    hd = _popcount(np.int64(code_l[y, x, j] ^ code_r[y, xr, j]))
                    inv = bits - hd + flip_penalty
                    s += hd if hd < inv else inv
                vol[y, x, k] = s
    return vol


@nb.njit(inline="always")
def _step(cost_p, lprev, lcur, d0p, d0q, n, p1, p2):  # pragma: no cover - numba
    """One path step: fill ``lcur`` (n,) from the previous pixel's ``lprev`` (n,)."""
    mprev = INF16 * 4
    for k in range(n):
        if lprev[k] < mprev:
            mprev = lprev[k]
    off = d0p - d0q  # absolute d = d0p + k  ->  index in q's band: k + off
    for k in range(n):
        kq = k + off
        best = mprev + p2
        if 0 <= kq < n:
            v = lprev[kq]
            if v < best:
                best = v
        if 0 <= kq - 1 < n:
            v = lprev[kq - 1] + p1
            if v < best:
                best = v
        if 0 <= kq + 1 < n:
            v = lprev[kq + 1] + p1
            if v < best:
                best = v
        lcur[k] = cost_p[k] + best - mprev


@nb.njit(cache=True, parallel=True)
def _rows(vol, d0, guide, p1, p2, forward, total):  # pragma: no cover - numba
    h, w, n = vol.shape
    for y in nb.prange(h):
        lprev = np.empty(n, np.int32)
        lcur = np.empty(n, np.int32)
        for i in range(w):
            x = i if forward else w - 1 - i
            if i == 0:
                for k in range(n):
                    lcur[k] = vol[y, x, k]
            else:
                q = x - 1 if forward else x + 1
                pen = int(p2 / (1.0 + abs(guide[y, x] - guide[y, q])))
                _step(vol[y, x], lprev, lcur, d0[y, x], d0[y, q], n, p1, max(pen, p1 + 1))
            for k in range(n):
                total[y, x, k] += lcur[k]
            lprev, lcur = lcur, lprev


@nb.njit(cache=True, parallel=True)
def _vertical(vol, d0, guide, p1, p2, forward, total):  # pragma: no cover - numba
    """Straight vertical paths: columns are independent (one thread per column)."""
    h, w, n = vol.shape
    for x in nb.prange(w):
        lprev = np.empty(n, np.int32)
        lcur = np.empty(n, np.int32)
        for i in range(h):
            y = i if forward else h - 1 - i
            if i == 0:
                for k in range(n):
                    lcur[k] = vol[y, x, k]
            else:
                q = y - 1 if forward else y + 1
                pen = int(p2 / (1.0 + abs(guide[y, x] - guide[q, x])))
                _step(vol[y, x], lprev, lcur, d0[y, x], d0[q, x], n, p1, max(pen, p1 + 1))
            for k in range(n):
                total[y, x, k] += lcur[k]
            lprev, lcur = lcur, lprev


@nb.njit(cache=True, parallel=True)
def _cols(vol, d0, guide, p1, p2, dy, dx, total):  # pragma: no cover - numba
    """Paths with a vertical step ``dy`` (+-1) and horizontal step ``dx`` (-1, 0, 1)."""
    h, w, n = vol.shape
    prev = np.empty((w, n), np.int32)
    cur = np.empty((w, n), np.int32)
    for i in range(h):
        y = i if dy > 0 else h - 1 - i
        for x in nb.prange(w):
            xq = x - dx
            if i == 0 or xq < 0 or xq >= w:
                for k in range(n):
                    cur[x, k] = vol[y, x, k]
            else:
                yq = y - dy
                pen = int(p2 / (1.0 + abs(guide[y, x] - guide[yq, xq])))
                _step(vol[y, x], prev[xq], cur[x], d0[y, x], d0[yq, xq], n, p1, max(pen, p1 + 1))
            for k in range(n):
                total[y, x, k] += cur[x, k]
        prev, cur = cur, prev


def aggregate(
    vol: np.ndarray, d0: np.ndarray, guide: np.ndarray, p1: int, p2: int, paths: int = 8
) -> np.ndarray:
    """Summed path costs S (H, W, n) uint16 of a cost volume (module doc).

    ``guide`` (H, W) float32 scales P2 down across its edges (units: 1 = one P2 halving);
    ``paths`` 4 (rows, columns) or 8 (plus diagonals).
    """
    h, w, n = vol.shape
    d0 = np.ascontiguousarray(np.broadcast_to(d0, (h, w)), np.int32)
    guide = np.ascontiguousarray(guide, np.float32)
    total = np.zeros((h, w, n), np.uint32)
    _rows(vol, d0, guide, p1, p2, True, total)
    _rows(vol, d0, guide, p1, p2, False, total)
    _vertical(vol, d0, guide, p1, p2, True, total)
    _vertical(vol, d0, guide, p1, p2, False, total)
    for dy, dx in [(1, 1), (1, -1), (-1, 1), (-1, -1)] if paths == 8 else []:
        _cols(vol, d0, guide, p1, p2, dy, dx, total)
    return np.minimum(total, INF16).astype(np.uint16)


@nb.njit(cache=True, parallel=True)
def winner(agg, d0, radius):  # pragma: no cover - numba
    """Sub-pixel winner disparity, its cost, and the best cost outside +-``radius`` of it."""
    h, w, n = agg.shape
    disp = np.empty((h, w), np.float32)
    best = np.empty((h, w), np.float32)
    second = np.empty((h, w), np.float32)
    for y in nb.prange(h):
        for x in range(w):
            kb = 0
            vb = agg[y, x, 0]
            for k in range(1, n):
                if agg[y, x, k] < vb:
                    vb = agg[y, x, k]
                    kb = k
            v2 = INF16
            for k in range(n):
                if abs(k - kb) > radius and agg[y, x, k] < v2:
                    v2 = agg[y, x, k]
            frac = 0.0
            if 0 < kb < n - 1:
                a = float(agg[y, x, kb - 1])
                c = float(agg[y, x, kb + 1])
                den = a + c - 2.0 * vb
                if den > 0:
                    frac = 0.5 * (a - c) / den
            disp[y, x] = d0[y, x] + kb + frac
            best[y, x] = vb
            second[y, x] = v2
    return disp, best, second


@nb.njit(cache=True, parallel=True)
def right_winner(agg, d0):  # pragma: no cover - numba
    """Right-view disparity from the same volume: argmin_d S(y, xr + d, d) (NaN if none)."""
    h, w, n = agg.shape
    disp = np.full((h, w), np.nan, np.float32)
    for y in nb.prange(h):
        bestv = np.full(w, INF16 + 1, np.int32)
        for x in range(w):
            for k in range(n):
                xr = x - d0[y, x] - k
                if 0 <= xr < w and agg[y, x, k] < bestv[xr]:
                    bestv[xr] = agg[y, x, k]
                    disp[y, xr] = d0[y, x] + k
    return disp


@nb.njit(cache=True, parallel=True)
def box_sum(vol, radius):  # pragma: no cover - numba
    """Cost volume summed over a (2 radius + 1)^2 window per disparity index (clamped)."""
    h, w, n = vol.shape
    tmp = np.zeros((h, w, n), np.uint32)
    for y in nb.prange(h):
        for x in range(w):
            for dx in range(-radius, radius + 1):
                xx = min(max(x + dx, 0), w - 1)
                for k in range(n):
                    tmp[y, x, k] += vol[y, xx, k]
    out = np.empty((h, w, n), np.uint16)
    area = (2 * radius + 1) ** 2
    for y in nb.prange(h):
        for x in range(w):
            for k in range(n):
                acc = 0
                for dy in range(-radius, radius + 1):
                    acc += tmp[min(max(y + dy, 0), h - 1), x, k]
                out[y, x, k] = (acc + area // 2) // area
    return out
