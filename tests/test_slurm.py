"""The small workflow on a real single-node SLURM gives the same products as a local run.

A session fixture starts SLURM on localhost through `.ci/slurm_up.sh` (installing slurm-wlm
and munge when missing) and stops what it started through `.ci/slurm_down.sh`. The workflow
and package are copied to a temporary snapshot (both runs see the same code even while the
checkout is edited), then the workflow runs with `--profile profiles/slurm` (every job
submitted with sbatch) into a fresh working directory (`--directory`; the checkout's results/
is untouched), on the first scene of the small session. Its products must equal those of
the session's local small build (conftest `small_build`, four scenes; a synthetic piece depends
only on the rig config and its name, so the first scene is the same scene): every file
the SLURM run made exists in the local build with the same content. Products are compared by
content: arrays of zarr stores, pixels of PNG/TIFF pages, parsed CSV/JSON, bytes of anything
else; logs and benchmarks are excluded. Without SLURM the test
skips, unless CI_REQUIRE_SLURM=1, where it fails.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import tifffile
import xarray as xr

REPO = Path(__file__).resolve().parents[1]
# What the SLURM run builds: the whole small database, with one of its four scenes (CI budget:
# each SLURM job costs seconds of scheduling; calibration and one scene exercise every rule).
TARGETS: tuple[str, ...] = ("all",)
EXTRA_CONFIG = Path("config", "slurm_test.yaml")  # written into the snapshot
EXTRA_YAML = "synthetic:\n  size: small\n  n_scenes: 1\n"
CONFIG = Path("config", "small.yaml")
SNAPSHOT = ("Snakefile", "workflow", "config", "profiles", "src")
RUN_TIMEOUT_S = 900
# Products that aggregate every scene of a build (compared only between equal builds).
SCENE_AGGREGATES = {"report/metrics.html"}
# Path parts whose files are run records, not products.
VOLATILE_PARTS = {"logs", "benchmarks", ".snakemake"}


# --- product comparison --------------------------------------------------------------------


def product_files(root: Path) -> set[str]:
    """Relative paths of the products under ``root``: files, and zarr stores as one entry."""
    out: set[str] = set()
    for path in root.rglob("*"):
        rel = path.relative_to(root)
        if VOLATILE_PARTS & set(rel.parts) or path.suffix == ".log":
            continue
        if any(p.endswith(".zarr") for p in rel.parts[:-1]):
            continue  # inside a store: compared through the store
        if path.suffix == ".zarr" or path.is_file():
            out.add(rel.as_posix())
    return out


def _tiff_pages(path: Path) -> list[np.ndarray]:
    with tifffile.TiffFile(path) as tif:
        return [page.asarray() for page in tif.pages]


def assert_same_product(a: Path, b: Path) -> None:
    """Assert two products hold the same content (arrays, pixels, tables), not the same bytes."""
    suffix = a.suffix.lower()
    if suffix == ".zarr":
        with warnings.catch_warnings():  # Snakemake's marker file in a directory() output
            warnings.filterwarnings("ignore", message=".*snakemake_timestamp")
            with (
                xr.open_zarr(a, consolidated=False) as da,
                xr.open_zarr(b, consolidated=False) as db,
            ):
                xr.testing.assert_equal(da.load(), db.load())
    elif suffix == ".png":
        pa, pb = (cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in (a, b))
        assert pa is not None and pb is not None, f"unreadable PNG {a} or {b}"
        np.testing.assert_array_equal(pa, pb, err_msg=str(a))
    elif suffix in {".tif", ".tiff"}:
        pages_a, pages_b = _tiff_pages(a), _tiff_pages(b)
        assert len(pages_a) == len(pages_b), f"{a}: page count differs"
        for pa, pb in zip(pages_a, pages_b, strict=True):
            np.testing.assert_array_equal(pa, pb, err_msg=str(a))
    elif suffix == ".csv":
        pd.testing.assert_frame_equal(pd.read_csv(a), pd.read_csv(b))
    elif suffix == ".json":
        # a record's `provenance` (git revision, config hash) describes the run, not the product
        ja, jb = (json.loads(p.read_text()) for p in (a, b))
        for record in (ja, jb):
            if isinstance(record, dict):
                record.pop("provenance", None)
        assert ja == jb, str(a)
    else:
        assert a.read_bytes() == b.read_bytes(), str(a)


def assert_same_products(root_a: Path, root_b: Path, *, subset: bool = False) -> int:
    """Assert both trees hold the same products with the same content; return their count.

    With ``subset``, ``root_b`` may hold more products (a larger build of the same session):
    every product of ``root_a`` must exist in ``root_b`` with the same content.
    """
    files_a, files_b = product_files(root_a), product_files(root_b)
    missing, extra = files_a - files_b, files_b - files_a
    assert not missing and (subset or not extra), (
        f"only in {root_a}: {missing}; only in {root_b}: {extra}"
    )
    assert files_a, f"no products under {root_a}"
    for rel in sorted(files_a):
        if subset and rel in SCENE_AGGREGATES:
            continue  # a table over every scene: the larger build lists more
        assert_same_product(root_a / rel, root_b / rel)
    return len(files_a)


def test_comparison_detects_a_changed_pixel_and_array(tmp_path):
    """The comparison passes on copies and fails on one changed pixel or array element."""
    for name in ("a", "b"):
        root = tmp_path / name
        (root / "scene").mkdir(parents=True)
        img = np.arange(48, dtype=np.uint8).reshape(4, 4, 3)
        data = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)
        if name == "b":
            img[1, 2, 0] += 1
            data[2, 3] = np.nextafter(data[2, 3], np.float32(2))
        cv2.imwrite(str(root / "scene" / "srgb.png"), img)
        xr.Dataset({"v": (("y", "x"), data)}).to_zarr(root / "scene" / "s.zarr", consolidated=False)
        (root / "logs").mkdir()
        (root / "logs" / "x.log").write_text(name)  # differs, but is not a product
    assert product_files(tmp_path / "a") == {"scene/srgb.png", "scene/s.zarr"}
    for rel in ("scene/srgb.png", "scene/s.zarr"):
        assert_same_product(tmp_path / "a" / rel, tmp_path / "a" / rel)
        with pytest.raises(AssertionError):
            assert_same_product(tmp_path / "a" / rel, tmp_path / "b" / rel)
    # a larger build may hold more products, never fewer
    shutil.copytree(tmp_path / "a", tmp_path / "c")
    (tmp_path / "c" / "more.csv").write_text("x\n1\n")
    assert assert_same_products(tmp_path / "a", tmp_path / "c", subset=True) == 2
    with pytest.raises(AssertionError, match="only in"):
        assert_same_products(tmp_path / "a", tmp_path / "c")
    with pytest.raises(AssertionError, match="only in"):
        assert_same_products(tmp_path / "c", tmp_path / "a", subset=True)


# --- the cluster ---------------------------------------------------------------------------


def _unavailable(reason: str) -> None:
    if os.environ.get("CI_REQUIRE_SLURM") == "1":
        pytest.fail(f"SLURM is required (CI_REQUIRE_SLURM=1) but unavailable: {reason}")
    pytest.skip(f"SLURM unavailable: {reason}")


@pytest.fixture(scope="session")
def slurm_cluster():
    """A running single-node SLURM on localhost; stopped afterwards if this fixture started it."""
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        _unavailable("snakemake-executor-plugin-slurm is not installed (pip install -e '.[slurm]')")
    up = subprocess.run(
        ["bash", str(REPO / ".ci" / "slurm_up.sh")], capture_output=True, text=True, timeout=600
    )
    facts = dict(line.split("=", 1) for line in up.stdout.splitlines() if "=" in line)
    if up.returncode != 0:
        subprocess.run(["bash", str(REPO / ".ci" / "slurm_down.sh")], capture_output=True)
        _unavailable(up.stderr.strip().splitlines()[-1] if up.stderr.strip() else "slurm_up failed")
    print(up.stderr, file=sys.stderr)
    yield facts
    if facts.get("STARTED") == "1":
        subprocess.run(["bash", str(REPO / ".ci" / "slurm_down.sh")], check=True, timeout=60)


def _snapshot(dest: Path) -> Path:
    """Copy the workflow and package to ``dest``: both runs then see the same code, even while
    the checkout is being edited (the package is imported from here through PYTHONPATH)."""
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info", ".snakemake")
    dest.mkdir(parents=True)
    for name in SNAPSHOT:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=skip)
        else:
            shutil.copy2(src, dest / name)
    (dest / EXTRA_CONFIG).write_text(EXTRA_YAML)
    return dest


def _snakemake(code: Path, workdir: Path, profile: str, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "snakemake",
        "-s", str(code / "Snakefile"),
        "--directory", str(workdir),
        "--configfile", str(code / CONFIG), str(code / EXTRA_CONFIG),
        "--profile", str(code / "profiles" / profile),
        *extra, "--", *TARGETS,
    ]  # fmt: skip


def _timed_run(args: list[str], env: dict[str, str]) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.perf_counter()
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    return out, time.perf_counter() - t0


def _failure(log: str) -> str:
    """The first error of a failed run's log, with a hint for requests the node cannot meet."""
    start = log.find("Error in rule")
    hint = ""
    if "Requested node configuration is not available" in log:
        hint = (
            "HINT: a job asks more mem_mb or threads than the test node has "
            "(RealMemory = $SPECTROPOL_SLURM_MEM_MB, default 4000; CPUs = 2).\n"
        )
    return hint + log[max(start, 0) :][:4000]


