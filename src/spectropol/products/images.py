"""The 8-bit images of a scene's products: colour-mapped DoLP/AoLP with colour bars, preview.

``dolp.png``: DoLP mapped linearly 0..1 onto viridis (values above 1 saturate); ``aolp.png``:
AoLP modulated by DoLP, the convention of polarization tools: hue = AoLP (-90..90 deg once
round the hue circle, so the cyclic angle has no seam), brightness = DoLP / ``AOLP_DOLP_FULL``
(clipped to 1), so unpolarized regions fade to black instead of showing the noise of an
undefined angle; both with a labelled colour bar (AoLP: a hue x brightness key) below the image
and undefined pixels mid grey; ``preview.png``: a one-page montage of the colour images,
DoLP, AoLP, S0 and the mean spectra.

No pixel of a preview is black for want of data (``FusionMarks``): pixels without a value are
plain mid grey; pixels ``outside`` the right camera's view are mid grey with a light grey
diagonal hatch (/); pixels of low fusion confidence (< ``LOW_CONFIDENCE``) keep their colour
dimmed, under a light hatch of the other diagonal (\\). The hatch period is a multiple of the
preview's subsampling step, so the montage shows the same hatch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..core.constants import WAVELENGTHS_NM
from .fusion import OUTSIDE
from .polarimetry import AOLP_RANGE_DEG

NO_VALUE_GREY = 128
"""Grey level (R = G = B) of pixels without a value, and of ``outside`` pixels."""
HATCH_GREY = 176
"""Grey level of the hatch lines over ``outside`` pixels."""
LOW_CONFIDENCE = 0.5
"""Fusion confidence under which a pixel is marked as low confidence."""
DIM = 0.6
"""Factor applied to the colour of low-confidence pixels."""
PREVIEW_PX = 600
"""Longest side (px) of an image in the preview montage."""


def preview_step(shape: tuple[int, ...]) -> int:
    """Subsampling step of an image of ``shape`` (H, W, ...) in the preview montage."""
    return max(1, math.ceil(max(shape[:2]) / PREVIEW_PX))


@dataclass(frozen=True)
class FusionMarks:
    """Where a preview marks pixels: ``outside`` and ``low`` (low confidence), (H, W) bool."""

    outside: np.ndarray
    low: np.ndarray

    @classmethod
    def of(cls, fusion: np.ndarray, confidence: np.ndarray) -> FusionMarks:
        """Marks of a fusion label map and confidence (H, W) (``spectropol.products.fusion``)."""
        outside = np.asarray(fusion) == OUTSIDE
        with np.errstate(invalid="ignore"):
            low = ~outside & ~(np.asarray(confidence) >= LOW_CONFIDENCE)
        return cls(outside, low)

    def outside_only(self) -> FusionMarks:
        """The same marks without the low-confidence ones: for the stand-alone product images,
        which users publish; the preview montage and the viewer show the confidence."""
        return FusionMarks(self.outside, np.zeros_like(self.low))

    @cached_property
    def _parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(low & not hatched, low & hatched, outside & hatched): computed once per image."""
        shape = self.outside.shape
        light = self.low & self.hatch(shape, anti=True) if self.low.any() else self.low
        lines = self.outside & self.hatch(shape) if self.outside.any() else self.outside
        return self.low & ~light, light, lines

    def hatch(self, shape: tuple[int, int], anti: bool = False) -> np.ndarray:
        """(H, W) bool diagonal lines ``/`` (``\\`` if ``anti``), 8 preview steps apart and 2
        steps wide."""
        step = preview_step(shape)
        period = 8 * step
        yy = np.arange(shape[0], dtype=np.int32)[:, None]
        xx = np.arange(shape[1], dtype=np.int32)[None, :]
        return ((xx - yy if anti else xx + yy) % period) < 2 * step

    def apply(self, image: np.ndarray, no_value: np.ndarray | None = None) -> np.ndarray:
        """``image`` (H, W, 3) uint8 with the marks (a new array); ``no_value`` (H, W) bool:
        pixels without a value, painted plain grey."""
        out = np.array(image, dtype=np.uint8, copy=True)
        if out.shape[:2] != self.outside.shape:
            raise ValueError(f"image {out.shape[:2]} and marks {self.outside.shape} differ")
        if no_value is not None:
            out[no_value] = NO_VALUE_GREY
        dim, light, lines = self._parts
        if self.low.any():
            out[dim] = (out[dim] * DIM).astype(np.uint8)
            out[light] = ((out[light].astype(np.uint16) + 255) // 2).astype(np.uint8)
        if self.outside.any():
            out[self.outside] = NO_VALUE_GREY
            out[lines] = HATCH_GREY
        return out

    def legend(self) -> str:
        """One line naming the marks and the share of pixels under each."""
        n = max(self.outside.size, 1)
        return (
            f"grey, hatched /: outside the right camera's view ({100 * self.outside.sum() / n:.1f}"
            f" %); dimmed, hatched \\: fusion confidence < {LOW_CONFIDENCE:g}"
            f" ({100 * self.low.sum() / n:.1f} %); plain grey: no value"
        )


AOLP_DOLP_FULL = 0.5
"""DoLP shown at full brightness in ``aolp.png`` (higher DoLP saturates)."""


@lru_cache(maxsize=4)
def _lut(name: str) -> np.ndarray:
    import matplotlib

    return (
        (matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255).round().astype(np.uint8)
    )


def colour_map(values: np.ndarray, lo: float, hi: float, cmap: str) -> np.ndarray:
    """(H, W, 3) uint8: ``values`` mapped linearly lo..hi onto ``cmap`` (clipped), NaN mid grey
    (``NO_VALUE_GREY``).

    Parameters
    ----------
    values : array_like
        (H, W) values, any unit.
    lo, hi : float
        Values mapped to the map's first and last colour (``hi != lo``).
    cmap : str
        A matplotlib colour map name (256-entry table).

    Returns
    -------
    numpy.ndarray
        (H, W, 3) uint8 RGB.

    Examples
    --------
    >>> colour_map(np.array([[0.0, 1.0, 2.0, np.nan]]), 0.0, 1.0, "gray").tolist()
    [[[0, 0, 0], [255, 255, 255], [255, 255, 255], [128, 128, 128]]]
    """
    scaled = np.clip((np.asarray(values, dtype=np.float32) - lo) * (255.0 / (hi - lo)), 0, 255)
    nan = np.isnan(scaled)
    scaled[nan] = 0
    out = _lut(cmap)[(scaled + 0.5).astype(np.uint8)]
    out[nan] = NO_VALUE_GREY
    return out


def with_colour_bar(
    image: np.ndarray,
    cmap: str | None,
    labels: list[str],
    title: str,
    key: np.ndarray | None = None,
) -> np.ndarray:
    """``image`` with a labelled colour bar strip below it (labels spread evenly).

    Parameters
    ----------
    image
        (H, W, 3) uint8.
    cmap
        matplotlib colour map of the bar (unused when ``key`` is given).
    labels
        Tick labels spread evenly from the bar's left to its right end.
    title
        Caption below the labels.
    key
        Optional (rows, n, 3) uint8 colour key drawn instead of the colour map (resampled to
        the bar's size; e.g. a 2-D hue x brightness key).

    Returns
    -------
    numpy.ndarray
        (H + strip, W, 3) uint8.

    Examples
    --------
    >>> out = with_colour_bar(np.zeros((32, 256, 3), np.uint8), "viridis", ["0", "1"], "DoLP")
    >>> out.shape[1:], out.dtype, out.shape[0] > 32, bool((out[:32] == 0).all())
    ((256, 3), dtype('uint8'), True, True)
    """
    import cv2

    w = image.shape[1]
    scale = max(w / 1000.0, 0.4)
    pad, bar_h, strip_h = int(20 * scale), int(18 * scale), int(90 * scale)
    if key is not None:
        bar_h *= 2
        strip_h += bar_h // 2
    strip = np.full((strip_h, w, 3), 255, np.uint8)
    if key is None:
        bar = _lut(cmap)[np.linspace(0, 255, w - 2 * pad).astype(np.uint8)][None]
    else:
        bar = cv2.resize(key, (w - 2 * pad, bar_h), interpolation=cv2.INTER_NEAREST)
    strip[pad // 2 : pad // 2 + bar_h, pad : w - pad] = bar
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


def dolp_image(
    dolp: np.ndarray, marks: FusionMarks | None = None, base: np.ndarray | None = None
) -> np.ndarray:
    """DoLP 0..1 on viridis with ``marks`` and a colour bar (NaN mid grey).

    Parameters
    ----------
    dolp : numpy.ndarray
        (H, W) degree of linear polarization, 1 (0..1; NaN where undefined).
    marks : FusionMarks, optional
        Pixels to mark (``outside``, low confidence).
    base : numpy.ndarray, optional
        ``colour_map(dolp, 0, 1, "viridis")`` when already made (one image, several marks).

    Returns
    -------
    numpy.ndarray
        (H + strip, W, 3) uint8 RGB: the image with its labelled colour bar strip below.

    Examples
    --------
    >>> dolp = np.full((32, 256), 0.5)
    >>> dolp[0, 0] = np.nan
    >>> image = dolp_image(dolp)
    >>> mid = colour_map(np.array([[0.5]]), 0.0, 1.0, "viridis")[0, 0]
    >>> image.shape[1:], image[0, 0].tolist(), bool((image[1, 1] == mid).all())
    ((256, 3), [128, 128, 128], True)
    """
    img = colour_map(dolp, 0.0, 1.0, "viridis") if base is None else base
    img = img if marks is None else marks.apply(img)
    return with_colour_bar(img, "viridis", ["0", "0.25", "0.5", "0.75", "1"], "DoLP")


def aolp_dolp_colours(
    aolp: np.ndarray, dolp: np.ndarray, dolp_full: float = AOLP_DOLP_FULL
) -> np.ndarray:
    """(H, W, 3) uint8 RGB: hue = AoLP, brightness = DoLP / ``dolp_full`` (clipped), NaN black.

    Parameters
    ----------
    aolp
        Angle of linear polarization (deg, -90..90); NaN where undefined.
    dolp
        Degree of linear polarization (0..1); NaN where undefined.
    dolp_full
        DoLP shown at full brightness.

    Returns
    -------
    numpy.ndarray
        The RGB image; -90 and 90 deg (the same angle) get the same hue.
    """
    import cv2

    lo, hi = AOLP_RANGE_DEG
    a = np.asarray(aolp, dtype=np.float32)
    d = np.asarray(dolp, dtype=np.float32)
    undefined = ~(np.isfinite(a) & np.isfinite(d))
    hue = np.mod((np.where(undefined, lo, a) - lo) * (180.0 / (hi - lo)), 180.0)  # OpenCV H 0..180
    value = np.clip(np.where(undefined, 0, d) * (255.0 / dolp_full), 0, 255)
    hsv = np.stack([hue, np.full_like(hue, 255), value], axis=-1).round().astype(np.uint8)
    hsv[..., 0] %= 180
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def aolp_colours(
    aolp: np.ndarray, dolp: np.ndarray | None = None, dolp_full: float = AOLP_DOLP_FULL
) -> np.ndarray:
    """The image of :func:`aolp_image` without marks or key: (H, W, 3) uint8 RGB, hue = AoLP,
    brightness = DoLP (None: full), mid grey where either is undefined."""
    if dolp is None:
        dolp = np.where(np.isnan(aolp), np.nan, dolp_full)
    img = aolp_dolp_colours(aolp, dolp, dolp_full)
    img[~(np.isfinite(aolp) & np.isfinite(dolp))] = (
        NO_VALUE_GREY  # no value: grey (DoLP 0 is black)
    )
    return img


def aolp_image(
    aolp: np.ndarray,
    dolp: np.ndarray | None = None,
    marks: FusionMarks | None = None,
    dolp_full: float = AOLP_DOLP_FULL,
    base: np.ndarray | None = None,
) -> np.ndarray:
    """AoLP image with its legend: hue = AoLP (-90..90 deg), brightness = DoLP (NaN mid grey).

    Parameters
    ----------
    aolp
        Angle of linear polarization (deg, -90..90).
    dolp
        Degree of linear polarization (0..1); None shows every defined angle at full
        brightness.
    marks
        Fusion marks drawn over the image (``FusionMarks.apply``).
    dolp_full
        DoLP shown at full brightness (the key's top row).
    base
        ``aolp_colours(aolp, dolp, dolp_full)`` when already made (one image, several marks).

    Returns
    -------
    numpy.ndarray
        (H + strip, W, 3) uint8 RGB with a hue (AoLP) x brightness (DoLP) key below the image.

    Examples
    --------
    >>> aolp = np.zeros((32, 256))
    >>> aolp[0, 0] = np.nan
    >>> image = aolp_image(aolp, np.full((32, 256), 0.5))
    >>> image.shape[1:], image.dtype, image[0, 0].tolist()
    ((256, 3), dtype('uint8'), [128, 128, 128])
    """
    img = aolp_colours(aolp, dolp, dolp_full) if base is None else base
    img = img if marks is None else marks.apply(img)
    lo, hi = AOLP_RANGE_DEG
    key = aolp_dolp_colours(
        np.linspace(lo, hi, 256)[None, :].repeat(16, 0),
        np.linspace(dolp_full, 0, 16)[:, None].repeat(256, 1),
        dolp_full,
    )
    labels = ["-90", "-45", "0", "45", "90"]
    title = f"hue: AoLP (deg); brightness: DoLP 0 (bottom) .. {dolp_full:g} (top)"
    return with_colour_bar(img, None, labels, title, key=key)


def preview_image(
    images: Mapping[str, np.ndarray],
    s0: np.ndarray,
    spectra: np.ndarray,
    title: str,
    marks: FusionMarks | None = None,
) -> np.ndarray:
    """One-page montage (RGB uint8): colour, unpolarized colour, DoLP, AoLP, S0, mean spectra.

    ``images`` are shown as given (mark them first); S0 gets ``marks`` and the figure a line
    explaining them.

    Parameters
    ----------
    images : mapping of str to numpy.ndarray
        Up to four RGB uint8 images by title, shown in order (panels 1-4).
    s0 : numpy.ndarray
        (H, W) broadband S0, intensity units; shown grey from 0 to its 99.5th percentile.
    spectra : numpy.ndarray
        (2, 36) mean r (S0) and r' (U) reflectance, plotted against wavelength (nm).
    title : str
        Figure title.
    marks : FusionMarks, optional
        Pixels marked on S0, explained below the figure.

    Returns
    -------
    numpy.ndarray
        (900, 1500, 3) uint8 RGB page (15 x 9 in at 100 dpi).
    """
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    step = preview_step(s0.shape)
    fig = Figure(figsize=(15, 9), dpi=100)
    axes = fig.subplots(2, 3)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.92, bottom=0.1, wspace=0.2, hspace=0.15)
    for ax, (name, img) in zip(axes.flat, images.items(), strict=False):
        ax.imshow(img[::step, ::step])
        ax.set_title(name)
        ax.axis("off")
    ax = axes.flat[4]
    hi = float(np.nanpercentile(s0[::step, ::step], 99.5)) if np.isfinite(s0).any() else 1.0
    hi = hi if hi > 0 else 1.0
    grey = colour_map(s0, 0.0, hi, "gray")
    ax.imshow((grey if marks is None else marks.apply(grey))[::step, ::step])
    fig.colorbar(ScalarMappable(Normalize(0, hi), colormaps["gray"]), ax=ax, shrink=0.8)
    ax.set_title("S0, sum of channels")
    ax.axis("off")
    ax = axes.flat[5]
    for label, spectrum in zip(("r (S0)", "r' (U)"), spectra, strict=True):
        ax.plot(WAVELENGTHS_NM, spectrum, label=label)
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("mean reflectance")
    ax.legend()
    fig.suptitle(title)
    if marks is not None:
        fig.text(0.5, 0.012, marks.legend(), ha="center", fontsize=10)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
