"""Every bad input of issue 8 gets InputError (or the documented warning) naming the file or
config key and saying what to do.  docs/errors.md lists the messages; regenerate them with
``BAD_INPUTS_LOG=/tmp/msgs.tsv pytest tests/test_bad_inputs.py`` (one line per test).
"""

from __future__ import annotations

import io
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tifffile

from spectropol.core.errors import InputError
from spectropol.io import read_raw_stack
from spectropol.io.published import PublishedScene, read_published_tiff, to_unit
from spectropol.pipeline.config import load_config
from spectropol.pipeline.plan import command_line_targets, resolve_plan, target_capture
from spectropol.pipeline.runtime import report_failure
from spectropol.preprocess.flatfield import correct, demosaic_frame, master_dark, master_white
from spectropol.spectral.patches import measure_patches
from spectropol.stereo import Board, calibrate
from spectropol.synth.stereo_toy import board_poses, render_board
from spectropol.synth.stereo_toy import make_pinhole_rig as make_rig

REPO = Path(__file__).resolve().parents[1]
SHAPE = (16, 16)
RIG_YAML = (
    "left: y\nbit_depth: 12\nlayout: IMX250MYR\n"
    "checkerboard: {columns: 9, rows: 6, square_mm: 25.0}\n"
)
REFERENCE_CSV = "wavelength_nm,p1,p2\n380,0.5,0.2\n730,0.5,0.3\n"


def _check(exc: BaseException, names: str | Path, fix: str) -> str:
    """The message names ``names`` (a file or config key) and says what to do (``fix``)."""
    msg = str(exc)
    assert str(names) in msg, msg
    assert fix in msg and " -> " in msg, msg
    # What a rule script prints for it (job_setup's exception hook): the message, no traceback.
    assert isinstance(exc, InputError), type(exc)
    terminal = io.StringIO()
    report_failure(type(exc), exc, exc.__traceback__, logging.getLogger("test"), terminal)
    assert terminal.getvalue() == f"InputError: {msg}\n" and "Traceback" not in terminal.getvalue()
    log = os.environ.get("BAD_INPUTS_LOG")
    if log:
        test = os.environ.get("PYTEST_CURRENT_TEST", "?").split("::")[-1].split(" ")[0]
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(f"{test}\t{msg!r}\n")
    return msg


def _frame(path: Path, value: int = 100, shape=SHAPE, dtype=np.uint16, pages: int = 1) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.full((pages, *shape) if pages > 1 else shape, value, dtype=dtype)
    tifffile.imwrite(path, data, photometric="minisblack")
    return path


