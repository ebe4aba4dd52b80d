"""Disparity on a rectified pair: OpenCV SGBM (baseline) and a spectrally robust default.

Both methods match at a reduced resolution when the search range is wide (a power-of-two factor
``s`` keeping the range <= ``MAX_RANGE_PX`` at the matching scale; full-size frames of this rig
match at s = 4) and return full-resolution disparity (px, float32, NaN = unknown),
``d = x_left - x_right``.

``sgbm`` - the method's semi-global matching on the grey (G 0 deg) images stretched to 8 bit,
OpenCV's own uniqueness, left-right (``disp12MaxDiff``) and speckle checks, upsampled bilinearly.

``robust`` (default) - several SGBM passes on inputs with different invariances, strict
confidence tests, photo-consistency arbitration and edge-anchored filling
(:mod:`spectropol.stereo.fill`):

1. passes (``passes``, in order; each fills only the pixels the earlier ones left unknown):
   ``raw`` - the grey image with the stronger ``smooth``; ``eq`` - histogram-equalised grey
   levels (ranks: monotone gain, offset and gamma differences between the filters vanish),
   ``|n|`` and ``|grad I|``; ``free`` - only sign-free channels (``|n|``, ``|grad I|`` twice),
   for regions whose contrast is inverted as a whole; ``base`` - the grey image with the
   baseline's smoothness (``BASE_SMOOTH``; most precise where both filters see the same
   contrast), kept in flat regions too where it ``agrees`` within ``lr_tol_px + 1`` px with the
   local mean of the disparities already known.  ``n`` is the locally normalised image
   ``(I - mean_9) / (std_9 + median std)``; ``|n|`` and the gradient magnitude keep an edge's
   place and strength when its contrast flips;
2. every pass runs left->right and right->left (mirrored images; ``smooth`` = P1, P2 per channel
   and block pixel) and keeps a pixel only when the two agree within ``lr_tol_px``.  With
   ``phases`` = 2 (and ``s`` even) it also matches against the right view shifted by s/2 whole
   full-resolution px (half a matching px) and averages the two estimates where they agree
   within ``phase_tol``: SGBM's parabolic sub-pixel values lock towards whole matching pixels
   (errors up to ~1 px at full size for quarter-pixel fractions), and the half-pixel-shifted
   match has the opposite bias;
3. a pixel of the ``raw``, ``eq`` and ``free`` passes is kept only if its 7 x 7 local std
   exceeds ``texture_snr`` times the noise's 7 x 7 std (``noise``: the signal-free
   polarization residual :func:`polarization_residual`, reduced like the image; ``fuse``
   passes it) - flat-region matches are guesses.  Without ``noise`` the MAD of the Laplacian
   stands in; it underestimates demosaicked noise (measured on the specular scene at the small
   size: 1.7e-4 against a residual std of 4e-4..1.3e-3), so 76 % of that scene's textureless
   backdrop passed as textured and was "matched" (wrongly: robust's matched bad-2px 79.9 % ->
   61.7 % with the residual, depths 19.0 -> 15.4, flip 15.6 -> 11.4 %);
4. at such textured pixels the confirmed ``base`` estimate replaces the kept one when they
   differ by > 1 px and ``base`` explains the pair better (``fill.adopt``: ZNCC over 7 x 7
   matching px >= ``adopt_zncc`` and above the kept value's ``|ZNCC|``) - the strong-smoothness
   passes propagate a neighbour's disparity into near-periodic texture;
5. speckles (connected blobs < ``speckle_px``) are removed; a run of unknown pixels along a row,
   then a column, is filled linearly only when both ends agree within ``fill_tol_px + 0.05 *
   run length`` (a smooth or slanted surface), never across an occlusion jump; runs up to
   ``max_fill_frac`` of the width are fillable, the rest stays NaN;
   then blobs that would hide, in the right view, more estimated farther pixels than they hold
   are dropped (``fill.drop_impossible_blobs``, uniqueness: one right pixel, one surface) - a
   periodic texture matched one period off passes the left-right check but not this (flip scene,
   small size: dense 75.4 -> 77.9 %); the row and column fills count as *interpolated*
   (:func:`disparity_and_matched`);
6. textured pixels still unknown, or filled or kept with a worse score, take the ``base``
   pass's own estimate (OpenCV's left-right check, as the baseline) under the same test - step 4
   after the fill;
7. upsampling to full resolution (``fill.upsample_edges``): bilinear on smooth surfaces, the
   neighbour of closest intensity across a depth jump (no ramp across an object's edge).

Why every method scores a few % on ``specular`` (diagnosed at the small size, issue 12): the
bench's truth is right - the true disparity warps the right view onto the left with the best
ZNCC at offset 0 on the wood table and the shadow edges, the search range (69-222 px) holds the
scene's 88-172 px, and no sign or crop offset is off.  64.5 % of the scored pixels are the
backdrop, a fronto-parallel wall (d = 88.1 px) whose 7 x 7 std (0.7e-3..1.7e-3) is the noise
level of the polarization residual (0.4e-3..1.3e-3): nothing to match, and its whole border
below is nearer objects, so any fill from its neighbours is foreground; the five glossy
uniform spheres (12 % more) show highlights matched at their virtual depth (ZNCC best at
-12 px) around a textureless interior.  On ``depths`` the uniform box faces and the glossy
sphere are the same case (textureless, bounded by depth edges).  The texture test's noise is
therefore the residual's, and unknown pixels are filled from the background side
(``fuse``, :func:`spectropol.stereo.fill.epipolar_fill`); the backdrop stays unsolved.

Measured (benchmarks/bench_stereo.py --size full, one run each; dense = share of non-occluded
pixels within 2 px, missing counted as bad). Without phases and steps 4, 6, 7 the default lost
on two scenes: specular 6.14 % vs sgbm 6.52 %, texture 81.98 vs 82.33 (flip bad-2px 21.1 %).
Why: the backdrops are 54-65 % of the scored pixels and on the specular scene textureless
(unrecoverable: the few edge matches bounding it are up to 2 matching px off); on the glossy
spheres both methods match reflections at their virtual depth; the losses against sgbm were
textured pixels where the strong-smoothness ``raw`` pass, claiming pixels first, was wrong and
``base`` right (~0.9 % of the scene), where the mirrored LR check rejected ``base``'s correct
matches in low-contrast shadow (~0.4 %), and pixel locking (median error of the correct pixels
-0.45 px on texture, +0.7 px on flip). Steps 2, 4, 6, 7 fix these: specular 6.84 %, depths 30.98
(28.59), flip 60.36 (58.52) at bad-2px 18.4 %, texture 82.82 %; bad-1px down by a third or more
(texture 24.5 -> 16.8 %, flip 59.8 -> 34.7 %); <= 3.4 s per pair. ``adopt_zncc``: without it
(any better score) specular 7.27, texture 83.12, but at the small size (no phases, noisier
matching-scale images) the flip scene lost 3 dense to wrong grey matches of moderate ZNCC
(0.6-0.9); 0.9 / 0.95 / 0.98 gave small-size flip bad-2px 16.2 / 15.6 / 15.4 % (sgbm/3 = 15.9)
and full-size specular 6.98 / 6.82 / 6.42 (sgbm 6.52).
Tried and dropped (same scenes, full-size screening of the matching-scale pipeline): SGBM on
locally normalised, rank or census-like inputs alone (amplify noise in flat regions); ZNCC
sub-pixel refinement at full or half resolution (9 x 9 .. 13 x 13 windows; noisier than SGBM's
own estimate even when started from the truth: 7 % bad-2px on texture); 4 phases instead of 2
(+0.03..0.35 dense, 8 more SGBM runs); a signal-dependent noise model for the texture test (no
gain, flip -7 dense); arbitration by ``|ZNCC|`` among all passes (``free``'s period-shifted
matches on the wood texture win on 7 x 7 .. 29 x 29 windows, texture -14 dense) or with a
grey+gradient score; a per-segment lower-envelope plane fill of textureless regions (RANSAC,
below-plane penalty; depths +14 dense but flip bad-2px 29-37 %, and the specular backdrop's
bounding matches are too imprecise to score); ``smooth`` (8, 64), (16, 64) or (12, 128) (each
lost 1-2 dense on flip or texture); ``base`` with OpenCV's LR check before the fill (flip -3
dense).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from .dense import DenseDisparity, dense_disparity
from .fill import adopt, agrees, drop_impossible_blobs, fill_holes, filter_speckles, upsample_edges

METHODS = ("census", "robust", "sgbm")
DEFAULT_METHOD = "robust"
MULTICHANNEL = ("census",)
"""Methods that match on every channel of the cubes (the others on the G 0 deg image)."""
MAX_RANGE_PX = 192
"""Largest disparity range (px) searched at the matching scale."""


def matching_scale(search: tuple[float, float], max_range: int = MAX_RANGE_PX) -> int:
    """Power-of-two reduction so that the search range fits ``max_range`` px."""
    span = max(float(search[1] - search[0]), 1.0)
    s = 1
    while span / s > max_range:
        s *= 2
    return s


def fill_nan(img: np.ndarray, sigma: float = 3.0) -> np.ndarray:
    """Replace NaN by a Gaussian-weighted mean of the valid neighbours (0 if none), float32."""
    img = np.asarray(img, np.float32)
    bad = ~np.isfinite(img)
    if not bad.any():
        return img
    w = cv2.GaussianBlur((~bad).astype(np.float32), (0, 0), sigma)
    v = cv2.GaussianBlur(np.where(bad, 0, img).astype(np.float32), (0, 0), sigma)
    filled = v / np.maximum(w, 1e-6)
    return np.where(bad, filled, img).astype(np.float32)


def downsample(img: np.ndarray, s: int) -> np.ndarray:
    """Area-average reduction by ``s`` (NaN-tolerant)."""
    img = fill_nan(img)
    if s == 1:
        return img
    h, w = img.shape[:2]
    return cv2.resize(img, (w // s, h // s), interpolation=cv2.INTER_AREA)


def to_uint8(img: np.ndarray, lo_pct: float = 0.5, hi_pct: float = 99.5) -> np.ndarray:
    """Percentile stretch to uint8 (per channel for (H, W, C))."""
    img = np.asarray(img, np.float32)
    sub = img[:: max(1, img.shape[0] // 256), :: max(1, img.shape[1] // 256)]
    lo, hi = np.percentile(sub, (lo_pct, hi_pct), axis=(0, 1))
    out = (img - lo) * (255.0 / np.maximum(hi - lo, 1e-12))
    return np.clip(out, 0, 255).astype(np.uint8)


def local_normalise(
    img: np.ndarray, window: int, floor: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """``(I - mean) / (std + floor * median(std))`` over a ``window`` box, and the local std.

    The floor keeps flat, noisy regions near 0 instead of amplifying their noise to unit size.
    """
    k = (window, window)
    mean = cv2.boxFilter(img, cv2.CV_32F, k)
    var = cv2.boxFilter(img * img, cv2.CV_32F, k) - mean * mean
    std = np.sqrt(np.maximum(var, 0))
    eps = floor * float(np.median(std)) + 1e-12
    return (img - mean) / (std + eps), std


def robust_features(img: np.ndarray, window: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """Two 3-channel uint8 matching images: (eq, |n|, |grad|) and the sign-free (|n|, |grad| x2).

    ``eq``: histogram-equalised grey levels (ranks: monotone gain, offset and gamma differences
    between the filters vanish).  ``|n|``: magnitude of the locally normalised image (noise floor
    = median local std).  ``|grad|``: Gaussian-gradient magnitude.  The last two are sign-free,
    so an edge or texture whose contrast flips between the filters keeps its shape.
    """
    eq = cv2.equalizeHist(to_uint8(img))
    n, _ = local_normalise(img, window, 1.0)
    mag, _ = local_normalise(np.abs(n), window, 1.0)
    mag8 = np.clip(mag * 50 + 128, 0, 255).astype(np.uint8)
    smooth = cv2.GaussianBlur(img, (0, 0), 1.0)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    edge = to_uint8(np.sqrt(gx * gx + gy * gy))
    return np.stack([eq, mag8, edge], -1), np.stack([mag8, edge, edge], -1)


def _features(img: np.ndarray) -> dict[str, np.ndarray]:
    """Matching inputs of one view per pass name (module doc, step 1)."""
    eq, free = robust_features(img)
    grey = to_uint8(img)
    return {"raw": grey, "eq": eq, "free": free, "base": grey}


def noise_sigma(img: np.ndarray) -> float:
    """Robust noise estimate: MAD of the 3x3 Laplacian, scaled to one pixel's std.

    Underestimates demosaicked noise (interpolation removes most of its high frequencies):
    prefer :func:`local_noise` of a zero-signal residual where the cube gives one.
    """
    lap = cv2.Laplacian(img, cv2.CV_32F)
    return float(1.4826 * np.median(np.abs(lap)) / np.sqrt(20.0)) + 1e-12


def polarization_residual(cube: np.ndarray, colour: int) -> np.ndarray:
    """``(I0 + I90 - I45 - I135) / 2`` (H, W) of one colour of a cube (H, W, colours, 4 angles).

    Zero for any light (I0 + I90 = I45 + I135 = S0), so it is pure noise with the variance of
    one angle channel (independent, equal noise per angle) and the same spatial correlation
    (the same demosaicking): a noise sample of e.g. the I0 image, signal-free.
    """
    c = cube[:, :, colour]
    return (0.5 * (c[..., 0] + c[..., 2] - c[..., 1] - c[..., 3])).astype(np.float32)


def local_std(img: np.ndarray, window: int = 7) -> np.ndarray:
    """Standard deviation of ``img`` (H, W) over ``window`` x ``window`` boxes."""
    k = (window, window)
    mean = cv2.boxFilter(img, cv2.CV_32F, k)
    return np.sqrt(np.maximum(cv2.boxFilter(img * img, cv2.CV_32F, k) - mean * mean, 0))


def local_noise(residual: np.ndarray, s: int, window: int = 7) -> float:
    """Median ``window``-box std of a noise-only ``residual`` after the matching reduction
    ``s``: the level a flat region's local std reaches from noise alone (same units)."""
    return float(np.median(local_std(downsample(residual, s), window))) + 1e-12


