"""Rectification geometry, disparity methods and the fused cube on pairs with known disparity."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import xarray as xr

from spectropol.core.constants import ANGLES_DEG, CHANNELS, COLOURS
from spectropol.stereo import disparity, from_rig, fuse, raw_to_fused, rectify, search_range
from spectropol.stereo.fuse import FUSION_FLAGS, fused_frame, inner_rectangle
from spectropol.stereo.rectify import rectify_maps, rectify_points, right_margin
from spectropol.synth.stereo_toy import layered_pair, relative_pose, texture
from spectropol.synth.stereo_toy import make_pinhole_rig as make_rig

SHAPE = (256, 320)
D_TRUE = 37


def identity_params(left: str = "bg", right: str = "y", f: float = 400.0):
    """A rectified rig: identical pinholes, no distortion, baseline along -x (T in mm)."""
    k = np.array([[f, 0, SHAPE[1] / 2], [0, f, SHAPE[0] / 2], [0, 0, 1.0]])
    return from_rig(
        k,
        np.zeros(5),
        k,
        np.zeros(5),
        np.eye(3),
        [-80.0, 0, 0],
        (SHAPE[1], SHAPE[0]),
        left=left,
        right=right,
    )


def cube_of(scene: np.ndarray, gains: np.ndarray) -> xr.Dataset:
    """Per-camera cube (colour, angle, y, x) = gain[colour, angle] * scene."""
    data = (scene[:, :, None, None] * gains[None, None]).astype(np.float32)
    da = xr.DataArray(
        data,
        dims=("y", "x", "colour", "angle"),
        coords={"colour": list(COLOURS), "angle": list(ANGLES_DEG)},
    ).transpose("colour", "angle", "y", "x")
    return xr.Dataset({"intensity": da, "valid": (("y", "x"), np.ones(SHAPE, bool))})


@pytest.fixture(scope="module")
def scene():
    return texture((SHAPE[0], SHAPE[1] + D_TRUE), seed=5)


def test_identity_rectification_is_exact(scene):
    p = identity_params()
    img = scene[:, : SHAPE[1]]
    out = rectify(img, p, "left")
    np.testing.assert_allclose(out[..., 0] if out.ndim == 3 else out, img, atol=1e-5)


@pytest.mark.parametrize("method", ["census", "robust", "sgbm"])
def test_constant_disparity_pair_fuses_exactly(scene, method):
    p = identity_params()
    gl = np.linspace(0.5, 1.0, 12).reshape(3, 4)
    gr = np.linspace(1.2, 0.3, 12).reshape(3, 4)
    left = scene[:, : SHAPE[1]]
    right = scene[:, D_TRUE : D_TRUE + SHAPE[1]]  # right(x) = left(x + d)
    depth = p.focal_px * p.baseline_mm / D_TRUE
    ds = fuse(
        {"bg": cube_of(left, gl), "y": cube_of(right, gr)},
        p,
        method=method,
        depth_range_mm=(0.7 * depth, 1.5 * depth),
    )
    assert list(ds["intensity"].dims) == ["channel", "angle", "y", "x"]
    assert list(ds["channel"].values) == list(CHANNELS)
    r0, c0 = ds.attrs["crop_origin"]
    # columns the right camera cannot see are labelled outside, with no disparity
    band = ds["fusion"].values[:, : D_TRUE - 3] == FUSION_FLAGS.index("outside")
    assert band.mean() > 0.99  # sgbm: a few spurious small-disparity matches
    assert np.isnan(ds["disparity"].values[:, : D_TRUE - 3][band]).all()
    valid = ds["valid"].values & (ds["fusion"].values != FUSION_FLAGS.index("outside"))
    if method == "sgbm":  # the baseline guesses a few pixels of the frame-occluded band
        valid[:, : D_TRUE + 3] = False
    assert valid.mean() > 1 - (D_TRUE + 4) / SHAPE[1]
    d = ds["disparity"].values[valid]
    assert np.mean(np.abs(d - D_TRUE) <= 0.25) > 0.995 and np.abs(d - D_TRUE).max() <= 2
    assert np.median(d) == pytest.approx(D_TRUE, abs=0.01)
    truth = left[r0 : r0 + valid.shape[0], c0 : c0 + valid.shape[1]]
    for ci, colour in enumerate(COLOURS):
        got = ds["intensity"].sel(channel=f"{colour}_y").values[:, valid]
        assert np.median(np.abs(got - gr[ci][:, None] * truth[valid])) < 2e-3
        got = ds["intensity"].sel(channel=f"{colour}_bg").values[:, valid]
        np.testing.assert_allclose(got, gl[ci][:, None] * truth[valid], atol=1e-5)


def test_given_disparity_warps_exactly(scene):
    p = identity_params()
    gains = np.ones((3, 4))
    left, right = scene[:, : SHAPE[1]], scene[:, D_TRUE : D_TRUE + SHAPE[1]]
    ds = fuse(
        {"bg": cube_of(left, gains), "y": cube_of(right, gains)},
        p,
        disparity_map=np.full(SHAPE, D_TRUE, np.float32),
    )
    v = ds["valid"].values
    fused = ds["intensity"].values
    np.testing.assert_allclose(fused[3:][:, :, v], fused[:3][:, :, v], atol=1e-5)
    assert ds.attrs["method"] == "given"


def test_right_camera_seen_left_of_the_rectified_frame_is_used():
    """A right camera whose raw frame reaches 20+ px left of the rectified frame (principal
    point off centre, as on a verged rig): the left band x - d < 0 still gets right-camera
    data, read at the raw pixel that rectifies to x - d (checked with cv2.undistortPoints)."""
    f, d_true = 400.0, 40.0
    k1 = np.array([[f, 0, SHAPE[1] / 2], [0, f, SHAPE[0] / 2], [0, 0, 1.0]])
    k2 = k1.copy()
    k2[0, 2] += 20
    p = from_rig(k1, np.zeros(5), k2, np.zeros(5), np.eye(3), [-80.0, 0, 0], (SHAPE[1], SHAPE[0]))
    margin = right_margin(p, 100.0)
    assert margin >= 20
    u = np.broadcast_to(np.arange(SHAPE[1], dtype=np.float32)[None, :], SHAPE)
    cube = np.repeat(np.repeat(u[:, :, None, None], 3, 2), 4, 3)  # value = raw column u
    ds = fuse({"bg": cube, "y": cube.copy()}, p, disparity_map=np.full(SHAPE, d_true, np.float32))
    r0, c0 = ds.attrs["crop_origin"]
    x = np.arange(ds.sizes["x"]) + c0
    band = (x - d_true > -margin + 2) & (x - d_true < 0)
    assert band.sum() >= 15
    fusion = ds["fusion"].values[:, band]
    assert (fusion != FUSION_FLAGS.index("outside")).all()
    u_hat = ds["intensity"].sel(channel="G_y", angle=0).values[:, band]
    rows = np.arange(ds.sizes["y"]) + r0
    pts = np.column_stack([u_hat.ravel(), np.repeat(rows, band.sum())]).astype(np.float64)
    x_rect = rectify_points(pts, p, "right")[:, 0].reshape(u_hat.shape)
    np.testing.assert_allclose(x_rect, (x[band] - d_true)[None, :].repeat(len(rows), 0), atol=0.02)
    beyond = x - d_true < -margin - 1
    assert (ds["fusion"].values[:, beyond] == FUSION_FLAGS.index("outside")).all()


def test_camera_roles_swap_cleanly(scene):
    """left = y: y is the reference grid, channel order stays R_bg G_bg B_bg R_y G_y B_y."""
    gains_bg, gains_y = np.full((3, 4), 0.5), np.full((3, 4), 2.0)
    view_y, view_bg = scene[:, : SHAPE[1]], scene[:, D_TRUE : D_TRUE + SHAPE[1]]
    cubes = {"bg": cube_of(view_bg, gains_bg), "y": cube_of(view_y, gains_y)}
    ds = fuse(
        cubes,
        identity_params(left="y", right="bg"),
        disparity_map=np.full(SHAPE, D_TRUE, np.float32),
    )
    assert list(ds["channel"].values) == list(CHANNELS)
    assert ds.attrs["left"] == "y" and ds.attrs["right"] == "bg"
    v = ds["valid"].values
    r0, c0 = ds.attrs["crop_origin"]
    ref = view_y[r0 : r0 + v.shape[0], c0 : c0 + v.shape[1]][v]
    np.testing.assert_allclose(
        ds["intensity"].sel(channel="G_y").values[:, v], 2.0 * ref[None].repeat(4, 0), atol=1e-5
    )
    np.testing.assert_allclose(
        ds["intensity"].sel(channel="R_bg").values[:, v], 0.5 * ref[None].repeat(4, 0), atol=1e-5
    )


def test_robust_beats_sgbm_on_contrast_flip():
    left, right, truth, occluded = layered_pair((256, 320), 40.0, 65.0, flip=True, seed=2)
    scores = {}
    for method in ("sgbm", "robust"):
        d = disparity(left, right, method, search=(30.0, 80.0))
        ok = ~occluded
        good = np.isfinite(d) & ok & (np.abs(d - truth) <= 2)
        scores[method] = good.sum() / ok.sum()
    assert scores["robust"] > 0.92
    assert scores["robust"] > scores["sgbm"] + 0.1


def test_raw_to_fused_matches_rectification_maps():
    left, right = make_rig((512, 612))
    rot, t = relative_pose(left, right)
    p = from_rig(left.K, left.D, right.K, right.D, rot, t, (612, 512))
    mx, my = rectify_maps(p, "left")
    rect = np.array([[100.0, 80.0], [300.5, 250.25], [500.0, 400.0]])
    raw = np.column_stack(
        [
            cv2.remap(
                mx, rect[:, :1].astype(np.float32), rect[:, 1:].astype(np.float32), cv2.INTER_LINEAR
            ).ravel(),
            cv2.remap(
                my, rect[:, :1].astype(np.float32), rect[:, 1:].astype(np.float32), cv2.INTER_LINEAR
            ).ravel(),
        ]
    )
    fused = raw_to_fused(raw, p, crop_origin=[7, 90])
    np.testing.assert_allclose(fused, rect - [90, 7], atol=0.02)


def test_fused_frame_is_where_fuse_crops():
    """From the calibration alone, the crop origin and shape the fused cube of finite cubes
    gets (a verged, distorted rig)."""
    k = np.array([[150.0, 0, 84], [0, 150.0, 60], [0, 0, 1]])
    dist = np.array([-0.25, 0.08, 0.0, 0.0, 0.0])
    rot = cv2.Rodrigues(np.array([0.01, 0.07, 0.02]))[0]
    p = from_rig(k, dist, k, dist, rot, [-80.0, 2.0, 0.0], (160, 128))
    img = texture((128, 160), seed=3)
    cube = (img[:, :, None, None] * np.ones((1, 1, 3, 4))).astype(np.float32)
    cubes = {"bg": cube, "y": cube}
    ds = fuse(cubes, p, method="sgbm", disparity_map=np.full((128, 160), 4.0, np.float32))
    origin, shape = fused_frame(p)
    assert origin == ds.attrs["crop_origin"]
    assert shape == (ds.sizes["y"], ds.sizes["x"])


def test_search_range_from_depth():
    p = identity_params(f=400.0)
    lo, hi = search_range(p, (400.0, 1000.0), margin=0.0)
    assert lo == pytest.approx(400 * 80 / 1000) and hi == pytest.approx(400 * 80 / 400)


def test_inner_rectangle_holds_only_true():
    mask = np.zeros((60, 80), bool)
    mask[5:50, 10:75] = True
    mask[5:9, 10:14] = False  # a notch
    r0, r1, c0, c1 = inner_rectangle(mask)
    assert mask[r0:r1, c0:c1].all()
    assert (r1 - r0) * (c1 - c0) >= 0.85 * 45 * 65


def test_fused_cube_carries_the_fusion_contract(scene):
    """census: label and confidence, complete disparity and intensity except ``outside``."""
    p = identity_params()
    gains = np.linspace(0.5, 1.0, 12).reshape(3, 4)
    left = scene[:, : SHAPE[1]].copy()
    right = scene[:, D_TRUE : D_TRUE + SHAPE[1]].copy()
    valid_l = np.ones(SHAPE, bool)
    valid_l[100:104, 200:204] = False  # a flat-field defect: only `valid` knows
    cube_l = cube_of(left, gains)
    cube_l["valid"] = (("y", "x"), valid_l)
    depth = p.focal_px * p.baseline_mm / D_TRUE
    ds = fuse(
        {"bg": cube_l, "y": cube_of(right, gains)},
        p,
        method="census",
        depth_range_mm=(0.7 * depth, 2 * depth),
    )
    assert ds.attrs["method"] == "census"
    fusion = ds["fusion"]
    assert fusion.dtype == np.uint8
    assert fusion.attrs["flag_values"] == [0, 1, 2, 3]
    assert fusion.attrs["flag_meanings"].split() == list(FUSION_FLAGS)
    conf = ds["confidence"].values
    assert conf.dtype == np.float32 and conf.min() >= 0 and conf.max() <= 1
    inside = fusion.values != FUSION_FLAGS.index("outside")
    assert inside.mean() > 1 - (D_TRUE + 3) / SHAPE[1]  # the band x < d is outside
    assert np.isfinite(ds["disparity"].values[inside]).all()
    assert np.isfinite(ds["intensity"].values[:, :, inside]).all()
    assert np.isnan(ds["disparity"].values[~inside]).all()
    assert (conf[~inside] == 0).all()
    # matched pixels are right; `valid` keeps only its flat-field meaning
    matched = fusion.values == FUSION_FLAGS.index("matched")
    assert matched.mean() > 0.8
    assert np.mean(np.abs(ds["disparity"].values[matched] - D_TRUE) <= 1) > 0.99
    r0, c0 = ds.attrs["crop_origin"]
    v = ds["valid"].values
    assert not v[100 - r0 : 104 - r0, 200 - c0 : 204 - c0].any()
    assert v[inside].mean() > 0.99


def with_parts(cube: xr.Dataset, specular: float) -> xr.Dataset:
    """``cube`` carrying separated parts: diffuse = S0 per colour, a constant specular."""
    s0 = 0.5 * cube["intensity"].sum("angle").transpose("colour", "y", "x")
    spec = np.full(cube["valid"].shape, specular, np.float32)
    return cube.assign(diffuse=s0.astype(np.float32), specular=(("y", "x"), spec))


@pytest.mark.parametrize("left", ["bg", "y"])
def test_separated_parts_are_warped_like_the_intensities(scene, left):
    """diffuse (channel, y, x) and specular (camera, y, x) take the intensities' warp: fused
    diffuse = fused S0 in every channel, specular rows = each camera's constant."""
    right = "y" if left == "bg" else "bg"
    view_l, view_r = scene[:, : SHAPE[1]], scene[:, D_TRUE : D_TRUE + SHAPE[1]]
    gains = {left: np.linspace(0.5, 1.6, 12).reshape(3, 4), right: np.full((3, 4), 0.7)}
    spec = {left: 0.25, right: 0.125}
    cubes = {
        left: with_parts(cube_of(view_l, gains[left]), spec[left]),
        right: with_parts(cube_of(view_r, gains[right]), spec[right]),
    }
    ds = fuse(
        cubes,
        identity_params(left=left, right=right),
        disparity_map=np.full(SHAPE, D_TRUE, np.float32),
    )
    inside = ds["fusion"].values != FUSION_FLAGS.index("outside")
    s0 = 0.5 * ds["intensity"].sum("angle").transpose("channel", "y", "x").values
    diffuse = ds["diffuse"].transpose("channel", "y", "x").values
    assert list(ds["diffuse"]["channel"].values) == list(CHANNELS)
    np.testing.assert_allclose(diffuse[:, inside], s0[:, inside], rtol=1e-5, atol=1e-6)
    assert list(ds["camera"].values) == [left, right]
    for k, cam in enumerate((left, right)):
        np.testing.assert_allclose(ds["specular"].values[k][inside], spec[cam], rtol=1e-5)


