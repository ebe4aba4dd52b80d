"""Benchmark: bytes and stored error per variable when a build's stores are written the way
the workflow now writes them (``Precision`` tables, one compressor), from the same values.

    python benchmarks/bench_storage.py BUILD_DIR [--scenes NAME ...] [--noise RAW_DIR]

For each scene of a finished build (any version: its values are read as stored), the fused
cube (``FUSED_PRECISION``), ``stokes.zarr`` and ``reflectance.zarr`` (``STORE_PRECISION``) and
``depth.zarr`` (``LENGTH_MM``), and once per build the flat-field masters
(``MASTER_WHITE_PRECISION``), are rewritten with ``write_zarr`` into a temporary folder, one
variable at a time; per variable: bytes before (the build's own store) and after, and the
largest absolute difference between stored and read-back values (finite values). Per-camera
cubes count 0 after (``temp()`` by default).  ``reflectance`` after holds only the sources of
``DEFAULT_STORED_SOURCES`` (plus ``M``); for each other source the largest difference between
the build's stored cube and M times the rewritten ``stokes.zarr`` variable is reported
(``derived_max_abs_error``, what ``open_reflectance`` returns against what the build stored).

``--noise RAW_DIR``: also measure the temporal noise of the processed intensities (per-angle
I, S0, S1, S2) from the raw session's dark and white frames processed like the captures
(demosaic, flat-field with the build's masters) on a central 256 px crop: per channel the
std at zero signal (dark frames) and the variance per unit of signal (white - dark), the
figures ``zarrio.INTENSITY_NOISE`` / ``S0_NOISE`` / ``S12_NOISE`` are the minima of; and the
largest rounding std / noise std of the stored grids over the measured models.  Prints a
table, writes ``benchmarks/out/storage.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from spectropol.core.constants import COLOURS
from spectropol.io.reflectance import DEFAULT_STORED_SOURCES, SOURCE_STOKES
from spectropol.io.zarrio import (
    FUSED_PRECISION,
    LENGTH_MM,
    MASTER_WHITE_PRECISION,
    Precision,
    write_zarr,
)
from spectropol.products.settings import load_matrix
from spectropol.products.stores import STORE_PRECISION

OUT = Path(__file__).resolve().parents[1] / "benchmarks" / "out" / "storage.json"
MB = 1e6


def tree_bytes(path: Path) -> int:
    """Bytes of every file under ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def restore(
    store: Path, table: dict[str, Precision], tmp: Path, select: dict | None = None
) -> list[dict]:
    """Per variable of ``store``: bytes as built, bytes and max error as now stored
    (``select``: by variable, the ``sel`` of what is kept, e.g. the stored sources)."""
    ds = xr.open_zarr(store, consolidated=None)
    rows = []
    for var in ds.data_vars:
        values = ds[var].load()
        if select and str(var) in select:
            values = values.sel(select[str(var)])
        out = tmp / f"{store.name}_{var}.zarr"
        refs = table.get(str(var), Precision()).reference
        extra = {r: ds[r].load() for r in refs}  # S1, S2, DoLP, AoLP: rounded by S0's noise
        write_zarr(values.to_dataset(name=str(var)).assign(extra), out, precision=table)
        back = xr.open_zarr(out)[var].values
        err = 0.0
        if values.dtype.kind == "f":
            both = np.isfinite(values.values) & np.isfinite(back)
            if both.any():
                diff = np.abs(back[both].astype(np.float64) - values.values[both])
                if values.attrs.get("units") == "deg":  # an angle in [-90, 90): mod 180
                    diff = np.minimum(diff, 180 - diff)
                err = float(diff.max())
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


def derived_errors(refl_store: Path, tmp: Path, matrix: np.ndarray) -> dict[str, dict]:
    """Per source the build stored but the default does not: the largest and the 99th
    percentile of |stored r - M x the rewritten stokes.zarr variable| (finite values; the
    percentile over row blocks' own 99th percentiles), computed in row blocks."""
    ds = xr.open_zarr(refl_store, consolidated=None)
    m = np.asarray(matrix, np.float32)
    errors = {}
    for src in (str(v) for v in ds["source"].values):
        if src in DEFAULT_STORED_SOURCES:
            continue
        var = SOURCE_STOKES[src]
        stokes = xr.open_zarr(tmp / f"stokes.zarr_{var}.zarr")[var]
        stored = ds["reflectance"].sel(source=src)
        worst, p99 = 0.0, []
        for y0 in range(0, stored.sizes["y"], 256):
            rows = slice(y0, y0 + 256)
            want = stored.isel(y=rows).values
            got = np.einsum("lc,cyx->lyx", m, stokes.isel(y=rows).values)
            both = np.isfinite(want) & np.isfinite(got)
            if both.any():
                diff = np.abs(got[both] - want[both])
                worst = max(worst, float(diff.max()))
                p99.append(float(np.quantile(diff, 0.99)))
        errors[src] = {"max": worst, "p99": float(np.median(p99)) if p99 else 0.0}
    return errors


