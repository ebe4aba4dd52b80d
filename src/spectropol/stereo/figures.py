"""Figures of the stereo stage: per-view reprojection errors and a disparity preview."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import atomic_path, write_png
from .params import StereoParams


def error_figure(params: StereoParams, path: str | Path) -> None:
    """Bar chart of per-view RMS reprojection error (px) for both cameras, written as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per_view = params.extra.get("per_view_rms_px", {})
    views = list(per_view)
    x = np.arange(len(views))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.45 * len(views) + 2), 3.2), dpi=120)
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
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def disparity_preview(disparity: np.ndarray, path: str | Path) -> None:
    """Colour-mapped disparity (turbo, robust 1..99 % range) as RGB PNG; unknown pixels black."""
    from matplotlib import colormaps

    finite = np.isfinite(disparity)
    if finite.any():
        lo, hi = np.percentile(disparity[finite], (1, 99))
    else:
        lo, hi = 0.0, 1.0
    norm = np.clip((np.nan_to_num(disparity, nan=lo) - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = (colormaps["turbo"](norm)[..., :3] * 255).astype(np.uint8)
    rgb[~finite] = 0
    write_png(path, rgb)
