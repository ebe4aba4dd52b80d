"""Benchmark: Stokes + reflectance + colour of one published-layout scene.

Compares, in the same run and each in a fresh subprocess (so peak RSS is per method):

* ``chunked``: spectropol's path (``PublishedScene`` tiles -> ``iter_tiles`` on the process's
  cores, Stokes and reflectance per tile, XYZ kept -> 8-bit sRGB of r and r'), no file writing;
* ``chunked+write``: the whole ``scene_products`` (zarr stores and PNGs written), for reference;
* ``float64``: a straightforward whole-array float64 numpy translation of the published recipe
  (plus DoLP/AoLP), the baseline of the goal.

The scene (uint16 pages, 1330 x 1920 for ``--size full``) is generated and written as TIFFs
once; the timed part starts after the TIFFs are read. Misc files: the real ones from
``$SPECTROPOL_SHARED`` or ``../shared/published-database`` when present, else synthetic.

    python benchmarks/bench_products.py [--size small|full] [--repeat 3]

Prints a table and writes ``benchmarks/out/products.json``. Goals (full size): chunked
<= 3 s, <= 1.5 GB peak RSS (VmHWM of the worker), >= 3x faster than float64 by both the
minimum and the median time. On a shared machine compare ratios of one run, not times.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SIZES = {"full": (1330, 1920), "small": (333, 480)}
OUT = Path(__file__).resolve().parent / "out" / "products.json"
SHARED = Path(
    os.environ.get("SPECTROPOL_SHARED")
    or Path(__file__).resolve().parents[2] / "shared" / "published-database"
)
METHODS = ("chunked", "chunked+write", "float64")


# ----------------------------------------------------------------------------- data
def make_database(root: Path, shape: tuple[int, int]) -> None:
    """A one-scene database: Data/{bg,y}_bench.tif (uint16) and Misc/ (real or synthetic)."""
    import scipy.io
    import tifffile

    rng = np.random.default_rng(2026)
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32) / max(h, w)
    (root / "Data").mkdir(parents=True)
    for k, cam in enumerate(("bg", "y")):
        base = 0.2 + 0.5 * np.stack([xx, yy, 1 - xx * yy], axis=-1) * (0.8 + 0.2 * k)
        base *= 0.7 + 0.3 * rng.random((h, w, 1), dtype=np.float32)
        angle = np.pi * (xx + yy)[..., None]
        pages = np.stack(
            [base / 2 * (1 + 0.4 * np.cos(2 * (np.radians(a) - angle))) for a in (0, 45, 90, 135)]
        )
        pages = np.round(np.clip(pages, 0, 1) * 65535).astype(np.uint16)
        tifffile.imwrite(root / "Data" / f"{cam}_bench.tif", pages, photometric="rgb")
    misc = root / "Misc"
    if (SHARED / "Misc" / "M_s.mat").is_file():
        misc.symlink_to(SHARED / "Misc")
        return
    import colour

    misc.mkdir()
    m = rng.normal(0.1, 0.3, (36, 6))
    scipy.io.savemat(misc / "M_s.mat", {"M_s": m})
    scipy.io.savemat(misc / "norm_factors.mat", {"norm_factors": rng.uniform(0.1, 0.6, (1, 6))})
    wl = np.arange(360, 831, 5)
    cmf = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"][wl]
    np.savetxt(misc / "ciexyz31.csv", np.column_stack([wl, cmf]), delimiter=",", fmt="%.12g")


# ----------------------------------------------------------------------------- methods
_BRADFORD = np.array(
    [[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]]
)
_SRGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])


def float64_recipe(bg: np.ndarray, y: np.ndarray, m_s, norm, table) -> dict[str, np.ndarray]:
    """The published recipe as whole-array float64 numpy (the baseline)."""

    def unit(p):
        return p / np.iinfo(p.dtype).max if p.dtype.kind in "ui" else np.where(p == np.inf, 1, p)

    i = np.concatenate([unit(bg), unit(y)], axis=-1) / norm  # (4, H, W, 6)
    p0, p45, p90, p135 = i
    s0, s1, s2 = p0 + p90, p0 - p90, p45 - p135
    pol = np.sqrt(s1**2 + s2**2)
    u = s0 - pol
    with np.errstate(invalid="ignore", divide="ignore"):
        dolp = np.where(s0 > 0, pol / s0, np.nan)
    aolp = np.degrees(0.5 * np.arctan2(s2, s1))
    r, rp = s0 @ m_s.T, u @ m_s.T
    c = table[np.flatnonzero(table[:, 0] == 380)[0] :: 2][:36, 1:]
    d65 = np.array([0.3127 / 0.3290, 1.0, (1 - 0.3127 - 0.3290) / 0.3290])
    cat = np.linalg.inv(_BRADFORD) @ np.diag((_BRADFORD @ d65) / _BRADFORD.sum(axis=1)) @ _BRADFORD
    out = {"S1": s1, "S2": s2, "dolp": dolp, "aolp": aolp, "r": r, "rp": rp}
    for key, refl in (("srgb", r), ("srgb_u", rp)):
        xyz = refl @ c * 100 / c[:, 1].sum()
        xyz /= xyz.max()
        lin = np.clip(2 * xyz @ (_SRGB @ cat).T, 0, 1)
        v = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
        out[key] = np.round(v * 255).astype(np.uint8)
    return out


def _vm_mb(key: str) -> float:
    """A /proc/self/status memory figure (VmHWM: peak RSS, VmRSS: current) in MiB. ru_maxrss
    is not used: Linux carries it across exec, so a worker would report its parent's peak."""
    status = Path("/proc/self/status")
    for line in status.read_text().splitlines() if status.is_file() else []:
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024  # kB -> MiB
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _worker(method: str, root: Path, repeat: int) -> dict:
    from spectropol import products
    from spectropol.io import published as pub

    paths = {k: str(v) for k, v in pub.misc_paths(root).items()}
    misc = pub.read_misc(paths["M_s"], paths["norm_factors"], paths["cmfs"])
    bg_path, y_path = pub.data_path(root, "bg", "bench"), pub.data_path(root, "y", "bench")
    scene = pub.PublishedScene(bg_path, y_path, misc.norm_factors)
    settings = products.resolve_settings({}, "published")
    recipe = products.make_recipe(settings, misc.cmf_table)
    rss_before = _vm_mb("VmHWM")
    times, loads = [], []
    for i in range(repeat):
        loads.append(os.getloadavg()[0])
        t0 = time.perf_counter()
        if method == "chunked":
            keep = products.SceneArrays.empty(scene.shape)
            for _tile in products.iter_tiles(scene, misc.M_s, recipe, settings, keep):
                pass  # each tile's Stokes and reflectance are computed, XYZ kept in keep
            srgb = [recipe.to_srgb8(keep.xyz[k]) for k in range(2)]
            assert srgb[0].dtype == np.uint8
        elif method == "chunked+write":
            out = products.product_paths(f"run{i}", root / "products")
            products.scene_products(scene, misc.M_s, settings, out, recipe)
        else:
            bg, y = scene.pages["bg"], scene.pages["y"]
            res = float64_recipe(bg, y, misc.M_s, misc.norm_factors, misc.cmf_table)
            assert res["srgb"].dtype == np.uint8
        times.append(time.perf_counter() - t0)
    peak = _vm_mb("VmHWM")
    return {
        "method": method,
        "seconds_min": min(times),
        "seconds_median": float(np.median(times)),
        "seconds_all": times,
        "peak_rss_mb": peak,
        "rss_before_work_mb": rss_before,
        "load_1min_at_start": loads,
    }


