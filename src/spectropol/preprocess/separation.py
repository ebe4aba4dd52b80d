"""Diffuse / specular separation of one camera's 12-channel cube (3 colours x 4 angles).

A per-camera preprocessing step (``add_separation``, rule ``preprocess_capture`` for scenes):
the view-dependent highlight is removed before fusion, so it never mixes across cameras.  The
scene products built from the parts are in ``spectropol.products.separation``.

Model (dichromatic + Fresnel).  Per pixel, with the camera's illuminant colour ``w`` (3,) (its
response to a white; after the white-frame flat-field the white master's channel levels),
in *illuminant units* ``x_c = S0_c / w_c`` and ``q_c = (S1_c + i S2_c) / w_c``:

* colour: ``x_c = d_c + s`` - the specular light ``s`` has the illuminant's colour, so it is
  the same in every colour in these units, while the diffuse ``d_c`` has the body colour;
* polarization: ``q_c = A + d_c B``, with the specular part ``A = -s rho_s e^{2i phi}`` polarized
  perpendicular to the plane of incidence and the diffuse part ``B = rho_d e^{2i phi}`` weakly
  polarized parallel to it (for a surface seen near the mirror direction the planes coincide,
  hence the sign).  ``rho_d(theta)`` and ``rho_s(theta)`` are the Fresnel DoLPs of diffuse
  emission and of specular reflection at the viewing angle ``theta`` (index ``ior``).

Estimate (vectorised numpy/OpenCV, no per-pixel loop):

1. ``B``: the slope of ``q_c`` against ``x_c`` across the colours - differences between colours
   cancel ``s``, so this is specular-free; its least-squares numerator and denominator are
   Gaussian-averaged over a neighbourhood (``slope_sigma``) so chromatic neighbours carry grey
   pixels.  ``rho_d = |B|`` gives the viewing angle (inverse of ``diffuse_dolp``) and from it
   ``rho_s`` (Fresnel), scaled by ``depolarization`` (rough surfaces depolarize their highlights).
2. The residual ``R = mean(q) - mean(x) B = -s (rho_s + rho_d) e^{2i phi}`` (lightly smoothed,
   ``residual_sigma``), less a noise floor ``noise_floor * mean(x)``, and weighted down where the
   polarization is not achromatic (demosaicking's false polarization at edges is coloured):
   ``s = |R| g / max(rho_s + rho_d, rho_min)``, ``g = |R|^2 / (|R|^2 + residual^2)``.
   B is used only where the neighbourhood is chromatic (``CHROMA_FOR_B``) and B stands out of
   its error (2 sigma): on a grey body B is noise, and dividing by its small rho made
   specular speckles on matte walls.  Shares below ``min_share`` are ramped to zero on the
   share averaged over the residual's neighbourhood (an isolated noisy pixel is no highlight).
3. Highlight cores (``_refine_cores``): near normal incidence a highlight is barely polarized,
   so steps 1-2 leave it in the diffuse light, where it is a blob brighter than its rim by
   the same amount in every colour and whiter than the rim.  The rim's light is a grey-scale
   opening (radius ``core_radius``); a chromatic body takes the dichromatic model with the
   rim's whiteness, a grey body the blob's achromatic excess; thresholds sit above the
   image's own noise (median + ``NOISE_SIGMAS`` robust sigmas); a core that would lose a
   whole colour (clipped) keeps the rim's diffuse colour.
4. ``s`` is clipped to ``[0, min_c x_c]`` (no negative diffuse light); diffuse intensities are
   ``D_c = (x_c - s) w_c``, the specular intensity ``s`` (illuminant units, i.e. the S0 a white
   would have reflected specularly, per colour times ``w_c``).

The method's baseline, ``U = S0 - sqrt(S1^2 + S2^2)`` (``unpolarized_baseline``), removes only
the polarized part of the light.  Sizes (``slope_sigma``, ``residual_sigma``) are in pixels of
the 612-px-wide small frame and scale with the frame width.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import xarray as xr

from ..core.constants import ANGLES_DEG, COLOURS
from ..core.fresnel import diffuse_dolp, fresnel

IOR = 1.5
"""Refractive index assumed for the dielectric surfaces (plastics, paints, glass)."""
DEPOLARIZATION = 0.6
"""Fraction of the Fresnel-predicted specular DoLP kept by a real (rough) surface."""
SLOPE_SIGMA_PX = 4.0
RESIDUAL_SIGMA_PX = 1.5
REFERENCE_WIDTH_PX = 612
"""Frame width the pixel sizes above refer to (they scale with the width)."""
NOISE_FLOOR = 0.01
"""Polarized residual ignored, as a fraction of the mean intensity (noise bias of |R|)."""
RHO_MIN = 0.15
"""Smallest polarization sum divided by: near normal incidence a highlight is barely
polarized, and its size cannot be read from the polarization (s is then underestimated)."""

CHROMA_FOR_B = (0.04, 0.12)
"""Neighbourhood colour spread (RMS over the colours / mean, illuminant units) ramped from a
grey body (B, the slope across colours, is noise there) to a measurable one."""

MIN_SHARE = (0.02, 0.06)
"""Estimated specular shares (of the mean intensity) ramped from 0 (at the first) to kept (at
the second): the model's error on matte surfaces is a few per cent."""


