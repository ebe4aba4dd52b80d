"""Style gates that CI enforces: ruff, snakefmt and snakemake --lint."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest


def _run(args, cwd):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize(
    "args",
    [
        ["ruff", "check", "src", "tests", "benchmarks", "workflow/scripts"],
        ["ruff", "format", "--check", "src", "tests", "benchmarks", "workflow/scripts"],
    ],
    ids=["ruff-check", "ruff-format"],
)
def test_ruff(repo, args):
    if shutil.which("ruff") is None:
        pytest.skip("ruff not installed")
    result = _run(args, repo)
    assert result.returncode == 0, result.stdout + result.stderr


def test_snakefmt(repo):
    if shutil.which("snakefmt") is None:
        pytest.skip("snakefmt not installed")
    files = ["Snakefile", "workflow/Snakefile", "workflow/rules"]
    result = _run(["snakefmt", "--check", *files], repo)
    assert result.returncode == 0, result.stdout + result.stderr


def test_snakemake_lint(repo, tmp_path):
    result = _run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--lint",
            "-s",
            str(repo / "Snakefile"),
            "--directory",
            str(tmp_path),
            "--configfile",
            str(repo / "config" / "small.yaml"),
        ],
        repo,
    )
    assert result.returncode == 0, result.stdout + result.stderr
