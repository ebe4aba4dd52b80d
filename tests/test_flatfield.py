"""Flat-field: masters from dark/white stacks, correction, masking and bad white sets."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from spectropol.core.errors import InputError
from spectropol.core.layouts import mosaic
from spectropol.preprocess.flatfield import (
    correct,
    demosaic_frame,
    master_dark,
    master_white,
    preprocess_frame,
)

FULL = 4095.0
SHAPE = (64, 96)
DARK_DN = 60.0


def _vignetting() -> np.ndarray:
    yy, xx = np.mgrid[: SHAPE[0], : SHAPE[1]]
    r2 = ((yy - 30.0) / 50.0) ** 2 + ((xx - 50.0) / 60.0) ** 2
    return (1.0 - 0.45 * r2).astype(np.float32)  # cos^4-like fall-off, 0.55..1


# per-channel gains (colour x angle): colour response and unequal polarizer transmittances
GAIN = np.array([[0.5, 0.48, 0.52, 0.5], [0.8, 0.82, 0.79, 0.8], [0.3, 0.31, 0.29, 0.3]])


def _frames(level: float, n: int, seed: int, noise: float = 0.0) -> np.ndarray:
    """n raw frames of a flat unpolarized scene of ``level`` (full scale) through the rig."""
    rng = np.random.default_rng(seed)
    cube = level * _vignetting()[..., None, None] * GAIN[None, None]
    expected = mosaic(cube.astype(np.float32)) * FULL + DARK_DN
    frames = expected[None] + noise * rng.standard_normal((n, *SHAPE))
    return np.clip(np.round(frames), 0, FULL).astype(np.uint16)


def _master(white_level: float = 0.9, saturation: float = 0.98, method: str = "bilinear"):
    dark = master_dark(_frames(0.0, 4, 0, noise=2.0), method)
    return master_white(_frames(white_level, 8, 1, noise=2.0), dark, saturation)


@pytest.mark.parametrize("method", ["bilinear", "eari"])
def test_flat_field_removes_vignetting(method):
    """A flat grey scene seen through vignetting and channel gains comes out flat."""
    master = _master(method=method)
    assert master.attrs["n_masked"] == 0 and bool(master["valid"].all())
    scene = demosaic_frame(_frames(0.4, 1, 2, noise=0.0)[0], master)
    out = correct(scene, master)
    values = out["intensity"].transpose("y", "x", "colour", "angle").values
    # expected: the same scene seen without vignetting and at the mean channel level
    expected = (master["white_mean"] - master["dark_mean"]).values * (0.4 / 0.9)
    rel = values / expected[None, None] - 1
    assert np.abs(rel).max() < 0.03  # vignetting of up to 45 % removed to < 3 % ...
    assert np.abs(rel[8:-8, 8:-8]).max() < 0.01  # ... and to < 1 % away from the border
    scene = scene.transpose("y", "x", "colour", "angle").values
    raw_rel = (scene - DARK_DN / FULL) / scene.mean(axis=(0, 1)) - 1
    assert np.abs(raw_rel).max() > 0.2  # ... and it was there before the correction


@pytest.mark.parametrize("method", ["bilinear", "eari"])
def test_hot_pixels_removed_before_interpolation(method):
    """Hot pixels of the dark frames leave no trace in a corrected flat scene."""
    darks, whites, scene = _frames(0.0, 4, 0), _frames(0.9, 4, 1), _frames(0.4, 1, 2)
    for stack in (darks, whites, scene):
        stack[:, 21, 33] += 900  # the same hot pixel (dark current) in every frame
        stack[:, 40, 70] += 300
    master = master_white(whites, master_dark(darks, method), 0.98)
    assert master.attrs["dark_pedestal_dn"] == pytest.approx(DARK_DN, abs=1)
    out = (
        correct(demosaic_frame(scene[0], master), master)["intensity"]
        .transpose("y", "x", "colour", "angle")
        .values
    )
    expected = (master["white_mean"] - master["dark_mean"]).values * (0.4 / 0.9)
    assert np.abs(out / expected - 1).max() < 0.03


def test_corrected_white_equals_channel_mean():
    master = _master()
    white = demosaic_frame(_frames(0.9, 1, 3)[0], master)
    out = correct(white, master)["intensity"].transpose("y", "x", "colour", "angle").values
    np.testing.assert_allclose(
        out.mean(axis=(0, 1)), (master["white_mean"] - master["dark_mean"]).values, rtol=5e-3
    )


def test_nonpositive_white_is_masked_without_inf_or_warnings():
    dark = master_dark(_frames(0.0, 2, 0), "bilinear")
    white = _frames(0.9, 2, 1)
    white[:, 20:28, 40:48] = 0  # a dead region: w - d < 0
    master = master_white(white, dark, 0.98)
    valid = master["valid"].values
    assert not valid[22:26, 42:46].any() and valid[:10, :10].all()
    assert master.attrs["n_masked_nonpositive"] > 0
    scene = demosaic_frame(_frames(0.4, 1, 2)[0], master)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = correct(scene, master)
    values = out["intensity"].transpose("y", "x", "colour", "angle").values
    assert not np.isinf(values).any()
    assert np.isnan(values[~out["valid"].values]).all()
    assert np.isfinite(values[out["valid"].values]).all()
    assert out.attrs["n_masked"] == int((~out["valid"].values).sum()) > 0


def test_saturated_white_is_masked():
    dark = master_dark(_frames(0.0, 2, 0), "bilinear")
    white = _frames(0.9, 2, 1)
    white[:, 8:12, 8:12] = 4095
    master = master_white(white, dark, 0.98)
    assert not master["valid"].values[8:12, 8:12].any()
    assert master.attrs["n_masked_saturated"] >= 16


@pytest.mark.parametrize(
    "white_level, match",
    [(0.0, "no brighter than the dark"), (5.0, "saturated")],
    ids=["all-dark", "all-saturated"],
)
def test_unusable_white_set_raises(white_level, match):
    dark = master_dark(_frames(0.0, 2, 0), "bilinear")
    with pytest.raises(InputError, match=match):
        master_white(_frames(white_level, 2, 1), dark, 0.98, path="white/bg")


def test_method_mismatch_raises():
    master = _master(method="bilinear")
    scene = demosaic_frame(_frames(0.4, 1, 2)[0], master, "eari")
    with pytest.raises(InputError, match="method"):
        correct(scene, master)


def test_preprocess_frame_records_source(tmp_path):
    import tifffile

    path = tmp_path / "scene.tif"
    tifffile.imwrite(path, _frames(0.4, 1, 2)[0])
    master = _master()
    out = preprocess_frame(path, master)
    assert out.attrs["source"] == str(path) and len(out.attrs["source_sha256"]) == 64
    assert out["intensity"].dims == ("colour", "angle", "y", "x")
    assert out["valid"].dtype == bool


def test_master_opened_lazily_from_its_store_corrects_alike(tmp_path):
    """The preprocess rule opens the master lazily and the flat field reads it one band at a
    time: the cube is the loaded master's, bit for bit."""
    import tifffile

    from spectropol.io import read_zarr, write_zarr

    path = tmp_path / "scene.tif"
    tifffile.imwrite(path, _frames(0.4, 1, 3, noise=20.0)[0])
    master = _master()
    want = preprocess_frame(path, master)
    write_zarr(master, tmp_path / "m.zarr", chunks={"colour": 1, "angle": 1})
    lazy = read_zarr(tmp_path / "m.zarr", load=False)
    got = preprocess_frame(path, lazy)
    np.testing.assert_array_equal(got["intensity"].values, want["intensity"].values)
    np.testing.assert_array_equal(got["valid"].values, want["valid"].values)
    assert np.isfinite(got["intensity"].values[:, :, got["valid"].values]).all()