def measure_noise(raw: Path, flatfield: Path, crop: int = 256, margin: int = 8) -> dict:
    """Temporal noise per channel of the processed I, S0, S1, S2 (module doc)."""
    from spectropol.io import read_raw_frame, read_zarr
    from spectropol.preprocess.flatfield import correct, demosaic_frame

    out: dict = {k: {"read_std": [], "shot_var_per_unit": []} for k in ("I", "S0", "S1", "S2")}
    for cam in ("bg", "y"):
        master = read_zarr(flatfield / f"{cam}.zarr")
        h, w = master["valid"].shape
        side = min(crop, h, w) // 8 * 8
        r0, c0 = (h - side) // 2 // 8 * 8, (w - side) // 2 // 8 * 8
        win = {"y": slice(r0, r0 + side), "x": slice(c0, c0 + side)}
        sub, bits = master.isel(win), int(master.attrs["bit_depth"])
        stats = {}
        for kind in ("dark", "white"):
            frames = []
            for f in sorted((raw / kind / cam).glob("*.tif")):
                frame = read_raw_frame(f, bits, (h, w))[win["y"], win["x"]]
                cube = correct(demosaic_frame(frame, sub), sub)["intensity"]
                c = cube.transpose("colour", "angle", "y", "x").sel(colour=list(COLOURS)).values
                c = c[..., margin:-margin, margin:-margin].astype(np.float64)
                frames.append(
                    {
                        "I": c.reshape(-1, *c.shape[2:]),
                        "S0": c.sum(axis=1) / 2,
                        "S1": c[:, 0] - c[:, 2],
                        "S2": c[:, 1] - c[:, 3],
                    }
                )
            stats[kind] = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
        for k in out:
            var_d = np.nanmean(stats["dark"][k].var(axis=0, ddof=1), axis=(1, 2))  # NaN: masked
            var_w = np.nanmean(stats["white"][k].var(axis=0, ddof=1), axis=(1, 2))
            sig = "I" if k == "I" else "S0"  # S1, S2: noise per unit of the pixel's S0
            level = np.nanmean(stats["white"][sig], axis=(0, 2, 3)) - np.nanmean(
                stats["dark"][sig], axis=(0, 2, 3)
            )
            out[k]["read_std"] += np.sqrt(var_d).tolist()
            out[k]["shot_var_per_unit"] += ((var_w - var_d) / level).tolist()
    return out


def rounding_ratio(kept: Precision, read_std: float, shot: float) -> float:
    """Largest rounding std / noise std of ``kept`` over signals 0..4 (noise model read, shot)."""
    signal = np.concatenate([np.linspace(0, 1 / 16, 4001), np.geomspace(1 / 16, 4, 8001)])
    signal = signal.astype(np.float32)
    sigma = np.sqrt(read_std**2 + shot * signal)
    step = 2 * kept.error_bound(signal, *([signal] if kept.reference else []))
    return float((step / np.sqrt(12) / sigma).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=Path)
    parser.add_argument("--scenes", nargs="*")
    parser.add_argument("--noise", type=Path, help="the raw session (dark/, white/)")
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
            kept = {"reflectance": {"source": list(DEFAULT_STORED_SOURCES)}}
            for name, (store, table) in stores.items():
                if store.is_dir():
                    rows[name] = restore(store, table, tmp, kept if name == "reflectance" else None)
            m = load_matrix(results / "calibration" / "spectral" / "M.csv")
            if all(r["variable"] != "M" for r in rows["reflectance"]):
                rows["reflectance"].append(  # M, stored beside the kept sources
                    {
                        "variable": "M",
                        "before_bytes": 0,
                        "after_bytes": m.size * 4,
                        "max_abs_error": 0.0,
                        "stored": "lossless float32",
                    }
                )
            derived = derived_errors(stores["reflectance"][0], tmp, m)
            report.setdefault("derived_max_abs_error", {})[scene] = derived
            for src, err in derived.items():
                print(
                    f"{scene:12s} reflectance {src} = M x stokes: |diff| max {err['max']:.2e}, "
                    f"p99 {err['p99']:.2e}"
                )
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
    totals = {
        scene: {
            k: (sum(r["before_bytes"] for r in v) / MB, sum(r["after_bytes"] for r in v) / MB)
            for k, v in rows.items()
        }
        for scene, rows in report["scenes"].items()
    }
    report["store_mb"] = totals
    for scene, t in totals.items():
        print(f"{scene}: " + ", ".join(f"{k} {a:.1f} -> {b:.1f} MB" for k, (a, b) in t.items()))
    if args.noise:
        noise = measure_noise(args.noise, results / "calibration" / "flatfield")
        grids = {"I": FUSED_PRECISION["intensity"], **STORE_PRECISION["stokes"]}
        report["noise"] = noise
        report["rounding_std_over_noise"] = {}
        for k, model in noise.items():
            kept = grids[k]
            ratio = max(
                rounding_ratio(kept, r, s)
                for r, s in zip(model["read_std"], model["shot_var_per_unit"], strict=True)
            )
            report["rounding_std_over_noise"][k] = ratio
            print(
                f"noise {k:3s} read std {min(model['read_std']):.3g}..{max(model['read_std']):.3g}"
                f", shot {min(model['shot_var_per_unit']):.3g}.."
                f"{max(model['shot_var_per_unit']):.3g} per unit; stored grid: rounding std <= "
                f"{ratio:.3f} x noise std; 2^-13 grid: "
                f"{rounding_ratio(Precision(bits=13), min(model['read_std']), 0.0):.3f}"
            )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
