"""Disparity on a rectified pair: OpenCV SGBM (baseline) and a spectrally robust default.

Both methods match at a reduced resolution when the search range is wide (a power-of-two factor
``s`` keeping the range <= ``MAX_RANGE_PX`` at the matching scale; full-size frames of this rig
match at s = 2 or 4) and return full-resolution disparity (px, float32, NaN = unknown),
``d = x_left - x_right``.

``sgbm`` - the method's semi-global matching on the grey (G 0 deg) images stretched to 8 bit,
OpenCV's own uniqueness, left-right (``disp12MaxDiff``) and speckle checks, upsampled.

``robust`` (default) - several SGBM passes on inputs with different invariances, strict
confidence tests, and edge-anchored filling:

1. passes (``passes``, in order; each fills only the pixels the earlier ones left unknown):
   ``base`` - the grey image with the baseline's own smoothness (``BASE_SMOOTH``; most precise
   where both filters see the same contrast), kept in flat regions too where it ``agrees``
   within ``lr_tol_px + 1`` px with the local mean of the disparities already known;
   ``raw`` - the grey image with the stronger ``smooth`` (optional);
   ``eq`` - histogram-equalised grey levels (ranks: monotone gain, offset and gamma differences
   between the filters vanish), ``|n|`` and ``|grad I|``; ``free`` - only sign-free channels
   (``|n|``, ``|grad I|`` twice), for regions whose contrast is inverted as a whole.  ``n`` is
   the locally normalised image ``(I - mean_9) / (std_9 + median std)``; ``|n|`` and the
   Gaussian-gradient magnitude keep an edge's place and strength when its contrast flips;
2. every pass runs left->right and right->left (mirrored images) with stronger smoothness
   (``smooth`` = P1, P2 per channel and block pixel; 16, 96) and keeps a pixel only when the two
   agree within ``lr_tol_px``;
3. a pixel of the ``raw``, ``eq`` and ``free`` passes is kept only if its 7 x 7 local std
   exceeds ``texture_snr`` times the image noise (MAD of the Laplacian) - flat-region matches
   are guesses; then speckles (connected blobs < ``speckle_px``) are removed;
4. confidence-aware hole filling: a run of unknown pixels along a row, then a column, is filled
   by linear interpolation only when both ends are known and agree within ``fill_tol_px +
   0.05 * run length`` (a smooth or slanted surface), never across an occlusion jump; runs up to
   ``max_fill_frac`` of the width are fillable, the rest stays NaN;
5. the result (SGBM's 1/16-px sub-pixel values) is upsampled to full resolution.

On the synthetic scenes (large flat colour regions, contrast flips) steps 3-4 raise the fraction
of correct pixels most. The default order ``raw, eq, free, base`` was chosen by measurement
(benchmarks/bench_stereo.py, full size, one run each): with ``base`` first the contrast-flip
scene's bad-2px rate rose to 24.9 % (sgbm 66.7 %); with no ``base`` pass the shaded spheres lost
the baseline's correct matches (dense 5.8 % vs sgbm 6.5 %); ``base`` last keeps the flip scene at
21.1 % and adds those matches where they agree with their neighbours (dense 6.1 %).
Tried and dropped: SGBM on locally normalised, rank or census-like
inputs alone (amplify noise in flat regions), and a full-resolution ZNCC sub-pixel refinement
(raised the 2-px error rate at full size).
"""

from __future__ import annotations

import cv2
import numpy as np

METHODS = ("robust", "sgbm")
DEFAULT_METHOD = "robust"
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


def noise_sigma(img: np.ndarray) -> float:
    """Robust noise estimate: MAD of the 3x3 Laplacian, scaled to one pixel's std."""
    lap = cv2.Laplacian(img, cv2.CV_32F)
    return float(1.4826 * np.median(np.abs(lap)) / np.sqrt(20.0)) + 1e-12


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


def _fill_runs_1d(d: np.ndarray, max_len: int, tol: float, slope: float) -> np.ndarray:
    """Fill NaN runs along axis 1 between agreeing valid ends (see module doc, step 4)."""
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


def fill_holes(d: np.ndarray, max_len: int, tol: float, slope: float = 0.05) -> np.ndarray:
    """Confidence-aware hole filling along rows, then columns (module doc, step 4)."""
    out = _fill_runs_1d(d, max_len, tol, slope)
    return _fill_runs_1d(out.T, max_len, tol, slope).T


def filter_speckles(d: np.ndarray, max_size: int, max_diff: float) -> np.ndarray:
    """Remove connected blobs smaller than ``max_size`` px (OpenCV ``filterSpeckles``)."""
    fixed = np.where(np.isfinite(d), np.rint(d * 16), -32768).astype(np.int16)
    cv2.filterSpeckles(fixed, -32768, max_size, int(max_diff * 16))
    return np.where(fixed == -32768, np.nan, d).astype(np.float32)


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
) -> np.ndarray:
    """Disparity (H, W) float32 px of rectified grey images (H, W); NaN where unknown.

    ``search`` = (min, max) disparity px at full resolution (:func:`rectify.search_range`);
    ``scale`` overrides the matching reduction.  Tolerances are px at the matching scale;
    holes up to ``max_fill_frac`` of the width are fillable.
    """
    name = method or DEFAULT_METHOD
    if name not in METHODS:
        raise ValueError(f"unknown disparity method {name!r}; use one of {METHODS}")
    if left.shape != right.shape or left.ndim != 2:
        raise ValueError(f"need two grey images of equal shape, got {left.shape}, {right.shape}")
    s = scale or matching_scale(search)
    lo, ro = downsample(left, s), downsample(right, s)
    if name == "sgbm":
        dl, _ = _match(to_uint8(lo), to_uint8(ro), search, s, block, both=False)
        return upsample(dl, left.shape, s)
    (la, lb), (ra, rb) = robust_features(lo), robust_features(ro)
    d = np.full(lo.shape, np.nan, np.float32)
    raw = (to_uint8(lo), to_uint8(ro))
    feats = {"raw": raw, "eq": (la, ra), "free": (lb, rb), "base": raw}
    std = np.sqrt(
        np.maximum(cv2.boxFilter(lo * lo, -1, (7, 7)) - cv2.boxFilter(lo, -1, (7, 7)) ** 2, 0)
    )
    textured = std > texture_snr * noise_sigma(lo)
    for k in passes:  # later passes fill what earlier ones reject
        lf, rf = feats[k]
        sm = BASE_SMOOTH if k == "base" else smooth
        dl, dr = _match(lf, rf, search, s, block, both=True, smooth=sm)
        ok = lr_check(dl, dr, lr_tol_px)
        if k == "base":  # flat-region baseline matches only where the known ones agree
            ok &= textured | agrees(dl, d, lr_tol_px + 1.0)
        else:
            ok &= textured
        d = np.where(np.isfinite(d), d, np.where(ok, dl, np.nan))
    d = filter_speckles(d, speckle_px, 1.0)
    d = fill_holes(d, int(max_fill_frac * lo.shape[1]), fill_tol_px)
    return upsample(d, left.shape, s)
