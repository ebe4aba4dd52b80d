"""The calibration and evaluation steps end to end on small synthetic chart cubes."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from spectropol.core.constants import CHANNELS, WAVELENGTHS_NM
from spectropol.core.errors import InputError
from spectropol.io import read_zarr, write_zarr
from spectropol.spectral import (
    METHODS,
    calibrate_chart,
    calibrate_uncertainty,
    evaluate_charts,
    fit_matrix,
    measure_chart,
    read_matrix,
    read_reference,
)
from spectropol.spectral import simulate as sm

SHAPE = (360, 480)


def _write_reference(path, refl, names):
    frame = pd.DataFrame(refl, columns=names)
    frame.insert(0, "wavelength_nm", WAVELENGTHS_NM)
    frame.to_csv(path, index=False)


def _fused(path, img):
    per_angle = np.repeat(img[:, None] / 2, 4, axis=1).astype(np.float32)
    ds = xr.Dataset(
        {"intensity": (("channel", "angle", "y", "x"), per_angle),
         "valid": (("y", "x"), np.ones(img.shape[1:], dtype=bool))},
        coords={"channel": np.array(CHANNELS, dtype=object), "angle": [0, 45, 90, 135]},
        attrs={"crop_origin": [0, 0]},
    )  # fmt: skip
    write_zarr(ds, path)


def _per_camera(path, img):
    per_angle = np.repeat(img[:, None] / 2, 4, axis=1).astype(np.float32)
    da = xr.DataArray(per_angle, dims=("colour", "angle", "y", "x"),
                      coords={"colour": np.array(["R", "G", "B"], dtype=object),
                              "angle": [0, 45, 90, 135]}, name="intensity")  # fmt: skip
    write_zarr(da.to_dataset(), path)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    root = tmp_path_factory.mktemp("spectral")
    out = {}
    for chart, source, rows, cols in (("train", "colorchecker", 4, 6), ("test", "tcs_vs", 4, 7)):
        refl, names = sm.reflectances(source)
        refl, names = refl[:, : rows * cols], names[: rows * cols]
        values = sm.responses(refl)
        img, truth = sm.render_chart(values, rows, cols, SHAPE, noise=0.0)
        (root / chart).mkdir()
        _write_reference(root / chart / "reference.csv", refl, names)
        _fused(root / f"{chart}.zarr", img)
        out[chart] = {"values": values, "refl": refl, "names": names, "truth": truth}
    return root, out


def test_calibration_writes_labelled_matrix(session, tmp_path):
    root, charts = session
    paths = {k: tmp_path / k for k in ("M.csv", "M.zarr", "patches_train.csv")}
    settings = {"method": "pinv", "patches": "detect", "window_px": 10}
    m = calibrate_chart(root / "train.zarr", root / "train" / "reference.csv", settings,
                        paths["M.csv"], paths["M.zarr"], paths["patches_train.csv"])  # fmt: skip
    train = charts["train"]
    expect = fit_matrix(train["values"], train["refl"], "pinv")
    # pinv is ill-conditioned: compare what M does, not its float32-sensitive coefficients
    test = charts["test"]
    np.testing.assert_allclose(m.values @ test["values"], expect.values @ test["values"], atol=2e-4)
    csv = pd.read_csv(paths["M.csv"], index_col=0)
    assert csv.index.name == "wavelength_nm" and list(csv.columns) == list(CHANNELS)
    np.testing.assert_array_equal(csv.index, WAVELENGTHS_NM)
    np.testing.assert_allclose(np.asarray(read_matrix(paths["M.csv"])), np.asarray(m), rtol=1e-8)
    stored = read_zarr(paths["M.zarr"], ("M",))["M"]
    assert stored.attrs["method"] == "pinv" and stored.dims == ("wavelength", "channel")
    # the per-pixel uncertainty model products read: b from the chart's leave-one-out
    expect_b = calibrate_uncertainty(train["values"], train["refl"], "pinv")
    assert stored.attrs["uncertainty_bias_per_energy"] == pytest.approx(expect_b, rel=0.05)
    table = pd.read_csv(paths["patches_train.csv"])
    assert table["source"].iloc[0] == "detect"
    np.testing.assert_allclose(table[["row", "col"]].to_numpy(), train["truth"], atol=1.0)
    np.testing.assert_allclose(table[list(CHANNELS)].to_numpy().T, train["values"], rtol=1e-4)


def test_evaluation_tables_and_figures(session, tmp_path):
    root, charts = session
    settings = {"patches": "detect"}
    patches = tmp_path / "patches_train.csv"
    calibrate_chart(root / "train.zarr", root / "train" / "reference.csv", settings,
                    tmp_path / "M.csv", tmp_path / "M.zarr", patches)  # fmt: skip
    keys = (
        "metrics",
        "patches",
        "spectra_train",
        "spectra_test",
        "metrics_train",
        "metrics_test",
        "channels",
    )
    outputs = {k: tmp_path / (f"{k}.png" if k.startswith(("spectra", "metrics_", "channels"))
                               else f"{k}.csv")
               for k in keys}  # fmt: skip
    metrics = evaluate_charts(patches, root / "test.zarr", root / "train" / "reference.csv",
                              root / "test" / "reference.csv", settings, outputs)  # fmt: skip
    table = pd.read_csv(outputs["metrics"])
    assert set(table["method"]) == set(METHODS)
    assert set(table["channels"]) == {3, 6} and set(table["evaluation"]) == {"test", "loo"}
    agg = table[(table["kind"] == "aggregate") & (table["patch"] == "mean")]
    assert len(agg) == len(METHODS) * 2 * 2
    per_test = table[(table["kind"] == "patch") & (table["evaluation"] == "test")]
    assert len(per_test) == len(METHODS) * 2 * 28
    six = agg.set_index(["evaluation", "channels", "method"])
    # noiseless responses: 6 channels beat the BG39 camera's 3 alone on the test chart
    assert six.loc[("test", 6, "pinv"), "rmse"] < six.loc[("test", 3, "pinv"), "rmse"]
    assert six.loc[("test", 6, "pinv"), "rmse"] < 0.05
    assert len(metrics) == len(table)
    for key in ("spectra_train", "spectra_test", "metrics_train", "metrics_test", "channels"):
        img = cv2.imread(str(outputs[key]))
        assert img is not None and img.shape[0] > 200 and img.std() > 5


def test_per_camera_cubes_csv_for_left_detect_for_right(tmp_path):
    refl, names = sm.reflectances("colorchecker")
    values = sm.responses(refl)
    left, truth_l = sm.render_chart(values[3:], 4, 6, SHAPE)
    corners_r = np.array([[40, 80], [330, 85], [320, 290], [50, 280]])  # shifted, other pose
    right, truth_r = sm.render_chart(values[:3], 4, 6, SHAPE, corners_r)
    (tmp_path / "train").mkdir()
    _per_camera(tmp_path / "train" / "y.zarr", left)
    _per_camera(tmp_path / "train" / "bg.zarr", right)
    csv = tmp_path / "patches.csv"
    pd.DataFrame({"name": names, "u": truth_l[:, 1], "v": truth_l[:, 0]}).to_csv(csv, index=False)
    _write_reference(tmp_path / "reference.csv", refl, names)
    ref = read_reference(tmp_path / "reference.csv")
    table = measure_chart([tmp_path / "train" / "y.zarr", tmp_path / "train" / "bg.zarr"], ref,
                          {"patches": "auto"}, patches_csv=csv)  # fmt: skip
    assert table["source"].iloc[0] == "csv+detect"
    np.testing.assert_allclose(table[list(CHANNELS)].to_numpy().T, values, rtol=1e-4)
    np.testing.assert_allclose(table[["u", "v"]].to_numpy(), truth_l[:, ::-1])


def test_patches_outside_the_cube_are_input_errors(session, tmp_path):
    root, charts = session
    csv = tmp_path / "patches.csv"
    names = charts["train"]["names"]
    pd.DataFrame({"name": names, "u": 5000.0, "v": 10.0}).to_csv(csv, index=False)
    (tmp_path / "cam").mkdir()
    img, _ = sm.render_chart(charts["train"]["values"][:3], 4, 6, SHAPE)
    _per_camera(tmp_path / "cam" / "bg.zarr", img)
    ref = read_reference(root / "train" / "reference.csv")
    with pytest.raises(InputError, match="leaves the"):
        measure_chart(tmp_path / "cam" / "bg.zarr", ref, {"patches": "csv"}, patches_csv=csv)


def test_rule_inputs_follow_the_plan(tmp_path):
    from spectropol.pipeline.inputs import chart_inputs, chart_truth, spectral_settings
    from spectropol.pipeline.plan import Plan

    plan = Plan("raw", tmp_path, {"left": "y", "right": "bg"})
    per_cam = chart_inputs(plan, "train", fused=False)
    assert per_cam["cubes"] == ["results/cubes/charts/train/y.zarr",
                                "results/cubes/charts/train/bg.zarr"]  # fmt: skip
    assert "patches" not in per_cam and "stereo" not in per_cam and "truth" not in per_cam
    (tmp_path / "charts" / "train").mkdir(parents=True)
    (tmp_path / "charts" / "train" / "patches.csv").write_text("name,u,v\n")
    fused = chart_inputs(plan, "train", fused=True)
    assert fused["cubes"] == ["results/cubes/charts/train.zarr"]
    assert fused["stereo"] == "results/calibration/stereo.json"
    assert fused["patches"].endswith("charts/train/patches.csv")
    assert chart_truth(plan, "train") is None
    synthetic = Plan("synthetic", tmp_path, {"left": "bg", "right": "y"})
    assert chart_truth(synthetic, "test").endswith("truth/charts/test.zarr")
    assert "truth" in chart_inputs(synthetic, "test", fused=True)
    cfg = {"spectral": {"method": None, "window_px": 7, "train_chart": "train"}}
    assert spectral_settings(cfg) == {"method": None, "window_px": 7}


def test_fused_cube_crop_drops_patches_and_bad_csv_is_error(session, tmp_path):
    import json

    root, charts = session
    train = charts["train"]
    k = [[500.0, 0, 240], [0, 500.0, 180], [0, 0, 1]]
    p = [[500.0, 0, 240, 0], [0, 500.0, 180, 0], [0, 0, 1, 0]]
    eye = np.eye(3).tolist()
    record = {"K1": k, "D1": [0.0] * 5, "K2": k, "D2": [0.0] * 5, "R": eye, "T": [-80.0, 0, 0],
              "E": eye, "F": eye, "R1": eye, "R2": eye, "P1": p, "P2": p,
              "Q": np.eye(4).tolist(), "image_size": [SHAPE[1], SHAPE[0]],
              "cameras": {"left": "bg", "right": "y"}}  # fmt: skip
    stereo = tmp_path / "stereo.json"
    stereo.write_text(json.dumps(record))
    # identity rectification: the fused cube is the left image cropped by 150 columns
    crop = 150
    ds = read_zarr(root / "train.zarr")
    ds = ds.isel(x=slice(crop, None)).assign_attrs(crop_origin=[0, crop])
    write_zarr(ds, tmp_path / "train.zarr")
    truth = train["truth"]
    csv = tmp_path / "patches.csv"
    pd.DataFrame({"name": train["names"], "u": truth[:, 1], "v": truth[:, 0]}).to_csv(
        csv, index=False
    )
    ref = read_reference(root / "train" / "reference.csv")
    table = measure_chart(tmp_path / "train.zarr", ref, {"patches": "csv"}, csv, stereo)
    cut = truth[:, 1] - crop < 5  # windows that leave the cropped cube
    assert cut.any() and not cut.all()
    assert np.all(table.loc[cut, "n_pixels"] == 0) and table.loc[cut, "R_bg"].isna().all()
    np.testing.assert_allclose(table.loc[~cut, list(CHANNELS)].to_numpy().T,
                               train["values"][:, ~cut], rtol=1e-4)  # fmt: skip
    np.testing.assert_allclose(table.loc[~cut, "col"], truth[~cut, 1] - crop, atol=1e-6)
    pd.DataFrame({"name": train["names"], "u": 9999.0, "v": 10.0}).to_csv(csv, index=False)
    with pytest.raises(InputError, match="outside the 480x360 left raw frame"):
        measure_chart(tmp_path / "train.zarr", ref, {"patches": "csv"}, csv, stereo)


def _masters(root, level):
    """Flat-field masters whose white reads ``level`` (6,) after the half_sum of 4 angles."""
    paths = {}
    for k, cam in enumerate(("bg", "y")):
        net = np.repeat(np.asarray(level[3 * k : 3 * k + 3])[:, None] / 2, 4, axis=1)
        ds = xr.Dataset(
            {"white_mean": (("colour", "angle"), net.astype(np.float32) + 0.01),
             "dark_mean": (("colour", "angle"), np.full((3, 4), 0.01, np.float32)),
             "valid": (("y", "x"), np.ones((8, 8), bool))},
            coords={"colour": np.array(["R", "G", "B"], dtype=object),
                    "angle": [0, 45, 90, 135]},
        )  # fmt: skip
        paths[cam] = root / f"{cam}.zarr"
        write_zarr(ds, paths[cam])
    return paths


@pytest.mark.parametrize("policy", ["report", "correct"])
def test_known_exposure_mismatch_is_detected_and_corrected(session, tmp_path, policy):
    root, charts = session
    train, test = charts["train"], charts["test"]
    flatfield = _masters(tmp_path, sm.responses(np.ones((36, 1)))[:, 0])
    bright = tmp_path / "bright.zarr"  # the chart exposed 1.3x longer than the white frames
    _fused(bright, 1.3 * sm.render_chart(train["values"], 4, 6, SHAPE, noise=0.0)[0])
    settings = {"method": "pinv", "patches": "detect", "window_px": 10, "exposure": policy}
    outs = [tmp_path / n for n in ("M.csv", "M.zarr", "p.csv")]
    m = calibrate_chart(bright, root / "train" / "reference.csv", settings, *outs,
                        flatfield=flatfield)  # fmt: skip
    assert m.attrs["exposure_mismatch"] == 1
    np.testing.assert_allclose(m.attrs["exposure_ratio"], 1.3, rtol=0.02)
    assert read_zarr(outs[1], ("M",))["M"].attrs["exposure_policy"] == policy
    truth = fit_matrix(train["values"], train["refl"], "pinv").values @ test["values"]
    err = np.sqrt(np.mean((m.values @ test["values"] - truth) ** 2))
    if policy == "correct":  # divided out: M as fitted on the consistent chart
        np.testing.assert_allclose(m.attrs["exposure_gain"], 1.3, rtol=0.02)
        assert err < 2e-3
    else:  # reported only: every reflectance comes out 1/1.3 too low
        assert m.attrs["exposure_gain"] == [1.0] * 6
        np.testing.assert_allclose(m.values @ test["values"], truth / 1.3, atol=2e-3)


def test_consistent_exposure_is_not_flagged(session, tmp_path):
    root, charts = session
    flatfield = _masters(tmp_path, sm.responses(np.ones((36, 1)))[:, 0])
    settings = {"method": "pinv", "patches": "detect", "window_px": 10, "exposure": "correct"}
    outs = [tmp_path / n for n in ("M.csv", "M.zarr", "p.csv")]
    m = calibrate_chart(root / "train.zarr", root / "train" / "reference.csv", settings, *outs,
                        flatfield=flatfield)  # fmt: skip
    assert m.attrs["exposure_mismatch"] == 0
    np.testing.assert_allclose(m.attrs["exposure_ratio"], 1.0, atol=0.03)
    assert m.attrs["exposure_gain"] == [1.0] * 6
