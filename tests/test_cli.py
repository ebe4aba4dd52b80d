"""The ``spectropol`` command: ``check`` finds every bad input of docs/errors.md with the
workflow's own message, ``info``, ``export`` (ENVI read by SPy), ``view``, help and exit codes."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import spectral
import tifffile
import zarr

from spectropol.core.errors import InputError
from spectropol.io import read_raw_stack, read_zarr, write_zarr
from spectropol.io.chart_tables import read_reference
from spectropol.io.published import PublishedScene
from spectropol.pipeline.config import load_config
from spectropol.pipeline.plan import resolve_plan
from spectropol.preprocess.flatfield import master_dark, master_white, preprocess_frame
from spectropol.products import open_reflectance
from spectropol.publish import cmf_table
from spectropol.spectral.chart import measure_chart
from spectropol.stereo import Board
from spectropol.stereo.stage import calibrate_session, fuse_files
from spectropol.synth.stereo_toy import board_poses, render_board
from spectropol.synth.stereo_toy import make_pinhole_rig as make_rig
from spectropol.tools.cli import main

from .product_helpers import make_products
from .test_bad_inputs import RIG_YAML, _empty, _remove, _session
from .test_bad_inputs import _frame as _small_frame

REPO = Path(__file__).resolve().parents[1]
ERRORS_MD = REPO / "docs" / "errors.md"

STAGE_ONLY: dict[str, str] = {}
"""Rows of docs/errors.md found by the rules only (none: check calibrates, as the rules do,
and places the chart patch windows in the fused cube that the calibration implies)."""

SHAPE = (120, 160)
"""Frame size of the sessions checked here: large enough for a detectable checkerboard."""
BOARD = Board(5, 4, 25.0)
N_VIEWS = 8  # stereo.min_views' default


def _frame(path: Path, value: int = 100, shape=SHAPE, **kw) -> Path:
    return _small_frame(path, value, shape=shape, **kw)


@pytest.fixture(scope="module")
def board_images() -> dict[str, list[np.ndarray]]:
    """Grey renderings (0..1) of the board in N_VIEWS poses seen whole by both cameras, which
    calibrate (RMS 0.11 px, baseline 81.5 mm of the true 80)."""
    rig = make_rig(SHAPE, pixel_um=55.2)
    poses = board_poses(N_VIEWS, rig, SHAPE, BOARD, seed=3)  # seed 1: a degenerate solve
    rng = np.random.default_rng(0)
    return {
        cam: [render_board(rig[i], *pose, BOARD, SHAPE, rng=rng) for pose in poses]
        for i, cam in enumerate(("y", "bg"))  # rig.yaml: left y
    }


def _write_board(path: Path, grey: np.ndarray) -> None:
    """A raw frame of the board: dark level 60 plus the grey image times the white's 2940 DN."""
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = np.rint(60 + 2940 * np.clip(grey, 0, 1)).astype(np.uint16)
    tifffile.imwrite(path, raw, photometric="minisblack")


def _good_session(root: Path, boards: dict[str, list[np.ndarray]]) -> Path:
    """``_session`` at SHAPE with a rendered checkerboard in N_VIEWS views (5 x 4 corners)."""
    _session(root)
    for path in root.rglob("*.tif"):
        _frame(path, int(tifffile.imread(path).flat[0]))
    (root / "rig.yaml").write_text(
        RIG_YAML.replace("columns: 9, rows: 6", f"columns: {BOARD.columns}, rows: {BOARD.rows}")
    )
    for cam in ("bg", "y"):
        for old in (root / "checkerboard" / cam).glob("*.tif"):
            old.unlink()
        for i, grey in enumerate(boards[cam]):
            _write_board(root / "checkerboard" / cam / f"v{i}.tif", grey)
    return root


def _rows() -> list[str]:
    """The 'bad input' cell of every row of the docs/errors.md table."""
    text = ERRORS_MD.read_text(encoding="utf-8")
    table = text.split("## The table", 1)[1]
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line]
    return [row.split(" | ")[0].lstrip("| ").strip() for row in rows[1:]]


