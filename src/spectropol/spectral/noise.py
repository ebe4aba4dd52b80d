"""Per-pixel noise model of flat-fielded intensities, from a session's own dark and white frames.

The variance of one pixel's intensity (after demosaicking, flat-field and the angle
combination) is modelled per channel as ``var(I) = read + shot * I``: ``read`` is the temporal
variance of the dark frames, ``shot`` the slope from the dark to the white frames' variance
(photon noise is linear in the signal).  Variances are taken over the frame stack per pixel
(the stack's mean removed, so fixed patterns drop out) and averaged over valid pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError


@dataclass(frozen=True)
class NoiseModel:
    """``var(I_k) = read[k] + shot[k] * I_k`` per channel k (intensity units of the cube)."""

    read: np.ndarray  # (K,)
    shot: np.ndarray  # (K,)

    def variance(self, intensities: np.ndarray) -> np.ndarray:
        """Variance (K, ...) of intensities (K, ...) (negative intensities count as 0)."""
        i_arr = np.asarray(intensities, np.float64)
        shape = (-1,) + (1,) * (i_arr.ndim - 1)
        return self.read.reshape(shape) + self.shot.reshape(shape) * np.maximum(i_arr, 0.0)

    def to_attrs(self) -> dict[str, list[float]]:
        """Plain lists for attrs / JSON."""
        return {"noise_read": self.read.tolist(), "noise_shot": self.shot.tolist()}


def _stack_stats(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean intensity (K,) and mean per-pixel temporal variance (K,) of frames (F, K, H, W)."""
    f = np.asarray(frames, np.float64)
    if f.ndim != 4 or f.shape[0] < 2:
        raise InputError(
            f"noise frames have shape {f.shape}, expected (frames >= 2, channel, y, x)",
            fix="give at least two dark and two white frames",
        )
    ok = np.isfinite(f).all(axis=(0, 1))
    var = f.var(axis=0, ddof=1)[:, ok].mean(axis=1)
    return f.mean(axis=0)[:, ok].mean(axis=1), var


def noise_model(dark: np.ndarray, white: np.ndarray) -> NoiseModel:
    """Noise model from flat-fielded dark and white frames, each (F, K, H, W).

    The frames must be processed exactly as the captures (demosaic, flat-field, angle
    combination), so the variances include what demosaicking does to noise.
    """
    m_d, v_d = _stack_stats(dark)
    m_w, v_w = _stack_stats(white)
    if np.any(m_w - m_d <= 0):
        raise InputError("white frames are not brighter than the dark frames in every channel")
    shot = np.maximum(v_w - v_d, 0.0) / (m_w - m_d)
    return NoiseModel(read=np.maximum(v_d, 0.0), shot=shot)
