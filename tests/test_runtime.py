"""A rule script's failures and warnings (``pipeline.runtime.job_setup``): bad input prints its
one-line message and no traceback, on stderr and in the rule's log; other errors keep their
traceback, in the log too; warnings go to the log."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """
import sys, warnings
from types import SimpleNamespace
from spectropol.core.errors import InputError
from spectropol.pipeline.runtime import job_setup

job_setup(SimpleNamespace(log=[sys.argv[1]], threads=1, rule="demo", wildcards={}))
warnings.warn("white frames are dim")
if sys.argv[2] == "input":
    raise InputError("raw frame has value 4096 above 2^12-1 = 4095", path="/s/white/bg/w1.tif",
                     fix="set rig bit_depth correctly")
if sys.argv[2] == "bug":
    {}["missing key"]
"""
MESSAGE = (
    "InputError: /s/white/bg/w1.tif: raw frame has value 4096 above 2^12-1 = 4095"
    " -> set rig bit_depth correctly"
)


def _run(tmp_path: Path, mode: str) -> tuple[subprocess.CompletedProcess, str]:
    log = tmp_path / "rule.log"
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(log), mode], capture_output=True, text=True, timeout=60
    )
    return run, log.read_text()


def test_input_error_is_one_line_without_traceback(tmp_path):
    run, log = _run(tmp_path, "input")
    assert run.returncode == 1
    assert run.stderr.strip().splitlines() == [MESSAGE]
    assert "Traceback" not in run.stderr and "Traceback" not in log
    assert MESSAGE in log
    assert "white frames are dim" in log  # the warning is in the log, not on the terminal
    assert "white frames are dim" not in run.stderr


def test_unexpected_error_keeps_its_traceback_in_the_log(tmp_path):
    run, log = _run(tmp_path, "bug")
    assert run.returncode == 1
    assert "Traceback" in run.stderr and "KeyError: 'missing key'" in run.stderr
    assert "Traceback" in log and "KeyError: 'missing key'" in log


def test_success_exits_zero_and_logs(tmp_path):
    run, log = _run(tmp_path, "ok")
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    assert "rule demo, threads 1" in log


@pytest.mark.workflow
def test_bad_white_frame_in_snakemake_prints_one_line(tmp_path):
    """What the user sees when a rule hits bad pixels: the message, no traceback, in the log."""
    from tests.test_bad_inputs import _frame, _session

    root = _session(tmp_path / "session")
    bad = _frame(root / "white" / "bg" / "w1.tif", 4096)
    repo = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, "-m", "snakemake", "--cores", "1", "-s", str(repo / "Snakefile")]
    cmd += ["--directory", str(tmp_path / "work"), "--config", "source=raw"]
    cmd += [f"raw_dir={root}", "--", "results/calibration/flatfield/bg.zarr"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    out = run.stdout + run.stderr
    assert run.returncode != 0
    message = f"InputError: {bad}: raw frame has value 4096 above 2^12-1 = 4095"
    assert message in out, out
    assert "Traceback" not in out, out
    logs = [
        p
        for p in (tmp_path / "work" / "results" / "logs").rglob("*")
        if p.is_file() and "master_white" in p.as_posix() and "bg" in p.name
    ]
    assert len(logs) == 1 and message in logs[0].read_text(), logs


def test_job_setup_limits_opencv_threads_without_importing_it(tmp_path):
    """limit_threads sets OpenCV's pool whether cv2 is loaded before or after (no import)."""
    code = (
        "import sys\n"
        "from spectropol.pipeline.runtime import limit_threads\n"
        "limit_threads(1)\n"
        "assert 'cv2' not in sys.modules\n"
        "import cv2\n"
        "assert cv2.getNumThreads() == 1, cv2.getNumThreads()\n"
        "limit_threads(2)\n"
        "assert cv2.getNumThreads() == 2, cv2.getNumThreads()\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)


def test_job_setup_of_a_do_nothing_script_loads_no_data_library(tmp_path):
    """A rule script's set-up (``job_setup``: log, provenance config, thread limits) imports
    none of xarray, zarr, pandas, tifffile, scipy, cv2 (each job's start-up)."""
    code = (
        "import sys\n"
        "from types import SimpleNamespace\n"
        "from spectropol.pipeline.runtime import job_setup\n"
        "smk = SimpleNamespace(log=['job.log'], threads=1, rule='noop', wildcards={},\n"
        "                      config={'source': 'synthetic'})\n"
        "job_setup(smk)\n"
        "from spectropol.io.provenance import annotate_store, config_hash\n"
        "heavy = {'xarray', 'zarr', 'pandas', 'tifffile', 'scipy', 'cv2'} & set(sys.modules)\n"
        "assert not heavy, sorted(heavy)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path)
