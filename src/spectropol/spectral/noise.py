"""Per-pixel noise model of flat-fielded intensities, from a session's own dark and white frames.

The variance of one pixel's intensity (after demosaicking, flat-field and the angle
combination) is modelled per channel as ``var(I) = read + shot * I``: ``read`` is the temporal
variance of the dark frames, ``shot`` the slope from the dark to the white frames' variance
(photon noise is linear in the signal).  Variances are taken over the frame stack per pixel
(the stack's mean removed, so fixed patterns drop out) and averaged over valid pixels.

``session_noise`` builds the model of a session from its raw dark and white frames and the
flat-field masters, processed exactly as the captures (dark pattern removed, demosaicked,
flat-fielded, angles combined), on a central crop of each camera.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..core.constants import CAMERAS, COLOURS
from ..core.errors import InputError
from ..io import read_raw_frame
from ..preprocess.flatfield import correct, demosaic_frame
from .patches import combine_angles

NOISE_CROP_PX = 256
"""Side of the central crop (raw pixels) the session noise model is measured on."""
NOISE_MARGIN_PX = 8
"""Border of the crop dropped after demosaicking (the interpolation's edge effects)."""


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


def _crop_frames(
    frames: Sequence[str | Path | np.ndarray], master: xr.Dataset, win: dict[str, slice], mode: str
) -> np.ndarray:
    """Flat-fielded, angle-combined crops (F, 3, h, w) of raw frames (paths or (H, W) DN
    arrays), processed as captures."""
    sub = master.isel(win)
    bit_depth = int(master.attrs["bit_depth"])
    shape = master["valid"].shape
    out = []
    for frame in frames:
        raw = frame if isinstance(frame, np.ndarray) else read_raw_frame(frame, bit_depth, shape)
        raw = raw[win["y"], win["x"]]
        cube = correct(demosaic_frame(raw, sub), sub)["intensity"]
        planes = cube.transpose("colour", "angle", "y", "x").sel(colour=list(COLOURS)).values
        m = NOISE_MARGIN_PX
        out.append(combine_angles(planes, mode, axis=1)[:, m:-m, m:-m])
    return np.stack(out)


def session_noise(
    frames: Mapping[str, Mapping[str, Sequence[str | Path | np.ndarray]]],
    masters: Mapping[str, xr.Dataset],
    mode: str = "half_sum",
    crop: int = NOISE_CROP_PX,
) -> NoiseModel:
    """The six-channel noise model of a session from its own dark and white frames.

    Parameters
    ----------
    frames
        Camera -> ``{"dark": frames, "white": frames}`` raw frames (at least two of each):
        paths, or (H, W) arrays in DN.
    masters
        Camera -> flat-field master (``preprocess.flatfield.master_white``).
    mode
        Angle combination (``spectral.intensity``), as the chart and scene intensities.
    crop
        Side of the central crop in raw pixels (rounded down to the 8-pixel super-cell).

    Returns
    -------
    NoiseModel
        ``read`` and ``shot`` (6,) in the cube's intensity units, order ``CHANNELS``.
    """
    read, shot = [], []
    for cam in CAMERAS:
        if cam not in frames or cam not in masters:
            raise InputError(f"dark/white frames or the flat-field master of {cam!r} missing")
        h, w = masters[cam]["valid"].shape
        side = min(crop, h, w) // 8 * 8
        r0, c0 = (h - side) // 2 // 8 * 8, (w - side) // 2 // 8 * 8
        win = {"y": slice(r0, r0 + side), "x": slice(c0, c0 + side)}
        stacks = [_crop_frames(frames[cam][k], masters[cam], win, mode) for k in ("dark", "white")]
        model = noise_model(*stacks)
        read.append(model.read)
        shot.append(model.shot)
    return NoiseModel(np.concatenate(read), np.concatenate(shot))