def test_sample_session_white_flattens(sample_session):
    """On the independent simulator's session, its own white frame flat-fields to flat."""
    from spectropol.io import read_raw_stack

    frames = sorted((sample_session / "white" / "y").glob("*.tif"))
    darks = sorted((sample_session / "dark" / "y").glob("*.tif"))
    master = master_white(
        read_raw_stack(frames[1:]), master_dark(read_raw_stack(darks), "bilinear"), 0.98
    )
    out = correct(demosaic_frame(read_raw_stack(frames[:1])[0], master), master)
    values = out["intensity"].transpose("y", "x", "colour", "angle").values[16:-16, 16:-16]
    spread = np.nanstd(values, axis=(0, 1)) / np.nanmean(values, axis=(0, 1))
    assert spread.max() < 0.05  # residual: noise of one frame, not vignetting


def test_white_reveals_wrong_colour_layout():
    """master_white checks the declared colour cells on the white frames."""
    grbg = {"name": "GRBG", "angles": [[90, 45], [135, 0]], "colours": [["G", "R"], ["B", "G"]]}
    dark = master_dark(_frames(0.0, 2, 0), "bilinear", grbg)
    with pytest.raises(InputError, match="G cells"):
        master_white(_frames(0.9, 2, 1), dark, 0.98, path="white/bg")


def test_declared_layout_survives_the_master():
    """A custom (declared) layout is carried by the master to the capture cubes."""
    swap = {"name": "mine", "angles": [[0, 45], [135, 90]], "colours": [["R", "G"], ["G", "B"]]}
    dark = master_dark(_frames(0.0, 2, 0), "bilinear", swap)
    master = master_white(_frames(0.9, 2, 1), dark, 0.98)
    assert master.attrs["layout"] == "mine"
    assert master.attrs["layout_angles"] == [[0, 45], [135, 90]]
