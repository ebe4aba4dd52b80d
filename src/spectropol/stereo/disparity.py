"""Disparity on a rectified pair: OpenCV SGBM (baseline) and a spectrally robust default.

Both methods match at a reduced resolution when the search range is wide (a power-of-two factor
``s`` keeping the range <= ``MAX_RANGE_PX`` at the matching scale; full-size frames of this rig
match at s = 2 or 4) and return full-resolution disparity (px, float32, NaN = unknown),
``d = x_left - x_right``.

``sgbm`` - the method's semi-global matching on the grey (G 0 deg) images stretched to 8 bit,
OpenCV's own uniqueness, left-right (``disp12MaxDiff``) and speckle checks, upsampled.

``robust`` (default) - the same optimiser on inputs that survive a change of spectral band:

1. each image is *locally normalised*: ``n = (I - mean_w(I)) / std_w(I)`` over a
   ``norm_window`` box, so gain, offset and slowly varying shading differences vanish;
2. the matching channels are *sign-free*: ``|n|`` (weight 2) and the edge strength ``|grad n|``
   (weight 1), each normalised again.  Where an edge's contrast flips between the filters ``n``
   inverts but ``|n|`` and ``|grad n|`` do not, so the SGBM cost keeps its minimum at the true
   shift (on a fully inverted texture, matching ``n`` loses ~20 % of the pixels; these lose none);
3. SGBM runs left->right and right->left (mirrored images); pixels failing the left-right check
   (> ``lr_tol_px``), low-texture pixels (``std_w(I)`` below ``min_contrast`` of the image
   median) and small speckles are rejected;
4. confidence-aware hole filling: a run of rejected pixels along a row or column is filled by
   linear interpolation only when it is short (<= ``max_fill_px``) and the valid disparities at
   both ends agree within ``fill_tol_px`` - i.e. inside a smooth surface, never across an
   occlusion edge;
5. at s > 1 the upsampled disparity is refined at full resolution: the normalised images are
   compared at ``d0 + k`` (k = -s..s) with a windowed ZNCC whose absolute value is used (again
   invariant to contrast sign), and a parabola through the best score and its neighbours gives
   the sub-pixel value.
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


def local_normalise(img: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """``(I - mean) / std`` over a ``window`` box, and the local std (both float32)."""
    k = (window, window)
    mean = cv2.boxFilter(img, cv2.CV_32F, k)
    var = cv2.boxFilter(img * img, cv2.CV_32F, k) - mean * mean
    std = np.sqrt(np.maximum(var, 0))
    eps = 1e-3 * float(np.median(std)) + 1e-12
    return (img - mean) / (std + eps), std


def robust_features(img: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Sign-free 3-channel uint8 matching image (|n|, |n|, |grad n|) and the local std of img.

    ``|n|`` is weighted twice (it carries the texture), ``|grad n|`` once (it pins edges).
    """
    n, std = local_normalise(img, window)
    mag, _ = local_normalise(np.abs(n), window)
    smooth = cv2.GaussianBlur(n, (0, 0), 1.0)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    edge, _ = local_normalise(np.sqrt(gx * gx + gy * gy), window)
    mag8 = np.clip(mag * 40 + 128, 0, 255)
    feats = np.stack([mag8, mag8, np.clip(edge * 40 + 128, 0, 255)], -1)
    return feats.astype(np.uint8), std


def _sgbm(
    left: np.ndarray, right: np.ndarray, d_min: int, n_disp: int, block: int, channels: int
) -> cv2.StereoSGBM:
    return cv2.StereoSGBM_create(
        minDisparity=d_min,
        numDisparities=n_disp,
        blockSize=block,
        P1=8 * channels * block * block,
        P2=32 * channels * block * block,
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
) -> tuple[np.ndarray, np.ndarray | None]:
    """SGBM at the matching scale: left disparity and (if ``both``) right disparity, px."""
    d_min, n_disp = _range_at(search, s)
    pad = d_min + n_disp  # pad left so every disparity of the range has a source column
    channels = 1 if left8.ndim == 2 else left8.shape[2]
    sgbm = _sgbm(left8, right8, d_min, n_disp, block, channels)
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