def _run(argv: list[str], capsys) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out + out.err


def _workflow_problems(step) -> list[str]:
    """The message(s) the workflow gives: what the workflow's function raises."""
    with pytest.raises(InputError) as err:
        step()
    return [str(p) for p in getattr(err.value, "problems", None) or [err.value]]


def _raw(root: Path, **extra):
    return lambda: resolve_plan({"source": "raw", "raw_dir": str(root), **extra})


def _database(root: Path) -> Path:
    """A tiny published database: one scene pair and the Misc files."""
    rng = np.random.default_rng(0)
    for cam in ("bg", "y"):
        pages = (0.1 + 0.5 * rng.random((4, 8, 8, 3))).astype(np.float32)
        (root / "Data").mkdir(parents=True, exist_ok=True)
        tifffile.imwrite(root / "Data" / f"{cam}_s1.tif", pages, photometric="rgb")
    (root / "Misc").mkdir()
    scipy.io.savemat(root / "Misc" / "M_s.mat", {"M_s": rng.random((36, 6))})
    scipy.io.savemat(root / "Misc" / "norm_factors.mat", {"norm_factors": np.ones((1, 6))})
    np.savetxt(root / "Misc" / "ciexyz31.csv", cmf_table(), delimiter=",")
    return root


# Each case damages a good session (or database) the way its row says and returns the
# directory, the extra check arguments and the workflow's step whose messages check must print.
def _folder(path: str, damage):
    def case(s: Path, db: Path):
        damage(s / path)
        return s, [], _raw(s)

    return case


def _several(s: Path, db: Path):
    _remove(s / "dark" / "bg")
    _frame(s / "white" / "y" / "w1.tif", dtype=np.uint8)
    _frame(s / "checkerboard" / "bg" / "v1.tif", pages=2)
    (s / "rig.yaml").write_text("left: z\n")
    return s, [], _raw(s)


def _size_within(s: Path, db: Path):
    _frame(s / "white" / "bg" / "w1.tif", shape=(SHAPE[0], SHAPE[1] + 8))
    return s, [], _raw(s)


def _size_between(s: Path, db: Path):
    for path in sorted(s.rglob("y.tif")) + sorted(s.glob("*/y/*.tif")):
        _frame(path, shape=(SHAPE[0] + 8, SHAPE[1]))
    return s, [], _raw(s)


def _header(path: str, **kw):
    def case(s: Path, db: Path):
        _frame(s / path, **kw)
        return s, [], _raw(s)

    return case


def _truncated(s: Path, db: Path):
    bad = s / "dark" / "y" / "d1.tif"
    bad.write_bytes(bad.read_bytes()[:-100])
    return s, [], _raw(s)


def _corrupt(s: Path, db: Path):
    (s / "checkerboard" / "y" / "v0.tif").write_bytes(b"")
    (s / "checkerboard" / "y" / "v1.tif").write_bytes(b"II*\x00garbage")
    (s / "charts" / "test" / "bg.tif").write_bytes(b"not a tiff at all")
    return s, [], _raw(s)


def _zero_size(s: Path, db: Path):
    bad = s / "scenes" / "s1" / "y.tif"
    with tifffile.TiffFile(bad, mode="r+b") as tif:
        tif.pages[0].tags["ImageLength"].overwrite(0)
    return s, [], _raw(s)


def _unknown_scene(s: Path, db: Path):
    return s, ["--scene", "nope"], lambda: _raw(s)().check_name("scenes", "nope")


def _config_errors(s: Path, db: Path):
    bad = {"stereo": {"min_views": 1, "rms_policy": "maybe"}}
    args = ["--config", "stereo.min_views=1", "--config", "stereo.rms_policy=maybe"]
    overrides = dict(bad, source="raw", raw_dir=str(s))
    return s, args, lambda: load_config(overrides=overrides)


