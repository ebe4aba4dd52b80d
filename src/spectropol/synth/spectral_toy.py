"""A small spectral response model for tests and examples (not the full synthetic rig).

Channel sensitivities: a colour camera's RGB sensitivities (colour-science's
"Nikon 5100 (NPL)") times an approximated BG39 (band-pass, cut-off near 620 nm) or GG475
(long-pass, edge at 475 nm) transmittance, under CIE illuminant A.  A patch's intensity in
channel c is  I_c = sum_l S_c(l) r(l) / sum_l S_c(l)  (flat-field normalised: white = 1),
optionally with shot + read noise of a patch mean (relative to full scale).
"""

from __future__ import annotations

import colour
import numpy as np
from colour.quality import SDS_TCS, SDS_VS

from ..core.constants import WAVELENGTHS_NM


def _logistic(x: np.ndarray, edge: float, width: float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-(x - edge) / width))


def sensitivities() -> np.ndarray:
    """System matrix S (6, 36): R_bg G_bg B_bg R_y G_y B_y on 380..730 nm, each sum 1."""
    shape = colour.SpectralShape(380, 730, 10)
    cam = colour.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"].copy().align(shape).values
    light = colour.SDS_ILLUMINANTS["A"].copy().align(shape).values
    wl = WAVELENGTHS_NM.astype(np.float64)
    bg39 = 0.95 * _logistic(-wl, -615.0, 18.0) * _logistic(wl, 340.0, 20.0)
    gg475 = 0.92 * _logistic(wl, 478.0, 6.0)
    rows = [cam[:, c] * f * light for f in (bg39, gg475) for c in range(3)]
    s = np.array(rows)
    return s / s.sum(axis=1, keepdims=True)


def reflectances(name: str) -> tuple[np.ndarray, list[str]]:
    """Chart reflectances (36, N) and names: ``colorchecker`` (24, N Ohta) or ``tcs_vs``."""
    shape = colour.SpectralShape(380, 730, 10)
    if name == "colorchecker":
        sds = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    elif name == "tcs_vs":
        sds = {**SDS_TCS["CIE 1995"], **SDS_VS["NIST CQS 9.0"]}
    else:
        raise ValueError(f"unknown chart {name!r}")
    names = list(sds)
    refl = np.array([sds[n].copy().align(shape).values for n in names]).T
    return refl, names


def responses(
    refl: np.ndarray,
    s_mat: np.ndarray | None = None,
    noise: float = 0.0,
    exposure: float = 0.8,
    full_well: float = 10_000.0,
    read_noise: float = 3e-3,
    n_pixels: int = 100,
    seed: int = 0,
) -> np.ndarray:
    """Flat-field-normalised patch means (6, N) of reflectances (36, N).

    ``noise`` scales a shot + read noise model of a mean over ``n_pixels`` pixels at
    ``exposure`` (white level, fraction of full scale); 0 gives exact responses.
    """
    s_mat = sensitivities() if s_mat is None else s_mat
    clean = s_mat @ refl
    if noise <= 0:
        return clean
    rng = np.random.default_rng(seed)
    signal = clean * exposure
    var = signal / full_well + read_noise**2
    noisy = signal + noise * rng.standard_normal(clean.shape) * np.sqrt(var / n_pixels)
    return noisy / exposure


def render_chart(
    values: np.ndarray,
    rows: int,
    cols: int,
    shape: tuple[int, int] = (480, 640),
    corners_xy: np.ndarray | None = None,
    board: float = 0.04,
    background: float = 0.3,
    noise: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Image (C, H, W) float32 of a rows x cols patch chart seen in perspective, and the true
    patch centres (rows*cols, 2) as (row, col).

    ``values`` (C, rows*cols): patch values, row-major; the chart (patch pitch 60, patch 48,
    border 24 units, board value ``board``) is mapped onto the quadrilateral ``corners_xy``
    (4, 2) (x, y; clockwise from top-left) of an image filled with ``background``; additive
    Gaussian noise of sd ``noise``.
    """
    import cv2

    values = np.asarray(values, dtype=np.float32)
    pitch, size, border, scale = 60, 48, 24, 4
    bw, bh = 2 * border + cols * pitch, 2 * border + rows * pitch
    chart = np.full((values.shape[0], bh * scale, bw * scale), board, dtype=np.float32)
    centres = []
    for k in range(rows * cols):
        r, c = divmod(k, cols)
        y0 = border + r * pitch + (pitch - size) // 2
        x0 = border + c * pitch + (pitch - size) // 2
        chart[:, y0 * scale : (y0 + size) * scale, x0 * scale : (x0 + size) * scale] = values[
            :, k, None, None
        ]
        centres.append((x0 + size / 2, y0 + size / 2))
    height, width = shape
    if corners_xy is None:
        corners_xy = np.array(
            [[0.2 * width, 0.2 * height], [0.8 * width, 0.22 * height],
             [0.78 * width, 0.8 * height], [0.22 * width, 0.78 * height]]
        )  # fmt: skip
    src = np.float32([[0, 0], [bw, 0], [bw, bh], [0, bh]])
    hom = cv2.getPerspectiveTransform(src, np.float32(corners_xy))
    # chart pixel i sits at chart unit (i + 0.5) / scale; image pixel j spans [j, j + 1)
    to_units = np.array([[1 / scale, 0, 0.5 / scale], [0, 1 / scale, 0.5 / scale], [0, 0, 1]])
    to_index = np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1]])
    full = to_index @ hom @ to_units
    img = np.stack(
        [cv2.warpPerspective(ch, full, (width, height), flags=cv2.INTER_LINEAR,
                             borderValue=background) for ch in chart]
    )  # fmt: skip
    if noise > 0:
        img += np.random.default_rng(seed).normal(0.0, noise, img.shape).astype(np.float32)
    pts = np.float64(centres).reshape(-1, 1, 2)
    xy = cv2.perspectiveTransform(pts, hom).reshape(-1, 2) - 0.5
    return img, xy[:, ::-1].copy()
