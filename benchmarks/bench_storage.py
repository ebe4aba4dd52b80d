"""Benchmark: bytes and stored error per variable when a build's stores are written the way
the workflow now writes them (``Precision`` tables, one compressor), from the same values.

    python benchmarks/bench_storage.py BUILD_DIR [--scenes NAME ...]

For each scene of a finished build (any version: its values are read as stored), the fused
cube (``FUSED_PRECISION``), ``stokes.zarr`` and ``reflectance.zarr`` (``STORE_PRECISION``) and
``depth.zarr`` (``LENGTH_MM``), and once per build the flat-field masters
(``MASTER_WHITE_PRECISION``), are rewritten with ``write_zarr`` into a temporary folder, one
variable at a time; per variable: bytes before (the build's own store) and after, and the
largest absolute difference between stored and read-back values (finite values). Per-camera
cubes count 0 after (``temp()`` by default). Prints a table, writes
``benchmarks/out/storage.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from spectropol.io.zarrio import (
    FUSED_PRECISION,
    LENGTH_MM,
    MASTER_WHITE_PRECISION,
    Precision,
    write_zarr,
)
from spectropol.products.stores import STORE_PRECISION

OUT = Path(__file__).resolve().parents[1] / "benchmarks" / "out" / "storage.json"
MB = 1e6


def tree_bytes(path: Path) -> int:
    """Bytes of every file under ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def restore(store: Path, table: dict[str, Precision], tmp: Path) -> list[dict]:
    """Per variable of ``store``: bytes as built, bytes and max error as now stored."""
    ds = xr.open_zarr(store, consolidated=None)
    rows = []
    for var in ds.data_vars:
        values = ds[var].load()
        out = tmp / f"{store.name}_{var}.zarr"
        write_zarr(values.to_dataset(name=str(var)), out, precision=table)
        back = xr.open_zarr(out)[var].values
        err = 0.0
        if values.dtype.kind == "f":
            both = np.isfinite(values.values) & np.isfinite(back)
            if both.any():
                err = float(np.abs(back[both].astype(np.float64) - values.values[both]).max())
            assert (np.isfinite(values.values) == np.isfinite(back)).all(), var
        rows.append(
            {
                "variable": str(var),
                "before_bytes": tree_bytes(store / str(var)),
                "after_bytes": tree_bytes(out / str(var)),
                "max_abs_error": err,
                "stored": table.get(str(var), Precision()).describe(),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=Path)
    parser.add_argument("--scenes", nargs="*")
    args = parser.parse_args()
    results = args.build / "results"
    scenes = args.scenes or sorted(p.name for p in (results / "products").iterdir())
    report: dict = {"build": str(args.build), "scenes": {}}
    with tempfile.TemporaryDirectory(prefix="bench-storage-") as tmp_name:
        flat = Path(tmp_name) / "calibration"
        flat.mkdir()
        report["calibration"] = {}
        for store in sorted((results / "calibration" / "flatfield").glob("*.zarr")):
            rows = restore(store, MASTER_WHITE_PRECISION, flat)
            report["calibration"][store.name] = rows
            for r in rows:
                print(
                    f"{'calibration':12s} {store.name:12s} {r['variable']:20s} "
                    f"{r['before_bytes'] / MB:8.1f} -> {r['after_bytes'] / MB:8.1f} MB  "
                    f"max err {r['max_abs_error']:.2e}",
                    flush=True,
                )
        for scene in scenes:
            tmp = Path(tmp_name) / scene
            tmp.mkdir()
            stores = {
                "fused": (results / "cubes" / "scenes" / f"{scene}.zarr", FUSED_PRECISION),
                "stokes": (results / "products" / scene / "stokes.zarr", STORE_PRECISION["stokes"]),
                "reflectance": (
                    results / "products" / scene / "reflectance.zarr",
                    STORE_PRECISION["reflectance"],
                ),
                "depth": (
                    results / "products" / scene / "depth.zarr",
                    {v: LENGTH_MM for v in "XYZ"},
                ),
            }
            rows = {}
            for name, (store, table) in stores.items():
                if store.is_dir():
                    rows[name] = restore(store, table, tmp)
            cams = list((results / "cubes" / "scenes" / scene).glob("*.zarr"))
            rows["camera_cubes"] = [
                {
                    "variable": "(all, both cameras)",
                    "before_bytes": sum(tree_bytes(c) for c in cams),
                    "after_bytes": 0,
                    "max_abs_error": 0.0,
                    "stored": "temp(): deleted after fusion",
                }
            ]
            report["scenes"][scene] = rows
            for name, vars_ in rows.items():
                for r in vars_:
                    print(
                        f"{scene:12s} {name:12s} {r['variable']:20s} "
                        f"{r['before_bytes'] / MB:8.1f} -> {r['after_bytes'] / MB:8.1f} MB  "
                        f"max err {r['max_abs_error']:.2e}",
                        flush=True,
                    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
