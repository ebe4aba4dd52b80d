"""Colour from reflectance: XYZ with the CIE 1931 2-degree observer, then 8-bit sRGB.

Every recipe is linear up to the transfer curve, so it is carried as matrices:

* ``XYZ = weights.T @ r`` for a reflectance r (36 samples, 380..730 nm step 10), so with the
  reconstruction matrix M (36 x 6) the XYZ of an intensity vector I is ``(weights.T @ M) @ I``;
* ``rgb_linear = gain * to_rgb @ (XYZ / scale)`` where ``scale`` is 1 or the image-wide maximum
  of XYZ (all three components, ``normalise_by_max``);
* ``sRGB = OETF(rgb_linear)`` (IEC 61966-2-1), clipped to [0, 1] and rounded to 8 bits.

Two recipes:

``standard``
    Reflectance under an illuminant from colour-science's ``SDS_ILLUMINANTS`` (D65 default) with
    ``MSDS_CMFS['CIE 1931 2 Degree Standard Observer']``: ``weights = cmf * S / sum(ybar * S)``, so
    a perfect white reflector has Y = 1 (exposure fixed by the reference white, the same for the
    total and the unpolarized image). XYZ -> linear sRGB by Bradford adaptation from the
    illuminant's white to D65 and the sRGB matrix (what ``colour.XYZ_to_sRGB`` does).

``published``
    The published database's recipe: C = the CMF table at 380..730 nm step 10 (every other row
    of the 5-nm ``ciexyz31.csv``), ``XYZ = C.T r * 100 / sum(C_y)``, XYZ divided by its maximum
    over the whole image, Bradford E -> D65, sRGB matrix, times 2, sRGB OETF, clip.

Matrices (Bradford, sRGB) and the transfer curve come from colour-science; the 8-bit encoding
indexes a 65536-entry look-up table of colour-science's sRGB OETF (within one 8-bit step of
the exact curve). Images are encoded in blocks of ``ENCODE_PIXELS`` pixels, the block's
temporaries kept in cache (measured 2x faster than whole-image passes on 1330 x 1920).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import colour
import numpy as np

from ..core.constants import WAVELENGTHS_NM
from ..core.illuminants import illuminant_spd

OBSERVER = "CIE 1931 2 Degree Standard Observer"
RECIPES: tuple[str, ...] = ("standard", "published")
_LUT_SIZE = 1 << 16
ENCODE_PIXELS = 16384
"""Pixels per block of the 8-bit encoding."""
_INDEX_HALF = np.float32(0.5)
_INDEX_TOP = np.float32(_LUT_SIZE - 1) + _INDEX_HALF


@dataclass(frozen=True)
class ColourRecipe:
    """Reflectance -> 8-bit sRGB as matrices (see module docstring); float64 parameters."""

    name: str
    weights: np.ndarray  # (36, 3): XYZ = weights.T @ r
    to_rgb: np.ndarray  # (3, 3): linear sRGB = to_rgb @ XYZ
    gain: float = 1.0
    normalise_by_max: bool = False

    def xyz_from_intensity(self, matrix: np.ndarray) -> np.ndarray:
        """(3, 6) float32 matrix taking intensities straight to XYZ through ``matrix`` (36 x 6)."""
        return (self.weights.T @ np.asarray(matrix, dtype=np.float64)).astype(np.float32)

    def scale(self, xyz: np.ndarray) -> float:
        """Divisor of XYZ: its finite maximum over the image, or 1 (standard recipe)."""
        if not self.normalise_by_max:
            return 1.0
        xyz = np.asarray(xyz)
        peak = float(np.fmax.reduce(xyz, axis=None)) if xyz.size else -np.inf  # NaN skipped
        if np.isinf(peak):  # +-inf values: the maximum over finite values only
            peak = float(np.max(xyz, where=np.isfinite(xyz), initial=-np.inf))
        if not peak > 0:
            raise ValueError(f"XYZ maximum is {peak}; the image has no positive colour signal")
        return peak

    def to_srgb8(self, xyz: np.ndarray, scale: float | None = None) -> np.ndarray:
        """8-bit sRGB (..., 3) uint8 from XYZ (3, ...); NaN pixels become black."""
        if scale is None:
            scale = self.scale(xyz)
        xyz = np.asarray(xyz, dtype=np.float32)
        flat = xyz.reshape(3, -1)  # (3, pixels)
        # linear sRGB in units of look-up table steps
        m_t = (self.to_rgb.T * (self.gain / scale * (_LUT_SIZE - 1))).astype(np.float32)
        out = np.empty((flat.shape[1], 3), np.uint8)
        lin = np.empty((min(ENCODE_PIXELS, flat.shape[1]), 3), np.float32)
        for a in range(0, flat.shape[1], ENCODE_PIXELS):
            b = min(a + ENCODE_PIXELS, flat.shape[1])
            np.matmul(flat[:, a:b].T, m_t, out=lin[: b - a])
            _encode_steps(lin[: b - a], out[a:b])
        return out.reshape(xyz.shape[1:] + (3,))


def cmfs(wavelengths: np.ndarray = WAVELENGTHS_NM) -> np.ndarray:
    """CIE 1931 2-degree colour matching functions (n, 3) at ``wavelengths`` (nm)."""
    return np.asarray(colour.MSDS_CMFS[OBSERVER][np.asarray(wavelengths, dtype=np.float64)])


def xyz_to_srgb_matrix(white_xyz: np.ndarray) -> np.ndarray:
    """Linear sRGB from XYZ whose white is ``white_xyz``: Bradford to D65, then sRGB (3, 3)."""
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    d65 = colour.xy_to_XYZ(srgb.whitepoint)
    cat = colour.adaptation.matrix_chromatic_adaptation_VonKries(
        np.asarray(white_xyz, dtype=np.float64), d65, transform="Bradford"
    )
    return np.asarray(srgb.matrix_XYZ_to_RGB) @ cat


def standard_recipe(illuminant: str = "D65") -> ColourRecipe:
    """Reflectance under ``illuminant``; perfect white has Y = 1, XYZ -> sRGB via Bradford."""
    weighted = cmfs() * illuminant_spd(illuminant)[:, None]
    weights = weighted / weighted[:, 1].sum()
    white = weights.sum(axis=0)  # XYZ of a perfect reflector, Y = 1
    return ColourRecipe(f"standard:{illuminant}", weights, xyz_to_srgb_matrix(white))


def published_cmfs(table: np.ndarray, wavelengths: np.ndarray = WAVELENGTHS_NM) -> np.ndarray:
    """Rows of a (n, 4) CMF table [nm, x, y, z] at ``wavelengths`` (the 5-nm table's every other
    row from 380 nm); ValueError when a wavelength is missing."""
    table = np.asarray(table, dtype=np.float64)
    rows = np.searchsorted(table[:, 0], wavelengths)
    rows = np.minimum(rows, len(table) - 1)
    if not np.allclose(table[rows, 0], wavelengths):
        missing = sorted(set(np.asarray(wavelengths).tolist()) - set(table[:, 0].tolist()))
        raise ValueError(f"CMF table lacks wavelengths {missing[:5]} nm")
    return table[rows, 1:4]


def published_recipe(cmf_table: np.ndarray) -> ColourRecipe:
    """The published recipe from the database's ``ciexyz31.csv`` table (n, 4)."""
    c = published_cmfs(cmf_table)
    weights = c * (100.0 / c[:, 1].sum())
    return ColourRecipe("published", weights, xyz_to_srgb_matrix(np.ones(3)), 2.0, True)


