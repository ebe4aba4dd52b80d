"""Running the Snakemake workflow from tests, and reading what it did."""

from __future__ import annotations

import hashlib
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SMALL = REPO / "config" / "small.yaml"


def snakemake_cmd(workdir: Path, *args: str) -> list[str]:
    """Command line running the repository's workflow with ``workdir`` as working directory."""
    return [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"),
            "--directory", str(workdir), *args]  # fmt: skip


def snakemake(workdir: Path, *args: str, timeout: int = 1200, check: bool = True):
    """Run the repository's workflow with ``workdir`` as working directory."""
    cmd = snakemake_cmd(workdir, *args)
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if check and result.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}"
        )
    return result


def planned_jobs(workdir: Path, target: str, *options: str) -> dict[str, int]:
    """Rule -> job count that a dry run of ``target`` plans (empty when nothing to do)."""
    result = snakemake(workdir, *options, "-n", "--quiet", "rules", "--", target)
    text = result.stdout + result.stderr
    if "Nothing to be done" in text:
        return {}
    jobs = {}
    block = text.split("Job stats:", 1)[-1]
    for line in block.splitlines():
        match = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\s+(\d+)\s*$", line.strip())
        if match and match.group(1) != "total":
            jobs[match.group(1)] = int(match.group(2))
    return jobs


def tree_digest(root: Path) -> dict[str, str]:
    """sha256 per output: decoded values for zarr arrays, bytes for other files.

    Skips logs, benchmarks and snakemake metadata (they hold times).
    """
    import zarr

    digests: dict[str, str] = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        if any(part in rel for part in ("logs/", "benchmarks/", ".snakemake")):
            continue
        if path.suffix == ".zarr" and path.is_dir():
            group = zarr.open_group(str(path), mode="r")
            for name, array in sorted(group.arrays()):
                digests[f"{rel}/{name}"] = hashlib.sha256(
                    np.ascontiguousarray(array[...]).tobytes()
                ).hexdigest()
        elif (
            path.is_file()
            and ".zarr/" not in rel
            and path.suffix in {".png", ".tif", ".csv", ".json"}
        ):
            if path.name in {"provenance.json"} or rel.endswith("README.md"):
                continue
            digests[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digests