def _above_bit_depth(s: Path, db: Path):
    _frame(s / "white" / "bg" / "w1.tif", 4096)
    paths = sorted((s / "white" / "bg").glob("*.tif"))
    return s, [], lambda: read_raw_stack(paths, bit_depth=12)


def _white_level(level: int):
    def case(s: Path, db: Path):
        for path in (s / "white" / "bg").glob("*.tif"):
            _frame(path, level)
        paths = sorted((s / "white" / "bg").glob("*.tif"))
        darks = read_raw_stack(sorted((s / "dark" / "bg").glob("*.tif")), 12)
        dark = master_dark(darks, "eari", "IMX250MYR", 12)
        white = read_raw_stack(paths, 12)
        return s, [], lambda: master_white(white, dark, 0.98, path=str(paths[0]))

    return case


def _patch_outside(s: Path, db: Path):
    table = f"name,u,v\np1,4,4\np2,{SHAPE[1] + 2},3\n"
    (s / "charts" / "train" / "patches.csv").write_text(table)
    return s, [], _raw(s)


def _masters(s: Path, plan) -> dict[str, Path]:
    """Each camera's flat-field master, built and written as the workflow's rules do."""
    masters = {}
    for cam in ("bg", "y"):
        dark = master_dark(read_raw_stack(plan.dark[cam], 12), "eari", "IMX250MYR", 12)
        white = master_white(read_raw_stack(plan.white[cam], 12), dark, 0.98)
        masters[cam] = s.parent / f"master_{cam}.zarr"
        write_zarr(white, masters[cam])
    return masters


def _patch_window_leaves_the_cube(s: Path, db: Path):
    """A centre 1 px inside the left raw frame (so the parse-time check passes) whose 10-px
    window leaves the fused chart cube: the rule drops that patch with a warning (not an
    error), so check finds no problem and prints the warning
    (``test_check_warns_of_a_patch_window_as_the_rule_does``)."""
    patches = s / "charts" / "train" / "patches.csv"
    patches.write_text(f"name,u,v\np1,{SHAPE[1] // 2},{SHAPE[0] // 2}\np2,1,{SHAPE[0] // 2}\n")
    return s, [], None


def test_check_warns_of_a_patch_window_as_the_rule_does(inputs, capsys, caplog):
    """The workflow's own chain (calibration, per-camera chart cubes, the fused cube,
    ``measure_chart``) logs the warning; check prints the same text, naming the patches.csv
    to fix instead of the cube the rule measured."""
    s, _ = inputs
    _patch_window_leaves_the_cube(s, None)
    patches = s / "charts" / "train" / "patches.csv"
    plan = _raw(s)()
    masters = _masters(s, plan)
    frames = {
        cam: {v: plan.frame("checkerboard", v, cam) for v in plan.checkerboard}
        for cam in ("bg", "y")
    }
    stereo_json = s.parent / "stereo.json"
    stereo_json.write_text(json.dumps(calibrate_session(frames, masters, plan.rig, {}).to_dict()))
    cubes = {}
    for cam in ("bg", "y"):
        cubes[cam] = s.parent / f"train_{cam}.zarr"
        write_zarr(preprocess_frame(plan.frame("charts", "train", cam), read_zarr(masters[cam])),
                   cubes[cam])  # fmt: skip
    fused = s.parent / "train.zarr"
    write_zarr(fuse_files(cubes, stereo_json, {}), fused)
    reference = read_reference(s / "charts" / "train" / "reference.csv")
    with caplog.at_level("WARNING", logger="spectropol.spectral.patches"):
        measure_chart(fused, reference, {"window_px": 10}, patches, stereo_json)
    rule = [r.getMessage() for r in caplog.records if "is outside the" in r.getMessage()]
    assert len(rule) == 1 and "patch 'p2'" in rule[0], rule
    code, out = _run(["check", s], capsys)
    assert code == 0 and "no problem" in out, out
    assert f"warning: {rule[0].replace(str(fused), str(patches))}" in out.splitlines(), (rule, out)


