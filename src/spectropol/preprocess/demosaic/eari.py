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
   the channel's own sample grid.  R and B: the samples of one (colour, angle) form a plain
   pitch-4 lattice ``raw[oy::4, ox::4]`` (1/16 of the pixels); on it, box means over
   (2R+1)^2 samples of the samples and of the guide at the samples give
   ``a = cov(G, p) / (var(G) + eps)``, ``b = mean(p) - a mean(G)`` (then box-averaged), and
   every sample keeps its residual ``p - (a G + b)`` in ``b``.  G: the samples of one angle
   form a quincunx on the angle's half-resolution *cell grid* ``raw[ay::2, ax::2]`` (a Bayer
   of cells); the same statistics are masked box means there, and the residuals are
   interpolated bilinearly (cross kernel) between the samples.  The coefficients ``a`` and
   ``b + residual`` of every channel are then resampled bilinearly, with their sub-pixel
   phase, onto the common half-resolution grid of cell centres; there the per-angle estimates
   ``a G' + b`` (``G'`` the guide's 2x2 mean) feed step 3, and the sums over the four angles
   give the sharp full-resolution ``S0 = (sum(a) G + sum(b)) / 2`` (one 2x upsampling of the
   two sums per colour, applied to the full-resolution guide).
3. **Polarization-aware step** per colour.  From the half-resolution estimates: the pair sums
   ``A = I0 + I90``, ``B = I45 + I135`` (Malus: A = B = S0), the normalised Stokes
   ``s1 = (I0 - I90) / A``, ``s2 = (I45 - I135) / B`` and the pair imbalance
   ``d = (A - B) / (A + B)``.  These ratios carry no shading or texture, only polarization
   (and, for d, sensor-level angle gain differences, kept for the flat-field), so s1 and s2
   are smoothed by a guided filter steered by the half-resolution S0, and d by a box filter.
   The guided filter is noise-adaptive: a wide filter (``pol_radius``, statistics at quarter
   resolution, coefficients upsampled) and a narrow one (``pol_radius_min``, half resolution)
   are blended by one Wiener-like weight shared by s1 and s2, so flat polarization is
   averaged widely while true polarization edges, detected as structure above the local
   noise, stay sharp.  This removes the noise and the per-angle interpolation phase errors
   that create false polarization at edges.  The channels are the full-resolution S0 times
   modulation factors formed at half resolution and upsampled bilinearly:
   ``I0 = S0 (1 + d) (1 + s1) / 2``, ``I90 = S0 (1 + d) (1 - s1) / 2``,
   ``I45 = S0 (1 - d) (1 + s2) / 2``, ``I135 = S0 (1 - d) (1 - s2) / 2``, written straight into
   the channel-first output buffer.

Everything is float32 OpenCV box / separable filters; a constant image is reproduced exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...core.constants import ANGLES_DEG, COLOURS
from ...core.layouts import Layout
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
    gf_radius_lattice: int = 1
    """Guided-filter radius of R and B on their pitch-4 lattice (1: 3x3 samples = 12x12 px)."""
    gf_eps: float = 1e-4
    """Guided-filter regularisation (full scale^2)."""
    pol_radius: int = 2
    """Wide polarization guided-filter radius at quarter resolution (2: 5x5 = 20x20 px)."""
    pol_radius_min: int = 1
    """Radius at half resolution (1: 6x6 px) of the edge-keeping polarization filter blended in
    where structure shows."""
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
    pad = np.empty((h + 4, w + 4), np.float32)
    pad[2:-2, 2:-2] = img
    pad[:2, 2:-2], pad[-2:, 2:-2] = img[2:4], img[h - 4 : h - 2]  # rows -2, -1; h, h + 1
    pad[:, :2], pad[:, -2:] = pad[:, 4:6], pad[:, w - 2 : w]  # the same for the columns
    return cv2.sepFilter2D(pad, cv2.CV_32F, _PPI, _PPI, borderType=BORDER)[2:-2, 2:-2]


