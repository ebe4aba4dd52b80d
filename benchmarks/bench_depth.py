"""Benchmark: depth of a built synthetic session against its truth.

For every scene of a results folder (``snakemake --configfile config/small.yaml all``), each
left raw pixel with a true surface (``synthetic/truth/scenes/<scene>.zarr``: ``depth_mm``, not
``occluded``) is mapped onto the fused cube grid with the *estimated* calibration (the mapping
the fusion used: ``spectropol.stereo.raw_to_fused``) and its true Z compared with
``products/<scene>/depth.zarr`` at the nearest cube pixel. The estimated depth comes from the
matched disparity, so this measures matching and calibration together; the depth module alone
is tested exactly on a known disparity in tests/test_depth.py. Only pixels within
``stereo.depth_range_mm`` count.

    python benchmarks/bench_depth.py [--results results] [--near 350] [--far 1000]

Prints a table (per scene: coverage, median and 90th percentile of |dZ| / Z) and writes
``benchmarks/out/depth.json``. Goal (issue 18): median error <= 1 % within the depth range.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "out" / "depth.json"


def scene_errors(results: Path, scene: str, near: float, far: float) -> dict[str, float]:
    """Coverage and relative depth errors of one scene (see the module doc)."""
    from spectropol.io import read_zarr
    from spectropol.stereo import raw_to_fused
    from spectropol.stereo.params import load_params

    truth = read_zarr(results / "synthetic" / "truth" / "scenes" / f"{scene}.zarr")
    depth = read_zarr(results / "products" / scene / "depth.zarr")
    params = load_params(results / "calibration" / "stereo.json")
    z_true = truth["depth_mm"].values.astype(np.float64)
    seen = np.isfinite(z_true) & ~truth["occluded"].values & (z_true >= near) & (z_true <= far)
    v, u = np.nonzero(seen)
    xy = raw_to_fused(np.stack([u, v], 1).astype(np.float64), params, depth.attrs["crop_origin"])
    col, row = np.rint(xy[:, 0]).astype(int), np.rint(xy[:, 1]).astype(int)
    z = depth["Z"].values
    inside = (row >= 0) & (row < z.shape[0]) & (col >= 0) & (col < z.shape[1])
    z_est = np.full(len(u), np.nan)
    z_est[inside] = z[row[inside], col[inside]]
    rel = np.abs(z_est - z_true[v, u]) / z_true[v, u]
    found = np.isfinite(rel)
    out = {
        "truth_pixels": int(len(u)),
        "coverage": float(found.mean()) if len(u) else float("nan"),
        "median_rel_error": float(np.median(rel[found])) if found.any() else float("nan"),
        "p90_rel_error": float(np.percentile(rel[found], 90)) if found.any() else float("nan"),
    }
    if "fusion" in depth:
        matched = np.zeros(len(u), bool)
        matched[inside] = depth["fusion"].values[row[inside], col[inside]] == 0
        sel = found & matched
        out["median_rel_error_matched"] = float(np.median(rel[sel])) if sel.any() else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results", type=Path)
    ap.add_argument("--near", type=float, default=350.0, help="depth range start, mm")
    ap.add_argument("--far", type=float, default=1000.0, help="depth range end, mm")
    args = ap.parse_args()
    scenes = sorted(p.name for p in (args.results / "products").iterdir() if p.is_dir())
    rows = {s: scene_errors(args.results, s, args.near, args.far) for s in scenes}
    print(f"{'scene':<14} {'truth px':>9} {'coverage':>9} {'median |dZ|/Z':>14} {'p90':>8}")
    for scene, r in rows.items():
        print(
            f"{scene:<14} {r['truth_pixels']:>9} {100 * r['coverage']:>8.1f}% "
            f"{100 * r['median_rel_error']:>13.3f}% {100 * r['p90_rel_error']:>7.2f}%"
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps(
            {"results": str(args.results), "range_mm": [args.near, args.far], "scenes": rows},
            indent=2,
        )
        + "\n"
    )
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
