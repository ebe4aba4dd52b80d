"""Highlight cores of one camera's separation: their diffuse light filled in from their rim.

The polarization steps of ``spectropol.preprocess.separation`` cannot see a highlight seen
near normal incidence (it is barely polarized) nor one that is clipped (its colours no longer
follow the dichromatic model).  Such a core is left in the diffuse light as a blob brighter
than its rim by about the same amount in every colour (illuminant units).  This step
(``fill_highlights``) finds those blobs and replaces their diffuse light:

1. Blobs (``blob_mask``), on the reference-width grid: the white top-hat of each colour (the
   colour less its grey-scale opening by a disk of ``radius``).  A core is where the smallest
   colour's top-hat is a large share of the light (``HAT_SHARE``, above the image's own noise)
   and the top-hat is whiter than the body (``HAT_ACHROMATIC``: a shading crest's top-hat has
   the body's colour, a highlight's the illuminant's; on a grey body only the share tells).
   Hysteresis: a blob is the connected region above the lower share around a seed above the
   upper one, compact (``BLOB_SIDE``), next to a highlight the polarization saw
   (``HALO_SHARE``) unless very strong (``STRONG_SHARE``); the holes it rings (a clipped
   centre is no longer white) are its own.
2. Fill: the diffuse light of the blob (grown by ``GROW_PX``) is inpainted from its rim per
   colour on that grid (``cv2.inpaint``, Navier-Stokes; its Telea mode returns garbage on
   float32 in OpenCV 5.1): the body colour and shading around it, continued through it.
3. Per pixel (full resolution, only in the blobs): where the body is chromatic and the pixel's
   hue ``x - min(x)`` (which the illuminant-coloured specular light does not change) agrees with
   the fill's (``HUE_MATCH``; a clipped pixel's does not), the dichromatic projection with the
   fill's whiteness ``t = min(d) / mean(d)`` gives the pixel's own diffuse light
   ``d = x - min(x) + t k``, ``k = sum(x - min x) / (3 (1 - t))``; elsewhere (grey bodies,
   clipped or off-model colours) the fill itself.  The diffuse light only ever loses light
   (``d <= x - s`` of the polarization steps; ``d >= 0`` unless noise makes ``x - s`` < 0).
"""

from __future__ import annotations

import cv2
import numpy as np

REFERENCE_WIDTH_PX = 612
"""Frame width the pixel sizes refer to (they scale with the width)."""
HAT_ACHROMATIC = (0.3, 0.6)
"""min / max colour of a blob's top-hat (illuminant units) ramped from a bright texture
(coloured) to a highlight (the illuminant's colour)."""
HAT_SHARE = (0.05, 0.30)
"""The smallest colour's top-hat, as a share of the light, ramped from shading to highlight;
the seeds of a blob are above the upper value (the lamp highlights are strong), the blob
itself above the lower."""
GREY_BODY = (0.10, 0.25)
"""Rim chroma ``1 - min / max`` ramped from a grey body (a shading crest is as white as a
highlight there: only the share tells) to a chromatic one."""
HALO_SHARE = 0.1
"""Specular share the polarization must have found within the radius of a blob: a highlight
core is flanked by its polarized part, a texture's bright blob is not."""
STRONG_SHARE = 0.5
"""A blob whose share reaches this needs no polarized halo (on a grey body the polarization
steps remove only the polarized amount, and may not see the flanks)."""
NOISE_SIGMAS = 4.0
"""A blob threshold is at least this many robust sigmas (1.4826 MAD) above the image's median
of the tested quantity: noise alone must not make blobs."""
BLOB_EDGE = 0.2
"""A blob's edge: its share relative to the largest share within the radius."""
BLOB_SIDE = 1.5
"""Largest side of a blob's bounding box, in core diameters."""
GROW_PX = 5
"""Pixels (reference grid) a blob is grown by before the fill: its faint flanks go too."""
CHROMA_MIN = (0.10, 0.25)
"""Body chroma ``1 - t`` ramped from a grey body (its hue is noise) to a trusted one."""
HUE_MATCH = (0.97, 0.995)
"""Cosine between a pixel's hue ``x - min(x)`` and the fill's, ramped from off-model (clipped,
another material) to the dichromatic projection trusted."""
INPAINT_RADIUS_PX = 3.0
"""Neighbourhood (reference grid px) of the fill."""


