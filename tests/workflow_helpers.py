"""Running the Snakemake workflow from tests, and reading what it did."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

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
