"""The 8-bit images of a scene's products: colour-mapped DoLP/AoLP with colour bars, preview.

``dolp.png``: DoLP mapped linearly 0..1 onto viridis (values above 1 saturate); ``aolp.png``:
AoLP, -90..90 deg mapped onto the cyclic twilight map; both with a labelled colour bar below
the image and undefined pixels black; ``preview.png``: a one-page montage of the colour images,
DoLP, AoLP, S0 and the mean spectra.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from ..core.constants import WAVELENGTHS_NM
from .polarimetry import AOLP_RANGE_DEG


@lru_cache(maxsize=4)
def _lut(name: str) -> np.ndarray:
    import matplotlib

    return (
        (matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255).round().astype(np.uint8)
    )


def colour_map(values: np.ndarray, lo: float, hi: float, cmap: str) -> np.ndarray:
    """(H, W, 3) uint8: ``values`` mapped linearly lo..hi onto ``cmap`` (clipped), NaN black."""
    scaled = np.clip((np.asarray(values, dtype=np.float32) - lo) * (255.0 / (hi - lo)), 0, 255)
    nan = np.isnan(scaled)
    scaled[nan] = 0
    out = _lut(cmap)[(scaled + 0.5).astype(np.uint8)]
    out[nan] = 0
    return out


def with_colour_bar(image: np.ndarray, cmap: str, labels: list[str], title: str) -> np.ndarray:
    """``image`` with a labelled colour bar strip below it (labels spread evenly)."""
    import cv2

    w = image.shape[1]
    scale = max(w / 1000.0, 0.4)
    pad, bar_h, strip_h = int(20 * scale), int(18 * scale), int(90 * scale)
    strip = np.full((strip_h, w, 3), 255, np.uint8)
    bar = _lut(cmap)[np.linspace(0, 255, w - 2 * pad).astype(np.uint8)]
    strip[pad // 2 : pad // 2 + bar_h, pad : w - pad] = bar[None]
    ty = pad // 2 + bar_h + int(25 * scale)
    font, thick = cv2.FONT_HERSHEY_SIMPLEX, max(1, int(round(1.5 * scale)))
    for i, text in enumerate(labels):
        x = pad + int(i * (w - 2 * pad) / max(len(labels) - 1, 1))
        (tw, _), _ = cv2.getTextSize(text, font, 0.6 * scale, thick)
        x = int(np.clip(x - tw / 2, 0, w - tw))
        cv2.putText(strip, text, (x, ty), font, 0.6 * scale, (0, 0, 0), thick, cv2.LINE_AA)
    (tw, _), _ = cv2.getTextSize(title, font, 0.6 * scale, thick)
    cv2.putText(
        strip,
        title,
        ((w - tw) // 2, strip_h - int(8 * scale)),
        font,
        0.6 * scale,
        (0, 0, 0),
        thick,
        cv2.LINE_AA,
    )
    return np.concatenate([image, strip], axis=0)


def dolp_image(dolp: np.ndarray) -> np.ndarray:
    """DoLP 0..1 on viridis with a colour bar (NaN black)."""
    img = colour_map(dolp, 0.0, 1.0, "viridis")
    return with_colour_bar(img, "viridis", ["0", "0.25", "0.5", "0.75", "1"], "DoLP")


def aolp_image(aolp: np.ndarray) -> np.ndarray:
    """AoLP -90..90 deg on the cyclic twilight map with a colour bar (NaN black)."""
    img = colour_map(aolp, *AOLP_RANGE_DEG, "twilight")
    labels = ["-90", "-45", "0", "45", "90"]
    return with_colour_bar(img, "twilight", labels, "AoLP (deg)")


def preview_image(
    images: Mapping[str, np.ndarray], s0: np.ndarray, spectra: np.ndarray, title: str
) -> np.ndarray:
    """One-page montage (RGB uint8): colour, unpolarized colour, DoLP, AoLP, S0, mean spectra."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    step = max(1, int(np.ceil(max(s0.shape) / 600)))
    fig = Figure(figsize=(15, 9), dpi=100)
    axes = fig.subplots(2, 3)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.92, bottom=0.07, wspace=0.08, hspace=0.15)
    for ax, (name, img) in zip(axes.flat, images.items(), strict=False):
        ax.imshow(img[::step, ::step])
        ax.set_title(name)
        ax.axis("off")
    ax = axes.flat[4]
    shown = s0[::step, ::step]
    hi = np.nanpercentile(shown, 99.5) if np.isfinite(shown).any() else 1.0
    im = ax.imshow(shown, cmap="gray", vmin=0, vmax=hi)
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title("S0, sum of channels")
    ax.axis("off")
    ax = axes.flat[5]
    for label, spectrum in zip(("r (S0)", "r' (U)"), spectra, strict=True):
        ax.plot(WAVELENGTHS_NM, spectrum, label=label)
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("mean reflectance")
    ax.legend()
    fig.suptitle(title)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
