"""Benchmark: a raw session through the workflow: wall per rule and in total, bytes per scene by
variable, the no-op dry run, and per-job start-up.

    python benchmarks/bench_workflow.py [--size small|full] [--scenes N] [--cores 2]
        [--cache /tmp/storage] [--keep DIR] [--config KEY=VALUE ...]

1. The synthetic rig's raw session (``--size``, ``--scenes`` scenes) is simulated ONCE into
   ``--cache`` (``<size>_<N>/results/synthetic/raw``) and reused by later runs: the simulation
   is not timed.
2. ``source=raw`` on that session: the default target is built in a fresh working directory with
   ``--cores`` and timed (wall); each rule's job times and peak memory come from Snakemake's
   ``benchmark:`` files (``results/benchmarks/**.tsv``).
3. Disk: every file under ``results/`` is summed; every zarr store is walked, array by array,
   and its bytes are attributed to a store pattern (the scene name replaced by ``<scene>``),
   giving bytes per scene by variable.
4. The no-op dry run (``snakemake -n``) of the finished build, best of three.
5. Per-job start-up: a workflow of ``--noop-jobs`` rule scripts that only call
   ``job_setup`` and write an empty output, built with ``--cores 1``: each job's benchmark
   seconds, and (wall - its dry run) / jobs; plus the import time of every rule script's
   top-level imports in a fresh interpreter (the start-up each real rule pays before working).

Prints the tables and writes ``benchmarks/out/workflow.json`` (``--out``).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "out" / "workflow.json"
MB = 1e6


def snakemake(workdir: Path, *args: str, snakefile: Path = REPO / "Snakefile") -> float:
    """Run snakemake in ``workdir``; return wall seconds (raises SystemExit on failure)."""
    cmd = [sys.executable, "-m", "snakemake", "-s", str(snakefile), "--directory", str(workdir)]
    cmd += list(args)
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{result.stderr[-4000:]}")
    return seconds


def raw_session(cache: Path, size: str, scenes: int) -> Path:
    """The simulated raw session of ``scenes`` scenes at ``size``, simulated once into ``cache``."""
    root = cache / f"{size}_{scenes}"
    raw = root / "results" / "synthetic" / "raw"
    done = root / "simulated.ok"
    if done.exists():
        return raw
    root.mkdir(parents=True, exist_ok=True)
    synthetic = yaml.safe_load((REPO / "config" / "config.yaml").read_text())["synthetic"]
    synthetic |= {"size": size, "n_scenes": scenes}
    config = root / "simulate.yaml"
    config.write_text(yaml.safe_dump({"synthetic": synthetic}, sort_keys=False))
    print(f"simulating {size} session of {scenes} scenes into {root} (not timed)", flush=True)
    snakemake(root, "--cores", "2", "simulate", "--configfile", str(config))
    done.write_text("")
    return raw


def log_wall_seconds(workdir: Path) -> float:
    """Summed wall seconds of the Snakemake runs logged in ``workdir`` (first to last job
    timestamp of each ``.snakemake/log/*.log``; a build finished in several runs)."""
    total = 0.0
    for log in sorted((workdir / ".snakemake" / "log").glob("*.log")):
        stamps = [
            time.mktime(time.strptime(m, "%a %b %d %H:%M:%S %Y"))
            for m in re.findall(r"^\[(\w{3} \w{3} +\d+ [\d:]+ \d{4})\]", log.read_text(), re.M)
        ]
        if stamps:
            total += max(stamps) - min(stamps)
    return total


def rule_table(workdir: Path) -> pd.DataFrame:
    """Per rule: jobs, mean/max/summed job seconds, mean CPU seconds (less load-dependent
    than wall on a shared machine) and peak memory (MB) from benchmark files.

    ``max_rss`` is summed over a job's processes (shared pages counted in each); ``max_pss``
    shares them out, so it is the job's real footprint.
    """
    rows = []
    bench = workdir / "results" / "benchmarks"
    for tsv in sorted(bench.rglob("*.tsv")):
        frame = pd.read_csv(tsv, sep="\t")
        rows.append(
            {
                "rule": tsv.relative_to(bench).parts[0],
                "s": float(frame["s"].iloc[0]),
                "cpu_s": float(pd.to_numeric(frame["cpu_time"], errors="coerce").iloc[0]),
                "max_rss_mb": float(pd.to_numeric(frame["max_rss"], errors="coerce").iloc[0]),
                "max_pss_mb": float(pd.to_numeric(frame["max_pss"], errors="coerce").iloc[0]),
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
            sum_s=("s", "sum"),
            mean_cpu_s=("cpu_s", "mean"),
            peak_rss_mb=("max_rss_mb", "max"),
            peak_pss_mb=("max_pss_mb", "max"),
        )
        .reset_index()
    )


def tree_bytes(path: Path) -> int:
    """Bytes of every file under ``path`` (a file: its size)."""
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def disk_usage(results: Path, scenes: list[str]) -> dict:
    """Bytes of the results tree: by top-level part, and per zarr store pattern and variable.

    A store's pattern is its path with a scene's name replaced by ``<scene>``; its bytes by
    variable are each array's files (metadata included), divided by the number of stores of
    that pattern (so scene patterns give bytes per scene).
    """
    names = set(scenes)

    def pattern(rel: Path) -> str:
        return "/".join("<scene>" if p in names else p for p in rel.parts)

    stores: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    counts: dict[str, int] = defaultdict(int)
    files: dict[str, int] = defaultdict(int)
    for store in sorted(results.rglob("*.zarr")):
        if not store.is_dir():
            continue
        key = pattern(store.relative_to(results))
        counts[key] += 1
        for child in store.iterdir():
            stores[key][child.name if child.is_dir() else "(metadata)"] += tree_bytes(child)
    for path in results.rglob("*"):
        if path.is_file() and ".zarr" not in path.as_posix():
            rel = path.relative_to(results)
            key = pattern(rel)
            files[key] += path.stat().st_size
    by_var = {
        key: {var: b / counts[key] for var, b in sorted(vars_.items())}
        for key, vars_ in sorted(stores.items())
    }
    total = tree_bytes(results)
    per_scene_files = {k: b / max(1, len(scenes)) for k, b in files.items() if "<scene>" in k}
    return {
        "total_bytes": total,
        "per_scene_total_bytes": total / max(1, len(scenes)),
        "top_level_bytes": {
            p.name: tree_bytes(p) for p in sorted(results.iterdir()) if not p.name.startswith(".")
        },
        "zarr_bytes_by_variable": by_var,
        "zarr_stores": dict(counts),
        "scene_file_bytes": {k: v for k, v in sorted(per_scene_files.items()) if ".zarr" not in k},
    }


NOOP_SNAKEFILE = """
rule all:
    input:
        expand("noop/{{i}}.txt", i=range({jobs})),


rule noop:
    output:
        "noop/{{i}}.txt",
    log:
        "logs/noop/{{i}}.log",
    benchmark:
        "benchmarks/noop/{{i}}.tsv"
    threads: 1
    script:
        "{script}"
"""

NOOP_SCRIPT = '''"""A rule script doing nothing but the job set-up every rule script does."""

from pathlib import Path

from spectropol.pipeline.runtime import job_setup

job_setup(snakemake)  # noqa: F821
Path(snakemake.output[0]).write_text("")  # noqa: F821
'''


def job_startup(tmp: Path, jobs: int) -> dict:
    """Start-up of a do-nothing rule script: per-job benchmark s and wall per job."""
    root = tmp / "noop"
    root.mkdir()
    script = root / "noop_script.py"
    script.write_text(NOOP_SCRIPT)
    snakefile = root / "Snakefile"
    snakefile.write_text(NOOP_SNAKEFILE.format(jobs=jobs, script=script))
    dry = snakemake(root, "-n", "--cores", "1", snakefile=snakefile)
    wall = snakemake(root, "--cores", "1", snakefile=snakefile)
    seconds = [
        float(pd.read_csv(t, sep="\t")["s"].iloc[0])
        for t in (root / "benchmarks" / "noop").glob("*.tsv")
    ]
    return {
        "jobs": jobs,
        "job_benchmark_s_median": statistics.median(seconds),
        "job_benchmark_s_max": max(seconds),
        "wall_per_job_s": (wall - dry) / jobs,
    }


def script_imports(script: Path) -> list[str]:
    """The top-level import statements of a rule script, as source lines."""
    tree = ast.parse(script.read_text())
    return [
        ast.unparse(node) for node in tree.body if isinstance(node, ast.Import | ast.ImportFrom)
    ]


def import_seconds(statements: list[str], repeat: int = 3) -> float:
    """Best-of-``repeat`` wall seconds of a fresh interpreter running ``statements`` (minus an
    empty interpreter's start)."""
    code = "\n".join(statements) or "pass"

    def once(src: str) -> float:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", src], check=True, capture_output=True)
        return time.perf_counter() - start

    empty = min(once("pass") for _ in range(repeat))
    return max(0.0, min(once(code) for _ in range(repeat)) - empty)


def script_import_table() -> pd.DataFrame:
    """Per workflow script: the seconds its top-level imports take in a fresh interpreter."""
    rows = []
    for script in sorted((REPO / "workflow" / "scripts").glob("*.py")):
        rows.append({"script": script.stem, "import_s": import_seconds(script_imports(script))})
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=["small", "full"], default="small")
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "storage")
    parser.add_argument("--keep", type=Path, help="build here and keep it (default: a temp dir)")
    parser.add_argument("--target", default="all")
    parser.add_argument(
        "--config", nargs="*", default=[], help="extra KEY=VALUE for snakemake --config"
    )
    parser.add_argument(
        "--existing",
        type=Path,
        help="analyse this finished build (no build: wall_s from its Snakemake logs)",
    )
    parser.add_argument("--noop-jobs", type=int, default=6)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()

    raw = raw_session(args.cache, args.size, args.scenes)
    scenes = sorted(p.name for p in (raw / "scenes").iterdir() if p.is_dir())
    config = ["source=raw", f"raw_dir={raw}", *args.config]
    report: dict = {
        "size": args.size,
        "scenes": len(scenes),
        "cores": args.cores,
        "config": config,
        "commit": subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
        ).stdout.strip(),
        "load_avg_start": os.getloadavg(),
    }
    with tempfile.TemporaryDirectory(prefix="spectropol-bench-") as tmp_name:
        tmp = Path(tmp_name)
        workdir = args.existing or args.keep or tmp / "build"
        if args.existing:
            wall = log_wall_seconds(workdir)
        else:
            wall = snakemake(workdir, args.target, "--cores", str(args.cores), "--config", *config)
        report["wall_s"] = wall
        report["load_avg_end"] = os.getloadavg()
        print(f"{args.target} with --cores {args.cores}: {wall:.1f} s wall", flush=True)
        noop = [snakemake(workdir, args.target, "-n", "--config", *config) for _ in range(3)]
        report["noop_dry_run_s"] = min(noop)
        table = rule_table(workdir)
        report["rules"] = table.to_dict(orient="records")
        report["disk"] = disk_usage(workdir / "results", scenes)
        report["startup"] = job_startup(tmp, args.noop_jobs)
    imports = script_import_table()
    report["script_import_s"] = dict(zip(imports["script"], imports["import_s"], strict=True))

    fmt = {"float_format": lambda v: f"{v:.1f}", "index": False}
    print(table.to_string(**fmt))
    disk = report["disk"]
    print(
        f"\nresults/: {disk['total_bytes'] / MB:.0f} MB, {disk['per_scene_total_bytes'] / MB:.0f}"
        f" MB per scene (calibration included)"
    )
    for part, b in disk["top_level_bytes"].items():
        print(f"  {part:<14} {b / MB:9.1f} MB")
    print("zarr stores, MB per store by variable (<scene> patterns: per scene):")
    for store, vars_ in disk["zarr_bytes_by_variable"].items():
        n = disk["zarr_stores"][store]
        total = sum(vars_.values())
        parts = ", ".join(f"{v} {b / MB:.1f}" for v, b in vars_.items() if b > 0.05 * MB)
        print(f"  {store} (x{n}): {total / MB:.1f} MB [{parts}]")
    print(f"\nno-op dry run: {report['noop_dry_run_s']:.2f} s (best of 3)")
    st = report["startup"]
    print(
        f"do-nothing rule script: {st['job_benchmark_s_median']:.2f} s per job (benchmark: "
        f"median of {st['jobs']}, max {st['job_benchmark_s_max']:.2f}), "
        f"{st['wall_per_job_s']:.2f} s wall per job (--cores 1)"
    )
    print("rule scripts' top-level imports (s, fresh interpreter, best of 3):")
    print(imports.to_string(float_format=lambda v: f"{v:.2f}", index=False))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2, default=float) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