def test_cubes_without_parts_fuse_without_them(scene):
    ds = fuse(
        {
            "bg": cube_of(scene[:, : SHAPE[1]], np.ones((3, 4))),
            "y": cube_of(scene[:, : SHAPE[1]], np.ones((3, 4))),
        },
        identity_params(),
        disparity_map=np.zeros(SHAPE, np.float32),
    )
    assert not {"diffuse", "specular", "camera"} & set(ds.variables)


def test_remap_weights_do_not_depend_on_the_channel_count():
    """A 12-channel image is warped exactly like each of its channels (exact bilinear)."""
    from spectropol.stereo.rectify import remap

    rng = np.random.default_rng(4)
    img = rng.random((40, 48, 12), dtype=np.float32)
    mx, my = np.meshgrid(np.arange(48, dtype=np.float32) + 0.37, np.arange(40, dtype=np.float32))
    my = my + np.float32(0.21)
    many = remap(img, mx, my)
    for c in (0, 5, 11):
        np.testing.assert_array_equal(
            many[..., c], remap(np.ascontiguousarray(img[..., c]), mx, my)
        )
    x0, fx = 10, np.float32(0.37)  # known answer inside the image: bilinear of the corners
    want = (1 - fx) * (0.79 * img[5, x0] + 0.21 * img[6, x0]) + fx * (
        0.79 * img[5, x0 + 1] + 0.21 * img[6, x0 + 1]
    )
    np.testing.assert_allclose(many[5, x0], want, atol=1e-6)