def _session(root: Path) -> Path:
    """A complete tiny raw session: 16x16 frames, 2 darks/whites, 2 views, 2 charts, 1 scene."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "rig.yaml").write_text(RIG_YAML)
    for cam in ("bg", "y"):
        for i in range(2):
            _frame(root / "dark" / cam / f"d{i}.tif", 60)
            _frame(root / "white" / cam / f"w{i}.tif", 3000)
        for v in ("v0", "v1"):
            _frame(root / "checkerboard" / cam / f"{v}.tif")
        for c in ("train", "test"):
            _frame(root / "charts" / c / f"{cam}.tif")
        _frame(root / "scenes" / "s1" / f"{cam}.tif")
    for c in ("train", "test"):
        (root / "charts" / c / "reference.csv").write_text(REFERENCE_CSV)
    return root


def _plan_error(root: Path) -> InputError:
    with pytest.raises(InputError) as err:
        resolve_plan({"source": "raw", "raw_dir": str(root)})
    return err.value


@pytest.fixture
def session(tmp_path: Path) -> Path:
    root = _session(tmp_path / "session")
    assert resolve_plan({"source": "raw", "raw_dir": str(root)}).scenes == ["s1"]  # good as is
    return root


# --- before any work: resolve_plan (Snakemake parse time) -----------------------------------


def _remove(folder: Path) -> None:
    for p in sorted(folder.rglob("*"), reverse=True):
        p.rmdir() if p.is_dir() else p.unlink()
    folder.rmdir()


def _empty(folder: Path) -> None:
    _remove(folder)
    folder.mkdir()


@pytest.mark.parametrize(
    ("folder", "damage", "what"),
    [
        ("dark/bg", _remove, "dark folder is missing"),
        ("dark/y", _empty, "dark folder holds no .tif frames"),
        ("white/bg", _remove, "white folder is missing"),
        ("white/y", _empty, "white folder holds no .tif frames"),
        ("checkerboard/bg", _remove, "checkerboard folder is missing"),
        ("checkerboard/y", _empty, "checkerboard folder holds no .tif frames"),
        ("charts", _remove, "charts folder is missing"),
        ("charts", _empty, "charts folder holds no captures"),
        ("scenes", _remove, "scenes folder is missing"),
        ("scenes", _empty, "scenes folder holds no captures"),
    ],
)
def test_missing_or_empty_folder(session, folder, damage, what):
    damage(session / folder)
    err = _plan_error(session)
    assert what in str(err) and not hasattr(err, "problems")  # one problem, reported alone
    _check(err, session / folder, "see the raw session layout in config/README.md")


def test_missing_chart_and_capture_frame(session):
    _remove(session / "charts" / "test")
    (session / "scenes" / "s1" / "y.tif").unlink()
    msg = _check(_plan_error(session), session / "charts" / "test", "spectral.test_chart")
    assert "chart 'test' is missing" in msg
    _check(_plan_error(session), session / "scenes" / "s1" / "y.tif", "needs bg.tif and y.tif")


def test_all_problems_are_listed_at_once(session):
    _remove(session / "dark" / "bg")
    _frame(session / "white" / "y" / "w1.tif", dtype=np.uint8)
    _frame(session / "checkerboard" / "bg" / "v1.tif", pages=2)
    (session / "rig.yaml").write_text("left: z\n")
    err = _plan_error(session)
    assert len(err.problems) == 5
    msg = _check(err, session / "dark" / "bg", "fix each listed file or folder")
    for part in (
        "white/y/w1.tif: raw frame has dtype uint8",
        "checkerboard/bg/v1.tif: raw frame has 2 pages",
        "rig.yaml: rig facts missing",
        "rig.yaml: rig 'left' is 'z' -> use one of ('bg', 'y')",
    ):
        assert part in msg


@pytest.mark.parametrize(
    ("rig_yaml", "expected", "fix"),
    [
        ("bit_depth: 20", "rig 'bit_depth' is 20", "use an integer 8..16"),
        ("bit_depth: 12.5", "rig 'bit_depth' is 12.5", "use an integer 8..16"),
        ("left: cam1", "rig 'left' is 'cam1'", "use one of ('bg', 'y')"),
        ("layout: IMX999", "rig 'layout': unknown mosaic layout 'IMX999'", "use one of"),
        (
            "checkerboard: {columns: 8, rows: 6, square_mm: 25.0}",
            "checkerboard 8x6 inner corners, square 25.0 mm cannot be oriented",
            "one odd and one even",
        ),
        (
            "checkerboard: {columns: 9, rows: 6, square_mm: -1}",
            "checkerboard 9x6 inner corners, square -1 mm cannot be oriented",
            "square_mm > 0",
        ),
    ],
)
def test_bad_rig_values_are_found_before_work(session, rig_yaml, expected, fix):
    key = rig_yaml.split(":")[0]
    lines = [ln for ln in RIG_YAML.splitlines() if not ln.startswith(key)]
    (session / "rig.yaml").write_text("\n".join([*lines, rig_yaml]) + "\n")
    msg = _check(_plan_error(session), session / "rig.yaml", fix)
    assert expected in msg


def test_every_rig_problem_is_listed_at_once(session):
    (session / "rig.yaml").write_text("left: z\nbit_depth: 4\nlayout: X\ncheckerboard: 3\n")
    err = _plan_error(session)
    assert [str(p).split(": ", 1)[1].split(" -> ")[0] for p in err.problems] == [
        "rig 'left' is 'z'",
        "rig 'bit_depth' is 4",
        "rig 'layout': unknown mosaic layout 'X'",
        "rig 'checkerboard' is 3",
    ]


@pytest.mark.parametrize(
    ("table", "expected", "fix"),
    [
        ("wavelength_nm,p1\n400,0.5\n730,0.5\n", "wavelengths 400..730 nm do not cover 380..730 nm",
         "full 380..730 nm range"),
        ("wavelength_nm,p1\n380,0.5\n380,0.4\n730,0.5\n", "must be strictly increasing",
         "sort the rows"),
        ("wavelength_nm,p1\n380,50\n730,60\n", "reflectances reach 60: looks like percent",
         "0..1 scale"),
        ("wavelength_nm,p1\n380,-0.2\n730,0.5\n", "reflectances go down to -0.2, below 0",
         "0..1 scale"),
        ("wavelength_nm,p1\n380,0.5\n730,\n", "reference holds empty or non-finite values",
         "a number for every patch"),
        ("nm,p1\n380,0.5\n730,0.5\n", "header is ['nm', 'p1']", "first column wavelength_nm"),
    ],
)  # fmt: skip
def test_bad_reference_table_is_found_before_work(session, table, expected, fix):
    path = session / "charts" / "test" / "reference.csv"
    path.write_text(table)
    msg = _check(_plan_error(session), path, fix)
    assert expected in msg


def test_chart_patch_centre_outside_the_frame_is_found_before_work(session):
    path = session / "charts" / "train" / "patches.csv"
    path.write_text("name,u,v\np1,4,4\np2,16.2,3\n")  # frames are 16x16: u=16.2 is outside
    msg = _check(_plan_error(session), path, "(u=column, v=row) in left-camera raw pixels")
    assert "1 patch centres lie outside the 16x16 left raw frame" in msg
    path.write_text("name,u,v\np1,4,4\n")
    msg = _check(_plan_error(session), path, "give one row per reference column")
    assert "patches ['p2'] of the reference have no centre" in msg
    path.write_text("name,u,v\np1,4,4\np2,15.4,0\n")  # inside: no problem
    assert resolve_plan({"source": "raw", "raw_dir": str(session)}).charts == ["test", "train"]
    path.write_text("name,u,v\np1,4,4\np2,99,0\n")  # not used when patches come from truth
    config = {"source": "raw", "raw_dir": str(session), "spectral": {"patches": "detect"}}
    assert resolve_plan(config).charts == ["test", "train"]


def test_frame_size_differs_within_a_set(session):
    odd = _frame(session / "white" / "bg" / "w1.tif", shape=(16, 24))
    err = _plan_error(session)
    msg = _check(err, odd, "same size")
    assert (
        "frame size (16, 24) differs from the (16, 16) of the other 8 frames of camera 'bg'" in msg
    )


def test_frame_size_differs_between_cameras(session):
    for path in sorted((session).rglob("y.tif")) + sorted(session.glob("*/y/*.tif")):
        _frame(path, shape=(24, 24))
    msg = _check(_plan_error(session), session, "same sensor size")
    assert "the cameras' frames differ in size: bg (16, 16)" in msg and "y (24, 24)" in msg


def test_wrong_dtype(session):
    bad = _frame(session / "scenes" / "s1" / "bg.tif", dtype=np.float32)
    msg = _check(_plan_error(session), bad, "16-bit unsigned integers")
    assert "dtype float32, expected uint16" in msg


def test_multi_page_frame(session):
    bad = _frame(session / "charts" / "train" / "y.tif", pages=3)
    msg = _check(_plan_error(session), bad, "one 2-D mosaic per file")
    assert "3 pages, expected exactly one" in msg


def test_truncated_frame(session):
    bad = session / "dark" / "y" / "d1.tif"
    bad.write_bytes(bad.read_bytes()[:-100])
    msg = _check(_plan_error(session), bad, "copy it again from the camera")
    assert "TIFF is truncated" in msg


@pytest.mark.parametrize("content", [b"", b"II*\x00garbage", b"not a tiff at all"])
def test_corrupt_frame(session, content):
    bad = session / "checkerboard" / "y" / "v0.tif"
    bad.write_bytes(content)
    msg = _check(_plan_error(session), bad, "copy it again from the camera")
    assert "cannot read TIFF" in msg


def test_empty_frame(session):
    bad = session / "scenes" / "s1" / "y.tif"
    with tifffile.TiffFile(bad, mode="r+b") as tif:
        tif.pages[0].tags["ImageLength"].overwrite(0)
    msg = _check(_plan_error(session), bad, "copy it again from the camera")
    assert "raw frame is empty: size (0, 16)" in msg


def test_unknown_scene_name(session):
    plan = resolve_plan({"source": "raw", "raw_dir": str(session)})
    with pytest.raises(InputError) as err:
        plan.frame("scenes", "nope", "bg")
    msg = _check(err.value, session / "scenes", "ask for one of those")
    assert "scene 'nope' is not in the raw session (it has scenes: s1)" in msg


def _parse_only(tmp_path: Path, *args: str) -> str:
    """What the terminal shows when Snakemake's dry run stops while parsing the workflow."""
    cmd = [sys.executable, "-m", "snakemake", "-n", "-s", str(REPO / "Snakefile")]
    cmd += ["--directory", str(tmp_path), f"--configfile={REPO / 'config' / 'small.yaml'}"]
    run = subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=120)
    assert run.returncode == 1, run.stdout + run.stderr
    out = run.stdout + run.stderr
    assert "Traceback" not in out and 'File "' not in out, out
    return out


