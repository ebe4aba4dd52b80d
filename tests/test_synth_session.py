"""A simulated small session: contract layout, raw reader, checkerboard detection, truth files."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import xarray as xr
import yaml

from spectropol.core.constants import CAMERAS, CHANNELS, WAVELENGTHS_NM
from spectropol.core.errors import InputError
from spectropol.io import load_rig, read_raw_frame, read_zarr, scan_session
from spectropol.pipeline.plan import SYNTHETIC_RAW, resolve_plan
from spectropol.synth import (
    merge_checkerboard_truth,
    rig_config,
    simulate_capture,
    simulate_checkerboard,
    simulate_flat,
    simulate_rig,
    simulate_session,
)
from spectropol.synth.truth import truth_reflectance

from .conftest import SHARED

CFG = {"size": "small", "seed": 11, "n_scenes": 4}
SAMPLE = SHARED / "sample-session"


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    summary = simulate_session(root / "raw", root / "truth", CFG)
    return root / "raw", root / "truth", summary


def _grey(raw: np.ndarray) -> np.ndarray:
    """8-bit grey image of a CPFA mosaic: 2x2 cells averaged, colours balanced, upsampled."""
    cells = raw.reshape(raw.shape[0] // 2, 2, raw.shape[1] // 2, 2).mean(axis=(1, 3))
    out = np.empty_like(cells)
    for dy in (0, 1):
        for dx in (0, 1):
            plane = cells[dy::2, dx::2] - 60.0
            out[dy::2, dx::2] = plane / max(np.percentile(plane, 99.5), 1.0)
    img = cv2.resize(out.astype(np.float32), raw.shape[::-1], interpolation=cv2.INTER_LINEAR)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def test_session_has_the_contract_layout(session):
    raw, _, summary = session
    plan = resolve_plan({"source": "synthetic", "synthetic": CFG})
    expected = [Path(p).relative_to(SYNTHETIC_RAW) for p in plan.raw_frames()]
    expected += [Path(plan.reference(c)).relative_to(SYNTHETIC_RAW) for c in plan.charts]
    expected += [Path(plan.patches(c)).relative_to(SYNTHETIC_RAW) for c in plan.charts]
    for rel in expected:
        assert (raw / rel).is_file(), rel
    facts = yaml.safe_load((raw / "rig.yaml").read_text())
    assert facts["left"] == "bg" and facts["bit_depth"] == 12 and facts["layout"] == "IMX250MYR"
    assert facts["checkerboard"] == {"columns": 9, "rows": 6, "square_mm": 25.0}
    frame = read_raw_frame(raw / "scenes" / summary["scenes"][0] / "y.tif", 12, (512, 612))
    assert frame.dtype == np.uint16 and frame.max() < 4096


def test_raw_reader_accepts_the_simulated_session(session):
    raw, _, _ = session
    s = scan_session(raw, required_charts=("train", "test"))
    assert len(s.checkerboard) == 14 and s.charts == ["test", "train"] and len(s.scenes) == 4
    assert all(len(s.dark[c]) == 4 and len(s.white[c]) == 4 for c in CAMERAS)
    rig = load_rig(raw)
    assert rig["left"] == "bg" and rig["right"] == "y"
    assert "checkerboard views: 14" in s.summary()


@pytest.mark.skipif(not SAMPLE.is_dir(), reason="shared/sample-session is absent")
def test_raw_reader_accepts_the_shared_sample_session():
    s = scan_session(SAMPLE, required_charts=("train", "test"))
    rig = load_rig(SAMPLE)
    assert rig["left"] == "y" and rig["bit_depth"] == 12 and rig["layout"] == "IMX250MYR"
    assert len(s.checkerboard) >= 12 and {"train", "test"} <= set(s.charts)
    assert all(len(s.dark[c]) >= 1 and len(s.white[c]) >= 1 for c in CAMERAS)
    text = s.summary()
    for scene in s.scenes:
        assert scene in text
    frame = read_raw_frame(s.frame("scenes", s.scenes[0], "bg"), rig["bit_depth"])
    assert frame.ndim == 2 and frame.max() < 4096
    ref = pd.read_csv(SAMPLE / "charts" / "train" / "reference.csv")
    assert ref.columns[0] == "wavelength_nm" and ref.shape[1] > 20


def test_opencv_finds_the_checkerboard_in_every_view(session):
    raw, truth, _ = session
    boards = json.loads((truth / "checkerboard.json").read_text())["views"]
    for view, board in boards.items():
        for cam in CAMERAS:
            img = _grey(read_raw_frame(raw / "checkerboard" / cam / f"{view}.tif"))
            ok, corners = cv2.findChessboardCornersSB(img, (9, 6))
            assert ok, (view, cam)
            found = corners.reshape(-1, 2)
            true = np.asarray(board["corners_px"][cam])
            if np.linalg.norm(found[0] - true[0]) > np.linalg.norm(found[0] - true[-1]):
                found = found[::-1]
            # detection on a noisy, cell-binned mosaic: sub-pixel agreement with the truth
            assert np.median(np.linalg.norm(found - true, axis=1)) < 0.6, (view, cam)


def test_truth_matches_the_frames(session):
    raw, truth, summary = session
    rig = json.loads((truth / "rig.json").read_text())
    assert rig["left"] == "bg" and rig["image_size"] == [612, 512]
    r = np.asarray(rig["R"])
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
    assert 75 < np.linalg.norm(rig["T"]) < 85
    rigz = read_zarr(truth / "rig.zarr", ("response", "vignetting"))
    assert rigz["response"].shape == (2, 3, len(WAVELENGTHS_NM))
    for scene in summary["scenes"]:
        ds = read_zarr(truth / "scenes" / f"{scene}.zarr", ("stokes", "depth_mm", "occluded"))
        assert list(ds["channel"].values) == list(CHANNELS)
        depth = ds["depth_mm"].values
        assert np.nanmin(depth) > 300 and np.nanmax(depth) < 900
        assert 0.01 < float(ds["occluded"].mean()) < 0.5  # occlusions and out-of-view parts
        s0 = ds["stokes"].sel(component="S0").values
        assert np.all(s0 >= 0) and np.all(np.isfinite(s0))
        # the right camera's truth channels, sampled on the left grid, agree with its frame
        frame = read_raw_frame(raw / "scenes" / scene / "y.tif").astype(np.float64)
        vis = ~ds["occluded"].values
        rows, cols = np.nonzero(vis)
        sel = np.random.default_rng(0).choice(len(rows), 3000, replace=False)
        rows, cols = rows[sel], cols[sel]
        xr_, yr_ = ds["right_x"].values[rows, cols], ds["right_y"].values[rows, cols]
        u, v = np.rint(xr_).astype(int), np.rint(yr_).astype(int)
        ok = (u >= 2) & (u < 610) & (v >= 2) & (v < 510)
        cells = frame.reshape(256, 2, 306, 2).mean(axis=(1, 3))  # one colour per cell
        colour = np.array([["R", "G"], ["G", "B"]])[(v // 2) % 2, (u // 2) % 2]
        s0y = {c: ds["stokes"].sel(component="S0", channel=f"{c}_y").values for c in "RGB"}
        pred = np.array([s0y[c][r, k] for c, r, k in zip(colour, rows, cols, strict=True)])
        meas = cells[v // 2, u // 2] - 60.0
        vig = rigz["vignetting"].sel(camera="y").values[v, u]
        ratio = meas[ok] / np.maximum(0.5 * pred[ok] * vig[ok] * 4095, 1e-6)
        bright = pred[ok] > 0.1
        assert np.median(ratio[bright]) == pytest.approx(1.0, abs=0.05)


def test_chart_reference_patches_and_truth_agree(session):
    raw, truth, _ = session
    for chart, n in (("train", 24), ("test", 30)):
        ref = pd.read_csv(raw / "charts" / chart / "reference.csv")
        assert ref.columns[0] == "wavelength_nm" and ref.shape == (36, n + 1)
        np.testing.assert_array_equal(ref["wavelength_nm"].values, WAVELENGTHS_NM)
        assert ref.iloc[:, 1:].values.min() >= 0 and ref.iloc[:, 1:].values.max() <= 1
        patches = pd.read_csv(raw / "charts" / chart / "patches.csv")
        assert list(patches.columns) == ["name", "u", "v"] and len(patches) == n
        ds = read_zarr(truth / "charts" / f"{chart}.zarr")
        rows = np.rint(patches["v"].values).astype(int)
        cols = np.rint(patches["u"].values).astype(int)
        # a 10x10 window around every patch centre sees only that patch, in both cameras
        for dy in (-5, 5):
            for dx in (-5, 5):
                got = truth_reflectance(ds, rows + dy, cols + dx)
                np.testing.assert_allclose(got, ref.iloc[:, 1:].values.T, atol=2e-3)
        assert not ds["occluded"].values[rows, cols].any()


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_session_is_deterministic(tmp_path):
    cfg = {"size": "small", "seed": 5, "n_scenes": 1, "n_checkerboard": 1, "n_dark": 1,
           "n_white": 1}  # fmt: skip
    simulate_session(tmp_path / "a" / "raw", tmp_path / "a" / "truth", cfg, workers=2)
    simulate_session(tmp_path / "b" / "raw", tmp_path / "b" / "truth", cfg, workers=1)
    a, b = _digest(tmp_path / "a" / "raw"), _digest(tmp_path / "b" / "raw")
    assert a == b and len(a) == 2 * (1 + 1 + 1 + 2 + 1) + 4 + 1
    ta = xr.open_zarr(tmp_path / "a" / "truth" / "scenes" / "specular_00.zarr").load()
    tb = xr.open_zarr(tmp_path / "b" / "truth" / "scenes" / "specular_00.zarr").load()
    xr.testing.assert_identical(ta, tb)
    simulate_session(tmp_path / "c" / "raw", tmp_path / "c" / "truth", dict(cfg, seed=6), 1)
    c = _digest(tmp_path / "c" / "raw")
    assert c["scenes/specular_00/bg.tif"] != a["scenes/specular_00/bg.tif"]


def _store_digest(store: Path) -> dict[str, str]:
    """sha256 per file of a zarr store (metadata and chunks)."""
    return {
        str(p.relative_to(store)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(store.rglob("*"))
        if p.is_file()
    }


def test_pieces_alone_equal_the_whole_session(session, tmp_path):
    """Each piece written alone, under a config with other scene/view/frame lists, has the same
    bytes as in the whole session: nothing depends on which other captures exist."""
    raw, truth, summary = session
    alone = dict(CFG, n_scenes=1, n_checkerboard=4, n_white=4)  # another session's lists
    assert rig_config(alone) == rig_config(CFG) and "n_scenes" not in rig_config(CFG)
    a_raw, a_truth = tmp_path / "raw", tmp_path / "truth"
    scene = summary["scenes"][2]  # not a scene of ``alone``
    simulate_capture(a_raw, a_truth, "scenes", scene, alone)
    simulate_capture(a_raw, a_truth, "charts", "test", alone)
    simulate_checkerboard(a_raw, a_truth, "v11", alone)  # not a view of ``alone``
    simulate_flat(a_raw, "white", alone, ["y"])
    simulate_rig(a_raw, a_truth, alone)
    written, whole = _digest(a_raw), _digest(raw)  # TIFFs, reference.csv, patches.csv, rig.yaml
    assert len(written) == 2 + 4 + 2 + 4 + 1, sorted(written)
    for rel, digest in written.items():
        assert digest == whole[rel], rel
    for rel in ("rig.json", "checkerboard/v11.json"):
        assert (a_truth / rel).read_bytes() == (truth / rel).read_bytes(), rel
    for rel in (f"scenes/{scene}.zarr", "charts/test.zarr", "rig.zarr"):
        assert _store_digest(a_truth / rel) == _store_digest(truth / rel), rel


def test_checkerboard_truth_merges_the_views(session, tmp_path):
    _, truth, summary = session
    views = sorted((truth / "checkerboard").glob("*.json"))
    assert len(views) == summary["checkerboard"] == 14
    merge_checkerboard_truth(views, tmp_path / "merged.json")
    assert (tmp_path / "merged.json").read_bytes() == (truth / "checkerboard.json").read_bytes()
    bad = tmp_path / "bad.json"
    bad.write_text('{"board_R": []}')
    with pytest.raises(InputError, match="not a checkerboard view truth file"):
        merge_checkerboard_truth([views[0], bad], tmp_path / "out.json")
    with pytest.raises(InputError, match="unknown flat-field kind"):
        simulate_flat(tmp_path, "grey", CFG)
    with pytest.raises(InputError, match="unknown capture kind"):
        simulate_capture(tmp_path, tmp_path, "dark", "d00", CFG)
