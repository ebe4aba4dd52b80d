"""Benchmark: the workflow's stereo calibration rules on a raw session, time and accuracy.

    python benchmarks/bench_calibration.py [--size small|full] [--scenes 4] [--cores 2]
        [--cache /tmp/spectropol-bench] [--baseline CHECKOUT] [--keep DIR]

1. The synthetic raw session is simulated once into ``--cache`` (``bench_workflow.raw_session``,
   not timed); its truth (``results/synthetic/truth``) gives every view's true corner pixels
   and the true rig (``spectropol.synth.make_rig`` of the same ``synthetic`` config).
2. For each checkout - ``--baseline`` (another checkout of the repository, e.g. ``git worktree
   add /tmp/base main``: its Snakefile, its ``src`` first on ``PYTHONPATH``), then this one - in
   a fresh working directory, ``source=raw``: the flat-field masters are built (not timed), then
   ``results/calibration/stereo.json`` with ``--cores``: wall seconds and the CPU seconds of
   every process (``getrusage`` of the children), the 1-min load before and after, and per rule
   (``board_flatfield``, ``checkerboard_corners``, ``stereo_calibration``) the jobs' wall, CPU
   and peak RSS from Snakemake's ``benchmark:`` files.
3. Accuracy of each: per-corner error against the true corner pixels (each detected corner
   against the nearest true one: RMS, 95th percentile, max, mean x / y bias), and the
   calibration against the true rig (``bench_stereo.calibration_metrics``: reprojection RMS,
   focal and principal-point errors, baseline, rotation, rectified row errors).

Prints the tables and writes ``benchmarks/out/calibration.json`` (``--out``).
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
import pandas as pd
import yaml
from bench_stereo import calibration_metrics
from bench_workflow import raw_session

from spectropol.stereo import load_params
from spectropol.synth import make_rig

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "calibration.json"
RULES = ("board_flatfield", "checkerboard_corners", "stereo_calibration")
MASTERS = [f"results/calibration/flatfield/{cam}.zarr" for cam in ("bg", "y")]
TARGET = "results/calibration/stereo.json"


def run_snakemake(checkout: Path, workdir: Path, *args: str) -> dict:
    """Snakemake of ``checkout`` in ``workdir`` (its ``src`` first on the path): wall and CPU s."""
    cmd = [sys.executable, "-m", "snakemake", "-s", str(checkout / "Snakefile")]
    cmd += ["--directory", str(workdir), *args]
    env = dict(os.environ, PYTHONPATH=str(checkout / "src"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{result.stderr[-4000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg()[0]}


def rule_times(workdir: Path) -> dict:
    """Per calibration rule: jobs, summed / max wall s, summed CPU s, peak max_rss MB."""
    out = {}
    for rule in RULES:
        files = sorted((workdir / "results" / "benchmarks" / rule).rglob("*.tsv"))
        if not files:
            continue
        frame = pd.concat([pd.read_csv(f, sep="\t") for f in files])
        out[rule] = {
            "jobs": len(files),
            "wall_sum_s": float(frame["s"].sum()),
            "wall_max_s": float(frame["s"].max()),
            "cpu_sum_s": float(frame["cpu_time"].sum()),
            "max_rss_mb": float(frame["max_rss"].max()),
        }
    return out


def corner_errors(workdir: Path, truth: dict) -> dict:
    """Detected corners against the true ones (each against the nearest true corner), px."""
    errs, found, total = [], 0, 0
    for view, record in truth["views"].items():
        path = workdir / "results" / "calibration" / "checkerboard" / f"{view}.json"
        detected = json.loads(path.read_text(encoding="utf-8"))["corners"]
        for cam, true in record["corners_px"].items():
            total += 1
            if detected.get(cam) is None:
                continue
            found += 1
            est, true = np.asarray(detected[cam]), np.asarray(true)
            nearest = np.linalg.norm(est[:, None] - true[None], axis=-1).argmin(1)
            errs.append(est - true[nearest])
    err = np.concatenate(errs)
    norm = np.linalg.norm(err, axis=1)
    return {
        "found": f"{found}/{total}",
        "corner_rms_px": float(np.sqrt(np.mean(norm**2))),
        "corner_p95_px": float(np.percentile(norm, 95)),
        "corner_max_px": float(norm.max()),
        "bias_x_px": float(err[:, 0].mean()),
        "bias_y_px": float(err[:, 1].mean()),
    }


def measure(label: str, checkout: Path, workdir: Path, raw: Path, cores: int, rig) -> dict:
    """Masters (not timed), then the calibration (timed), then its accuracy."""
    config = ["--config", "source=raw", f"raw_dir={raw}"]
    print(f"{label}: masters (not timed) in {workdir}", flush=True)
    run_snakemake(checkout, workdir, *MASTERS, "--cores", str(cores), *config)
    print(f"{label}: calibration (timed)", flush=True)
    timing = run_snakemake(checkout, workdir, TARGET, "--cores", str(cores), *config)
    truth = json.loads((raw.parent / "truth" / "checkerboard.json").read_text(encoding="utf-8"))
    params = load_params(workdir / TARGET)
    return {
        "checkout": str(checkout),
        **timing,
        "rules": rule_times(workdir),
        "corners": corner_errors(workdir, truth),
        "calibration": calibration_metrics(rig, params),
    }


def table(result: dict) -> str:
    runs = result["runs"]
    labels = list(runs)
    lines = [
        f"stereo calibration rules, size {result['size']}, --cores {result['cores']}",
        f"{'':<34}" + "".join(f"{k:>14}" for k in labels),
    ]

    def row(name: str, values: list, fmt: str) -> None:
        lines.append(f"{name:<34}" + "".join(f"{v:>14{fmt}}" for v in values))

    row("wall s (snakemake call)", [runs[k]["wall_s"] for k in labels], ".1f")
    row("CPU s (all processes)", [runs[k]["cpu_s"] for k in labels], ".1f")
    row("load 1-min before", [runs[k]["load_before"] for k in labels], ".1f")
    row("load 1-min after", [runs[k]["load_after"] for k in labels], ".1f")
    for rule in RULES:
        for key in ("jobs", "wall_sum_s", "wall_max_s", "cpu_sum_s", "max_rss_mb"):
            values = [runs[k]["rules"].get(rule, {}).get(key, float("nan")) for k in labels]
            row(f"{rule[:20]} {key}", values, ".1f")
    for key in runs[labels[0]]["corners"]:
        values = [runs[k]["corners"][key] for k in labels]
        row(key, values, "" if key == "found" else ".4f")
    for key in runs[labels[0]]["calibration"]:
        row(key, [runs[k]["calibration"][key] for k in labels], ".4f")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", choices=("small", "full"), default="full")
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "spectropol-bench")
    ap.add_argument("--baseline", type=Path, help="a checkout of the baseline (measured first)")
    ap.add_argument("--keep", type=Path, help="build here and keep it (default: a temp dir)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    raw = raw_session(args.cache, args.size, args.scenes)
    synthetic = yaml.safe_load((REPO / "config" / "config.yaml").read_text())["synthetic"]
    rig = make_rig(synthetic | {"size": args.size, "n_scenes": args.scenes})
    checkouts = {"before": args.baseline} if args.baseline else {}
    checkouts["after"] = REPO
    result = {"size": args.size, "cores": args.cores, "runs": {}}
    with tempfile.TemporaryDirectory(prefix="bench-calibration-") as tmp:
        root = args.keep or Path(tmp)
        for label, checkout in checkouts.items():
            workdir = root / label
            workdir.mkdir(parents=True, exist_ok=True)
            result["runs"][label] = measure(label, checkout, workdir, raw, args.cores, rig)
    print(table(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
