"""Sensor model: CPFA sampling of the light field, then photons to 12-bit digital numbers.

``intensity_mosaic`` samples the expected per-pixel value (full-scale units) straight from the
Stokes maps with the layout's 4x4 super-pixel (strided slices, no 12-channel cube needed)::

    I = dark + V * 0.5 * (S0 + eta * (S1 cos 2theta + S2 sin 2theta))

``expose`` turns it into a raw frame.  Per pixel: signal electrons = (I - dark) * FS * gain *
PRNU, plus the dark current of hot pixels; photon shot noise and read noise as one Gaussian of
variance ``e + read_noise^2`` (Poisson is Gaussian at these counts); full-well clip; back to DN
with the black level, per-pixel DSNU and a column pattern; rounding and the ADC clip at 4095.
The fixed patterns (DSNU, column offsets, PRNU, hot pixels) are fixed per camera (seeded by the
rig), identical in every frame, as on a real sensor.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..core.constants import ANGLES_DEG, COLOURS
from ..core.layouts import Layout
from .rig import Camera


def intensity_mosaic(
    stokes: np.ndarray, vig: np.ndarray, dark: float, eta: float, layout: Layout
) -> np.ndarray:
    """Expected mosaic (H, W) float32 from Stokes planes (3 colours, 3, H, W), vignetting (H, W)."""
    h, w = stokes.shape[2:]
    out = np.empty((h, w), np.float32)
    for dy in range(4):
        for dx in range(4):
            c = COLOURS.index(layout.colour_at(dy, dx))
            th = np.deg2rad(layout.angle_at(dy, dx))
            sub = stokes[c, :, dy::4, dx::4]
            pol = np.float32(np.cos(2 * th)) * sub[1] + np.float32(np.sin(2 * th)) * sub[2]
            out[dy::4, dx::4] = dark + vig[dy::4, dx::4] * np.float32(0.5) * (
                sub[0] + np.float32(eta) * pol
            )
    return out


def intensity_cube(stokes: np.ndarray, vig: np.ndarray, dark: float, eta: float) -> np.ndarray:
    """Expected value of every (colour, angle), (H, W, 3, 4) float32, from planes (3, 3, H, W)."""
    h, w = stokes.shape[2:]
    out = np.empty((h, w, len(COLOURS), len(ANGLES_DEG)), np.float32)
    for c in range(len(COLOURS)):
        for i, a in enumerate(ANGLES_DEG):
            th = np.deg2rad(a)
            pol = (
                np.float32(np.cos(2 * th)) * stokes[c, 1]
                + np.float32(np.sin(2 * th)) * stokes[c, 2]
            )
            out[..., c, i] = dark + vig * np.float32(0.5) * (stokes[c, 0] + np.float32(eta) * pol)
    return out


@dataclass(frozen=True)
class FixedPattern:
    """Per-camera fixed patterns: DSNU (H, W) DN, column offsets (W,) DN, PRNU, hot pixels."""

    dsnu: np.ndarray
    column: np.ndarray
    prnu: np.ndarray
    hot_rows: np.ndarray
    hot_cols: np.ndarray
    hot_dn: np.ndarray


@functools.lru_cache(maxsize=4)
def fixed_pattern(cam: Camera) -> FixedPattern:
    """The camera's fixed patterns (cached; seeded by the camera)."""
    s = cam.sensor
    h, w = cam.shape
    rng = np.random.default_rng(cam.seed)
    dsnu = (s.dsnu_dn * rng.standard_normal((h, w), dtype=np.float32)).astype(np.float32)
    column = (s.column_fpn_dn * rng.standard_normal(w, dtype=np.float32)).astype(np.float32)
    prnu = (1.0 + s.prnu * rng.standard_normal((h, w), dtype=np.float32)).astype(np.float32)
    n_hot = max(s.min_hot_pixels, round(s.hot_pixel_fraction * h * w))
    flat = rng.choice(h * w, size=n_hot, replace=False)
    lo, hi = np.log(s.hot_dn[0]), np.log(s.hot_dn[1])
    hot_dn = np.exp(rng.uniform(lo, hi, n_hot)).astype(np.float32)
    for arr in (dsnu, column, prnu):
        arr.flags.writeable = False
    return FixedPattern(dsnu, column, prnu, flat // w, flat % w, hot_dn)


def quantise(mosaic: np.ndarray, bit_depth: int = 12) -> np.ndarray:
    """Noiseless ADC: round the full-scale mosaic to uint16 codes in [0, 2^bit_depth - 1]."""
    fs = float((1 << bit_depth) - 1)
    return np.clip(np.rint(mosaic * fs), 0, fs).astype(np.uint16)


def expose(mosaic: np.ndarray, cam: Camera, rng: np.random.Generator | None) -> np.ndarray:
    """Raw frame (H, W) uint16 from the expected mosaic (full-scale units, incl. black level).

    ``rng=None`` gives the noiseless frame ``quantise(mosaic)``.
    """
    s = cam.sensor
    if rng is None:
        return quantise(mosaic, s.bit_depth)
    fs = np.float32(s.full_scale_dn)
    fp = fixed_pattern(cam)
    gain = np.float32(s.gain_e_per_dn)
    electrons = np.maximum(mosaic - np.float32(s.dark_level), 0) * (fs * gain) * fp.prnu
    electrons[fp.hot_rows, fp.hot_cols] += fp.hot_dn * gain
    sigma = np.sqrt(electrons + np.float32(s.read_noise_e**2))
    electrons += sigma * rng.standard_normal(electrons.shape, dtype=np.float32)
    np.minimum(electrons, np.float32(s.full_well_e), out=electrons)
    dn = electrons / gain + (np.float32(s.dark_offset_dn) + fp.dsnu + fp.column[None, :])
    return np.clip(np.rint(dn), 0, fs).astype(np.uint16)