def _rms_above_the_threshold(s: Path, db: Path):
    """``stereo.max_rms_px`` below the rig's RMS with ``rms_policy: fail``: the rule's error
    (with ``warn``, check prints the rule's warning and finds no problem)."""
    stereo = {"max_rms_px": 0.001, "rms_policy": "fail"}
    args = ["--config", "stereo.max_rms_px=0.001", "--config", "stereo.rms_policy=fail"]

    def workflow():
        plan = _raw(s)()
        frames = {
            cam: {v: plan.frame("checkerboard", v, cam) for v in plan.checkerboard}
            for cam in ("bg", "y")
        }
        calibrate_session(frames, _masters(s, plan), plan.rig, stereo)

    return s, args, workflow


def test_check_warns_of_the_rms_as_the_rule_does(inputs, capsys):
    session, _ = inputs
    code, out = _run(["check", session, "--config", "stereo.max_rms_px=0.001"], capsys)
    assert code == 0 and "no problem" in out, out
    assert "warning: " in out and "exceeds stereo.max_rms_px = 0.001" in out, out


def _bad_rig_value(s: Path, db: Path):
    rig = (s / "rig.yaml").read_text().replace("bit_depth: 12", "bit_depth: 20")
    (s / "rig.yaml").write_text(rig.replace("layout: IMX250MYR", "layout: IMX999"))
    return s, [], _raw(s)


def _bad_reference(s: Path, db: Path):
    (s / "charts" / "test" / "reference.csv").write_text("wavelength_nm,p1\n400,0.5\n730,0.5\n")
    return s, [], _raw(s)


def _boards_missing(s: Path, db: Path):
    for i in range(N_VIEWS - 2):  # the board found in 2 views only
        _frame(s / "checkerboard" / "bg" / f"v{i}.tif", 1500)
    plan = _raw(s)()
    masters = _masters(s, plan)
    frames = {
        cam: {v: plan.frame("checkerboard", v, cam) for v in plan.checkerboard}
        for cam in ("bg", "y")
    }
    return s, [], lambda: calibrate_session(frames, masters, plan.rig, {})


def _single_page(s: Path, db: Path):
    path = db / "Data" / "bg_s1.tif"
    tifffile.imwrite(path, np.zeros((8, 8, 3), np.uint16), photometric="rgb")
    return db, [], lambda: PublishedScene(path, db / "Data" / "y_s1.tif", np.ones(6))


def _no_error_masked(s: Path, db: Path):
    for path in (s / "white" / "y").glob("*.tif"):
        data = np.full(SHAPE, 3000, np.uint16)
        data[4:8, 8:12] = 20  # below the dark: masked and counted, no error
        tifffile.imwrite(path, data, photometric="minisblack")
    return s, [], None


def _no_error_inf_nan(s: Path, db: Path):
    path = db / "Data" / "y_s1.tif"
    pages = np.full((4, 8, 8, 3), 0.25, np.float32)
    pages[1, 2, 3, 0] = np.inf
    pages[2, 5, 5, 2] = np.nan
    tifffile.imwrite(path, pages, photometric="rgb")
    return db, [], None


