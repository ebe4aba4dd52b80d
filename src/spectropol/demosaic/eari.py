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
   bilinearly (tent kernel for R, B; cross kernel for the G quincunx).  Only ``a`` and
   ``b + residual`` are upsampled 2x (with the angle's sub-cell phase) to give
   ``I = a G + b + r`` at full resolution; it reproduces every raw sample exactly.
3. **Polarization-aware step** per colour.  The four estimates give the pair sums
   ``A = I0 + I90``, ``B = I45 + I135`` (Malus: A = B = S0) and the normalised Stokes
   ``s1 = (I0 - I90) / A``, ``s2 = (I45 - I135) / B`` and the pair imbalance
   ``d = (A - B) / (A + B)``.  These ratios carry no shading or texture, only polarization
   (and, for d, sensor-level angle gain differences, kept for the flat-field), so s1 and s2 are
   smoothed by a guided filter steered by the sharp ``S0 = (A + B) / 2`` (fast guided filter:
   statistics at half resolution, coefficients upsampled), and d by a box filter.  The guided
   filter is noise-adaptive: a wide (``pol_radius``) and a narrow (``pol_radius_min``) filter
   are blended by a Wiener-like weight, so flat polarization is averaged widely while true
   polarization edges, detected as structure above the local noise, stay sharp.  Edges of S0
   stay sharp while the noise and the per-angle interpolation phase errors that create false
   polarization at edges are averaged out; the channels are rebuilt as
   ``I0 = S0 (1 + d) (1 + s1) / 2`` etc.

Everything is float32 OpenCV box / separable filters; a constant image is reproduced exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..constants import ANGLES_DEG, COLOURS
from ..layouts import Layout
from ._grid import BORDER, angle_offset, box, colour_masks, interpolate, upsample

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


def _line_mean(img: np.ndarray, r: int, horizontal: bool) -> np.ndarray:
    k = (2 * r + 1, 1) if horizontal else (1, 2 * r + 1)
    return cv2.boxFilter(img, cv2.CV_32F, k, normalize=True, borderType=BORDER)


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
        m = np.stack([[_line_mean(ph[i, j], r, horizontal) for j in range(4)] for i in range(4)])
        lm = np.stack([[_line_mean(lph[i, j], r, horizontal) for j in range(4)] for i in range(4)])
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


def residual_interpolation(
    raw: np.ndarray, guide: np.ndarray, layout: Layout, p: EariParams
) -> np.ndarray:
    """Guided residual interpolation of every channel, channel-first (3, 4, H, W) float32."""
    shape = raw.shape
    out = np.empty((len(COLOURS), len(ANGLES_DEG), *shape), dtype=np.float32)
    masks = counts = None
    for ai, angle in enumerate(ANGLES_DEG):
        off = angle_offset(layout, angle)
        cell = np.ascontiguousarray(raw[off[0] :: 2, off[1] :: 2])
        gcell = np.ascontiguousarray(guide[off[0] :: 2, off[1] :: 2])
        if masks is None:
            masks = colour_masks(layout, cell.shape)
            counts = [box(m, p.gf_radius) for m in masks]
        for ci, colour in enumerate(COLOURS):
            a, b = _guided_on_cells(cell, gcell, masks[ci], counts[ci], p)
            resid = masks[ci] * (cell - a * gcell - b)
            b += interpolate(resid, masks[ci], quincunx=colour == "G")
            plane = out[ci, ai]
            np.multiply(upsample(a, off, shape), guide, out=plane)
            plane += upsample(b, off, shape)
            np.maximum(plane, 0, out=plane)
    return out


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
    s0: np.ndarray, g: np.ndarray, stats: dict, ratio: np.ndarray, p: EariParams
) -> np.ndarray:
    """Noise-adaptive guided filter of one ratio image steered by ``s0`` (half-res stats).

    Two guided filters (radius ``pol_radius_min`` and ``pol_radius``) are blended per pixel
    by a Wiener-like weight ``w = max(E - kappa v / n, 0) / E``: ``E`` the local energy of
    ``f_small - f_big``, ``v / n`` the noise of ``f_small`` (``v`` the local variance of the
    ratio about it, ``n`` its window size).
    """
    r, r_small = p.pol_radius, p.pol_radius_min
    q = _half(ratio)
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


def polarization_step(cube: np.ndarray, p: EariParams) -> np.ndarray:
    """Smooth s1, s2 (adaptive, guided by S0) and the pair imbalance (box), in place on
    the channel-first cube (3, 4, H, W)."""
    for planes in cube:
        i0, i45, i90, i135 = planes
        pa = np.maximum(i0 + i90, _TINY)
        pb = np.maximum(i45 + i135, _TINY)
        s1 = _clip1(np.divide(i0 - i90, pa))
        s2 = _clip1(np.divide(i45 - i135, pb))
        s0 = pa + pb
        imbalance = _half(np.divide(pa - pb, s0))
        s0 *= 0.5
        g = _half(s0)
        stats = {}
        for rad in (p.pol_radius_min, p.pol_radius):
            mg = box(g, rad)
            stats[rad] = (mg, box(g * g, rad) - mg * mg + np.float32(p.pol_eps))
        f1 = _smooth_ratio(s0, g, stats, s1, p)
        f2 = _smooth_ratio(s0, g, stats, s2, p)
        f3 = _full(box(imbalance, p.pol_radius), s0.shape)
        # pair sums A = S0 (1 + d), B = S0 (1 - d); halves of each pair from s1, s2
        np.multiply(s0, 1 + f3, out=pa)
        np.multiply(s0, 1 - f3, out=pb)
        pa *= 0.5
        pb *= 0.5
        np.multiply(pa, 1 + f1, out=i0)
        np.multiply(pa, 1 - f1, out=i90)
        np.multiply(pb, 1 + f2, out=i45)
        np.multiply(pb, 1 - f2, out=i135)
    return cube


def eari(raw: np.ndarray, layout: Layout, params: EariParams | None = None) -> np.ndarray:
    """Demosaic a float32 mosaic (H, W), full-scale units, into (H, W, 3, 4) by EARI.

    Returns a view of a channel-first buffer (each (colour, angle) plane contiguous).
    """
    p = params or EariParams()
    guide = intensity_guide(raw, p)
    cube = residual_interpolation(raw, guide, layout, p)
    del guide
    polarization_step(cube, p)
    return np.moveaxis(cube, (0, 1), (2, 3))