def soft_step(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """0 below ``lo``, 1 above ``hi``, linear between (float32)."""
    return np.clip((a - np.float32(lo)) * np.float32(1 / (hi - lo)), 0, 1)


def _above_noise(a: np.ndarray, ramp: tuple[float, float]) -> tuple[float, float]:
    """``ramp`` moved up to ``NOISE_SIGMAS`` robust sigmas above ``a``'s median (most pixels are
    no core, so the median and MAD measure what noise and shading alone give)."""
    sample = a[:: max(1, a.shape[0] // 128), :: max(1, a.shape[1] // 128)]
    med = float(np.median(sample))
    mad = float(np.median(np.abs(sample - med)))
    lo = max(ramp[0], med + NOISE_SIGMAS * 1.4826 * mad)
    return lo, lo + (ramp[1] - ramp[0])


def _disk(radius: float) -> np.ndarray:
    r = max(1, int(round(radius)))
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def blob_mask(d: np.ndarray, seen: np.ndarray, radius: float) -> np.ndarray:
    """Highlight blobs (h, w) uint8 of diffuse light ``d`` (3, h, w) (illuminant units, one
    grid): step 1 of the module doc; ``seen`` (h, w) bool marks the polarization's highlights."""
    f32 = np.float32
    se = _disk(radius)
    db = np.stack([cv2.GaussianBlur(np.ascontiguousarray(c), (0, 0), 1.0) for c in d])
    rim = np.stack([cv2.morphologyEx(db[c], cv2.MORPH_OPEN, se) for c in range(3)])
    hat = db - rim
    hmin = np.maximum(hat.min(0), 0)
    hmax = np.maximum(hat.max(0), f32(1e-9))
    dm = np.maximum(db.mean(0), f32(1e-9))
    # whiter than the body: a shading crest's top-hat has the rim's colour (min / max ratio
    # ``t_rim``), a highlight's the illuminant's (ratio 1); on a grey body both are white
    t_rim = np.maximum(rim.min(0), 0) / np.maximum(rim.max(0), f32(1e-9))
    white = (hmin / hmax - t_rim) / np.maximum(1 - t_rim, f32(1e-3))
    grey = soft_step(-t_rim, -1 + GREY_BODY[1], -1 + GREY_BODY[0])  # 1 on a grey body
    white = grey + (1 - grey) * white
    share = hmin / dm * soft_step(white, *HAT_ACHROMATIC)
    lo, hi = _above_noise(hmin / dm, HAT_SHARE)
    # a blob ends where its share falls below a fifth of its peak (on a grey body a shading
    # crest is as white as a highlight, and would join it)
    peak = cv2.dilate(share, se)
    weak = (share > np.maximum(f32(lo), f32(BLOB_EDGE) * peak)).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(weak, connectivity=8)
    if n <= 1:
        return np.zeros_like(weak)
    # a highlight core is compact (a texture's bright pattern is a network or a large patch)
    side = BLOB_SIDE * 2 * radius
    keep = (stats[:, cv2.CC_STAT_WIDTH] <= side) & (stats[:, cv2.CC_STAT_HEIGHT] <= side)
    seeded = np.zeros(n, bool)
    seeded[np.unique(labels[share > f32(hi)])] = True
    keep &= seeded
    near = cv2.dilate(seen.astype(np.uint8), se).astype(bool)
    halo = np.zeros(n, bool)
    halo[np.unique(labels[near])] = True
    strong = np.zeros(n, bool)  # a blob this white and bright is a highlight by itself
    strong[np.unique(labels[share > f32(STRONG_SHARE)])] = True
    keep &= halo | strong
    keep[0] = False
    mask = keep[labels].astype(np.uint8)
    if mask.any():  # a clipped centre is no longer white: the holes a blob rings are its own
        n_h, holes, stats, _ = cv2.connectedComponentsWithStats(1 - mask, connectivity=4)
        hh, ww = mask.shape
        x0, y0, bw, bh = (stats[:, k] for k in range(4))
        inner = (x0 > 0) & (y0 > 0) & (x0 + bw < ww) & (y0 + bh < hh)
        inner &= stats[:, cv2.CC_STAT_AREA] <= np.pi * (2 * radius) ** 2
        mask[inner[holes]] = 1
    if GROW_PX > 0 and mask.any():
        mask = cv2.dilate(mask, _disk(GROW_PX))
    return mask


def fill_highlights(
    x: np.ndarray,
    spec: np.ndarray,
    ok: np.ndarray,
    w: np.ndarray,
    radius: float,
    diffuse: np.ndarray,
) -> None:
    """Highlight cores' diffuse light from their rim (module doc), in place.

    Parameters
    ----------
    x
        (3, H, W) float32 measured S0 per colour in illuminant units (S0_c / w_c).
    spec
        (H, W) float32 specular S0 of the polarization steps (illuminant units); updated.
    ok
        (H, W) bool finite pixels.
    w
        (3,) the camera's illuminant colour (cube units per illuminant unit).
    radius
        Largest core radius in pixels of this frame.
    diffuse
        (H, W, 3) float32 diffuse S0 (cube units); updated in the cores.
    """
    f32 = np.float32
    h, wd = spec.shape
    spec0 = spec if ok.all() else np.where(ok, spec, f32(0))
    f = max(1, int(round(wd / REFERENCE_WIDTH_PX)))
    size = (max(1, wd // f), max(1, h // f))
    if f > 1:  # INTER_AREA is a mean: the coarse diffuse light is coarse x less coarse s
        s_small = cv2.resize(spec0, size, interpolation=cv2.INTER_AREA)
        d_small = np.stack([
            np.maximum(cv2.resize(x[c], size, interpolation=cv2.INTER_AREA) - s_small, 0)
            for c in range(3)
        ])  # fmt: skip
    else:
        s_small = spec0
        d_small = np.maximum(x - spec0, 0)
    seen = s_small > f32(HALO_SHARE) * (d_small.mean(0) + s_small)
    mask = blob_mask(d_small, seen, radius / f)
    if not mask.any():
        return
    fill = np.stack([
        cv2.inpaint(np.ascontiguousarray(d_small[c]), mask, INPAINT_RADIUS_PX, cv2.INPAINT_NS)
        for c in range(3)
    ])  # fmt: skip
    if f > 1:
        mask = cv2.resize(mask, (wd, h), interpolation=cv2.INTER_NEAREST)
    rows, cols = np.nonzero(mask.astype(bool) & ok)
    if rows.size == 0:
        return
    fp = _bilinear(fill, rows, cols, f)
    xp, sp = x[:, rows, cols], spec[rows, cols]
    d0 = xp - sp  # the measured light less the polarized specular (noise may make it < 0)
    fmin = np.maximum(fp.min(0), 0)
    fmean = np.maximum(fp.mean(0), f32(1e-9))
    t = np.minimum(fmin / fmean, f32(0.99))
    u = fp - fmin
    v = xp - xp.min(0)
    cos = (u * v).sum(0) / np.maximum(np.sqrt((u * u).sum(0) * (v * v).sum(0)), f32(1e-12))
    trust = soft_step(1 - t, *CHROMA_MIN) * soft_step(cos, *HUE_MATCH)
    k = v.sum(0) / (3 * (1 - t))
    d_dc = v + t * k
    # at most the measured light less the polarized specular (the demosaicking's undershoot
    # ring around a bright blob stays: lifting it to the fill also lifts dark pixels beside it)
    d_new = np.clip(trust * d_dc + (1 - trust) * fp, 0, d0)
    spec[rows, cols] = (xp - d_new).mean(0)
    diffuse[rows, cols] = (d_new * np.asarray(w, f32)[:, None]).T


def _bilinear(a: np.ndarray, rows: np.ndarray, cols: np.ndarray, f: int) -> np.ndarray:
    """A coarse map ``a`` (k, h', w') (grid factor ``f``) at full-resolution pixels (k, n)."""
    f32 = np.float32
    if f == 1:
        return a[:, rows, cols]
    hs, ws = a.shape[1:]
    fy = np.clip((rows + 0.5) / f - 0.5, 0, hs - 1).astype(f32)
    fx = np.clip((cols + 0.5) / f - 0.5, 0, ws - 1).astype(f32)
    y0 = np.clip(fy.astype(np.int64), 0, max(hs - 2, 0))
    x0 = np.clip(fx.astype(np.int64), 0, max(ws - 2, 0))
    wy, wx = fy - y0, fx - x0
    y1, x1 = np.minimum(y0 + 1, hs - 1), np.minimum(x0 + 1, ws - 1)
    top = a[:, y0, x0] * (1 - wx) + a[:, y0, x1] * wx
    bottom = a[:, y1, x0] * (1 - wx) + a[:, y1, x1] * wx
    return (top * (1 - wy) + bottom * wy).astype(f32)


VEIL_RADIUS_PX = 24.0
"""Radius (reference grid px) over which a material's body whiteness is its most saturated
pixel's."""
VEIL_GRID = 2
"""The veil's maps run on a grid this much coarser than the reference width (they are smooth)."""
VEIL_BLUR = 2.0
"""Gaussian sigma (reference grid px) of the diffuse light the whiteness is read from."""
VEIL_SEEN = (0.03, 0.10)
"""Specular share found by the polarization ramped from none to a surface with a veil."""
HUE_BINS = 24
"""Hue sectors (of the specular-free hue ``x - min(x)``) a material is told apart by."""
VEIL_CHROMA = (0.30, 0.45)
"""Observed chroma ``1 - t`` ramped from unusable (pale or grey: its light cannot be told from
the illuminant's) to trusted for the veil."""


def remove_veil(
    x: np.ndarray,
    spec: np.ndarray,
    ok: np.ndarray,
    w: np.ndarray,
    radius: float,
    diffuse: np.ndarray,
) -> None:
    """An illuminant-coloured veil (a glossy surface mirroring the room) from the body colour.

    In illuminant units ``x = k sigma + s``: the veil ``s`` whitens the body colour but leaves its
    hue ``x - min(x)`` alone.  A material's whiteness ``t = min(d) / mean(d)`` is that of its most
    saturated pixel (the one seen with the least veil, where it faces the camera): the minimum
    of the (lightly smoothed) observed whiteness over a disk of ``radius`` among the pixels of
    the same hue sector.  Then ``s = (min x - t mean x) / (1 - t)`` per pixel; it only adds to
    the polarization's estimate, only where the polarization found specular light at all
    (``VEIL_SEEN``: the polarization says where, the colour how much), and only on bodies
    that look chromatic (``VEIL_CHROMA``, veil included: a paler material of the same hue next
    to a saturated one keeps its own whiteness).  The maps run on a grid ``VEIL_GRID`` times
    coarser than the reference width.  Parameters as ``fill_highlights`` (``radius`` in
    pixels of this frame).
    """
    f32 = np.float32
    h, wd = spec.shape
    spec0 = spec if ok.all() else np.where(ok, spec, f32(0))
    f = VEIL_GRID * max(1, int(round(wd / REFERENCE_WIDTH_PX)))
    size = (max(1, wd // f), max(1, h // f))
    if f > 1:
        s_small = cv2.resize(spec0, size, interpolation=cv2.INTER_AREA)
        xs = np.stack([cv2.resize(x[c], size, interpolation=cv2.INTER_AREA) for c in range(3)])
    else:
        s_small, xs = spec0, x
    d = np.maximum(xs - s_small, 0)
    d = np.stack(
        [cv2.GaussianBlur(np.ascontiguousarray(c), (0, 0), VEIL_BLUR / VEIL_GRID) for c in d]
    )
    dmin = d.min(0)
    dm = np.maximum(d.mean(0), f32(1e-9))
    t = (dmin / dm).astype(f32)
    hh = d - dmin
    hue = np.arctan2((hh[1] - hh[2]) * f32(np.sqrt(3.0)), 2 * hh[0] - hh[1] - hh[2])
    sector = ((hue + np.pi) * (HUE_BINS / (2 * np.pi))).astype(np.int32) % HUE_BINS
    r = max(1, int(round(radius / f)))
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * r + 1, 2 * r + 1))
    t_mat = np.ones_like(t)
    big = f32(2)
    for k in range(HUE_BINS):  # neighbouring sectors count too: a hue on a sector's edge
        own = sector == k
        if not own.any():
            continue
        near = own | (sector == (k + 1) % HUE_BINS) | (sector == (k - 1) % HUE_BINS)
        eroded = cv2.erode(np.where(near, t, big), se)
        t_mat[own] = eroded[own]
    t_mat = np.minimum(t_mat, t)
    # on a chromatic body only, as observed (veil included): a paler material of the same hue
    # next to a saturated one must not lose its own whiteness
    trust = soft_step(1 - t, *VEIL_CHROMA)
    # the polarization says where there is specular light at all; the colour, how much
    seen = soft_step(s_small / np.maximum(d.mean(0) + s_small, f32(1e-9)), *VEIL_SEEN)
    trust *= cv2.GaussianBlur(seen, (0, 0), 2.0 / VEIL_GRID)
    if not trust.any():
        return
    if f > 1:
        t_mat = cv2.resize(t_mat, (wd, h), interpolation=cv2.INTER_LINEAR)
        trust = cv2.resize(trust, (wd, h), interpolation=cv2.INTER_LINEAR)
    xmin = np.minimum(np.minimum(x[0], x[1]), x[2])
    xm = (x[0] + x[1] + x[2]) * f32(1 / 3)
    s_dc = (xmin - t_mat * xm) / np.maximum(1 - t_mat, f32(1e-3))
    s_new = np.clip(spec0 + trust * np.maximum(s_dc - spec0, 0), 0, np.maximum(xmin, 0))
    s_new = np.where(ok, s_new, spec)
    for c in range(3):
        diffuse[..., c] = np.where(ok, (x[c] - s_new) * f32(w[c]), diffuse[..., c])
    spec[...] = s_new
