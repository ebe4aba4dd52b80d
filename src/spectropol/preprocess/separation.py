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

Estimate (per-pixel passes compiled by numba in ``separation_kernels``, each reading the cube
once; neighbourhood maps with OpenCV):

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
3. ``s`` is clipped to ``[0, min_c x_c]`` (no negative diffuse light); diffuse intensities are
   ``D_c = (x_c - s) w_c``, the specular intensity ``s`` (illuminant units, i.e. the S0 a white
   would have reflected specularly, per colour times ``w_c``).
4. The veil (``highlights.remove_veil``, ``veil_radius``): a glossy surface mirroring the room
   is whitened everywhere by a weakly polarized veil; where the polarization found specular
   light, a chromatic material's whiteness is its most saturated pixel's nearby (same hue),
   and the dichromatic model gives the veil.
5. Highlight cores (``highlights.fill_highlights``, ``core_radius``): near normal incidence a
   highlight is barely polarized and a clipped one is off the model, so steps 1-4 leave it in
   the diffuse light as a blob brighter and whiter than its rim.  Its diffuse light is filled
   in from the rim (inpainted per colour: the material's colour and shading continued
   through it), or, where the body is chromatic and the pixel's specular-free hue agrees with
   the fill's, the dichromatic projection with the fill's whiteness.

The method's baseline, ``U = S0 - sqrt(S1^2 + S2^2)`` (``unpolarized_baseline``), removes only
the polarized part of the light.  Sizes (``slope_sigma``, ``residual_sigma``, ``core_radius``,
``veil_radius``) are in pixels of the 612-px-wide small frame and scale with the frame width.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
import xarray as xr

from ..core.constants import ANGLES_DEG, COLOURS
from ..core.fresnel import diffuse_dolp, fresnel
from . import separation_kernels as kernels
from .highlights import (
    REFERENCE_WIDTH_PX,
    VEIL_RADIUS_PX,
    fill_highlights,
    remove_veil,
    soft_step,
)

IOR = 1.5
"""Refractive index assumed for the dielectric surfaces (plastics, paints, glass)."""
DEPOLARIZATION = 0.6
"""Fraction of the Fresnel-predicted specular DoLP kept by a real (rough) surface."""
SLOPE_SIGMA_PX = 4.0
RESIDUAL_SIGMA_PX = 1.5
# REFERENCE_WIDTH_PX (612, from .highlights): the frame width the pixel sizes refer to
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


CORE_RADIUS_PX = 14.0
"""Radius of the largest highlight core whose diffuse light is filled from its rim
(``spectropol.preprocess.highlights``)."""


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
    veil_radius: float = VEIL_RADIUS_PX,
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
    ior, depolarization, slope_sigma, residual_sigma, noise_floor, rho_min, min_share
        Model constants (module doc); sigmas in pixels of a 612-px-wide frame.
    core_radius, veil_radius
        Largest highlight core and the veil's neighbourhood, in pixels of a 612-px-wide frame
        (0 skips the step).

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
    inv = (1.0 / w).astype(f32)
    # pass 1: the planes in illuminant units, their means and the colour regression's sums
    x, maps, ok = kernels.colour_sums(cube, inv)
    xm, own = maps[0], maps[5]
    # 1. specular-free slope B of q against x across colours, averaged over a neighbourhood
    den = np.maximum(_smooth(own, sig_b), f32(1e-8))
    br = _smooth(maps[3], sig_b) / den
    bi = _smooth(maps[4], sig_b) / den
    # how chromatic the neighbourhood is (its colour spread / its level): B, a slope across
    # the colours, is only measurable on a chromatic body
    chroma = soft_step(np.sqrt(den) / np.maximum(xm, f32(1e-6)), *CHROMA_FOR_B)
    del den
    # 2. polarized residual R: the achromatic (specular) polarization, and how achromatic it is
    rr = maps[1] - xm * br
    ri = maps[2] - xm * bi
    res2 = kernels.colour_residual(cube, inv, rr, ri, br, bi)
    rr, ri, res2 = _smooth(rr, sig_r), _smooth(ri, sig_r), _smooth(res2, sig_r)
    rho_d_max, rho_s_of_rho_d = _rho_s_lookup(float(ior), float(depolarization))
    lut_scale = f32((len(rho_s_of_rho_d) - 1) / rho_d_max)
    # the specular polarization is perpendicular to the diffuse one (B): where B is known,
    # only the part of R opposite to B is specular; where it is not (grey surfaces), only
    # the polarized amount is removed (as U would), never divided by rho
    share = kernels.specular_share(
        br, bi, rr, ri, res2, xm, own, chroma, _smooth(maps[1], sig_r), _smooth(maps[2], sig_r),
        rho_s_of_rho_d, lut_scale, f32(rho_d_max), f32(noise_floor), f32(rho_min),
    )  # fmt: skip
    del br, bi, rr, ri, res2, chroma
    # 3. small shares are not told apart from model error and noise (diffuse polarization,
    # faint sheen): ramped to zero where the share, averaged over the residual's
    # neighbourhood, is below ``min_share`` (an isolated noisy pixel is not a highlight)
    ramp = soft_step(_blur(share, sig_r), *min_share)
    # 4. no negative diffuse light; the diffuse light
    spec, diffuse = kernels.diffuse_parts(x, ok, w.astype(f32), share, ramp, xm)
    del share, ramp, maps
    if veil_radius > 0:
        remove_veil(x, spec, ok, w, veil_radius * wd / REFERENCE_WIDTH_PX, diffuse)
    if core_radius > 0:
        fill_highlights(x, spec, ok, w, core_radius * wd / REFERENCE_WIDTH_PX, diffuse)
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
