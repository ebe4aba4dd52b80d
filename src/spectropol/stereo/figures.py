"""Figures of the stereo stage: per-view reprojection errors; disparity, fusion label and
confidence of a fused cube."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_path
from ..io.figure import subplots
from .params import StereoParams


def error_figure(params: StereoParams, path: str | Path) -> None:
    """Bar chart of per-view RMS reprojection error (px) for both cameras, written as PNG."""
    per_view = params.extra.get("per_view_rms_px", {})
    views = list(per_view)
    x = np.arange(len(views))
    fig, ax = subplots(figsize=(max(5.0, 0.45 * len(views) + 2), 3.2), dpi=120)
    for i, side in enumerate(("left", "right")):
        cam = params.left if side == "left" else params.right
        ax.bar(
            x + (i - 0.5) * 0.4, [per_view[v][side] for v in views], 0.4, label=f"{side} ({cam})"
        )
    ax.axhline(params.rms, color="k", lw=0.8, ls="--", label=f"stereo RMS {params.rms:.3f} px")
    ax.set_xticks(x, views, rotation=90, fontsize=7)
    ax.set_ylabel("RMS reprojection error (px)")
    skipped = params.extra.get("views_skipped", {})
    title = f"checkerboard views: {len(views)} used"
    ax.set_title(title + (f", {len(skipped)} skipped" if skipped else ""), fontsize=9)
    ax.legend(fontsize=7)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")


FUSION_COLOURS: dict[str, str] = {
    "matched": "#1b9e77",
    "interpolated": "#7570b3",
    "occluded": "#d95f02",
    "outside": "#bdbdbd",
}
"""Categorical colours of the fusion labels in the disparity figure (outside: light grey)."""

FIGURE_PX = 600
"""Longest side (px) of each panel's image in the disparity figure."""


def disparity_figure(
    disparity: np.ndarray,
    fusion: np.ndarray,
    confidence: np.ndarray,
    path: str | Path,
    flag_meanings: tuple[str, ...] | list[str],
    title: str = "",
) -> None:
    """Disparity, fusion label and confidence side by side, written as PNG.

    Parameters
    ----------
    disparity : (H, W) float32, px (x_left - x_right, rectified); turbo over its robust
        1..99 % range, NaN grey.
    fusion : (H, W) uint8 flag values, index into ``flag_meanings``; categorical colours
        (``FUSION_COLOURS``) with a legend giving each label's share of the pixels.
    confidence : (H, W) float32 in [0, 1]; viridis, NaN grey.
    path : the PNG to write (atomically).
    flag_meanings : the label names, e.g. the cube's ``fusion.attrs["flag_meanings"].split()``.
    title : figure title (e.g. the capture).
    """
    import matplotlib
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    step = max(1, int(np.ceil(max(disparity.shape) / FIGURE_PX)))
    d = np.asarray(disparity, np.float32)[::step, ::step]
    finite = np.isfinite(d)
    lo, hi = np.percentile(d[finite], (1, 99)) if finite.any() else (0.0, 1.0)
    names = list(flag_meanings)
    colours = [FUSION_COLOURS.get(n, "#000000") for n in names]
    label_map = ListedColormap(colours)
    label_norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
    aspect = d.shape[0] / d.shape[1]
    fig, axes = subplots(1, 3, figsize=(15, 5 * aspect + 2.0), dpi=100, constrained_layout=True)
    grey = matplotlib.colormaps["turbo"].with_extremes(bad="#808080")
    im = axes[0].imshow(d, cmap=grey, vmin=lo, vmax=max(hi, lo + 1e-6), interpolation="nearest")
    fig.colorbar(im, ax=axes[0], location="bottom", shrink=0.8, label="disparity (px)")
    axes[0].set_title(f"disparity ({100 * np.isfinite(disparity).mean():.1f} % of pixels)")
    axes[1].imshow(
        np.asarray(fusion)[::step, ::step], cmap=label_map, norm=label_norm,
        interpolation="nearest",
    )  # fmt: skip
    counts = np.bincount(np.asarray(fusion).ravel(), minlength=len(names))[: len(names)]
    share = 100 * counts / max(np.asarray(fusion).size, 1)
    handles = [
        Patch(color=c, label=f"{n} {s:.1f} %")
        for n, c, s in zip(names, colours, share, strict=True)
    ]
    axes[1].legend(
        handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=2, fontsize=9
    )
    axes[1].set_title("fusion label")
    conf = matplotlib.colormaps["viridis"].with_extremes(bad="#808080")
    im = axes[2].imshow(
        np.asarray(confidence, np.float32)[::step, ::step], cmap=conf, vmin=0, vmax=1,
        interpolation="nearest",
    )  # fmt: skip
    fig.colorbar(im, ax=axes[2], location="bottom", shrink=0.8, label="confidence (1)")
    axes[2].set_title("confidence")
    for ax in axes:
        ax.axis("off")
    if title:
        fig.suptitle(title)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