CASES = {
    "dark folder missing": _folder("dark/bg", _remove),
    "dark folder empty": _folder("dark/y", _empty),
    "white folder missing / empty": _folder("white/bg", _remove),
    "checkerboard folder missing / empty": _folder("checkerboard/y", _empty),
    "charts folder missing": _folder("charts", _remove),
    "charts folder empty": _folder("charts", _empty),
    "scenes folder missing / empty": _folder("scenes", _remove),
    "required chart missing": _folder("charts/test", _remove),
    "capture lacks one camera's frame": _folder("scenes/s1/y.tif", Path.unlink),
    "several problems at once (folder, rig.yaml, pages, dtype)": _several,
    "frame size differs within a set": _size_within,
    "frame sizes differ between cameras": _size_between,
    "wrong dtype": _header("scenes/s1/bg.tif", dtype=np.float32),
    "multi-page raw frame": _header("charts/train/y.tif", pages=3),
    "truncated TIFF": _truncated,
    "corrupt TIFF: empty file / no page / not a TIFF": _corrupt,
    "empty (0-size) frame (found by fuzzing)": _zero_size,
    "unknown scene name (raw, synthetic)": _unknown_scene,
    "config schema errors": _config_errors,
    "values above 2^bit_depth - 1": _above_bit_depth,
    "all-saturated white frames": _white_level(4095),
    "all-dark white frames": _white_level(60),
    "white <= dark in some pixels": _no_error_masked,
    "single page where 4 are expected (published)": _single_page,
    "+inf / NaN in published pages": _no_error_inf_nan,
    "chart patch centre outside the left frame (patches.csv)": _patch_outside,
    "bad rig.yaml values (bit depth, left camera, layout, board)": _bad_rig_value,
    "bad reference.csv (wavelengths, values)": _bad_reference,
    "checkerboard not found in some views": _boards_missing,
    "chart patch window leaves the fused chart cube": _patch_window_leaves_the_cube,
    "stereo RMS above `stereo.max_rms_px`": _rms_above_the_threshold,
}


def test_every_row_of_errors_md_has_a_case():
    rows = _rows()
    assert len(rows) >= 28
    assert sorted(rows) == sorted([*CASES, *STAGE_ONLY])


@pytest.fixture
def inputs(tmp_path, board_images):
    session = _good_session(tmp_path / "session", board_images)
    database = _database(tmp_path / "database")
    return session, database


def test_good_inputs_have_no_problem(inputs, capsys):
    for path, source in zip(inputs, ("raw", "published"), strict=True):
        code, out = _run(["check", path], capsys)
        assert code == 0, out
        assert f"{path}: {source}, no problem" in out and "problem:" not in out


@pytest.mark.parametrize("row", list(CASES))
def test_check_finds_the_row_with_the_workflow_message(row, inputs, capsys):
    where, args, step = CASES[row](*inputs)
    code, out = _run(["check", where, *args], capsys)
    if step is None:  # a documented no-error row: masked and counted, not a problem
        assert code == 0 and "no problem" in out, out
        return
    expected = _workflow_problems(step)
    assert code == 1, out
    printed = [
        line[len("problem: ") :] for line in out.splitlines() if line.startswith("problem: ")
    ]
    for message in expected:
        assert message in printed, (message, out)
    assert len(printed) == len(expected), out  # nothing else


def test_corrupt_case_lists_all_three_files(inputs, capsys):
    session, db = inputs
    _corrupt(session, db)
    code, out = _run(["check", session], capsys)
    assert code == 1 and out.count("problem: ") == 3
    assert "holds no image page" in out or "not a TIFF file" in out


def test_info_lists_scenes_and_coverage(tmp_path, capsys):
    make_products(tmp_path / "results", "tiny")
    code, out = _run(["info", tmp_path / "results"], capsys)
    assert code == 0, out
    valid = read_zarr(tmp_path / "results" / "products" / "tiny" / "stokes.zarr")["valid"]
    assert "scenes: 1" in out and "tiny:" in out
    assert f"valid {100 * float(valid.values.mean()):.1f} %" in out
    assert "not built: viewer.html, depth.zarr, points.ply" in out
    assert re.search(r"versions: spectropol \S+, python", out)
    code, out = _run(["info", tmp_path / "nothing"], capsys)
    assert code == 1 and "results folder does not exist" in out


