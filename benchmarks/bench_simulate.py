"""Simulation benchmark: how long ``simulate_session`` takes for a small and a full session.

    python benchmarks/bench_simulate.py [--size small|full|both] [--workers 2] [--serial]

Simulates the default session (4 dark + 4 white + 14 checkerboard views + 2 charts + 4 scenes,
both cameras, with ground truth) into a temporary folder and reports, per size: wall-clock
seconds, CPU seconds (summed over the simulation jobs), frames and bytes written, and the
1-minute load average before and after (on a shared machine compare CPU s / workers with the
wall time).
``--serial`` adds the single-process baseline of the same session in the same run (always on
for ``small``).  Goals of issue 2: full <= 120 s, small <= 10 s on 2 cores.  Writes
``benchmarks/out/simulate.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from spectropol.synth import simulate_session

OUT = Path(__file__).parent / "out" / "simulate.json"
GOALS_S = {"small": 10.0, "full": 120.0}


def run(size: str, workers: int) -> dict:
    """Simulate one session of ``size`` with ``workers`` processes; timings and volume."""
    with tempfile.TemporaryDirectory(prefix="bench_simulate_") as tmp:
        root = Path(tmp)
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        summary = simulate_session(root / "raw", root / "truth", {"size": size}, workers=workers)
        wall, cpu = time.perf_counter() - t0, summary["cpu_s"]
        files = [p for p in root.rglob("*") if p.is_file()]
        frames = sum(p.suffix == ".tif" for p in files)
        raw_mb = sum(p.stat().st_size for p in files if "raw" in p.parts) / 1e6
        truth_mb = sum(p.stat().st_size for p in files if "truth" in p.parts) / 1e6
    return {
        "size": size,
        "workers": workers,
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "frames": frames,
        "raw_mb": round(raw_mb, 1),
        "truth_mb": round(truth_mb, 1),
        "load_before": round(load0, 2),
        "load_after": round(os.getloadavg()[0], 2),
        "goal_s": GOALS_S[size],
        "meets_goal": wall <= GOALS_S[size],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["small", "full", "both"], default="both")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--serial", action="store_true", help="also time 1 worker (full size)")
    args = ap.parse_args(argv)
    sizes = ["small", "full"] if args.size == "both" else [args.size]
    rows = []
    for size in sizes:
        rows.append(run(size, args.workers))
        if args.workers != 1 and (size == "small" or args.serial):
            rows.append(run(size, 1))
    cols = ("size", "workers", "wall_s", "cpu_s", "frames", "raw_mb", "truth_mb", "load_before",
            "load_after", "goal_s", "meets_goal")  # fmt: skip
    print(" | ".join(f"{c:>11}" for c in cols))
    for r in rows:
        print(" | ".join(f"{r[c]!s:>11}" for c in cols))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps({"benchmark": "simulate", "cpus": os.cpu_count(), "rows": rows}, indent=2) + "\n"
    )
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