def test_unknown_scene_target_in_snakemake(tmp_path):
    """What the user sees: one line, found while the workflow is parsed (before the DAG)."""
    out = _parse_only(tmp_path, "--", "results/products/nope/srgb.png")
    lines = [ln for ln in out.splitlines() if ln.startswith("InputError")]
    assert lines == [
        "InputError: scene 'nope' is not in the synthetic session (it has scenes: specular_00, "
        "depths_01, flip_02, texture_03) -> ask for one of those, or add the capture 'nope' "
        "(synthetic.scene_names)"
    ]
    out = _parse_only(tmp_path, "--", "results/cubes/charts/nochart.zarr")
    assert "InputError: chart 'nochart' is not in the synthetic session" in out


def test_bad_raw_session_in_snakemake_prints_one_error_without_traceback(tmp_path, session):
    _remove(session / "dark" / "bg")
    out = _parse_only(tmp_path, "--config", "source=raw", f"raw_dir={session}")
    assert f"InputError: {session / 'dark' / 'bg'}: dark folder is missing -> " in out


def test_target_capture_reads_the_results_layout(tmp_path):
    assert target_capture("results/products/s1/srgb.png") == ("scenes", "s1")
    assert target_capture("results/cubes/charts/train.zarr") == ("charts", "train")
    assert target_capture("results/cubes/scenes/s2_disparity.png") == ("scenes", "s2")
    assert target_capture("results/cubes/checkerboard/v3/bg.zarr") == ("checkerboard", "v3")
    assert target_capture(str(tmp_path / "results/products/s4/x.zarr"), tmp_path) == (
        "scenes",
        "s4",
    )
    for other in ("all", "results/calibration/stereo.json", "results/products", "/elsewhere/x"):
        assert target_capture(other) is None
    argv = ["/venv/lib/snakemake/__main__.py", "-n", "--configfile=a.yaml", "--", "t1", "t2"]
    assert command_line_targets(argv) == ["t1", "t2"]
    assert command_line_targets(["pytest", "t1"]) == []