def intensity_guide(raw: np.ndarray, p: EariParams) -> np.ndarray:
    """Full-resolution intensity guide (H, W) float32 from a mosaic in full-scale units."""
    low = _ppi(raw)
    ph, lph = _phases(raw), _phases(low)
    r = p.gain_radius
    gains = []
    for horizontal in (True, False):
        m, lm = _line_mean(ph, r, horizontal), _line_mean(lph, r, horizontal)
        lm += _TINY
        m += _TINY
        gains.append(np.divide(lm, m, out=m))
    lum = lph.mean(axis=(0, 1))
    # gradient across each estimation direction, on the lattice (4 px per step)
    grad_x = box(np.abs(cv2.sepFilter2D(lum, cv2.CV_32F, _DIFF, _ONE, borderType=BORDER)), 1)
    grad_y = box(np.abs(cv2.sepFilter2D(lum, cv2.CV_32F, _ONE, _DIFF, borderType=BORDER)), 1)
    w_h = 1.0 / (grad_x + 1e-3) ** 2
    w_v = 1.0 / (grad_y + 1e-3) ** 2
    g_h, g_v = gains
    # gain = (w_h g_h + w_v g_v) / (w_h + w_v) = g_v + w_h / (w_h + w_v) (g_h - g_v)
    diff = g_h - g_v
    gain = diff * (w_h / (w_h + w_v))
    gain += g_v
    gain *= ph
    balanced = _unphases(gain)
    g_h += g_v
    diff /= g_h
    diff *= diff
    diff *= np.float32(1 / p.detail_tau**2)
    diff += 1
    conf = cv2.erode(_unphases(np.reciprocal(diff, out=diff)), np.ones((3, 3), np.uint8))
    detail = balanced - _ppi(balanced)
    detail *= conf
    detail *= np.float32(p.detail)
    detail += low
    return detail


def _guided(
    p_: np.ndarray, g: np.ndarray, r: int, eps: float, mask=None, count=None
) -> tuple[np.ndarray, np.ndarray]:
    """Guided-filter coefficients ``a`` and ``b + residual`` of the samples ``p_`` of one channel.

    Without ``mask`` the images are the channel's own lattice (every pixel a sample) and the
    residual at each sample is kept as is; with ``mask`` (the G quincunx on the cell grid) the
    box means are masked (``count`` the box mean of the mask) and the residuals are
    interpolated bilinearly between the samples.
    """
    if mask is None:
        gp = g * p_
        mg, mp, mgg, mgp = box(g, r), box(p_, r), box(g * g, r), box(gp, r)
    else:
        mg_ = mask * g
        mg, mp = box(mg_, r) / count, box(mask * p_, r) / count
        mgg, mgp = box(mg_ * g, r) / count, box(mg_ * p_, r) / count
    a = (mgp - mg * mp) / (mgg - mg * mg + np.float32(eps))
    b = mp - a * mg
    a, b = box(a, r), box(b, r)
    res = p_ - a * g - b
    if mask is None:
        return a, b + res
    return a, b + interpolate(mask * res, mask, quincunx=True)