@lru_cache(maxsize=1)
def _srgb8_lut() -> np.ndarray:
    x = np.linspace(0.0, 1.0, _LUT_SIZE)
    return np.round(255.0 * colour.models.eotf_inverse_sRGB(x)).astype(np.uint8)


def encode_srgb8(linear: np.ndarray) -> np.ndarray:
    """8-bit sRGB from linear sRGB (any shape): clip to [0, 1], OETF, round; NaN -> 0.

    Parameters
    ----------
    linear
        Linear sRGB values (1 = white).

    Returns
    -------
    numpy.ndarray
        uint8 codes of the same shape.

    Examples
    --------
    >>> encode_srgb8(np.array([0.0, 0.5, 1.0, 2.0, np.nan])).tolist()
    [0, 188, 255, 255, 0]
    """
    steps = np.asarray(linear, dtype=np.float32) * np.float32(_LUT_SIZE - 1)
    out = np.empty(steps.shape, np.uint8)
    _encode_steps(steps, out)
    return out


def _encode_steps(steps: np.ndarray, out: np.ndarray) -> None:
    """``out`` (uint8) = the look-up table at ``steps`` (linear sRGB x (LUT size - 1), float32,
    overwritten) rounded and clipped to the table; NaN -> 0."""
    np.add(steps, _INDEX_HALF, out=steps)
    np.fmax(steps, _INDEX_HALF, out=steps)  # fmax: NaN -> the first entry
    np.fmin(steps, _INDEX_TOP, out=steps)
    np.take(_srgb8_lut(), steps.astype(np.uint16), out=out)
