"""Fresnel optics of a smooth dielectric: the renderer's shading and the separation share it.

``fresnel`` gives the power reflectances of light reflected off the surface (specular), and
``diffuse_dolp`` the degree of linear polarization of light leaving it after subsurface
scattering (diffuse), both from air onto index ``n``.
"""

from __future__ import annotations

import numpy as np


def fresnel(cos_i: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fresnel power reflectances (Rs, Rp) from air onto index ``n`` at incidence cosine.

    Parameters
    ----------
    cos_i : array_like
        Cosine of the incidence angle (clipped to [0, 1]).
    n : array_like
        Refractive index of the surface (air = 1); broadcasts with ``cos_i``.

    Returns
    -------
    tuple of ndarray
        (Rs, Rp), power reflectances perpendicular and parallel to the plane of incidence (1).

    Examples
    --------
    Normal incidence on glass reflects 4 %; at Brewster's angle Rp vanishes:

    >>> import numpy as np
    >>> rs, rp = fresnel(1.0, 1.5)
    >>> print(f"{rs:.4f} {rp:.4f}")
    0.0400 0.0400
    >>> rs, rp = fresnel(np.cos(np.arctan(1.5)), 1.5)
    >>> print(f"{rs:.4f} {rp:.4f}")
    0.1479 0.0000
    """
    cos_i = np.clip(cos_i, 0.0, 1.0)
    sin2_t = (1.0 - cos_i * cos_i) / (n * n)
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return rs * rs, rp * rp


def diffuse_dolp(cos_v: np.ndarray, n: np.ndarray) -> np.ndarray:
    """DoLP of diffuse light leaving a dielectric at emission cosine ``cos_v``.

    Parameters
    ----------
    cos_v : array_like
        Cosine of the emission (viewing) angle from the surface normal (clipped to [0, 1]).
    n : array_like
        Refractive index of the surface; broadcasts with ``cos_v``.

    Returns
    -------
    ndarray
        Degree of linear polarization (1), parallel to the plane of emission.

    Examples
    --------
    Unpolarized along the normal, rising towards grazing emission:

    >>> import numpy as np
    >>> np.round(diffuse_dolp(np.array([1.0, 0.5, 0.0]), 1.5), 4).tolist()
    [0.0, 0.0959, 0.3846]
    """
    cos_v = np.clip(cos_v, 0.0, 1.0)
    s2 = 1.0 - cos_v * cos_v
    num = (n - 1.0 / n) ** 2 * s2
    den = 2 + 2 * n * n - (n + 1.0 / n) ** 2 * s2 + 4 * cos_v * np.sqrt(np.maximum(n * n - s2, 0))
    return num / den
