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


def test_every_rule_names_the_one_software_environment(repo):
    """Every rule with a script names workflow/envs/spectropol.yaml, and that file installs this
    repository's own package with pip (so its dependencies are pyproject.toml's, one source).

    The conda solve itself is not run here: CI reaches no conda channel (README, Quickstart).
    """
    import re

    import yaml

    env_file = repo / "workflow" / "envs" / "spectropol.yaml"
    env = yaml.safe_load(env_file.read_text())
    pip_entries = [d["pip"] for d in env["dependencies"] if isinstance(d, dict) and "pip" in d]
    assert len(pip_entries) == 1 and len(pip_entries[0]) == 1
    editable = pip_entries[0][0]
    assert editable.startswith("-e ")
    # Snakemake resolves pip paths relative to the env file's folder
    assert (env_file.parent / editable[3:]).resolve() == repo.resolve()
    assert (repo / "pyproject.toml").is_file()
    named = set()
    for smk in (repo / "workflow" / "rules").glob("*.smk"):
        text = smk.read_text()
        n_scripts = len(re.findall(r"^\s*script:", text, flags=re.M))
        n_conda = re.findall(r"^\s*conda:\s*\n\s*(\S+)", text, flags=re.M)
        assert len(n_conda) == n_scripts, f"{smk.name}: {n_scripts} scripts, {len(n_conda)} conda:"
        named.update(n_conda)
    assert named == {'"../envs/spectropol.yaml"'}