def _colour_estimates(
    raw: np.ndarray,
    guide: np.ndarray,
    guide_c: np.ndarray,
    layout: Layout,
    colour: str,
    p: EariParams,
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Residual interpolation of the four angles of one colour on their own sample grids.

    Returns, on the common half-resolution grid of cell centres, the sums over angles of the
    guided-filter slopes ``a`` and offsets ``b + residual`` (for S0 at full resolution) and
    the four dense per-angle estimates ``a G + b`` (for the polarization ratios).
    """
    shape = guide_c.shape
    sum_a = np.zeros(shape, np.float32)
    sum_b = np.zeros(shape, np.float32)
    halves = []
    cells = [(cy, cx) for cy in range(2) for cx in range(2) if layout.colours[cy][cx] == colour]
    if colour == "G":
        mask = colour_masks(layout, shape)[COLOURS.index("G")]
        count = box(mask, p.gf_radius)
    for angle in ANGLES_DEG:
        ay, ax = angle_offset(layout, angle)
        if colour == "G":  # quincunx: masked statistics on the angle's cell grid (pitch 2)
            a, b = _guided(
                np.ascontiguousarray(raw[ay::2, ax::2]),
                np.ascontiguousarray(guide[ay::2, ax::2]),
                p.gf_radius,
                p.gf_eps,
                mask,
                count,
            )
            origin, pitch = (ay, ax), 2
        else:  # R, B: the channel's own pitch-4 lattice
            ((cy, cx),) = cells
            origin, pitch = (2 * cy + ay, 2 * cx + ax), 4
            sl = (slice(origin[0], None, 4), slice(origin[1], None, 4))
            a, b = _guided(
                np.ascontiguousarray(raw[sl]),
                np.ascontiguousarray(guide[sl]),
                p.gf_radius_lattice,
                p.gf_eps,
            )
        a = to_centres(a, origin, pitch, shape)
        b = to_centres(b, origin, pitch, shape)
        sum_a += a
        sum_b += b
        est = a * guide_c
        est += b
        halves.append(np.maximum(est, 0, out=est))
    return sum_a, sum_b, halves


def _half(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    return cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)


def _full(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return cv2.resize(img, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def _gf_coeffs(
    g: np.ndarray, mg: np.ndarray, var: np.ndarray, q: np.ndarray, r: int
) -> tuple[np.ndarray, np.ndarray]:
    """Box-averaged guided-filter coefficients of the planes ``q`` (2, h, w) steered by ``g``
    (h, w) with ``mg = box(g)`` and ``var = box(g^2) - mg^2 + eps``."""
    mq = np.stack([box(x, r) for x in q])
    a = np.stack([box(g * x, r) for x in q])
    a -= mg * mq
    a /= var
    mq -= a * mg
    return np.stack([box(x, r) for x in a]), np.stack([box(x, r) for x in mq])


def _stats(g: np.ndarray, r: int, eps: float) -> tuple[np.ndarray, np.ndarray]:
    mg = box(g, r)
    return mg, box(g * g, r) - mg * mg + np.float32(eps)


def _smooth_ratios(g: np.ndarray, q: np.ndarray, p: EariParams) -> np.ndarray:
    """Noise-adaptive guided filter of the half-resolution ratio planes ``q`` (2, h, w), guide
    ``g`` (S0 at half resolution).

    Two guided filters are blended per pixel by one Wiener-like weight for both ratios,
    ``w = max(E - kappa v / n, 0) / E``: ``E`` the local energy of ``f_small - f_big``, ``v / n``
    the noise of ``f_small`` (``v`` the local variance of the ratios about it, ``n`` its window
    size).  The wide filter runs at quarter resolution (its coefficients are smooth).
    """
    shape = g.shape
    r, r_small = p.pol_radius, p.pol_radius_min
    gq = _half(g)
    a_b, b_b = _gf_coeffs(gq, *_stats(gq, r, p.pol_eps), np.stack([_half(x) for x in q]), r)
    f_b = np.stack([_full(a, shape) * g + _full(b, shape) for a, b in zip(a_b, b_b, strict=True)])
    a_s, b_s = _gf_coeffs(g, *_stats(g, r_small, p.pol_eps), q, r_small)
    f_s = a_s * g
    f_s += b_s
    res = q - f_s
    res *= res
    f_s -= f_b  # f_small - f_big
    noise = box(res[0] + res[1], r) * np.float32(p.pol_kappa / (2 * r_small + 1) ** 2)
    diff2 = f_s * f_s
    energy = box(diff2[0] + diff2[1], r_small)
    wt = np.maximum(energy - noise, 0) / (energy + np.float32(1e-12))
    f_s *= wt
    f_s += f_b
    return f_s


def _clip1(x: np.ndarray) -> np.ndarray:
    np.maximum(x, -1, out=x)
    return np.minimum(x, 1, out=x)


def _polarization(halves: list[np.ndarray], s0: np.ndarray, out: np.ndarray, p: EariParams) -> None:
    """Smooth s1, s2 (adaptive, guided by S0) and the pair imbalance (box) of one colour at half
    resolution and write its four full-resolution channels ``S0 m_k`` into ``out`` (4, H, W)."""
    h0, h45, h90, h135 = halves
    pa_h = np.maximum(h0 + h90, _TINY)
    pb_h = np.maximum(h45 + h135, _TINY)
    q = np.empty((2, *pa_h.shape), np.float32)
    np.divide(h0 - h90, pa_h, out=q[0])
    np.divide(h45 - h135, pb_h, out=q[1])
    _clip1(q)
    g = 0.5 * (pa_h + pb_h)  # S0 at half resolution
    imbalance = (pa_h - pb_h) / (pa_h + pb_h)
    f = _clip1(_smooth_ratios(g, q, p))
    f1, f2 = f
    d = box(imbalance, p.pol_radius)
    hp = 0.5 * (1 + d)
    hm = 0.5 * (1 - d)
    mods = (hp * (1 + f1), hm * (1 + f2), hp * (1 - f1), hm * (1 - f2))
    h, w = s0.shape
    for k, m in enumerate(mods):
        cv2.resize(m, (w, h), dst=out[k], interpolation=cv2.INTER_LINEAR)
        cv2.multiply(out[k], s0, dst=out[k])


def eari(raw: np.ndarray, layout: Layout, params: EariParams | None = None) -> np.ndarray:
    """Demosaic a float32 mosaic (H, W), full-scale units, into (H, W, 3, 4) by EARI.

    Returns a view of a channel-first buffer (each (colour, angle) plane contiguous).
    """
    p = params or EariParams()
    shape = raw.shape
    guide = intensity_guide(raw, p)
    guide_c = _half(guide)
    cube = np.empty((len(COLOURS), len(ANGLES_DEG), *shape), dtype=np.float32)
    for ci, colour in enumerate(COLOURS):
        sum_a, sum_b, halves = _colour_estimates(raw, guide, guide_c, layout, colour, p)
        s0 = _full(sum_a, shape)  # S0 = (sum_a G + sum_b) / 2 at full resolution
        s0 *= guide
        s0 += _full(sum_b, shape)
        s0 *= 0.5
        np.maximum(s0, _TINY, out=s0)
        _polarization(halves, s0, cube[ci], p)
    return np.moveaxis(cube, (0, 1), (2, 3))