def _run_worker(method: str, root: Path, repeat: int) -> dict:
    cmd = [
        sys.executable,
        __file__,
        "--worker",
        method,
        "--data",
        str(root),
        "--repeat",
        str(repeat),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=SIZES, default="full")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--worker", choices=METHODS, help=argparse.SUPPRESS)
    parser.add_argument("--data", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(_worker(args.worker, args.data, args.repeat)))
        return
    shape = SIZES[args.size]
    with tempfile.TemporaryDirectory(prefix="bench_products_") as tmp:
        root = Path(tmp)
        make_database(root, shape)
        real_misc = (root / "Misc").is_symlink()
        rows = [_run_worker(m, root, args.repeat) for m in METHODS]
    by = {r["method"]: r for r in rows}
    speedup = by["float64"]["seconds_min"] / by["chunked"]["seconds_min"]
    speedup_median = by["float64"]["seconds_median"] / by["chunked"]["seconds_median"]
    goals = {
        "chunked_seconds_le_3": by["chunked"]["seconds_min"] <= 3.0,
        "chunked_peak_rss_le_1500mb": by["chunked"]["peak_rss_mb"] <= 1500,
        "speedup_ge_3": speedup >= 3.0,
        "speedup_median_ge_3": speedup_median >= 3.0,
    }
    print(f"scene {shape[0]} x {shape[1]}, real Misc files: {real_misc}, nproc {os.cpu_count()}")
    print(f"{'method':<15} {'s (min)':>8} {'s (median)':>11} {'peak RSS MB':>12} {'load':>6}")
    for r in rows:
        load = max(r["load_1min_at_start"])
        print(
            f"{r['method']:<15} {r['seconds_min']:8.2f} {r['seconds_median']:11.2f} "
            f"{r['peak_rss_mb']:12.0f} {load:6.2f}"
        )
    print(f"speedup float64 / chunked: {speedup:.1f}x (min), {speedup_median:.1f}x (median)")
    print(f"goals: {goals}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    result = {
        "benchmark": "products",
        "size": args.size,
        "shape": list(shape),
        "real_misc": real_misc,
        "nproc": os.cpu_count(),
        "repeat": args.repeat,
        "methods": rows,
        "speedup_float64_over_chunked": speedup,
        "speedup_float64_over_chunked_median": speedup_median,
        "goals": goals,
    }
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