@pytest.mark.slurm
@pytest.mark.workflow
@pytest.mark.xdist_group("builds")
@pytest.mark.filterwarnings("ignore:Object at .snakemake_timestamp:UserWarning")
def test_slurm_run_equals_local_run(slurm_cluster, small_build, tmp_path):
    """Every job goes through sbatch, and the products equal those of the local build."""
    code = _snapshot(tmp_path / "code")
    env = dict(os.environ, SLURM_CONF=slurm_cluster["SLURM_CONF"])
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(code / "src"), env.get("PYTHONPATH", "")])
    # the test cluster's site settings, through the profile's variables (.ci/slurm_up.sh)
    env |= {"SPECTROPOL_SLURM_PARTITION": "debug", "SPECTROPOL_SLURM_ACCOUNT": ""}
    slurm_dir = tmp_path / "slurm"
    cluster, t_cluster = _timed_run(
        _snakemake(code, slurm_dir, "slurm", "--slurm-keep-successful-logs"), env
    )
    assert cluster.returncode == 0, _failure(cluster.stdout + cluster.stderr)

    # each non-local job ran as its own SLURM job, with a SLURM log of a successful snakemake
    log = cluster.stdout + cluster.stderr
    n_remote = sum(line.startswith("rule ") for line in log.splitlines())
    slurm_logs = sorted((slurm_dir / ".snakemake" / "slurm_logs").rglob("*.log"))
    assert n_remote >= 1 and len(slurm_logs) == n_remote, log[-5000:]
    for path in slurm_logs:
        assert "1 of 1 steps (100%) done" in path.read_text(), path

    n = assert_same_products(slurm_dir / "results", small_build / "results", subset=True)
    print(f"{n} products equal; {n_remote} SLURM jobs; {t_cluster:.1f} s", file=sys.stderr)
