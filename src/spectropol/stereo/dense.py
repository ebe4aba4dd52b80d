"""``census`` disparity: all-channel census SGM, left-right occlusion labels, complete filling.

1. Features (each view, at the matching scale ``s`` of
   :func:`spectropol.stereo.disparity.matching_scale`) from all 12 colour x angle channels of the
   rectified cube: each colour's mean over the four angles, its Gaussian-gradient magnitude
   (sign-free: an edge whose contrast flips between the filters keeps its place and shape), and
   the linear Stokes differences I0 - I90, I45 - I135 of the colours' sum (polarization depends
   on geometry, not on the filter).
2. Cost (:mod:`spectropol.stereo.sgm`): per feature channel the Hamming distance ``h`` of 5 x 5
   census codes whose comparisons need ``CENSUS_EPS`` noise sigmas (invariant to any monotone
   gain/offset per channel; flat regions give flat costs instead of matched noise), taken as
   ``min(h, 24 - h + FLIP_PENALTY)`` (a channel with inverted contrast still matches, at a
   penalty), summed over channels, averaged over a 5 x 5 box; the whole calibrated search
   range; 8-path semi-global aggregation with P2 lowered across edges of the left image.
3. Left-right check on the same aggregated volume (the right view's winner
   ``argmin_d S(x_r + d, d)``): a left pixel is *matched* when both agree within ``lr_tol`` px
   and its peak ratio (``PEAK_SCALE`` x (1 - best / second best cost > 1 px away)) reaches
   ``peak_min`` (flat regions have flat census costs, so a low ratio).  An
   inconsistent pixel is *occluded* when the right pixel it points at belongs to a nearer
   surface (right disparity larger by > ``lr_tol``) or falls outside the right image; the rest
   (inconsistent, unsure or flat) is *interpolated*.
4. Filling (:mod:`spectropol.stereo.fill`): occluded pixels take the background-side (smaller)
   neighbouring disparity along the row; inconsistent and unsure pixels the edge-aware harmonic
   fill of the rest (plane-exact where the guide is flat, held back at intensity edges).
5. When ``refine_to`` < ``s`` (full-size frames: ``s`` = 4): the same matching at ``s / 2`` ...
   ``refine_to`` in a band of ``+-band`` px around the upsampled disparity, labels and filling
   redone at each scale; then edge-aware upsampling to full resolution
   (:func:`spectropol.stereo.fill.upsample_edges`).

Returns disparity (px, finite everywhere), a label (0 matched, 1 interpolated, 2 occluded: the
first three :data:`spectropol.stereo.fuse.FUSION_FLAGS`) and a confidence in [0, 1] (matched:
the peak ratio; interpolated: 0.3 x exp(-distance to the nearest matched pixel / 20 px);
occluded: 0.2).

Measured (``python benchmarks/bench_stereo.py --size small --methods sgbm census robust``, one
run, load ~24 on 2 cores): dense score specular / depths / flip / texture 8.7 / 57.1 / 64.1 /
80.1 % (sgbm 11.5 / 20.5 / 24.6 / 84.6, ``robust`` completed by ``fuse`` 13.1 / 62.4 / 68.7 /
86.9), matched bad-2px 86.8 / 23.5 / 18.3 / 7.7 %, 60-117 s per pair (``robust`` 9-17 s), so
``robust`` stays the default.  The specular scene's textureless backdrop and glossy spheres
remain unsolved (matched at wrong depths with high peak ratios).  Tried: coarse-to-fine from
``s`` x 2 with the full range only there (periodic wood texture aliases by one period at the
coarse scale on every pixel: texture bad-2px 60 %); ``FLIP_PENALTY`` 24 (= no sign-free
matching: flip -0.7, texture -1.2 dense); stronger P1/P2 (0.3/3 -> 0.5/6 per bit: texture
bad-2px 24 -> 20 %; 0.2/2 at the small size: dense -4 .. -8 on depths, flip, texture); a
2-noise-sigma census threshold (no change on the specular backdrop); a local-texture test for
*matched* (noise from the Laplacian's MAD overestimates the noise of fine textures: textured
planes lost every matched pixel).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .fill import background_fill, harmonic_fill, upsample_edges
from .sgm import aggregate, box_sum, census_codes, hamming_volume, right_winner, winner

MATCHED, INTERPOLATED, OCCLUDED = 0, 1, 2


@dataclass
class DenseDisparity:
    """Disparity (H, W) float32 px, label (H, W) uint8 and confidence (H, W) float32 [0, 1]."""

    disparity: np.ndarray
    label: np.ndarray
    confidence: np.ndarray


def _fill_nan(img: np.ndarray) -> np.ndarray:
    bad = ~np.isfinite(img)
    if not bad.any():
        return img
    w = cv2.GaussianBlur((~bad).astype(np.float32), (0, 0), 3.0)
    v = cv2.GaussianBlur(np.where(bad, 0, img).astype(np.float32), (0, 0), 3.0)
    return np.where(bad, v / np.maximum(w, 1e-6), img).astype(np.float32)


def reduce(cube: np.ndarray, s: int) -> np.ndarray:
    """Area reduction (H, W, C) by ``s``, NaN-tolerant (NaN -> smoothed neighbours)."""
    cube = np.asarray(cube, np.float32)
    if cube.ndim == 2:
        cube = cube[..., None]
    out = np.stack([_fill_nan(cube[..., c]) for c in range(cube.shape[2])], -1)
    if s == 1:
        return out
    h, w = out.shape[:2]
    res = cv2.resize(out, (w // s, h // s), interpolation=cv2.INTER_AREA)
    return res.reshape(h // s, w // s, -1)


def features(cube: np.ndarray, colours: int, angles: int) -> np.ndarray:
    """Matching features (H, W, F) of a cube (H, W, colours * angles) (colour-major): each
    colour's mean over the angles, its Gaussian-gradient magnitude, and with 4 angles the
    linear Stokes differences I0 - I90 and I45 - I135 of the colours' sum."""
    c4 = cube.reshape(cube.shape[0], cube.shape[1], colours, angles)
    means = c4.mean(-1)
    out = [means[..., c] for c in range(colours)]
    for c in range(colours):
        m = cv2.GaussianBlur(means[..., c], (0, 0), 1.0)
        gx = cv2.Sobel(m, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(m, cv2.CV_32F, 0, 1, ksize=3)
        out.append(np.sqrt(gx * gx + gy * gy))
    if angles == 4:
        tot = c4.sum(2)
        out += [tot[..., 0] - tot[..., 2], tot[..., 1] - tot[..., 3]]
    return np.ascontiguousarray(np.stack(out, -1), np.float32)


def noise_sigma(img: np.ndarray) -> float:
    """Robust noise estimate: MAD of the 3x3 Laplacian, scaled to one pixel's std."""
    lap = cv2.Laplacian(np.ascontiguousarray(img, np.float32), cv2.CV_32F)
    return float(1.4826 * np.median(np.abs(lap)) / np.sqrt(20.0)) + 1e-12


def _guide(cube: np.ndarray) -> np.ndarray:
    """Grey guide of a cube in noise units / ``GUIDE_STEP`` (P2 and fill weights)."""
    g = cube.mean(-1)
    return (g / (GUIDE_STEP * noise_sigma(g))).astype(np.float32)


FLIP_PENALTY = 6
"""Census bits (of 24) charged for matching a channel with inverted contrast."""

GUIDE_STEP = 32.0
"""Guide unit (noise sigmas): a step of this size halves P2."""

PEAK_SCALE = 4.0
"""Confidence of a match = PEAK_SCALE x (1 - best / second-best aggregated cost), clipped."""

CENSUS_EPS = 2.0
"""Census comparison threshold, in noise sigmas of each feature channel and view."""

BOX_RADIUS = 2
"""Census costs are averaged over a (2 r + 1)^2 box before aggregation (noise robustness)."""


def _match(
    fl: np.ndarray,
    fr: np.ndarray,
    d0: np.ndarray,
    n: int,
    guide: np.ndarray,
    p1: float,
    p2: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Left disparity, LR-confirmed-ness input (right disparity), best and second cost."""
    eps_l = np.array([noise_sigma(fl[..., c]) for c in range(fl.shape[2])]) * CENSUS_EPS
    eps_r = np.array([noise_sigma(fr[..., c]) for c in range(fr.shape[2])]) * CENSUS_EPS
    cl, cr = census_codes(fl, eps_l), census_codes(fr, eps_r)
    bits = fl.shape[2] * 24
    vol = hamming_volume(cl, cr, d0, n, bits // 2, 24, FLIP_PENALTY)
    del cl, cr
    if BOX_RADIUS:
        vol = box_sum(vol, BOX_RADIUS)
    agg = aggregate(vol, d0, guide, int(p1 * bits), int(p2 * bits))
    del vol
    dl, best, second = winner(agg, d0, 1)
    dr = right_winner(agg, d0)
    return dl, dr, best, second


def _lr(dl: np.ndarray, dr: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(consistent, occluded) masks of the left disparity against the right one."""
    h, w = dl.shape
    xr = np.rint(np.arange(w)[None, :] - dl).astype(np.int64)
    inside = (xr >= 0) & (xr < w)
    back = np.take_along_axis(dr, np.clip(xr, 0, w - 1), axis=1)
    back = np.where(inside, back, np.nan)
    ok = np.abs(back - dl) <= tol
    occluded = ~ok & (~inside | (back > dl + tol))
    return ok, occluded


def _level(
    fl: np.ndarray,
    fr: np.ndarray,
    d0: np.ndarray,
    n: int,
    colours: int,
    p1: float,
    p2: float,
    lr_tol: float,
    fill_sigma: float,
    peak_min: float,
    refill_unsure: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One scale: match in [d0, d0 + n), label (module doc, step 3) and fill (step 4)."""
    guide = _guide(fl[..., :colours])
    dl, dr, best, second = _match(fl, fr, d0, n, guide, p1, p2)
    ok, occ = _lr(dl, dr, lr_tol)
    peak = np.clip(PEAK_SCALE * (1.0 - best / np.maximum(second, 1.0)), 0, 1)
    sure = peak >= peak_min
    matched = ok & sure
    label = np.full(dl.shape, INTERPOLATED, np.uint8)
    label[matched] = MATCHED
    label[occ] = OCCLUDED
    conf = np.where(matched, peak, 0)
    d = np.where(ok & (sure | ~refill_unsure), dl, np.nan).astype(np.float32)
    d = background_fill(d, occ)
    d = harmonic_fill(d, ~np.isfinite(d), guide, fill_sigma)
    return d, label, conf.astype(np.float32)


def dense_disparity(
    left: np.ndarray,
    right: np.ndarray,
    *,
    search: tuple[float, float],
    scale: int,
    p1: float = 0.5,
    p2: float = 6.0,
    lr_tol: float = 1.0,
    band: int = 3,
    refine_to: int = 2,
    fill_sigma: float = 1.0,
    peak_min: float = 0.1,
    refill_unsure: bool = True,
) -> DenseDisparity:
    """Complete disparity of a rectified pair of cubes (H, W, colours, angles) or grey (H, W).

    ``search`` (min, max) px at full resolution; ``scale`` the coarse matching reduction (power
    of 2); ``p1``, ``p2`` the SGM penalties per census bit; ``lr_tol`` px at each scale;
    ``refine_to`` the finest scale matched (in a band of ``+-band`` px; 1 = full resolution).
    """
    left = np.asarray(left, np.float32)
    right = np.asarray(right, np.float32)
    if left.ndim == 2:
        left, right = left[..., None, None], right[..., None, None]
    colours, angles = left.shape[2:]
    h0, w0 = left.shape[:2]
    left = left.reshape(h0, w0, -1)
    right = right.reshape(h0, w0, -1)
    s = scale
    opts = (colours, p1, p2, lr_tol, fill_sigma, peak_min, refill_unsure)
    fl = features(reduce(left, s), colours, angles)
    fr = features(reduce(right, s), colours, angles)
    h, w = fl.shape[:2]
    d_lo = int(np.floor(search[0] / s))
    n = int(np.ceil(search[1] / s)) - d_lo + 2
    d, label, conf = _level(fl, fr, np.full((h, w), d_lo, np.int32), n, *opts)
    while s > refine_to:
        s //= 2
        fl = features(reduce(left, s), colours, angles)
        fr = features(reduce(right, s), colours, angles)
        h2, w2 = fl.shape[:2]
        up = cv2.resize(d, (w2, h2), interpolation=cv2.INTER_NEAREST) * 2
        d0 = (np.rint(up).astype(np.int32) - band).astype(np.int32)
        d, label, conf = _level(fl, fr, d0, 2 * band + 1, *opts)
    if s > 1:
        grey = _fill_nan(left.mean(-1))
        small = cv2.resize(grey, (d.shape[1], d.shape[0]), interpolation=cv2.INTER_AREA)
        d = upsample_edges(d, grey, small, s)
        size = (w0, h0)
        label = cv2.resize(label, size, interpolation=cv2.INTER_NEAREST)
        conf = cv2.resize(conf, size, interpolation=cv2.INTER_LINEAR)
    if d.shape != (h0, w0):  # odd sizes: pad the last rows / columns
        d = cv2.copyMakeBorder(d, 0, h0 - d.shape[0], 0, w0 - d.shape[1], cv2.BORDER_REPLICATE)
        label = cv2.copyMakeBorder(
            label, 0, h0 - label.shape[0], 0, w0 - label.shape[1], cv2.BORDER_REPLICATE
        )
        conf = cv2.copyMakeBorder(
            conf, 0, h0 - conf.shape[0], 0, w0 - conf.shape[1], cv2.BORDER_REPLICATE
        )
    dist = cv2.distanceTransform((label != MATCHED).astype(np.uint8), cv2.DIST_L2, 3)
    conf = np.where(label == INTERPOLATED, 0.3 * np.exp(-dist / 20.0), conf)
    conf = np.where(label == OCCLUDED, 0.2, conf)
    return DenseDisparity(d.astype(np.float32), label, np.clip(conf, 0, 1).astype(np.float32))