def test_config_schema_errors_name_every_key_path():
    bad = {"source": "camera", "stereo": {"min_views": 1, "rms_policy": "maybe"}}
    with pytest.raises(InputError) as err:
        load_config(overrides=bad)
    msg = _check(err.value, "config key 'stereo.min_views'", "config.schema.yaml")
    assert "config key 'source'" in msg and "config key 'stereo.rms_policy'" in msg


# --- in the rules: pixel values, flat-field, published pages, charts, stereo ------------------


def test_values_above_bit_depth(session):
    """Caught where pixels are read (rules master_dark / master_white / preprocess_capture)."""
    bad = _frame(session / "white" / "bg" / "w1.tif", 4096)
    paths = sorted((session / "white" / "bg").glob("*.tif"))
    with pytest.raises(InputError) as err:
        read_raw_stack(paths, bit_depth=12)
    msg = _check(err.value, bad, "rig.bit_depth")
    assert "value 4096 above 2^12-1 = 4095" in msg


def _dark() -> object:
    rng = np.random.default_rng(0)
    return master_dark(60 + rng.integers(0, 3, (2, *SHAPE)).astype(np.uint16), "bilinear")


@pytest.mark.parametrize(
    ("level", "what", "fix"),
    [
        (4095, "every white pixel is saturated", "lower the exposure"),
        (60, "no brighter than the dark frames", "dark with the cap on"),
    ],
)
def test_saturated_or_dark_white(level, what, fix):
    with pytest.raises(InputError) as err:
        master_white(np.full((2, *SHAPE), level, np.uint16), _dark(), path="white/bg/w0.tif")
    assert what in _check(err.value, "white/bg/w0.tif", fix)


def test_white_not_above_dark_is_masked_and_counted():
    white = np.full((2, *SHAPE), 2000, np.uint16)
    white[:, 4:8, 8:12] = 20  # below the dark (~60 DN)
    master = master_white(white, _dark())
    assert master.attrs["n_masked_nonpositive"] == master.attrs["n_masked"] == 16
    assert not master["valid"].values[4:8, 8:12].any() and master["valid"].values.sum() == 240
    out = correct(demosaic_frame(np.full(SHAPE, 1000, np.uint16), master), master)
    values = out["intensity"].values
    assert not np.isinf(values).any()
    assert np.isnan(values[4:8, 8:12]).all() and np.isfinite(values[~np.isnan(values)]).all()
    assert out.attrs["n_masked"] == 16