def test_export_writes_envi_that_spy_reads(tmp_path, capsys):
    folder = make_products(tmp_path, "tiny", shape=(20, 24))
    code, out = _run(["export", tmp_path / "products", "-o", tmp_path / "envi"], capsys)
    assert code == 0 and out.count("wrote ") == 3, out
    img = spectral.open_image(str(tmp_path / "envi" / "tiny_r_prime.hdr"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cube = np.asarray(img.load())
    want = open_reflectance(folder).sel(source="U")
    np.testing.assert_array_equal(cube, want.transpose("y", "x", "wavelength").values)
    assert img.bands.centers[0] == 380.0 and img.bands.centers[-1] == 730.0
    code, out = _run(["export", tmp_path, "-o", tmp_path / "e2", "--scene", "nope"], capsys)
    assert code == 1 and "scenes ['nope'] are not built here" in out


def test_view_builds_and_prints_the_page(tmp_path, capsys):
    make_products(tmp_path, "tiny", shape=(16, 20))
    args = ["view", "tiny", "--results", tmp_path, "--no-browser"]
    code, out = _run(args, capsys)
    page = (tmp_path / "products" / "tiny" / "viewer.html").resolve()
    assert code == 0 and page.is_file() and f"open this page in a browser: {page}" in out
    assert "built " in out
    code, out = _run(args, capsys)
    assert code == 0 and "built " not in out  # the existing page is opened as it is
    code, out = _run(["view", "nope", "--results", tmp_path, "--no-browser"], capsys)
    assert code == 1 and "no viewer page and no products" in out


@pytest.mark.parametrize("command", ["check", "info", "export", "view"])
def test_help_and_usage_exit_codes(command):
    exe = [sys.executable, "-m", "spectropol.tools.cli"]
    run = subprocess.run([*exe, command, "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and "exit codes: 0" in run.stdout
    run = subprocess.run([*exe, command, "--bogus"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and f"spectropol {command}: error:" in run.stderr


ABOVE = "ABOVE the threshold: stereo.max_rms_px"


@pytest.mark.parametrize(
    ("record", "flag"),
    [
        ({"rms": 0.8, "max_rms_px": 0.5}, f"RMS 0.8 px ({ABOVE} = 0.5 px)"),
        ({"rms": 0.2, "max_rms_px": 0.25}, "RMS 0.2 px (ok: stereo.max_rms_px = 0.25 px)"),
        ({"rms": 0.6}, f"RMS 0.6 px ({ABOVE} = 0.5 px)"),  # the default threshold
    ],
)  # fmt: skip
def test_info_flags_the_stereo_rms(tmp_path, capsys, record, flag):
    """The docs/errors.md row 'stereo RMS above' after a build: info prints it and flags it."""
    import json

    make_products(tmp_path / "results", "tiny")
    (tmp_path / "results" / "calibration").mkdir(parents=True)
    stereo = dict(record, baseline_mm=60.0, views_used=["v0", "v1"], views_skipped={})
    (tmp_path / "results" / "calibration" / "stereo.json").write_text(json.dumps(stereo))
    code, out = _run(["info", tmp_path / "results"], capsys)
    assert code == 0 and f"stereo: {flag}, baseline_mm 60" in out, out


def test_info_coverage_is_the_share_of_pixels_seen_by_both_with_values(tmp_path):
    from spectropol.tools.inventory import scene_coverage

    folder = make_products(tmp_path / "results", "tiny")
    store = folder / "stokes.zarr"
    ds = read_zarr(store)
    fusion = ds["fusion"].values
    outside = ds["fusion"].attrs["flag_meanings"].split().index("outside")
    inside = fusion != outside
    rows, cols = np.nonzero(inside)
    s0 = zarr.open_group(store, mode="r+")["S0"]
    axis = ds["S0"].dims.index("channel")
    for k, (r, c) in enumerate(zip(rows[:7], cols[:7], strict=True)):  # 7 pixels lose a channel
        index = [r, c]
        index.insert(axis, k % 6)
        s0[tuple(index)] = np.nan
    cov = scene_coverage(store)
    assert inside.sum() > 7 and (~inside).sum() > 0 and cov["shape"] == list(fusion.shape)
    assert cov["coverage"] == pytest.approx(1 - 7 / inside.sum())
    assert cov["fusion_fraction"]["outside"] == pytest.approx((~inside).mean())