def _fill_runs_1d(d: np.ndarray, max_len: int, tol: float) -> np.ndarray:
    """Fill NaN runs along axis 1 between agreeing valid ends (see module doc, step 4)."""
    h, w = d.shape
    valid = np.isfinite(d)
    idx = np.where(valid, np.arange(w)[None, :], -1)
    left_i = np.maximum.accumulate(idx, axis=1)
    idx_r = np.where(valid, np.arange(w)[None, :], w)
    right_i = np.minimum.accumulate(idx_r[:, ::-1], axis=1)[:, ::-1]
    ok = (~valid) & (left_i >= 0) & (right_i < w) & (right_i - left_i - 1 <= max_len)
    li, ri = np.clip(left_i, 0, w - 1), np.clip(right_i, 0, w - 1)
    dl = np.take_along_axis(d, li, axis=1)
    dr = np.take_along_axis(d, ri, axis=1)
    ok &= np.abs(dl - dr) <= tol
    t = (np.arange(w)[None, :] - li) / np.maximum(ri - li, 1)
    out = d.copy()
    out[ok] = (dl + (dr - dl) * t)[ok]
    return out


def fill_holes(d: np.ndarray, max_len: int, tol: float) -> np.ndarray:
    """Confidence-aware hole filling along rows, then columns."""
    out = _fill_runs_1d(d, max_len, tol)
    return _fill_runs_1d(out.T, max_len, tol).T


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


def _shift(img: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``img`` sampled at (x - d, y): the right image warped onto the left grid."""
    h, w = d.shape
    mx = np.arange(w, dtype=np.float32)[None, :] - d
    my = np.broadcast_to(np.arange(h, dtype=np.float32)[:, None], (h, w))
    return cv2.remap(
        img,
        mx.astype(np.float32),
        np.ascontiguousarray(my),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )


def refine(
    left_n: np.ndarray, right_n: np.ndarray, d0: np.ndarray, radius: int, window: int
) -> np.ndarray:
    """Full-resolution refinement of ``d0`` by |ZNCC| over offsets -radius..radius (step 5)."""
    k = (window, window)
    base = np.nan_to_num(d0, nan=0.0).astype(np.float32)
    lm = cv2.boxFilter(left_n, cv2.CV_32F, k)
    lv = np.maximum(cv2.boxFilter(left_n * left_n, cv2.CV_32F, k) - lm * lm, 1e-6)
    scores = []
    for off in range(-radius, radius + 1):
        r = _shift(right_n, base + off)
        rm = cv2.boxFilter(r, cv2.CV_32F, k)
        rv = np.maximum(cv2.boxFilter(r * r, cv2.CV_32F, k) - rm * rm, 1e-6)
        cov = cv2.boxFilter(left_n * r, cv2.CV_32F, k) - lm * rm
        scores.append(np.abs(cov) / np.sqrt(lv * rv))
    sc = np.stack(scores)
    best = np.argmax(sc, axis=0)
    inner = np.clip(best, 1, 2 * radius - 1)
    c0 = np.take_along_axis(sc, inner[None] - 1, 0)[0]
    c1 = np.take_along_axis(sc, inner[None], 0)[0]
    c2 = np.take_along_axis(sc, inner[None] + 1, 0)[0]
    denom = c0 - 2 * c1 + c2
    frac = np.where(denom < -1e-9, 0.5 * (c0 - c2) / np.where(denom < -1e-9, denom, -1), 0.0)
    frac = np.clip(frac, -0.5, 0.5)
    out = base + (inner - radius).astype(np.float32) + frac.astype(np.float32)
    return np.where(np.isfinite(d0), out, np.nan).astype(np.float32)


def disparity(
    left: np.ndarray,
    right: np.ndarray,
    method: str | None = None,
    *,
    search: tuple[float, float],
    scale: int | None = None,
    block: int = 5,
    norm_window: int = 9,
    lr_tol_px: float = 1.0,
    min_contrast: float = 0.05,
    max_fill_px: int = 24,
    fill_tol_px: float = 2.0,
    speckle_px: int = 150,
) -> np.ndarray:
    """Disparity (H, W) float32 px of rectified grey images (H, W); NaN where unknown.

    ``search`` = (min, max) disparity px at full resolution (:func:`rectify.search_range`);
    ``scale`` overrides the matching reduction.  Hole sizes and tolerances are in px at the
    matching scale.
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
    lf, lstd = robust_features(lo, norm_window)
    rf, _ = robust_features(ro, norm_window)
    dl, dr = _match(lf, rf, search, s, block, both=True)
    ok = lr_check(dl, dr, lr_tol_px) & (lstd > min_contrast * float(np.median(lstd)))
    d = filter_speckles(np.where(ok, dl, np.nan), speckle_px, 1.0)
    d = fill_holes(d, max_fill_px, fill_tol_px)
    d = upsample(d, left.shape, s)
    if s > 1:
        ln, _ = local_normalise(fill_nan(left), norm_window * s)
        rn, _ = local_normalise(fill_nan(right), norm_window * s)
        d = refine(ln, rn, d, radius=s, window=2 * s + 1)
    return d
