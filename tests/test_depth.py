"""Depth and point cloud from a fused disparity: truth from an independent projection."""

from __future__ import annotations

import cv2
import numpy as np
import plyfile
import pytest
import xarray as xr

from spectropol.io import read_zarr, write_zarr
from spectropol.products.depth import points_from_disparity, scene_depth
from spectropol.stereo import from_rig
from spectropol.synth.stereo_toy import make_pinhole_rig as make_rig
from spectropol.synth.stereo_toy import relative_pose

SHAPE = (256, 320)
CROP = (17, 29)  # [row, col] of the cube in rectified-left px
CUBE = (200, 240)
NEAR, FAR = 400.0, 900.0


@pytest.fixture(scope="module")
def rig():
    """A verged, distorted small rig (the synthetic rig's model) and its rectification."""
    left, right = make_rig(SHAPE, pixel_um=27.6)
    rot, t = relative_pose(left, right)
    return from_rig(left.K, left.D, right.K, right.D, rot, t, (SHAPE[1], SHAPE[0]))


@pytest.fixture(scope="module")
def truth(rig):
    """True Z (left camera frame) of a tilted plane with a bump on the cube grid, and the
    disparity each pixel has, by projecting the 3-D points with P1, P2 and R1."""
    h, w = CUBE
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    u, v = xx + CROP[1], yy + CROP[0]
    p1, p2, r1 = rig.P1, rig.P2, rig.R1
    ray_rect = np.stack([(u - p1[0, 2]) / p1[0, 0], (v - p1[1, 2]) / p1[1, 1], np.ones_like(u)], -1)
    ray_left = ray_rect @ r1  # R1^T applied to row vectors
    # depth in the left frame: a plane from NEAR to FAR across the image, with a bump
    z = NEAR + (FAR - NEAR) * xx / (w - 1) - 60 * np.exp(-((xx - 120) ** 2 + (yy - 90) ** 2) / 800)
    pts_left = ray_left * (z / ray_left[..., 2])[..., None]
    pts_rect = pts_left @ r1.T
    x_right = (p2[0, 0] * pts_rect[..., 0] + p2[0, 3]) / pts_rect[..., 2] + p2[0, 2]
    x_left = p1[0, 0] * pts_rect[..., 0] / pts_rect[..., 2] + p1[0, 2]
    assert np.allclose(x_left, u, atol=1e-6)  # the ray construction is consistent
    return z, pts_left, (x_left - x_right).astype(np.float32)


def test_depth_from_true_disparity_matches_truth(rig, truth):
    z, pts, d = truth
    assert 20 < d.min() < d.max() < 120  # a realistic disparity range, px
    xyz = points_from_disparity(d, rig, CROP)
    rel = np.abs(xyz[..., 2] - z) / z
    inside = (z >= NEAR) & (z <= FAR)
    assert np.median(rel[inside]) <= 0.01 and rel[inside].max() < 1e-3
    np.testing.assert_allclose(xyz, pts, atol=0.5)  # X, Y too (mm)
    # ignoring the crop origin would be wrong by far more than the bound
    shifted = points_from_disparity(d, rig, (0, 0))
    assert np.median(np.abs(shifted - pts)) > 5.0


def test_unknown_or_nonpositive_disparity_is_nan(rig, truth):
    d = truth[2].copy()
    d[:5] = np.nan
    d[5:8] = 0.0
    d[8:10] = -3.0
    xyz = points_from_disparity(d, rig, CROP)
    assert np.isnan(xyz[:10]).all() and np.isfinite(xyz[10:]).all()


def test_scene_depth_writes_zarr_and_ply(tmp_path, rig, truth):
    z, _, d = truth
    h, w = CUBE
    fusion = np.zeros(CUBE, np.uint8)
    fusion[:, :10] = 3  # outside
    d = d.copy()
    d[:, :10] = np.nan
    cube = xr.Dataset(
        {
            "disparity": (("y", "x"), d),
            "valid": (("y", "x"), np.isfinite(d)),
            "fusion": (
                ("y", "x"),
                fusion,
                {"flag_meanings": "matched interpolated occluded outside"},
            ),
            "confidence": (("y", "x"), np.ones(CUBE, np.float32)),
        },
        attrs={"crop_origin": list(CROP)},
    )
    write_zarr(cube, tmp_path / "cube.zarr")
    (tmp_path / "stereo.json").write_text(__import__("json").dumps(rig.to_dict()))
    rng = np.random.default_rng(0)
    srgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "srgb.png"), srgb[..., ::-1])
    summary = scene_depth(
        tmp_path / "cube.zarr",
        tmp_path / "stereo.json",
        tmp_path / "srgb.png",
        tmp_path / "depth.zarr",
        tmp_path / "points.ply",
        max_points=h * w // 4,
    )
    ds = read_zarr(tmp_path / "depth.zarr")
    assert ds["Z"].attrs["units"] == "mm" and ds["Z"].dtype == np.float32
    np.testing.assert_array_equal(ds["fusion"].values, fusion)
    rel = np.abs(ds["Z"].values[:, 10:] - z[:, 10:]) / z[:, 10:]
    assert np.nanmedian(rel) <= 0.01 and np.isnan(ds["Z"].values[:, :10]).all()
    step = summary["step"]
    assert step == 2
    ply = plyfile.PlyData.read(str(tmp_path / "points.ply"))
    assert ply.header.splitlines()[1] == "format binary_little_endian 1.0"
    vert = ply["vertex"]
    sub = np.isfinite(ds["Z"].values[::step, ::step])
    assert vert.count == summary["points"] == sub.sum()
    np.testing.assert_allclose(vert["z"], ds["Z"].values[::step, ::step][sub], rtol=1e-6)
    colours = np.stack([vert["red"], vert["green"], vert["blue"]], -1)
    np.testing.assert_array_equal(colours, srgb[::step, ::step][sub])