BASE_SMOOTH = (8, 32)
"""SGBM P1, P2 per channel and block pixel of the ``sgbm`` baseline (and the ``base`` pass)."""


def _sgbm(
    d_min: int, n_disp: int, block: int, channels: int, smooth: tuple[int, int]
) -> cv2.StereoSGBM:
    return cv2.StereoSGBM_create(
        minDisparity=d_min,
        numDisparities=n_disp,
        blockSize=block,
        P1=smooth[0] * channels * block * block,
        P2=smooth[1] * channels * block * block,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.StereoSGBM_MODE_SGBM_3WAY,
    )


def _range_at(search: tuple[float, float], s: int) -> tuple[int, int]:
    d_min = int(np.floor(search[0] / s))
    n_disp = int(np.ceil((search[1] / s - d_min + 1) / 16.0)) * 16
    return d_min, n_disp


def _to_float(raw: np.ndarray, d_min: int) -> np.ndarray:
    d = raw.astype(np.float32) / 16.0
    d[raw < d_min * 16] = np.nan
    return d


def _match(
    left8: np.ndarray,
    right8: np.ndarray,
    search: tuple[float, float],
    s: int,
    block: int,
    both: bool,
    smooth: tuple[int, int] = BASE_SMOOTH,
) -> tuple[np.ndarray, np.ndarray | None]:
    """SGBM at the matching scale: left disparity and (if ``both``) right disparity, px."""
    d_min, n_disp = _range_at(search, s)
    pad = d_min + n_disp  # pad left so every disparity of the range has a source column
    channels = 1 if left8.ndim == 2 else left8.shape[2]
    sgbm = _sgbm(d_min, n_disp, block, channels, smooth)
    widths = [(0, 0), (pad, 0)] + ([(0, 0)] if left8.ndim == 3 else [])
    dl = _to_float(
        sgbm.compute(np.pad(left8, widths, mode="edge"), np.pad(right8, widths, mode="edge"))[
            :, pad:
        ],
        d_min,
    )
    if not both:
        return dl, None
    widths = [(0, 0), (0, pad)] + ([(0, 0)] if left8.ndim == 3 else [])
    rl = np.pad(right8, widths, mode="edge")[:, ::-1]
    ll = np.pad(left8, widths, mode="edge")[:, ::-1]
    dr = _to_float(sgbm.compute(np.ascontiguousarray(rl), np.ascontiguousarray(ll)), d_min)
    return dl, dr[:, ::-1][:, : left8.shape[1]]


