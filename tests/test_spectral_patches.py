"""Patch measurement: angle combination, windows, exclusion of saturated/masked/NaN pixels."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from spectropol.core.constants import CHANNELS
from spectropol.core.errors import InputError
from spectropol.io import write_zarr
from spectropol.spectral import combine_angles, measure_patches, open_capture
from spectropol.spectral.patches import measure_capture, window_bounds
from spectropol.spectral.positions import raw_to_fused


def _cube(value: float = 0.3, shape: tuple[int, int] = (60, 80)) -> np.ndarray:
    """(6, 4, H, W): channel c, angle a holds value * (c + 1) * [1, 0.8, 0.6, 0.8][a]."""
    pol = np.array([1.0, 0.8, 0.6, 0.8])
    cube = value * (np.arange(1, 7)[:, None] * pol[None, :])
    return np.broadcast_to(cube[:, :, None, None], (6, 4, *shape)).astype(np.float32).copy()


def test_combine_angles_modes():
    per_angle = np.array([[0.4, 0.3, 0.2, 0.3]], dtype=np.float32)  # (1, 4)
    assert combine_angles(per_angle, "half_sum")[0] == pytest.approx(0.6)
    assert combine_angles(per_angle, "i0_i90")[0] == pytest.approx(0.6)
    skew = np.array([[0.4, 0.5, 0.2, 0.3]], dtype=np.float32)
    assert combine_angles(skew, "half_sum")[0] == pytest.approx(0.7)
    assert combine_angles(skew, "i0_i90")[0] == pytest.approx(0.6)
    with pytest.raises(InputError, match="intensity mode"):
        combine_angles(per_angle, "mean")


def test_window_bounds_centred():
    assert window_bounds(20.0, 10) == (16, 26)  # even window: half a pixel towards +
    assert window_bounds(20.0, 5) == (18, 23)  # odd window is centred exactly
    assert window_bounds(19.6, 1) == (20, 21)


def test_measurement_ignores_saturated_masked_and_nan_pixels():
    cube = _cube()
    expect = 0.3 * np.arange(1, 7) * (1.0 + 0.8 + 0.6 + 0.8) / 2
    saturated = np.zeros(cube.shape[2:], dtype=bool)
    valid = np.ones(cube.shape[2:], dtype=bool)
    # poison pixels inside the window around (30, 40): saturated, masked and NaN
    cube[:, 1, 28, 38] = 5.0
    saturated[28, 38] = True
    cube[:, :, 31, 41] = 7.0
    valid[31, 41] = False
    cube[2, 0, 33, 36] = np.nan
    means, counts = measure_patches(cube, [[30.0, 40.0]], 10, "half_sum", valid, saturated)
    np.testing.assert_allclose(means[:, 0], expect, rtol=1e-6)
    assert counts[0] == 100 - 3
    # without the masks the poisoned pixels do bias the mean
    biased, _ = measure_patches(cube, [[30.0, 40.0]], 10)
    assert np.all(np.abs(biased[:, 0] - expect) > 1e-3)


def test_fully_saturated_patch_is_nan_and_outside_is_error():
    cube = _cube()
    saturated = np.zeros(cube.shape[2:], dtype=bool)
    saturated[5:15, 5:15] = True
    means, counts = measure_patches(cube, [[9.5, 9.5], [30, 30]], 10, saturated=saturated)
    assert counts.tolist() == [0, 100]
    assert np.all(np.isnan(means[:, 0])) and np.all(np.isfinite(means[:, 1]))
    with pytest.raises(InputError, match="leaves the 60x80 image"):
        measure_patches(cube, [[3.0, 40.0]], 10, names=["edge"])


def test_open_fused_and_per_camera_cubes(tmp_path):
    cube = _cube()
    channels = np.array(["R_bg", "G_bg", "B_bg", "R_y", "G_y", "B_y"], dtype=object)
    fused = xr.Dataset(
        {"intensity": (("channel", "angle", "y", "x"), cube),
         "valid": (("y", "x"), np.ones(cube.shape[2:], dtype=bool))},
        coords={"channel": channels, "angle": [0, 45, 90, 135]},
        attrs={"crop_origin": [4, 6]},
    )  # fmt: skip
    write_zarr(fused, tmp_path / "train.zarr")
    cap = open_capture(tmp_path / "train.zarr")
    assert cap.channels == list(channels) and cap.crop_origin == (4, 6)
    means, _ = measure_capture(cap, [[30.0, 40.0]], 10)
    np.testing.assert_allclose(means[:, 0], 0.3 * np.arange(1, 7) * 1.6, rtol=1e-6)
    # a per-camera cube (colour, angle, y, x) of camera "y"
    per = xr.DataArray(
        cube[3:], dims=("colour", "angle", "y", "x"),
        coords={"colour": np.array(["R", "G", "B"], dtype=object), "angle": [0, 45, 90, 135]},
        name="intensity",
    )  # fmt: skip
    (tmp_path / "train").mkdir()
    write_zarr(per, tmp_path / "train" / "y.zarr")
    cap = open_capture(tmp_path / "train" / "y.zarr")
    assert cap.channels == ["R_y", "G_y", "B_y"]
    means, _ = measure_capture(cap, [[30.0, 40.0]], 10)
    np.testing.assert_allclose(means[:, 0], 0.3 * np.arange(4, 7) * 1.6, rtol=1e-6)


def test_raw_to_fused_matches_projection(tmp_path):
    import json

    import cv2

    k1 = np.array([[800.0, 0, 300], [0, 800.0, 250], [0, 0, 1]])
    d1 = np.array([-0.1, 0.02, 0.0, 0.0, 0.0])
    r1 = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))[0]
    p1 = np.array([[780.0, 0, 310, 0], [0, 780.0, 240, 0], [0, 0, 1, 0]])
    eye = np.eye(3).tolist()
    record = {"K1": k1.tolist(), "D1": d1.tolist(), "K2": k1.tolist(), "D2": d1.tolist(),
              "R": eye, "T": [-80.0, 0, 0], "E": eye, "F": eye, "R1": r1.tolist(),
              "R2": eye, "P1": p1.tolist(), "P2": p1.tolist(), "Q": np.eye(4).tolist(),
              "image_size": [612, 512], "cameras": {"left": "bg", "right": "y"}}  # fmt: skip
    path = tmp_path / "stereo.json"
    path.write_text(json.dumps(record))
    # forward: a rectified pixel -> ray -> left camera -> distorted raw pixel
    rect = np.array([[100.0, 80.0], [400.0, 300.0]])  # (x, y) rectified
    rays = np.linalg.inv(p1[:, :3]) @ np.vstack([rect.T, np.ones(2)])
    cam = (r1.T @ rays).T
    raw, _ = cv2.projectPoints(cam, np.zeros(3), np.zeros(3), k1, d1)
    out = raw_to_fused(raw.reshape(-1, 2), path, (10, 20))
    np.testing.assert_allclose(out, np.column_stack([rect[:, 1] - 10, rect[:, 0] - 20]), atol=1e-3)


def test_truth_centres_left_and_right(tmp_path):
    from spectropol.spectral.positions import truth_centres

    names = ["a", "b"]
    h, w = 40, 50
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    truth = xr.Dataset(
        {"patch_u": ("patch", [10.2, 30.0]), "patch_v": ("patch", [5.0, 20.7]),
         "right_x": (("y", "x"), xx - 7.0), "right_y": (("y", "x"), yy + 1.0)},
        coords={"patch": np.array(["b", "a"], dtype=object)},
    )  # fmt: skip
    write_zarr(truth, tmp_path / "train.zarr")
    write_zarr(xr.Dataset({"intensity": (("channel", "angle", "y", "x"), _cube(shape=(h, w)))},
                          coords={"channel": list(CHANNELS), "angle": [0, 45, 90, 135]}),
               tmp_path / "fused.zarr")  # fmt: skip
    cap = open_capture(tmp_path / "fused.zarr")
    left = truth_centres(cap, tmp_path / "train.zarr", names, role="left")
    np.testing.assert_allclose(left, [[20.7, 30.0], [5.0, 10.2]])
    right = truth_centres(cap, tmp_path / "train.zarr", names, role="right")
    np.testing.assert_allclose(right, [[22.0, 23.0], [6.0, 3.0]])  # at rounded left pixels
    with pytest.raises(InputError, match="stereo calibration"):
        truth_centres(cap, tmp_path / "train.zarr", names, role="fused")
