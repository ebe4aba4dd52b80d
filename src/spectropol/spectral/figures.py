"""Figures of the spectral evaluation (matplotlib off-screen, ``io.figure``), written as PNG
atomically.

* ``spectra_figure``: one panel per patch (chart grid layout), reference and estimated
  reflectance (0..1) against wavelength (nm) for a few methods.
* ``metrics_figure``: per-patch RMSE and CIEDE2000 bars, one colour per method.
* ``channels_figure``: 3 (R_bg G_bg B_bg) versus 6 channels: mean RMSE and CIEDE2000 per method
  on the test chart and by leave-one-out, with the metrics table under the bars.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..core.constants import WAVELENGTHS_NM
from ..io import write_png
from ..io.figure import figure, subplots
from .evaluate import Prediction
from .positions import grid_shape

COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")


def _save(fig: Any, path: str | Path) -> None:
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    write_png(path, np.ascontiguousarray(rgba[..., :3]))


def spectra_figure(preds: Mapping[str, Prediction], path: str | Path, title: str) -> None:
    """Grid of per-patch spectra: reference (black) and each method's estimate."""
    first = next(iter(preds.values()))
    n = len(first.names)
    rows, cols = grid_shape(n)
    fig, axes = subplots(
        rows,
        cols,
        figsize=(2.2 * cols, 1.8 * rows),
        sharex=True,
        sharey=True,
        squeeze=False,
        dpi=90,
    )
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        ax.plot(WAVELENGTHS_NM, first.reference[:, k], "k-", lw=1.6, label="reference")
        for c, (method, pred) in enumerate(preds.items()):
            ax.plot(
                WAVELENGTHS_NM,
                pred.estimate[:, k],
                "--",
                color=COLOURS[c % len(COLOURS)],
                lw=1.0,
                label=method,
            )
        ax.set_title(first.names[k][:22], fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_ylim(-0.05, 1.05)
    axes[0, 0].legend(fontsize=6, loc="upper left")
    fig.supxlabel("wavelength (nm)", fontsize=8)
    fig.supylabel("reflectance (0..1)", fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def metrics_figure(
    metrics: pd.DataFrame, evaluation: str, path: str | Path, channels: int = 6
) -> None:
    """Per-patch RMSE and CIEDE2000 of every method for one evaluation (test or loo)."""
    sel = metrics[
        (metrics["evaluation"] == evaluation)
        & (metrics["kind"] == "patch")
        & (metrics["channels"] == channels)
    ]
    methods = list(dict.fromkeys(sel["method"]))
    names = list(dict.fromkeys(sel["patch"]))
    x = np.arange(len(names))
    width = 0.8 / max(len(methods), 1)
    fig, axes = subplots(2, 1, figsize=(max(8.0, 0.35 * len(names)), 6), sharex=True, dpi=90)
    for ax, metric, label in zip(
        axes, ("rmse", "de2000"), ("RMSE (reflectance 0..1)", "CIEDE2000"), strict=True
    ):
        for c, method in enumerate(methods):
            values = sel[sel["method"] == method].set_index("patch").loc[names, metric]
            ax.bar(
                x + (c - (len(methods) - 1) / 2) * width,
                values,
                width,
                color=COLOURS[c % len(COLOURS)],
                label=method,
            )
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7)
    axes[1].set_xticks(x, [n[:18] for n in names], rotation=70, fontsize=6)
    fig.suptitle(f"per-patch metrics, {evaluation}, {channels} channels", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


def channels_figure(metrics: pd.DataFrame, path: str | Path) -> None:
    """Mean RMSE and CIEDE2000 per method with 3 and 6 channels (test chart, LOO) and a table."""
    agg = metrics[(metrics["kind"] == "aggregate") & (metrics["patch"] == "mean")]
    methods = list(dict.fromkeys(agg["method"]))
    evaluations = [e for e in ("test", "loo") if e in set(agg["evaluation"])]
    table = agg.set_index(["evaluation", "channels", "method"])
    fig = figure(figsize=(9.0, 7.0), dpi=90)
    grid = fig.add_gridspec(2, 2, height_ratios=(3, 2))
    x = np.arange(len(methods))
    for col, (metric, label) in enumerate(
        (("rmse", "mean RMSE (reflectance 0..1)"), ("de2000", "mean CIEDE2000"))
    ):
        ax = fig.add_subplot(grid[0, col])
        bars = [(e, c) for e in evaluations for c in (3, 6)]
        width = 0.8 / len(bars)
        for k, (evaluation, channels) in enumerate(bars):
            values = [table.loc[(evaluation, channels, m), metric] for m in methods]
            ax.bar(
                x + (k - (len(bars) - 1) / 2) * width,
                values,
                width,
                color=COLOURS[k % len(COLOURS)],
                label=f"{evaluation}, {channels} ch",
            )
        ax.set_xticks(x, methods, fontsize=8)
        ax.set_ylabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    rows = [(e, c) for e in evaluations for c in (3, 6)]
    cells = [
        [
            f"{table.loc[(e, c, m), 'rmse']:.4f} / {table.loc[(e, c, m), 'de2000']:.2f}"
            for m in methods
        ]
        for e, c in rows
    ]
    ax = fig.add_subplot(grid[1, :])
    ax.axis("off")
    tab = ax.table(
        cellText=cells,
        rowLabels=[f"{e}, {c} channels" for e, c in rows],
        colLabels=methods,
        loc="center",
    )
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    ax.set_title("mean RMSE / CIEDE2000 (D65, 2 deg) over patches", fontsize=8)
    fig.suptitle("3 (BG39 camera) versus 6 channels (both cameras)", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
