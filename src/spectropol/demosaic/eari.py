"""Edge-aware residual interpolation (EARI) of the colour-polarization mosaic.

After Morimatsu, Monno, Tanaka & Okutomi (ICIP 2020, EARI; IEEE Sensors J. 2021, intensity-guided
residual interpolation), adapted to the IMX250MYR: 2x2 polarizer cells (all four angles of one
colour) arranged as an RGGB Bayer of cells, so each (colour, angle) channel is sampled on a
pitch-4 lattice (R, B: 1/16 of the pixels) or a pitch-4 quincunx (G: 1/8).  Three steps:

1. **Intensity guide** (full resolution, colour- and polarization-agnostic).  A low-pass
   pseudo-panchromatic image ``L = k * raw`` with the separable kernel k = [1 2 2 2 1]/8, which
   weights every position of the 4x4 super-pixel equally and so cancels the mosaic pattern.
   Per-pixel detail comes from a balanced mosaic ``B = raw * gain``: on each of the 16 sample
   lattices the gain ``mean(L) / mean(raw)`` is estimated along rows and along columns
   (directional intensity estimates over 2r+1 samples) and the two are weighted by the inverse
   squared local gradient of L across that direction, so estimates never straddle an edge.  The
   guide is ``G = L + lambda * c * (B - k * B)``: the high-pass of B, damped by a confidence
   ``c = 1 / (1 + (|g_h - g_v| / (g_h + g_v) / tau)^2)`` (3x3 minimum) that falls where the two
   directional gains disagree, i.e. at colour edges where a gain is unreliable.
2. **Residual interpolation per channel** (guided filter, He et al.), with the statistics on
   the channel's own sample grid: for each angle the pixels ``raw[ay::2, ax::2]`` form a
   half-resolution Bayer *cell grid*; on it, masked box means over (2R+1)^2 cells of the
   channel's samples give ``a = cov(G, p) / (var(G) + eps)``, ``b = mean(p) - a mean(G)``
   (then box-averaged); the residuals ``p - (a G + b)`` at the samples are interpolated
   bilinearly (tent kernel for R, B; cross kernel for the G quincunx) and added to ``b``.
   This gives every channel densely on its cell grid (exact at its samples).  The four angles
   of a colour are resampled by a quarter cell onto the common grid of cell centres; there
   their estimates feed step 3, and the sums of their ``a`` and ``b`` give the sharp
   full-resolution ``S0 = (sum(a) G + sum(b)) / 2`` with one 2x upsampling per colour.
3. **Polarization-aware step** per colour.  From the half-resolution estimates: the pair sums
   ``A = I0 + I90``, ``B = I45 + I135`` (Malus: A = B = S0), the normalised Stokes
   ``s1 = (I0 - I90) / A``, ``s2 = (I45 - I135) / B`` and the pair imbalance
   ``d = (A - B) / (A + B)``.  These ratios carry no shading or texture, only polarization
   (and, for d, sensor-level angle gain differences, kept for the flat-field), so s1 and s2
   are smoothed by a guided filter steered by S0 (statistics at half resolution, coefficients
   upsampled and applied to the full-resolution S0), and d by a box filter.  The guided
   filter is noise-adaptive: a wide (``pol_radius``) and a narrow (``pol_radius_min``) filter
   are blended by a Wiener-like weight, so flat polarization is averaged widely while true
   polarization edges, detected as structure above the local noise, stay sharp.  This removes
   the noise and the per-angle interpolation phase errors that create false polarization at
   edges; the channels are rebuilt at full resolution as ``I0 = S0 (1 + d) (1 + s1) / 2``,
   ``I90 = S0 (1 + d) (1 - s1) / 2``, ``I45 = S0 (1 - d) (1 + s2) / 2``, ...

Everything is float32 OpenCV box / separable filters; a constant image is reproduced exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..constants import ANGLES_DEG, COLOURS
from ..layouts import Layout
from ._grid import BORDER, angle_offset, box, colour_masks, interpolate, to_centres

_PPI = np.array([1, 2, 2, 2, 1], np.float32) / 8
_DIFF = np.array([-1, 0, 1], np.float32)
_ONE = np.ones(1, np.float32)
_TINY = np.float32(1e-4)


@dataclass(frozen=True)
class EariParams:
    """Tunables of EARI (intensities in full-scale units)."""

    gain_radius: int = 1
    """Directional gain window: 2r+1 samples of a pitch-4 lattice (r=1: 12 px)."""
    detail: float = 0.5
    """Weight lambda of the balanced-mosaic high-pass in the guide."""
    detail_tau: float = 0.05
    """Directional-gain disagreement at which the detail confidence halves."""
    gf_radius: int = 2
    """Guided-filter window radius in cells (2: 5x5 cells = 10x10 px)."""
    gf_eps: float = 1e-4
    """Guided-filter regularisation (full scale^2)."""
    pol_radius: int = 3
    """Polarization guided-filter radius at half resolution (3: 14x14 px)."""
    pol_radius_min: int = 1
    """Radius of the edge-keeping polarization filter blended in where structure shows."""
    pol_eps: float = 1e-3
    """Polarization guided-filter regularisation (full scale^2 of S0)."""
    pol_kappa: float = 4.0
    """Noise multiple that structure must exceed before the small filter takes over."""


def _phases(raw: np.ndarray) -> np.ndarray:
    """The 16 pitch-4 sample lattices, (4, 4, H/4, W/4): ``out[dy, dx] = raw[dy::4, dx::4]``."""
    h, w = raw.shape
    return np.ascontiguousarray(raw.reshape(h // 4, 4, w // 4, 4).transpose(1, 3, 0, 2))


def _unphases(ph: np.ndarray) -> np.ndarray:
    _, _, h4, w4 = ph.shape
    return np.ascontiguousarray(ph.transpose(2, 0, 3, 1).reshape(h4 * 4, w4 * 4))


def _line_mean(ph: np.ndarray, r: int, horizontal: bool) -> np.ndarray:
    """Mean over 2r+1 samples along rows (or columns) of each of the 16 lattices (4, 4, h, w),
    in one filter call on the lattices packed so that the filter never crosses them."""
    n, _, h, w = ph.shape
    if horizontal:
        out = cv2.boxFilter(ph.reshape(n * n * h, w), cv2.CV_32F, (2 * r + 1, 1), borderType=BORDER)
        return out.reshape(ph.shape)
    packed = np.ascontiguousarray(ph.transpose(2, 0, 1, 3)).reshape(h, n * n * w)
    out = cv2.boxFilter(packed, cv2.CV_32F, (1, 2 * r + 1), borderType=BORDER)
    return out.reshape(h, n, n, w).transpose(1, 2, 0, 3)


def _ppi(img: np.ndarray) -> np.ndarray:
    """Low-pass k * img; borders extended by whole super-pixels so the mosaic phase holds."""
    h, w = img.shape
    rows = np.concatenate([img[4:8], img, img[h - 8 : h - 4]], axis=0)
    padded = np.concatenate([rows[:, 4:8], rows, rows[:, w - 8 : w - 4]], axis=1)
    return cv2.sepFilter2D(padded, cv2.CV_32F, _PPI, _PPI, borderType=BORDER)[4:-4, 4:-4]


def intensity_guide(raw: np.ndarray, p: EariParams) -> np.ndarray:
    """Full-resolution intensity guide (H, W) float32 from a mosaic in full-scale units."""
    low = _ppi(raw)
    ph, lph = _phases(raw), _phases(low)
    r = p.gain_radius
    gains = []
    for horizontal in (True, False):
        m, lm = _line_mean(ph, r, horizontal), _line_mean(lph, r, horizontal)
        gains.append((lm + _TINY) / (m + _TINY))
    lum = lph.mean(axis=(0, 1))
    # gradient across each estimation direction, on the lattice (4 px per step)
    grad_x = box(np.abs(cv2.sepFilter2D(lum, cv2.CV_32F, _DIFF, _ONE, borderType=BORDER)), 1)
    grad_y = box(np.abs(cv2.sepFilter2D(lum, cv2.CV_32F, _ONE, _DIFF, borderType=BORDER)), 1)
    w_h = 1.0 / (grad_x + 1e-3) ** 2
    w_v = 1.0 / (grad_y + 1e-3) ** 2
    g_h, g_v = gains
    balanced = _unphases(ph * ((w_h * g_h + w_v * g_v) / (w_h + w_v)))
    disagree = (g_h - g_v) / (g_h + g_v) / np.float32(p.detail_tau)
    conf = cv2.erode(_unphases(1.0 / (1.0 + disagree * disagree)), np.ones((3, 3), np.uint8))
    detail = balanced - _ppi(balanced)
    return low + np.float32(p.detail) * conf * detail


def _guided_on_cells(
    cell: np.ndarray, guide: np.ndarray, mask: np.ndarray, count: np.ndarray, p: EariParams
) -> tuple[np.ndarray, np.ndarray]:
    """Guided-filter coefficients (a, b) on the cell grid from the masked samples of one channel."""
    r = p.gf_radius
    mg = box(mask * guide, r) / count
    mp = box(mask * cell, r) / count
    mgg = box(mask * guide * guide, r) / count
    mgp = box(mask * guide * cell, r) / count
    a = (mgp - mg * mp) / (mgg - mg * mg + np.float32(p.gf_eps))
    b = mp - a * mg
    return box(a, r), box(b, r)


def _colour_estimates(
    cells: list[np.ndarray],
    guides: list[np.ndarray],
    offsets: list[tuple[int, int]],
    mask: np.ndarray,
    count: np.ndarray,
    quincunx: bool,
    p: EariParams,
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Residual interpolation of the four angles of one colour on their cell grids.

    Returns, on the common half-resolution grid of cell centres, the sums over angles of the
    guided-filter slopes ``a`` and offsets ``b + residual`` (for S0 at full resolution) and
    the four dense per-angle estimates (for the polarization ratios).
    """
    sum_a = np.zeros_like(cells[0])
    sum_b = np.zeros_like(cells[0])
    halves = []
    for cell, gcell, off in zip(cells, guides, offsets, strict=True):
        a, b = _guided_on_cells(cell, gcell, mask, count, p)
        b += interpolate(mask * (cell - a * gcell - b), mask, quincunx)
        halves.append(to_centres(np.maximum(a * gcell + b, 0), off))
        sum_a += to_centres(a, off)
        sum_b += to_centres(b, off)
    return sum_a, sum_b, halves


