"""Report figures that no stage draws itself: the flat-field masters."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.figure import subplots
from ..io.zarrio import read_zarr


def flatfield_figure(master: str | Path, path: str | Path, camera: str) -> None:
    """PNG of one camera's masters: white/mean(white) per colour at 0 deg, dark (G, 0 deg, in
    units of full scale) and the valid mask, with the masked-pixel count."""
    ds = read_zarr(master, ("dark", "white", "valid"))
    white, dark, valid = ds["white"], ds["dark"], ds["valid"].values
    step = max(1, white.sizes["x"] // 800)  # display resolution only
    fig, axes = subplots(1, 5, figsize=(18, 3.6), constrained_layout=True)
    for ax, colour in zip(axes[:3], ("R", "G", "B"), strict=True):
        plane = white.sel(colour=colour, angle=0).values[::step, ::step]
        rel = plane / np.nanmean(plane)
        im = ax.imshow(rel, cmap="magma", vmin=0.5, vmax=1.5)
        ax.set_title(f"white {colour} 0 deg / mean")
        fig.colorbar(im, ax=ax, shrink=0.8)
    im = axes[3].imshow(dark.sel(colour="G", angle=0).values[::step, ::step], cmap="gray")
    axes[3].set_title("dark G 0 deg (full scale)")
    fig.colorbar(im, ax=axes[3], shrink=0.8)
    valid_any = valid if valid.ndim == 2 else valid.all(axis=tuple(range(2, valid.ndim)))
    axes[4].imshow(valid_any[::step, ::step], cmap="gray", vmin=0, vmax=1)
    axes[4].set_title(f"valid ({int((~valid_any).sum())} masked px)")
    for ax in axes:
        ax.set_axis_off()
    fig.suptitle(f"flat-field masters, camera {camera}")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=80)