@dataclass(frozen=True)
class Separation:
    """Diffuse and specular parts of one camera's cube.

    ``diffuse`` (..., 3) float32: diffuse S0 per colour (the cube's units);
    ``specular`` (...,) float32: specular S0 in illuminant units (times ``w_c`` per colour).
    """

    diffuse: np.ndarray
    specular: np.ndarray


@lru_cache(maxsize=4)
def _fresnel_tables(ior: float) -> tuple[np.ndarray, np.ndarray]:
    """(rho_d, rho_s) on a grid of viewing angles 0..90 deg: diffuse DoLP increasing."""
    cos_t = np.cos(np.linspace(0.0, 0.4995 * np.pi, 2048))
    rho_d = diffuse_dolp(cos_t, ior)
    rs, rp = fresnel(cos_t, np.float64(ior))
    return rho_d, (rs - rp) / np.maximum(rs + rp, 1e-12)


def _blur(a: np.ndarray, sigma: float) -> np.ndarray:
    if sigma < 0.3:
        return a
    return cv2.GaussianBlur(a, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)


def _stokes(cube: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i0, i45, i90, i135 = (cube[..., k] for k in range(4))
    return 0.5 * (i0 + i45 + i90 + i135), i0 - i90, i45 - i135


def unpolarized_baseline(cube: np.ndarray) -> np.ndarray:
    """The method's U = S0 - sqrt(S1^2 + S2^2) per colour, (..., 3) from (..., 3, 4)."""
    s0, s1, s2 = _stokes(np.asarray(cube, np.float32))
    return s0 - np.sqrt(s1 * s1 + s2 * s2)


BLOCK_ROWS = 32
"""Rows per block of the per-pixel passes (their planes stay in a core's cache)."""


def _planes(block: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, ...]:
    """x, qr, qi (3, rows, W) float32 in illuminant units and the finite mask of a cube block
    (rows, W, 3, 4); non-finite pixels read 0."""
    p = np.moveaxis(block, (2, 3), (0, 1))  # (3, 4, rows, W) view
    inv = (1.0 / w).astype(np.float32)[:, None, None]
    x = (p[:, 0] + p[:, 1] + p[:, 2] + p[:, 3]) * (np.float32(0.5) * inv)
    qr = (p[:, 0] - p[:, 2]) * inv
    qi = (p[:, 1] - p[:, 3]) * inv
    ok = np.isfinite(x[0] + x[1] + x[2] + qr[0] + qr[1] + qr[2] + qi[0] + qi[1] + qi[2])
    if not ok.all():
        for a in (x, qr, qi):
            a[:, ~ok] = 0
    return x, qr, qi, ok


@lru_cache(maxsize=4)
def _rho_s_lookup(ior: float, depolarization: float, n: int = 4096) -> tuple[float, np.ndarray]:
    """(largest diffuse DoLP, rho_s on n uniform steps of rho_d 0..max) float32 table."""
    rho_d_table, rho_s_table = _fresnel_tables(ior)
    grid = np.linspace(0.0, rho_d_table[-1], n)
    table = np.interp(grid, rho_d_table, rho_s_table) * depolarization
    return float(rho_d_table[-1]), table.astype(np.float32)


def _smooth(a: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of a smooth field; wide kernels run on a reduced grid (factor ~sigma / 2)."""
    f = int(sigma // 2)
    if f < 2:
        return _blur(a, sigma)
    h, w = a.shape
    small = cv2.resize(a, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    small = _blur(small, sigma / f)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


EDGE_PX = 7
"""Width (px) of the colour-edge lines removed from the excess whiteness."""
CORE_RADIUS_PX = 8.0
"""Radius of the largest highlight core whose body colour is taken from its rim."""
CHROMA_MIN = (0.10, 0.25)
"""Body chroma ``1 - min(d) / mean(d)`` (illuminant units) ramped from unusable to trusted:
a grey body cannot tell its own light from the illuminant's."""
CORE_EXCESS = (0.02, 0.05)
"""Whiteness above the rim's (``t - t_rim``) ramped from noise to a highlight core."""


CORE_OFF_LINE = (0.1, 0.25)
"""Distance of a core's colour from the line rim colour - white (relative), ramped from
trusted to rejected."""
HAT_ACHROMATIC = (0.5, 0.8)
"""min / max colour of a core's excess over its rim (illuminant units) ramped from a bright
texture (coloured) to a highlight (the illuminant's colour)."""
HAT_SHARE = (0.04, 0.10)
"""A core's excess over its rim, as a share of its light, ramped from shading to highlight."""


def _ramp(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """0 below ``lo``, 1 above ``hi``, linear between (float32)."""
    return np.clip((a - np.float32(lo)) * np.float32(1 / (hi - lo)), 0, 1)


def _core_maps(d: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """On one grid: the rim's diffuse light per colour (3, h, w) - the grey-scale opening of
    each colour, which removes blobs brighter than their rim and narrower than ``radius`` px
    and keeps material edges - and the trust (h, w) in the chromatic core test."""
    f32 = np.float32
    r = max(1, int(round(radius)))
    se = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    d = np.stack([_blur(np.ascontiguousarray(d[c]), 1.0) for c in range(3)])
    rim = np.stack([cv2.morphologyEx(d[c], cv2.MORPH_OPEN, se) for c in range(3)])
    dm = (d[0] + d[1] + d[2]) * f32(1 / 3)
    t = np.minimum(np.minimum(d[0], d[1]), d[2]) / np.maximum(dm, f32(1e-6))
    t = np.where(dm > 0, t, f32(1)).astype(f32)
    t_rim = cv2.morphologyEx(t, cv2.MORPH_OPEN, se)
    trust = _ramp(1 - t_rim, *CHROMA_MIN)
    # the excess whiteness, opened by a small disk: a colour edge's mixed pixels are whiter
    # too, but only in a line a few pixels wide
    small = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (EDGE_PX, EDGE_PX))
    excess = cv2.morphologyEx(t - t_rim, cv2.MORPH_OPEN, small)
    trust *= _ramp(excess, *_above_noise(excess, CORE_EXCESS))
    # the pixel's colour must be the rim's diffuse colour plus white (a texture's whiter
    # blob is not): its distance from that line, relative to its own colour
    u = rim - (rim[0] + rim[1] + rim[2]) * f32(1 / 3)
    v = d - dm
    k = (u * v).sum(0) / np.maximum((u * u).sum(0), f32(1e-12))
    off = np.sqrt(np.square(v - k * u).sum(0) / np.maximum(np.square(v).sum(0), f32(1e-12)))
    lo, hi = CORE_OFF_LINE
    trust *= _ramp(f32(hi + lo) - off, lo, hi)
    # a grey body: a blob brighter than its rim by about the same in every colour
    hat = d - rim
    hmin = np.maximum(np.minimum(np.minimum(hat[0], hat[1]), hat[2]), 0)
    hmax = np.maximum(np.maximum(hat[0], hat[1]), hat[2])
    grey = _ramp(hmin / np.maximum(hmax, f32(1e-9)), *HAT_ACHROMATIC)
    share = hmin / np.maximum(dm, f32(1e-9))
    grey *= _ramp(share, *_above_noise(share, HAT_SHARE))
    return rim, np.stack([t_rim, trust, grey])


HALO_SHARE = 0.3
"""Specular share (of the light) the polarization must have found within ``core_radius`` of
a core candidate: a highlight core is flanked by its polarized part."""
NOISE_SIGMAS = 4.0
"""A core test's threshold is at least this many robust sigmas (1.4826 MAD) above the
image's median of the tested quantity: noise alone must not make cores."""


def _above_noise(a: np.ndarray, ramp: tuple[float, float]) -> tuple[float, float]:
    """``ramp`` moved up to ``NOISE_SIGMAS`` robust sigmas above ``a``'s median (most pixels are
    no core, so the median and MAD measure what noise and shading alone give)."""
    sample = a[:: max(1, a.shape[0] // 128), :: max(1, a.shape[1] // 128)]
    med = float(np.median(sample))
    mad = float(np.median(np.abs(sample - med)))
    lo = max(ramp[0], med + NOISE_SIGMAS * 1.4826 * mad)
    return lo, lo + (ramp[1] - ramp[0])


def _refine_cores(
    x: np.ndarray,
    spec: np.ndarray,
    ok: np.ndarray,
    w: np.ndarray,
    radius: float,
    diffuse: np.ndarray,
) -> None:
    """Highlight cores from their rim (in place on ``spec`` and ``diffuse``).

    Where the polarization under-reads a highlight (near normal incidence), the remaining
    "diffuse" light has a blob brighter than its rim, by the same amount in every colour (in
    illuminant units), and whiter than the rim.  The rim's light comes from a grey-scale
    opening (``_core_maps``); a chromatic body takes the dichromatic model with the rim's
    whiteness ``t = min(d) / mean(d)``: ``s = (min(x) - t mean(x)) / (1 - t)``; a grey body
    the blob's achromatic excess (the smallest colour's excess over the rim).  A core that
    would lose all of a colour (clipped, or off the model) keeps the rim's diffuse light.
    The openings run on the reference-width grid (``REFERENCE_WIDTH_PX``, where ``radius``
    is given) and the per-pixel work only on the candidate pixels, so the step costs little
    at full size.
    """
    f32 = np.float32
    h, wd = spec.shape
    spec0 = spec if ok.all() else np.where(ok, spec, f32(0))
    f = max(1, int(round(wd / REFERENCE_WIDTH_PX)))
    size = (max(1, wd // f), max(1, h // f))
    if f > 1:  # INTER_AREA is a mean, so the coarse diffuse light is x less s, coarse
        s_small = cv2.resize(spec0, size, interpolation=cv2.INTER_AREA)
        d_small = np.stack([
            np.maximum(cv2.resize(x[c], size, interpolation=cv2.INTER_AREA) - s_small, 0)
            for c in range(3)
        ])  # fmt: skip
    else:
        d_small = np.maximum(x - spec0, 0)
    rim_s, aux_s = _core_maps(d_small, radius / f)
    # a core lies within a highlight the polarization did see (its polarized flanks): only
    # there, so a matte texture's bright blob is never one
    s_coarse = cv2.resize(spec0, size, interpolation=cv2.INTER_AREA) if f > 1 else spec0
    seen = (s_coarse > f32(HALO_SHARE) * (d_small.mean(0) + s_coarse)).astype(np.uint8)
    r = max(1, int(round(radius / f)))
    seen = cv2.dilate(seen, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    aux_s[1:] *= seen.astype(f32)
    # candidates: a possible core on the coarse grid, grown by a pixel
    cand = cv2.dilate(((aux_s[1] > 0) | (aux_s[2] > 0)).astype(np.uint8), np.ones((3, 3), np.uint8))
    if f > 1:
        cand = cv2.resize(cand, (wd, h), interpolation=cv2.INTER_NEAREST)
    rows, cols = np.nonzero(cand.astype(bool) & ok)
    if rows.size == 0:
        return
    if f > 1:  # bilinear weights of the candidates on the coarse grid
        hs, ws = rim_s.shape[1:]
        fy = np.clip((rows + 0.5) / f - 0.5, 0, hs - 1).astype(f32)
        fx = np.clip((cols + 0.5) / f - 0.5, 0, ws - 1).astype(f32)
        y0, x0 = np.minimum(fy.astype(np.int64), hs - 2), np.minimum(fx.astype(np.int64), ws - 2)
        y0, x0 = np.maximum(y0, 0), np.maximum(x0, 0)
        wy, wx = fy - y0, fx - x0
        y1, x1 = np.minimum(y0 + 1, hs - 1), np.minimum(x0 + 1, ws - 1)

    def at(a: np.ndarray) -> np.ndarray:
        """A coarse map (k, h', w') at the candidates (k, n), bilinear."""
        if f == 1:
            return a[:, rows, cols]
        top = a[:, y0, x0] * (1 - wx) + a[:, y0, x1] * wx
        bottom = a[:, y1, x0] * (1 - wx) + a[:, y1, x1] * wx
        return (top * (1 - wy) + bottom * wy).astype(f32)

    rim = np.maximum(at(rim_s), 0)
    t_rim, trust, grey = at(aux_s)
    xp, sp = x[:, rows, cols], spec[rows, cols]
    xmin = np.minimum(np.minimum(xp[0], xp[1]), xp[2])
    xm = (xp[0] + xp[1] + xp[2]) * f32(1 / 3)
    s_col = (xmin - t_rim * xm) / np.maximum(f32(1) - t_rim, f32(1e-3))
    s_new = sp + trust * np.maximum(s_col - sp, 0)
    hat = np.maximum(xp - sp, 0) - rim
    hmin = np.maximum(np.minimum(np.minimum(hat[0], hat[1]), hat[2]), 0)
    s_new = s_new + grey * np.maximum(sp + hmin - s_new, 0)
    s_new = np.clip(s_new, 0, np.maximum(xmin, 0))
    d_new = xp - s_new
    emptied = (s_new >= f32(0.95) * xmin) & (grey > 0)
    d_new[:, emptied] = np.minimum(rim[:, emptied], xp[:, emptied])  # no negative specular
    spec[rows, cols] = s_new
    diffuse[rows, cols] = (d_new * w.astype(f32)[:, None]).T


def separate(
    cube: np.ndarray,
    illuminant: np.ndarray,
    *,
    ior: float = IOR,
    depolarization: float = DEPOLARIZATION,
    slope_sigma: float = SLOPE_SIGMA_PX,
    residual_sigma: float = RESIDUAL_SIGMA_PX,
    noise_floor: float = NOISE_FLOOR,
    rho_min: float = RHO_MIN,
    min_share: tuple[float, float] = MIN_SHARE,
    core_radius: float = CORE_RADIUS_PX,
) -> Separation:
    """Diffuse and specular parts of one camera's cube (module doc).

    Parameters
    ----------
    cube
        (H, W, 3 colours, 4 angles 0/45/90/135 deg) float32 flat-fielded intensities; NaN
        pixels stay NaN.
    illuminant
        (3,) the camera's response to a white (any common scale), e.g. the white master's
        channel levels.
    ior, depolarization, slope_sigma, residual_sigma, noise_floor, rho_min, min_share, core_radius
        Model constants (module doc); sigmas and the core radius in pixels of a 612-px-wide
        frame (``core_radius=0`` skips the highlight-core step).

    Returns
    -------
    Separation
        ``diffuse`` (H, W, 3) and ``specular`` (H, W), float32.
    """
    cube = np.asarray(cube, np.float32)
    if cube.ndim != 4 or cube.shape[2:] != (3, 4):
        raise ValueError(f"cube has shape {cube.shape}, expected (H, W, 3, 4)")
    w = np.asarray(illuminant, np.float64).reshape(3)
    if not np.all(w > 0):
        raise ValueError(f"illuminant colour must be positive, got {w}")
    h, wd = cube.shape[:2]
    sig_b, sig_r = slope_sigma * wd / REFERENCE_WIDTH_PX, residual_sigma * wd / REFERENCE_WIDTH_PX
    f32 = np.float32
    blocks = [slice(r, min(h, r + BLOCK_ROWS)) for r in range(0, h, BLOCK_ROWS)]
    maps = {k: np.empty((h, wd), f32) for k in ("xm", "qrm", "qim", "num_r", "num_i", "own")}
    ok = np.empty((h, wd), bool)
    planes = np.empty((3, 3, h, wd), f32)  # x, qr, qi per colour: later passes read these
    # pass 1 (row blocks, in cache): means and the colour regression's sums
    for rows in blocks:
        x, qr, qi, ok[rows] = _planes(cube[rows], w)
        planes[0, :, rows], planes[1, :, rows], planes[2, :, rows] = x, qr, qi
        xm = (x[0] + x[1] + x[2]) * f32(1 / 3)
        maps["xm"][rows] = xm
        maps["qrm"][rows] = (qr[0] + qr[1] + qr[2]) * f32(1 / 3)
        maps["qim"][rows] = (qi[0] + qi[1] + qi[2]) * f32(1 / 3)
        dx = x - xm
        maps["num_r"][rows] = np.einsum("chw,chw->hw", dx, qr)  # sum over colours (sum dx = 0)
        maps["num_i"][rows] = np.einsum("chw,chw->hw", dx, qi)
        maps["own"][rows] = np.einsum("chw,chw->hw", dx, dx)  # the pixel's own colour spread
    # 1. specular-free slope B of q against x across colours, averaged over a neighbourhood
    den = np.maximum(_smooth(maps["own"], sig_b), f32(1e-8))
    br = _smooth(maps.pop("num_r"), sig_b) / den
    bi = _smooth(maps.pop("num_i"), sig_b) / den
    # how chromatic the neighbourhood is (its colour spread / its level): B, a slope across
    # the colours, is only measurable on a chromatic body
    chroma = _ramp(np.sqrt(den) / np.maximum(maps["xm"], f32(1e-6)), *CHROMA_FOR_B)
    del den
    # 2. polarized residual R: the achromatic (specular) polarization, and how achromatic it is
    rr = maps["qrm"] - maps["xm"] * br
    ri = maps["qim"] - maps["xm"] * bi
    res2 = np.empty((h, wd), f32)
    for rows in blocks:
        x, qr, qi = planes[:, :, rows]
        er = qr - rr[rows] - x * br[rows]
        ei = qi - ri[rows] - x * bi[rows]
        res2[rows] = np.einsum("chw,chw->hw", er, er) + np.einsum("chw,chw->hw", ei, ei)
    rr, ri, res2 = _smooth(rr, sig_r), _smooth(ri, sig_r), _smooth(res2, sig_r)
    rho_d_max, rho_s_of_rho_d = _rho_s_lookup(float(ior), float(depolarization))
    lut_scale = f32((len(rho_s_of_rho_d) - 1) / rho_d_max)
    spec = np.empty((h, wd), f32)
    diffuse = np.empty((h, wd, 3), f32)
    qrm_s, qim_s = _smooth(maps["qrm"], sig_r), _smooth(maps["qim"], sig_r)
    # pass 3 (row blocks): the specular amount
    for rows in blocks:
        b_r, b_i, r_r, r_i, e2 = br[rows], bi[rows], rr[rows], ri[rows], res2[rows]
        xm, own = maps["xm"][rows], maps["own"][rows]
        bmag = np.hypot(b_r, b_i)
        rho_d = np.minimum(bmag, f32(rho_d_max))
        rho_s = rho_s_of_rho_d[(rho_d * lut_scale).astype(np.int32)]
        # the specular polarization is perpendicular to the diffuse one (B): where B is known,
        # only the part of R opposite to B is specular; where it is not (grey surfaces), only
        # the polarized amount is removed (as U would), never divided by rho
        b_err = np.sqrt(e2 / np.maximum(own, f32(1e-12)))
        rel = np.clip((bmag / np.maximum(b_err, f32(1e-12)) - 2) * f32(0.5), 0, 1)
        rel *= chroma[rows]
        floor = f32(noise_floor) * xm
        opp = np.maximum(-(r_r * b_r + r_i * b_i) / np.maximum(bmag, f32(1e-12)) - floor, 0)
        mag2 = np.square(np.maximum(np.hypot(r_r, r_i) - floor, 0))
        gate = mag2 / np.maximum(mag2 + e2, f32(1e-20))
        s = rel * gate * opp / np.maximum(rho_s + rho_d, f32(rho_min))
        own_pol = np.maximum(np.hypot(qrm_s[rows], qim_s[rows]) - floor, 0)
        s += (1 - rel) * own_pol  # where B is unknown: the polarized amount, as U removes
        spec[rows] = s / np.maximum(xm, f32(1e-12))
    del qrm_s, qim_s
    # 3. small shares are not told apart from model error and noise (diffuse polarization,
    # faint sheen): ramped to zero where the share, averaged over the residual's
    # neighbourhood, is below ``min_share`` (an isolated noisy pixel is not a highlight)
    lo, hi = min_share
    ramp = np.clip((_blur(spec, sig_r) - f32(lo)) * f32(1 / (hi - lo)), 0, 1)
    # pass 4 (row blocks): no negative diffuse light; the diffuse light
    for rows in blocks:
        s = spec[rows] * ramp[rows] * maps["xm"][rows]
        x, okb = planes[0, :, rows], ok[rows]
        s = np.clip(s, 0, np.maximum(np.minimum(np.minimum(x[0], x[1]), x[2]), 0))
        d = np.moveaxis((x - s) * w.astype(f32)[:, None, None], 0, -1)
        if not okb.all():
            d[~okb] = np.nan
            s[~okb] = np.nan
        spec[rows] = s
        diffuse[rows] = d
    del ramp
    if core_radius > 0:
        _refine_cores(planes[0], spec, ok, w, core_radius * wd / REFERENCE_WIDTH_PX, diffuse)
    return Separation(diffuse, spec)


def diffuse_cube(diffuse: np.ndarray) -> np.ndarray:
    """The diffuse part as an unpolarized cube (H, W, 3, 4): ``I(theta) = D / 2`` at every angle,
    so any cube consumer (fusion, Stokes) carries it like the measured light."""
    half = np.float32(0.5) * np.asarray(diffuse, np.float32)
    return np.repeat(half[..., None], 4, axis=-1)


def illuminant_from_master(master: xr.Dataset) -> np.ndarray:
    """A camera's illuminant colour (3,) in flat-fielded units: the corrected white's level per
    colour, ``mean(w) - mean(d)`` (``flatfield.correct``) averaged over the angles."""
    level = master["white_mean"].values - master["dark_mean"].values  # (colour, angle)
    return np.asarray(level, np.float64).reshape(3, -1).mean(axis=1)


def add_separation(cube: xr.Dataset, illuminant: np.ndarray) -> xr.Dataset:
    """``cube`` (a per-camera cube Dataset, ``intensity`` (colour, angle, y, x)) with
    ``diffuse`` (colour, y, x) and ``specular`` (y, x) added (``separate``)."""
    da = cube["intensity"].transpose("y", "x", "colour", "angle")
    if [str(c) for c in da["colour"].values] != list(COLOURS) or [
        int(a) for a in da["angle"].values
    ] != list(ANGLES_DEG):
        da = da.sel(colour=list(COLOURS), angle=list(ANGLES_DEG))
    parts = separate(da.values, illuminant)
    units = cube["intensity"].attrs.get("units", "")
    out = cube.copy()
    out["diffuse"] = (
        ("colour", "y", "x"),
        np.moveaxis(parts.diffuse, -1, 0),  # (3, H, W) view of separate's (H, W, 3)
        {"units": units, "long_name": "diffuse part of S0 (spectropol.preprocess.separation)"},
    )
    out["specular"] = (
        ("y", "x"),
        parts.specular,
        {
            "units": "illuminant units: specular S0 of a colour = specular x illuminant[colour]",
            "long_name": "specular part of S0 (spectropol.preprocess.separation)",
        },
    )
    out.attrs["illuminant"] = [float(v) for v in np.asarray(illuminant).ravel()]
    return out
