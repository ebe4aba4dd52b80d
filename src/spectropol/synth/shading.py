"""Polarized shading of dielectric surfaces: per-pixel Stokes (S0, S1, S2) per colour.

Units: a Lambertian white (reflectance 1) under irradiance 1 gives ``S0 = response @ 1`` (the
camera's colour responses, full-scale units); specular terms are radiance x pi in the same units.

Terms, for a surface of refractive index ``n`` seen from unit direction ``v``:

* **Diffuse**: albedo x (ambient + sum over lamps of shadowed cosine irradiance).  Light leaving
  the body is refracted out, so it is weakly polarized *parallel* to the plane of emission, with
  DoLP from the Fresnel transmission coefficients at the emission angle (Atkinson & Hancock).
* **Specular (lamps)**: Beckmann microfacet lobe ``D(h)`` times the Fresnel reflectances
  ``Rs, Rp`` at the microfacet incidence angle; polarized *perpendicular* to the plane of
  incidence (``l``, ``v``): DoLP = (Rs - Rp) / (Rs + Rp).  The lobe colour is the illuminant's
  (dielectric highlights are white).
* **Specular (environment)**: the uniform ambient mirrored by the interface, Fresnel at the
  viewing angle, polarized perpendicular to the plane (n, v); its DoLP fades with roughness.

The E-field direction ``e`` (3-D, perpendicular to ``v``) is expressed in the viewing camera's
frame and projected on its sensor: AoLP ``phi = atan2(-e_y, e_x)`` (counter-clockwise from the
+x (column) axis with rows pointing down), so a polarizer at ``theta`` transmits
``0.5 (S0 + S1 cos 2theta + S2 sin 2theta)`` with ``S1 = P cos 2phi``, ``S2 = P sin 2phi``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.fresnel import diffuse_dolp, fresnel
from .geometry import dot

LOBE_CUTOFF = 1e-5
"""Lamp lobe weights below this (full scale per unit Fresnel) are skipped (< 0.1 DN)."""


@dataclass
class Surface:
    """Hit points of n rays: geometry, optical properties and texture blend."""

    p: np.ndarray  # (3, n) world, mm
    normal: np.ndarray  # (3, n) outward unit normals
    ior: np.ndarray  # (n,)
    roughness: np.ndarray  # (n,)
    specular: np.ndarray  # (n,)
    mat_a: np.ndarray  # (n,) int16
    mat_b: np.ndarray  # (n,) int16
    mix: np.ndarray  # (n,) float32, weight of mat_b


def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors and norms of (3, n) vectors."""
    norm = np.sqrt(dot(v, v))
    return v / np.maximum(norm, 1e-12), norm


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of (3, n) vectors."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _angle_terms(e: np.ndarray, r_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cos 2phi, sin 2phi) of world E-field directions ``e`` (3, n) seen by a camera."""
    r = np.asarray(r_world, np.float32)
    ex = r[0, 0] * e[0] + r[0, 1] * e[1] + r[0, 2] * e[2]
    ey = -(r[1, 0] * e[0] + r[1, 1] * e[1] + r[1, 2] * e[2])
    den = np.maximum(ex * ex + ey * ey, 1e-12)
    return (ex * ex - ey * ey) / den, 2 * ex * ey / den


@dataclass
class Lighting:
    """View-independent lighting at the hit points."""

    to_light: list[np.ndarray]  # (3, n) unit vectors per lamp
    power: list[np.ndarray]  # (n,) lamp power / d^2 (no cosine)
    lit: list[np.ndarray]  # (n,) bool, lamp not shadowed
    irradiance: np.ndarray  # (n,) ambient + shadowed cosine irradiance
    ambient: float


def shade(
    s: Surface,
    light: Lighting,
    view_origin: np.ndarray,
    r_world: np.ndarray,
    albedo: np.ndarray,
    white: np.ndarray,
) -> np.ndarray:
    """Stokes (3 colours, 3, n) seen from ``view_origin`` by a camera with rotation ``r_world``.

    ``albedo`` (3, n) = the camera's colour responses to each point's reflectance;
    ``white`` (3,) = its responses to reflectance 1 (the illuminant colour).
    """
    v, _ = unit(np.asarray(view_origin, np.float32)[:, None] - s.p)
    cos_v = dot(s.normal, v)
    nrm = np.where(cos_v < 0, -s.normal, s.normal)  # thin surfaces seen from behind
    cos_v = np.abs(cos_v)
    cos_vc = np.maximum(cos_v, 0.05)

    # diffuse (weakly polarized parallel to the emission plane)
    diff = light.irradiance
    p_dir, _ = unit(nrm - cos_v * v)
    dc, ds = _angle_terms(p_dir, r_world)
    dpol = diffuse_dolp(cos_v, s.ior) * diff

    # environment reflection (polarized perpendicular to the (n, v) plane)
    s_dir, s_len = unit(cross(nrm, v))
    ec, es = _angle_terms(s_dir, r_world)
    rs, rp = fresnel(cos_v, s.ior)
    env = np.float32(light.ambient) * s.specular
    spec0 = env * 0.5 * (rs + rp)
    keep = np.clip(1.0 - s.roughness, 0.0, 1.0) * (s_len > 1e-6)
    spec1 = env * 0.5 * (rs - rp) * keep * ec
    spec2 = env * 0.5 * (rs - rp) * keep * es

    # lamp highlights, evaluated only where the lobe is not negligible
    alpha2 = np.maximum(s.roughness, 0.02) ** 2
    for l_dir, power, lit in zip(light.to_light, light.power, light.lit, strict=True):
        h, _ = unit(l_dir + v)
        cos_h = np.clip(dot(nrm, h), 1e-3, 1.0)
        c2 = cos_h * cos_h
        d = np.exp(-(1.0 - c2) / (c2 * alpha2)) / (alpha2 * c2 * c2)  # pi * Beckmann D
        facing = (dot(nrm, l_dir) > 0) & lit
        k = np.where(facing, s.specular * power * d / (4.0 * cos_vc), 0.0)
        sel = np.flatnonzero(k > LOBE_CUTOFF)
        if not len(sel):
            continue
        k, hs_, vs_ = k[sel], h[:, sel], v[:, sel]
        rs, rp = fresnel(np.clip(dot(l_dir[:, sel], hs_), 0.0, 1.0), s.ior[sel])
        sh_dir, sh_len = unit(cross(hs_, vs_))
        hc, hs = _angle_terms(sh_dir, r_world)
        pol = k * 0.5 * (rs - rp) * (sh_len > 1e-6)
        spec0[sel] += k * 0.5 * (rs + rp)
        spec1[sel] += pol * hc
        spec2[sel] += pol * hs

    white = np.asarray(white, np.float32)[:, None]
    out = np.empty((3, 3, s.p.shape[1]), np.float32)
    out[:, 0] = diff * albedo + spec0 * white
    out[:, 1] = (dpol * dc) * albedo + spec1 * white
    out[:, 2] = (dpol * ds) * albedo + spec2 * white
    return out