def _half(img: np.ndarray) -> np.ndarray:
    h, w = img.shape
    return cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)


def _full(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return cv2.resize(img, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def _gf_coeffs(g, mg, var, q, r):
    mq = box(q, r)
    a = (box(g * q, r) - mg * mq) / var
    return box(a, r), box(mq - a * mg, r)


def _apply(a: np.ndarray, b: np.ndarray, s0: np.ndarray) -> np.ndarray:
    """Full-resolution ``a s0 + b`` from half-resolution coefficients."""
    out = _full(a, s0.shape)
    out *= s0
    out += _full(b, s0.shape)
    return out


def _smooth_ratio(
    s0: np.ndarray, g: np.ndarray, stats: dict, q: np.ndarray, p: EariParams
) -> np.ndarray:
    """Noise-adaptive guided filter of one half-resolution ratio image ``q`` steered by S0.

    ``g`` is S0 at half resolution, ``s0`` at full resolution (the output's guide).  Two
    guided filters (radius ``pol_radius_min`` and ``pol_radius``) are blended per pixel by a
    Wiener-like weight ``w = max(E - kappa v / n, 0) / E``: ``E`` the local energy of
    ``f_small - f_big``, ``v / n`` the noise of ``f_small`` (``v`` the local variance of the
    ratio about it, ``n`` its window size).
    """
    r, r_small = p.pol_radius, p.pol_radius_min
    a_b, b_b = _gf_coeffs(g, *stats[r], q, r)
    a_s, b_s = _gf_coeffs(g, *stats[r_small], q, r_small)
    f_s = a_s * g + b_s
    diff = f_s - (a_b * g + b_b)
    noise = box((q - f_s) ** 2, r) * np.float32(p.pol_kappa / (2 * r_small + 1) ** 2)
    energy = box(diff * diff, r_small)
    w = np.maximum(energy - noise, 0) / (energy + np.float32(1e-12))
    return _apply(a_b + w * (a_s - a_b), b_b + w * (b_s - b_b), s0)


def _clip1(x: np.ndarray) -> np.ndarray:
    np.maximum(x, -1, out=x)
    return np.minimum(x, 1, out=x)


def _split(half: np.ndarray, ratio: np.ndarray, plus: np.ndarray, minus: np.ndarray) -> None:
    """``plus = half (1 + ratio)``, ``minus = half (1 - ratio)``; ``ratio`` is overwritten and
    ``half`` may be the same buffer as ``plus``."""
    np.multiply(half, ratio, out=ratio)
    np.subtract(half, ratio, out=minus)
    np.add(half, ratio, out=plus)


def _polarization(halves: list[np.ndarray], s0: np.ndarray, out: np.ndarray, p: EariParams) -> None:
    """Smooth s1, s2 (adaptive, guided by S0) and the pair imbalance (box) of one colour and
    write its four full-resolution channels into ``out`` (4, H, W); ``s0`` is overwritten."""
    h0, h45, h90, h135 = halves
    pa_h = np.maximum(h0 + h90, _TINY)
    pb_h = np.maximum(h45 + h135, _TINY)
    s1 = _clip1((h0 - h90) / pa_h)
    s2 = _clip1((h45 - h135) / pb_h)
    g = 0.5 * (pa_h + pb_h)  # S0 at half resolution
    imbalance = (pa_h - pb_h) / (pa_h + pb_h)
    stats = {}
    for rad in (p.pol_radius_min, p.pol_radius):
        mg = box(g, rad)
        stats[rad] = (mg, box(g * g, rad) - mg * mg + np.float32(p.pol_eps))
    f1 = _smooth_ratio(s0, g, stats, s1, p)
    f2 = _smooth_ratio(s0, g, stats, s2, p)
    f3 = _full(box(imbalance, p.pol_radius), s0.shape)
    # pair halves A / 2 = S0 (1 + d) / 2, B / 2 = S0 (1 - d) / 2; then I = half (1 +- s)
    i0, i45, i90, i135 = out
    s0 *= 0.5
    np.multiply(s0, f3, out=f3)
    np.add(s0, f3, out=i0)  # A / 2, in the I0 plane
    np.subtract(s0, f3, out=s0)  # B / 2
    _split(i0, f1, i0, i90)
    _split(s0, f2, i45, i135)


def eari(raw: np.ndarray, layout: Layout, params: EariParams | None = None) -> np.ndarray:
    """Demosaic a float32 mosaic (H, W), full-scale units, into (H, W, 3, 4) by EARI.

    Returns a view of a channel-first buffer (each (colour, angle) plane contiguous).
    """
    p = params or EariParams()
    shape = raw.shape
    guide = intensity_guide(raw, p)
    offsets = [angle_offset(layout, a) for a in ANGLES_DEG]
    cells = [np.ascontiguousarray(raw[ay::2, ax::2]) for ay, ax in offsets]
    guides = [np.ascontiguousarray(guide[ay::2, ax::2]) for ay, ax in offsets]
    masks = colour_masks(layout, cells[0].shape)
    cube = np.empty((len(COLOURS), len(ANGLES_DEG), *shape), dtype=np.float32)
    for ci, colour in enumerate(COLOURS):
        count = box(masks[ci], p.gf_radius)
        sum_a, sum_b, halves = _colour_estimates(
            cells, guides, offsets, masks[ci], count, colour == "G", p
        )
        s0 = _full(sum_a, shape)  # S0 = (sum_a G + sum_b) / 2 at full resolution
        s0 *= guide
        s0 += _full(sum_b, shape)
        s0 *= 0.5
        np.maximum(s0, _TINY, out=s0)
        _polarization(halves, s0, cube[ci], p)
    return np.moveaxis(cube, (0, 1), (2, 3))
