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
        if "fusion" in ds:
            flags = np.asarray(ds["fusion"].values).ravel()
            meanings = str(ds["fusion"].attrs.get("flag_meanings", "")).split()
            counts = np.bincount(flags, minlength=len(meanings)) / max(flags.size, 1)
            names = meanings or [str(i) for i in range(len(counts))]
            out["fusion_fraction"] = {
                n: round(float(c), 4) for n, c in zip(names, counts, strict=False)
            }
    return out


def calibration_summary(results: Path) -> dict[str, Any]:
    """Stereo RMS and baseline, spectral metrics (mean per column), flat-field masks."""
    out: dict[str, Any] = {}
    stereo = results / "calibration" / "stereo.json"
    if stereo.is_file():
        data = json.loads(stereo.read_text(encoding="utf-8"))
        out["stereo"] = {
            "rms_px": round(float(data.get("rms", float("nan"))), 4),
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