def lr_check(dl: np.ndarray, dr: np.ndarray, tol: float) -> np.ndarray:
    """Mask of left disparities confirmed by the right view within ``tol`` px."""
    h, w = dl.shape
    xs = np.arange(w, dtype=np.float32)[None, :] - np.nan_to_num(dl, nan=-1e6)
    xi = np.rint(xs).astype(np.int64)
    inside = (xi >= 0) & (xi < w) & np.isfinite(dl)
    back = np.take_along_axis(dr, np.clip(xi, 0, w - 1), axis=1)
    return inside & (np.abs(back - dl) <= tol)


def upsample(d: np.ndarray, shape: tuple[int, int], s: int) -> np.ndarray:
    """Disparity at the matching scale -> full resolution (values times ``s``, NaN kept)."""
    if s == 1 and d.shape == tuple(shape):
        return d
    h, w = shape
    bad = ~np.isfinite(d)
    filled = fill_nan(d, sigma=2.0) if bad.any() else d
    up = cv2.resize(filled, (w, h), interpolation=cv2.INTER_LINEAR) * s
    mask = cv2.resize(bad.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST) > 0
    up[mask] = np.nan
    return up.astype(np.float32)


def disparity(
    left: np.ndarray, right: np.ndarray, method: str | None = None, **options: Any
) -> np.ndarray:
    """Disparity (H, W) float32 px of rectified grey images (H, W); NaN where unknown.

    :func:`disparity_and_matched` without its mask of matched pixels.

    Parameters
    ----------
    left, right : numpy.ndarray
        Rectified grey images (H, W) of equal shape (``census``: cubes (H, W[, C]) too).
    method : str, optional
        One of ``METHODS`` (``robust`` when None).
    **options
        ``search`` (required) and the options of :func:`disparity_and_matched`.

    Returns
    -------
    numpy.ndarray
        Disparity ``x_left - x_right`` (H, W) float32 px at full resolution, NaN where unknown.
    """
    return disparity_and_matched(left, right, method, **options)[0]


