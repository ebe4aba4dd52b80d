"""Baseline: per-channel bilinear interpolation on each channel's own lattice.

Each (colour, angle) channel is interpolated on its half-resolution cell grid (tent kernel for
R and B, cross kernel for the G quincunx), then upsampled 2x with the correct sub-cell phase.
Equivalent to bilinear interpolation from the pitch-4 samples; exact at the samples.
"""

from __future__ import annotations

import numpy as np

from ...core.constants import ANGLES_DEG, COLOURS
from ...core.layouts import Layout
from ._grid import angle_offset, colour_masks, interpolate, upsample


def bilinear(raw: np.ndarray, layout: Layout) -> np.ndarray:
    """Demosaic a float32 mosaic (H, W) into (H, W, 3, 4) by per-channel bilinear interpolation.

    Returns a view of a channel-first buffer (each (colour, angle) plane contiguous).
    """
    shape = raw.shape
    out = np.empty((len(COLOURS), len(ANGLES_DEG), *shape), dtype=np.float32)
    masks = None
    for ai, angle in enumerate(ANGLES_DEG):
        off = angle_offset(layout, angle)
        cell = np.ascontiguousarray(raw[off[0] :: 2, off[1] :: 2])
        if masks is None:
            masks = colour_masks(layout, cell.shape)
        for ci, colour in enumerate(COLOURS):
            dense = interpolate(cell * masks[ci], masks[ci], quincunx=colour == "G")
            out[ci, ai] = upsample(dense, off, shape)
    return np.moveaxis(out, (0, 1), (2, 3))
