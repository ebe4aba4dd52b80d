"""Benchmark: published mode's products against the size of their input TIFFs, and their time.

    python benchmarks/bench_published.py BUILD_DIR [--scenes NAME ...]

The fused scene cubes of a finished raw or synthetic build (``BUILD_DIR/results/cubes/scenes``)
are exported in the published layout (``publish.stage.export_published_layout``: two 4-page
float32 RGB TIFFs per scene, uncompressed like the published database), then each scene's
products are built in published mode (``products.build_scene_products``, source
``published``) with the exported ``Misc/`` files (the build's M, unit norm factors, the CMFs).
Per scene: input TIFF bytes, product bytes (the stores by variable and the PNGs), their ratio,
and seconds. Prints a table and writes ``benchmarks/out/published.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from spectropol import products
from spectropol.io import published as pub
from spectropol.publish.stage import export_published_layout
from spectropol.spectral import read_matrix

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "published.json"
MB = 1e6


def tree_bytes(path: Path) -> int:
    """Bytes of every file under ``path`` (a file: its size)."""
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=Path)
    parser.add_argument("--scenes", nargs="*")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    results = args.build / "results"
    cubes = results / "cubes" / "scenes"
    scenes = args.scenes or sorted(p.stem for p in cubes.glob("*.zarr"))
    matrix = read_matrix(results / "calibration" / "spectral" / "M.zarr")
    report: dict = {"build": str(args.build), "scenes": {}}
    with tempfile.TemporaryDirectory(prefix="bench-published-") as tmp_name:
        db = Path(tmp_name) / "db"
        fused = {s: cubes / f"{s}.zarr" for s in scenes}
        export_published_layout(fused, matrix, "bg", db)
        misc = pub.misc_paths(db)
        for scene in scenes:
            tiffs = {cam: db / "Data" / f"{cam}_{scene}.tif" for cam in ("bg", "y")}
            outputs = products.product_paths(scene, Path(tmp_name) / "products")
            inputs = {
                **{k: str(v) for k, v in tiffs.items()},
                **{k: str(v) for k, v in misc.items()},
            }
            start = time.perf_counter()
            summary = products.build_scene_products(inputs, outputs, {}, "published", scene)
            seconds = time.perf_counter() - start
            by_var = {}
            for key in ("stokes", "reflectance"):
                store = Path(outputs[key])
                for child in sorted(store.iterdir()):
                    if child.is_dir():
                        by_var[f"{key}.zarr/{child.name}"] = tree_bytes(child)
            in_bytes = sum(tree_bytes(p) for p in tiffs.values())
            out_bytes = sum(tree_bytes(Path(p)) for p in outputs.values() if Path(p).exists())
            report["scenes"][scene] = {
                "shape": summary["shape"],
                "input_tiff_bytes": in_bytes,
                "product_bytes": out_bytes,
                "ratio": out_bytes / in_bytes,
                "seconds": seconds,
                "bytes_by_variable": by_var,
            }
            print(
                f"{scene:14s} {summary['shape']}: input {in_bytes / MB:7.1f} MB, products "
                f"{out_bytes / MB:7.1f} MB ({out_bytes / in_bytes:.2f}x), {seconds:.1f} s",
                flush=True,
            )
            for name, b in by_var.items():
                if b > 0.01 * in_bytes:
                    print(f"    {name:28s} {b / MB:7.2f} MB ({b / in_bytes:.3f}x input)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