def disparity_and_matched(
    left: np.ndarray,
    right: np.ndarray,
    method: str | None = None,
    *,
    search: tuple[float, float],
    scale: int | None = None,
    block: int = 5,
    lr_tol_px: float = 1.0,
    texture_snr: float = 5.0,
    max_fill_frac: float = 0.33,
    fill_tol_px: float = 2.0,
    speckle_px: int = 150,
    smooth: tuple[int, int] = (16, 96),
    passes: tuple[str, ...] = ("raw", "eq", "free", "base"),
    phases: int = 2,
    phase_tol: float = 1.0,
    adopt_zncc: float = 0.95,
    noise: np.ndarray | None = None,
    **kw,
) -> tuple[np.ndarray, np.ndarray]:
    """Disparity (H, W) float32 px of rectified grey images (H, W) and its matched pixels.

    Matched: a pixel of an accepted match (``robust``: a pass's confirmed textured match or an
    adopted ``base`` estimate, step 4 and 6); the rest of the finite pixels were filled along
    rows and columns (step 5), which ``fuse`` labels *interpolated*.  ``sgbm``: every finite
    pixel; ``census``: its ``matched`` label.

    ``search`` = (min, max) disparity px at full resolution (:func:`rectify.search_range`);
    ``scale`` overrides the matching reduction.  Tolerances are px at the matching scale;
    holes up to ``max_fill_frac`` of the width are fillable; ``phases`` > 1 averages matches
    against the right view shifted by 1/phases matching px (module doc, step 2; only when the
    matching scale is a multiple of ``phases``).

    Parameters
    ----------
    left, right : numpy.ndarray
        Rectified grey images (H, W) of equal shape (``census``: cubes (H, W[, C]) too).
    method : str, optional
        One of ``METHODS`` (``robust`` when None).
    search : tuple of float
        (min, max) disparity px at full resolution.
    scale : int, optional
        Matching reduction factor (default from ``search``, ``MAX_RANGE_PX``).
    block : int
        SGBM block size, matching px.
    lr_tol_px : float
        Left-right agreement tolerance, matching px (``robust``).
    texture_snr : float
        A match is kept only where the 7 x 7 local std exceeds this times the noise level
        (:func:`local_noise` of ``noise``, else :func:`noise_sigma`; module doc, step 3).
    max_fill_frac : float
        Longest fillable run of unknown pixels, fraction of the width.
    fill_tol_px : float
        Agreement of a run's two ends for it to be filled, matching px.
    speckle_px : int
        Connected blobs smaller than this (matching px) are removed.
    smooth : tuple of int
        SGBM (P1, P2) of the strong-smoothness passes, per channel and block pixel.
    passes : tuple of str
        ``robust`` passes in order (``raw``, ``eq``, ``free``, ``base``).
    phases : int
        Sub-pixel phases matched and averaged (1 disables).
    phase_tol : float
        Agreement of the phase estimates for averaging, matching px.
    adopt_zncc : float
        ZNCC the ``base`` estimate needs to replace a kept one.
    noise : numpy.ndarray, optional
        (H, W) signal-free residual with the noise of ``left``
        (:func:`polarization_residual`; ``fuse`` passes it for ``robust``).
    **kw
        Options of the ``census`` method (``spectropol.stereo.dense``); other methods take none.

    Returns
    -------
    numpy.ndarray
        Disparity ``x_left - x_right`` (H, W) float32 px at full resolution, NaN where unknown.
    numpy.ndarray
        (H, W) bool: the matched pixels (the rest of the finite ones were filled).

    Raises
    ------
    ValueError
        Unknown method, or images not grey and of equal shape.
    TypeError
        ``**kw`` given to a method other than ``census``.
    """
    name = method or DEFAULT_METHOD
    if name not in METHODS:
        raise ValueError(f"unknown disparity method {name!r}; use one of {METHODS}")
    if name == "census":
        res = dense(left, right, search=search, scale=scale, **kw)
        return res.disparity, res.label == 0
    if kw:
        raise TypeError(f"method {name!r} takes no options {sorted(kw)}")
    if left.shape != right.shape or left.ndim != 2:
        raise ValueError(f"need two grey images of equal shape, got {left.shape}, {right.shape}")
    s = scale or matching_scale(search)
    lo, ro = downsample(left, s), downsample(right, s)
    if name == "sgbm":
        dl, _ = _match(to_uint8(lo), to_uint8(ro), search, s, block, both=False)
        d_full = upsample(dl, left.shape, s)
        return d_full, np.isfinite(d_full)
    feats_l, feats_r = _features(lo), _features(ro)
    shifted = []  # right views shifted by k / phases matching px (whole full-resolution px)
    for k in range(1, phases) if phases > 1 and s % phases == 0 else ():
        px = k * s // phases
        moved = np.concatenate([np.repeat(right[:, :1], px, 1), right[:, :-px]], 1)
        shifted.append((k / phases, _features(downsample(moved, s))))
    level = noise_sigma(lo) if noise is None else local_noise(noise, s)
    textured = local_std(lo) > texture_snr * level
    d = np.full(lo.shape, np.nan, np.float32)
    base_own = np.full(lo.shape, np.nan, np.float32)
    for k in passes:  # later passes fill what earlier ones reject
        lf, rf = feats_l[k], feats_r[k]
        sm = BASE_SMOOTH if k == "base" else smooth
        dl, dr = _match(lf, rf, search, s, block, both=True, smooth=sm)
        ok = lr_check(dl, dr, lr_tol_px)
        if shifted:  # step 2: pixel-locking cancellation
            acc, cnt = dl.copy(), np.ones(dl.shape, np.float32)
            for frac, fs in shifted:
                dk, _ = _match(lf, fs[k], search, s, block, both=False, smooth=sm)
                near = np.abs(dk + frac - dl) <= phase_tol
                acc += np.where(near, dk + frac, 0)
                cnt += near
            dl = acc / cnt
        if k == "base":  # flat-region baseline matches only where the known ones agree
            base_own = dl
            keep = ok & (textured | agrees(dl, d, lr_tol_px + 1.0))
            d = np.where(np.isfinite(d), d, np.where(keep, dl, np.nan))
            d = adopt(d, dl, lo, ro, textured & ok, z_min=adopt_zncc)  # step 4
        else:
            d = np.where(np.isfinite(d), d, np.where(ok & textured, dl, np.nan))
    d = filter_speckles(d, speckle_px, 1.0)
    matched = np.isfinite(d)
    filled = fill_holes(d, int(max_fill_frac * lo.shape[1]), fill_tol_px)
    filled = drop_impossible_blobs(filled, lr_tol_px)  # uniqueness: periodic aliases
    matched &= np.isfinite(filled)
    d = adopt(filled, base_own, lo, ro, textured, z_min=adopt_zncc)  # step 6
    matched |= np.isfinite(d) & (d != filled)  # adopted: a confirmed base match
    d_full = upsample_edges(d, left, lo, s)
    size = (left.shape[1], left.shape[0])
    matched_full = cv2.resize(matched.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST)
    return d_full, (matched_full > 0) & np.isfinite(d_full)


def dense(
    left: np.ndarray,
    right: np.ndarray,
    *,
    search: tuple[float, float],
    scale: int | None = None,
    **kw,
) -> DenseDisparity:
    """The ``census`` method's disparity, label and confidence of rectified cubes (H, W[, C])."""
    if left.shape != right.shape:
        raise ValueError(f"need two images of equal shape, got {left.shape}, {right.shape}")
    s = scale or matching_scale(search)
    return dense_disparity(left, right, search=search, scale=s, **kw)