def test_single_page_published_file(tmp_path):
    path = tmp_path / "Data" / "bg_scene.tif"
    path.parent.mkdir()
    tifffile.imwrite(path, np.zeros((8, 8, 3), np.uint16), photometric="rgb")
    with pytest.raises(InputError) as err:
        read_published_tiff(path)
    msg = _check(err.value, path, "published multipage files unchanged")
    assert "TIFF has 1 pages, expected 4" in msg


def test_published_inf_becomes_one_and_nan_stays_nan(tmp_path):
    """The recipe replaces +inf by 1; NaN is not turned into a number, and is masked."""
    pages = np.full((4, 8, 8, 3), 0.25, np.float32)
    pages[1, 2, 3, 0] = np.inf
    pages[2, 5, 5, 2] = np.nan
    path = tmp_path / "y_scene.tif"
    tifffile.imwrite(path, pages, photometric="rgb")
    unit = to_unit(read_published_tiff(path))
    assert unit[1, 2, 3, 0] == 1.0
    assert np.isnan(unit[2, 5, 5, 2]) and np.isnan(unit).sum() == 1
    rest = np.ones(unit.shape, bool)
    rest[1, 2, 3, 0] = rest[2, 5, 5, 2] = False
    np.testing.assert_array_equal(unit[rest], np.float32(0.25))
    tifffile.imwrite(
        tmp_path / "bg_scene.tif", np.full((4, 8, 8, 3), 0.5, np.float32), photometric="rgb"
    )
    scene = PublishedScene(tmp_path / "bg_scene.tif", path, np.ones(6))
    _, valid = scene.tile(slice(0, 8))
    assert not valid[5, 5] and valid.sum() == 63


def test_chart_patch_outside_the_image():
    cube = np.zeros((6, 4, 16, 16), np.float32)
    centres = np.array([[8.0, 8.0], [15.0, 2.0]])
    with pytest.raises(InputError) as err:
        measure_patches(cube, centres, window=4, names=["A1", "B2"], path="charts/train.zarr")
    msg = _check(err.value, "charts/train.zarr", "check the patch centres")
    assert "patch 'B2' at (row 15.0, col 2.0)" in msg and "leaves the 16x16 image" in msg


BOARD = Board(5, 4, 25.0)
STEREO_SHAPE = (240, 320)


@pytest.fixture(scope="module")
def boards():
    """Four rendered views seen by both cameras, one seen by the left camera only, one blank."""
    rig = make_rig(STEREO_SHAPE, pixel_um=27.6)
    rng = np.random.default_rng(0)
    poses = board_poses(5, rig, STEREO_SHAPE, BOARD, seed=1)
    left = {
        f"v{i}": render_board(rig[0], *p, BOARD, STEREO_SHAPE, rng=rng) for i, p in enumerate(poses)
    }
    right = {
        f"v{i}": render_board(rig[1], *p, BOARD, STEREO_SHAPE, rng=rng) for i, p in enumerate(poses)
    }
    right["v4"] = np.full(STEREO_SHAPE, 0.3, np.float32)
    left["blank"] = right["blank"] = np.full(STEREO_SHAPE, 0.5, np.float32)
    return left, right


def test_checkerboard_not_found_in_some_views(boards):
    params = calibrate(*boards, BOARD, left="bg", right="y", min_views=3, max_rms_px=1.0)
    assert params.extra["views_skipped"] == {
        "blank": "board not found in bg, y",
        "v4": "board not found in y",
    }
    assert params.extra["views_used"] == ["v0", "v1", "v2", "v3"] and params.rms < 0.2
    with pytest.raises(InputError) as err:
        calibrate(*boards, BOARD, left="bg", right="y", min_views=8)
    msg = _check(err.value, "stereo.min_views = 8", "capture more views")
    assert "only 4 checkerboard views usable" in msg and "'v4': 'board not found in y'" in msg


def test_stereo_rms_above_bound(boards, caplog):
    with caplog.at_level(logging.WARNING, logger="spectropol.stereo.calibrate"):
        params = calibrate(*boards, BOARD, min_views=3, max_rms_px=1e-4, rms_policy="warn")
    warning = params.extra["rms_warning"]
    assert "exceeds stereo.max_rms_px = 0.0001" in warning and warning in caplog.text
    with pytest.raises(InputError) as err:
        calibrate(*boards, BOARD, min_views=3, max_rms_px=1e-4, rms_policy="fail")
    assert _check(err.value, "stereo.max_rms_px", "raise max_rms_px").startswith(warning)
