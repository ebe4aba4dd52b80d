"""Benchmark: the whole workflow, per-rule peak memory, parallel speed-up, no-op dry run.

    python benchmarks/bench_workflow.py [--size small|full] [--scenes 4|28] [--cores 1 2]

For each core count, builds the default target in a fresh working directory and times it;
then times a no-op dry run of the finished build and reads the Snakemake ``benchmark:``
files (results/benchmarks/**.tsv) for each rule's peak memory (max_rss, max_pss; MB) and time.
Prints a table and writes ``benchmarks/out/workflow.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "workflow.json"


def run(workdir: Path, configs: list[str], *args: str) -> float:
    """Run snakemake in ``workdir``; return wall seconds (raises on failure)."""
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(REPO / "Snakefile"),
        "--directory",
        str(workdir),
        *args,
        *[f"--configfile={c}" for c in configs],
    ]
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{result.stderr[-4000:]}")
    return seconds


def rule_table(workdir: Path) -> pd.DataFrame:
    """Per rule: jobs, mean/max wall seconds and peak memory (MB) from benchmark files.

    ``max_rss`` is summed over a job's processes (shared pages counted in each);
    ``max_pss`` shares them out, so it is the job's real footprint.
    """
    rows = []
    for tsv in sorted((workdir / "results" / "benchmarks").rglob("*.tsv")):
        rule = tsv.relative_to(workdir / "results" / "benchmarks").parts[0]
        frame = pd.read_csv(tsv, sep="\t")
        rows.append(
            {
                "rule": rule,
                "s": float(frame["s"].iloc[0]),
                "max_rss_mb": float(frame["max_rss"].iloc[0]),
                "max_pss_mb": float(frame["max_pss"].iloc[0]),
            }
        )
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    return (
        table.groupby("rule")
        .agg(
            jobs=("s", "size"),
            mean_s=("s", "mean"),
            max_s=("s", "max"),
            peak_rss_mb=("max_rss_mb", "max"),
            peak_pss_mb=("max_pss_mb", "max"),
        )
        .reset_index()
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=["small", "full"], default="small")
    parser.add_argument("--scenes", type=int, choices=[4, 28], default=28)
    parser.add_argument("--cores", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--keep", type=Path, help="build here (last core count) and keep it")
    args = parser.parse_args()
    configs = [str(REPO / "config" / "small.yaml")] if args.size == "small" else []
    if args.scenes == 28:
        configs.append(str(REPO / "config" / "database28.yaml"))
    if args.size == "small" and args.scenes == 28:
        # a later --configfile replaces a whole top-level section (database28.yaml's
        # `synthetic:` would drop small.yaml's `size: small`), so give both in one file
        merged = yaml.safe_load((REPO / "config" / "database28.yaml").read_text())
        merged["synthetic"]["size"] = "small"
        small28 = OUT.parent / "small28.yaml"
        small28.parent.mkdir(parents=True, exist_ok=True)
        small28.write_text(yaml.safe_dump(merged, sort_keys=False))
        configs = [str(small28)]
    report: dict = {"size": args.size, "scenes": args.scenes, "builds": {}}
    last = None
    with tempfile.TemporaryDirectory(prefix="spectropol-bench-") as tmp:
        for cores in args.cores:
            workdir = Path(tmp) / f"cores{cores}"
            if args.keep and cores == args.cores[-1]:
                workdir = args.keep
            seconds = run(workdir, configs, "--cores", str(cores))
            report["builds"][cores] = seconds
            print(f"build with --cores {cores}: {seconds:.1f} s", flush=True)
            last = workdir
        noop = [run(last, configs, "-n") for _ in range(3)]
        report["noop_dry_run_s"] = min(noop)
        table = rule_table(last)
    if 1 in report["builds"] and 2 in report["builds"]:
        report["speedup_2_vs_1"] = report["builds"][1] / report["builds"][2]
    report["rules"] = table.to_dict(orient="records")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    print(f"no-op dry run: {report['noop_dry_run_s']:.2f} s")
    if "speedup_2_vs_1" in report:
        print(f"speed-up 2 vs 1 core: {report['speedup_2_vs_1']:.2f}x")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
