"""Sample-grid helpers: per-angle cell grids, masked box statistics, phase-correct upsampling.

Every (colour, angle) channel of a CPFA lives on a lattice of pitch 4 (R, B) or a quincunx of
pitch 4 (G).  Taking the pixels of one angle, ``raw[ay::2, ax::2]``, gives a half-resolution
*cell grid* on which the colours form an ordinary Bayer pattern; all statistics are computed
there (4x fewer pixels than the frame) and only the final coefficients are upsampled.
"""

from __future__ import annotations

import cv2
import numpy as np

from ...core.constants import COLOURS
from ...core.layouts import Layout

BORDER = cv2.BORDER_REFLECT
"""Border rule of every filter (edge pixels repeated, keeps box statistics unbiased)."""

_TENT = np.array([0.5, 1.0, 0.5], dtype=np.float32)
_CROSS = np.array([[0, 0.25, 0], [0.25, 1, 0.25], [0, 0.25, 0]], dtype=np.float32)


def angle_offset(layout: Layout, angle: int) -> tuple[int, int]:
    """Position (ay, ax) of ``angle`` inside the 2x2 polarizer cell."""
    for ay in range(2):
        for ax in range(2):
            if layout.angles[ay][ax] == angle:
                return ay, ax
    raise ValueError(f"angle {angle} not in layout {layout.name}")


def colour_masks(layout: Layout, shape: tuple[int, int]) -> np.ndarray:
    """Cell-grid sampling masks (3, h, w) float32: 1 where cell (Y, X) has colour c."""
    h, w = shape
    out = np.zeros((len(COLOURS), h, w), dtype=np.float32)
    for cy in range(2):
        for cx in range(2):
            out[COLOURS.index(layout.colours[cy][cx]), cy::2, cx::2] = 1.0
    return out


def box(img: np.ndarray, radius: int) -> np.ndarray:
    """Mean over a (2r+1)^2 window (float32); separable taps for wide windows (faster)."""
    k = 2 * radius + 1
    if k >= 7:
        taps = np.full(k, 1.0 / k, dtype=np.float32)
        return cv2.sepFilter2D(img, cv2.CV_32F, taps, taps, borderType=BORDER)
    return cv2.boxFilter(img, cv2.CV_32F, (k, k), normalize=True, borderType=BORDER)


def interpolate(values: np.ndarray, mask: np.ndarray, quincunx: bool) -> np.ndarray:
    """Bilinear interpolation of samples ``values`` (0 off-mask) on a Bayer cell grid.

    Normalised convolution with a tent (R, B: one cell in four) or a cross (G: quincunx)
    kernel; exact at the samples.
    """
    if quincunx:
        num = cv2.filter2D(values, cv2.CV_32F, _CROSS, borderType=BORDER)
        den = cv2.filter2D(mask, cv2.CV_32F, _CROSS, borderType=BORDER)
    else:
        num = cv2.sepFilter2D(values, cv2.CV_32F, _TENT, _TENT, borderType=BORDER)
        den = cv2.sepFilter2D(mask, cv2.CV_32F, _TENT, _TENT, borderType=BORDER)
    return num / den


def upsample(cell: np.ndarray, offset: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    """Bilinear 2x upsampling of a cell-grid image whose sample (Y, X) sits at pixel
    (2Y + ay, 2X + ax); returns the full-resolution (H, W) float32 image."""
    ay, ax = offset
    h, w = shape
    m = np.array([[0.5, 0.0, -0.5 * ax], [0.0, 0.5, -0.5 * ay]], dtype=np.float64)
    return cv2.warpAffine(
        cell,
        m,
        (w, h),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )


def to_centres(
    img: np.ndarray, origin: tuple[int, int], pitch: int, shape: tuple[int, int]
) -> np.ndarray:
    """Resample a lattice image whose sample (Y, X) sits at pixel (pitch Y + oy, pitch X + ox)
    onto the common half-resolution grid of cell centres (pixel 2Y + 0.5, 2X + 0.5; the grid
    of ``cv2.resize`` by 1/2 with INTER_AREA), shape ``shape`` (h, w); bilinear."""
    oy, ox = origin
    s = 2.0 / pitch
    m = np.array([[s, 0.0, (0.5 - ox) / pitch], [0.0, s, (0.5 - oy) / pitch]], dtype=np.float64)
    return cv2.warpAffine(
        img,
        m,
        (shape[1], shape[0]),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )
