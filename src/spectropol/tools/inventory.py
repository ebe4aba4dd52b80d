"""What a results folder holds: scenes and their products, coverage, calibration figures and
versions (``spectropol info``)."""

from __future__ import annotations

import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..io.zarrio import read_zarr

SCENE_FILES: tuple[str, ...] = (
    "stokes.zarr",
    "reflectance.zarr",
    "srgb.png",
    "viewer.html",
    "depth.zarr",
    "points.ply",
)
"""Files of ``products/<scene>/`` that ``info`` reports (present or missing)."""

VERSIONED: tuple[str, ...] = ("numpy", "opencv-python-headless", "xarray", "zarr", "snakemake")
"""Packages whose installed versions ``info`` lists."""


def _size_mb(path: Path) -> float:
    files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
    return sum(p.stat().st_size for p in files) / 2**20


def scene_summary(folder: Path) -> dict[str, Any]:
    """One scene's products: which exist, size (MB), shape, coverage, fusion label counts."""
    out: dict[str, Any] = {"scene": folder.name, "files": {}}
    for name in SCENE_FILES:
        path = folder / name
        out["files"][name] = round(_size_mb(path), 2) if path.exists() else None
    stokes = folder / "stokes.zarr"
    if stokes.is_dir():
        ds = read_zarr(stokes, load=False)
        out["shape"] = [int(ds.sizes["y"]), int(ds.sizes["x"])]
        if "valid" in ds:
            out["valid_fraction"] = round(float(np.asarray(ds["valid"].values).mean()), 4)
        cov = scene_coverage(stokes)
        out["coverage"] = round(cov["coverage"], 4)
        if cov["fusion_fraction"]:
            out["fusion_fraction"] = {n: round(c, 4) for n, c in cov["fusion_fraction"].items()}
    return out


DEFAULT_MAX_RMS_PX = 0.5
"""``stereo.max_rms_px``'s default (workflow/schemas/config.schema.yaml): the threshold a
``stereo.json`` written before it recorded its own is compared with."""


def scene_coverage(stokes: str | Path) -> dict[str, Any]:
    """Coverage of one scene's products (``stokes.zarr``).

    Returns
    -------
    dict
        ``shape`` [rows, columns]; ``coverage``: share (0..1) of the pixels not labelled
        ``outside`` by the fusion (seen by both cameras) where S0 is finite in every channel;
        ``fusion_fraction``: share of all pixels per fusion label; ``labels``: label names.
    """
    ds = read_zarr(stokes, load=False)
    shape = [int(ds.sizes["y"]), int(ds.sizes["x"])]
    has_values = np.ones(shape, bool)
    for channel in ds["S0"]["channel"].values:
        has_values &= np.isfinite(ds["S0"].sel(channel=channel).values)
    if "fusion" in ds:
        flags = np.asarray(ds["fusion"].values)
        labels = str(ds["fusion"].attrs.get("flag_meanings", "")).split()
        labels = labels or [str(i) for i in range(int(flags.max()) + 1)]
        inside = flags != labels.index("outside") if "outside" in labels else np.ones(shape, bool)
        counts = np.bincount(flags.ravel(), minlength=len(labels)) / max(flags.size, 1)
        fractions = {n: float(c) for n, c in zip(labels, counts, strict=False)}
    else:
        labels, inside, fractions = [], np.ones(shape, bool), {}
    coverage = float((has_values & inside).sum() / max(int(inside.sum()), 1))
    return {"shape": shape, "coverage": coverage, "fusion_fraction": fractions, "labels": labels}


def rms_status(rms_px: float, max_rms_px: float) -> str:
    """``ok`` when the stereo RMS is within ``stereo.max_rms_px``, else ``above``."""
    return "ok" if rms_px <= max_rms_px else "above"


def calibration_summary(results: Path) -> dict[str, Any]:
    """Stereo RMS (with ``stereo.max_rms_px`` and ``status``), baseline and views; the
    spectral metrics' aggregate rows (mean, median, p95 per evaluation, method and channel
    set); flat-field masked pixels."""
    out: dict[str, Any] = {}
    stereo = results / "calibration" / "stereo.json"
    if stereo.is_file():
        data = json.loads(stereo.read_text(encoding="utf-8"))
        rms = float(data.get("rms", float("nan")))
        limit = float(data.get("max_rms_px", DEFAULT_MAX_RMS_PX))
        out["stereo"] = {
            "rms_px": round(rms, 4),
            "max_rms_px": limit,
            "status": rms_status(rms, limit),
            "baseline_mm": round(float(data.get("baseline_mm", float("nan"))), 2),
            "views_used": len(data.get("views_used", [])),
            "views_skipped": len(data.get("views_skipped", {})),
        }
        if data.get("rms_warning"):
            out["stereo"]["warning"] = data["rms_warning"]
    metrics = results / "calibration" / "spectral" / "metrics.csv"
    if metrics.is_file():
        import pandas as pd

        table = pd.read_csv(metrics)
        if "kind" in table.columns:  # the aggregates (mean, median, p95), not every patch
            table = table[table["kind"] == "aggregate"].drop(columns="kind")
            table = table.rename(columns={"patch": "statistic"})
        out["spectral_metrics"] = table.to_dict(orient="records")
    for cam in ("bg", "y"):
        master = results / "calibration" / "flatfield" / f"{cam}.zarr"
        if master.is_dir():
            attrs = read_zarr(master, load=False).attrs
            out[f"flatfield_{cam}"] = {"n_masked": attrs.get("n_masked")}
    return out


def versions(results: Path) -> dict[str, Any]:
    """spectropol, Python and key packages here; the release's provenance when there is one."""
    out: dict[str, Any] = {"spectropol": __version__, "python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    for prov in (results / "release" / "provenance.json", results / "provenance.json"):
        if prov.is_file():
            out["release_provenance"] = json.loads(prov.read_text(encoding="utf-8"))
            break
    return out


def results_summary(results: str | Path) -> dict[str, Any]:
    """Everything ``spectropol info`` prints about a results folder (or a release folder)."""
    root = Path(results)
    products = root / "products"
    scenes = sorted(p for p in products.iterdir() if p.is_dir()) if products.is_dir() else []
    return {
        "results": str(root),
        "scenes": [scene_summary(p) for p in scenes if not p.name.startswith(".")],
        "calibration": calibration_summary(root),
        "versions": versions(root),
    }
