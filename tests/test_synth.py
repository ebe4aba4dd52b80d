"""Synthetic rig: layout, determinism, radiometry, physics, and truth-vs-frame consistency."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spectropol.core.constants import ANGLES_DEG, COLOURS
from spectropol.core.layouts import get_layout, mosaic
from spectropol.synth import make_capture, make_rig, render_capture
from spectropol.synth.captures import flip_pairs
from spectropol.synth.materials import library
from spectropol.synth.optics import project
from spectropol.synth.sensor import quantise
from spectropol.synth.shading import diffuse_dolp, fresnel
from spectropol.synth.spectra import BG39_1MM, FINE_NM, GG475_3MM, filter_transmittance, sensor_qe

SEED = 7


@pytest.fixture(scope="module")
def rig():
    return make_rig({"size": "small", "seed": SEED})


@pytest.fixture(scope="module")
def specular(rig):
    cap = make_capture("scenes", "specular_00", rig, SEED)
    return cap, render_capture(rig, cap, rig.left, noise=False)


def test_mosaic_layout_round_trip(specular):
    """IMX250MYR sampling: pixel (y, x) carries colour of its 2x2 cell and angle of its position."""
    h, w = 8, 8
    cube = np.zeros((h, w, 3, 4), np.float32)
    for c in range(3):
        for a in range(4):
            cube[..., c, a] = 10 * c + a
    m = mosaic(cube, "IMX250MYR")
    # (0,0)=R/90, (0,1)=R/45, (1,0)=R/135, (1,1)=R/0; cell (0,1) G; cell (1,1) B
    assert m[0, 0] == 10 * COLOURS.index("R") + ANGLES_DEG.index(90)
    assert m[0, 1] == ANGLES_DEG.index(45)
    assert m[1, 0] == ANGLES_DEG.index(135)
    assert m[1, 1] == ANGLES_DEG.index(0)
    assert m[0, 2] == 10 * COLOURS.index("G") + ANGLES_DEG.index(90)
    assert m[3, 3] == 10 * COLOURS.index("B") + ANGLES_DEG.index(0)
    # the renderer's direct mosaic equals mosaic(clean), and raw is its quantisation
    _, r = specular
    direct = r.extra["mosaic"]
    np.testing.assert_allclose(mosaic(r.clean, get_layout(r.layout)), direct, atol=2e-6)
    np.testing.assert_array_equal(r.raw, quantise(direct))


def test_render_is_deterministic(rig):
    cap = make_capture("charts", "train", rig, SEED)
    a = render_capture(rig, cap, "y", noise=True, seed=3).raw
    b = render_capture(rig, make_capture("charts", "train", rig, SEED), "y", True, 3).raw
    c = render_capture(rig, cap, "y", noise=True, seed=4).raw
    np.testing.assert_array_equal(a, b)
    assert np.mean(a != c) > 0.5  # another noise draw
    d = make_rig({"size": "small", "seed": SEED + 1}).cameras["y"].K
    assert not np.allclose(d, rig.cameras["y"].K)


def test_radiometric_levels_and_saturation(rig, specular):
    dark = render_capture(rig, make_capture("dark", "d00", rig, SEED), "bg", True, 0).raw
    white = render_capture(rig, make_capture("white", "w00", rig, SEED), "bg", True, 0).raw
    scene = render_capture(rig, specular[0], "bg", True, 0).raw
    for raw in (dark, white, scene):
        assert raw.dtype == np.uint16 and raw.max() <= 4095
    offset = rig.cameras["bg"].sensor.dark_offset_dn
    assert abs(np.median(dark) - offset) <= 1
    assert np.median(dark) < np.median(scene) < np.median(white)
    # glossy spheres saturate; the white field does not (beyond its few hot pixels)
    assert np.mean(scene == 4095) > 1e-4
    assert np.mean(white >= 4095) < 1e-3
    # the white field is not flat: vignetting and lamp fall-off
    cells = white[: white.shape[0] // 4 * 4].astype(float)
    lo, hi = np.percentile(cells, [5, 95])
    assert (hi - offset) / (lo - offset) > 1.3


def test_noise_matches_shot_plus_read_model(rig):
    cam = rig.cameras["y"]
    s = cam.sensor
    cap = make_capture("white", "w", rig, SEED)
    a = render_capture(rig, cap, "y", True, 0)
    b = render_capture(rig, cap, "y", True, 1).raw.astype(np.float64)
    diff = a.raw.astype(np.float64) - b  # fixed patterns cancel
    signal = (a.extra["mosaic"] - s.dark_level) * s.full_scale_dn
    for lo, hi in ((300, 600), (900, 1400), (1800, 2400)):
        sel = (signal > lo) & (signal < hi)
        assert sel.sum() > 2000
        expected = 2 * (
            signal[sel].mean() * (1 + s.prnu**2) / s.gain_e_per_dn
            + (s.read_noise_e / s.gain_e_per_dn) ** 2
        )
        assert diff[sel].var() == pytest.approx(expected, rel=0.1)


def test_noiseless_render_re_derives_true_stokes(rig, specular):
    _, r = specular
    i = (r.clean - r.dark_level) / r.vignetting[..., None, None]
    s0 = 0.5 * i.sum(axis=3)
    s1 = (i[..., ANGLES_DEG.index(0)] - i[..., ANGLES_DEG.index(90)]) / r.eta
    s2 = (i[..., ANGLES_DEG.index(45)] - i[..., ANGLES_DEG.index(135)]) / r.eta
    est = np.stack([s0, s1, s2], axis=-1)
    np.testing.assert_allclose(est, r.stokes, atol=2e-5)
    # highlights are polarized (specular DoLP), the matte backdrop barely
    dolp = np.hypot(r.stokes[..., 1], r.stokes[..., 2]) / np.maximum(r.stokes[..., 0], 1e-6)
    hot = r.stokes[..., 1, 0] > np.percentile(r.stokes[..., 1, 0], 99.9)
    assert np.nanmax(dolp[..., 1]) > 0.3
    assert np.median(dolp[..., 1][~hot]) < 0.05


def test_projection_lands_where_the_renderer_put_it(rig):
    """Board corners projected with the true K, D, R, T (cv2) match the rendered image."""
    cap = make_capture("checkerboard", "v03", rig, SEED)
    left, right = rig.cameras[rig.left], rig.cameras[rig.right]
    corners = cap.info["corners_world_mm"]
    for cam in (left, right):
        r = render_capture(rig, cap, cam.name, noise=False)
        grey = r.stokes[..., 1, 0]  # S0 of G: a full-resolution image
        img = np.clip(grey / grey.max() * 255, 0, 255).astype(np.uint8)
        ok, found = cv2.findChessboardCornersSB(img, (9, 6), flags=cv2.CALIB_CB_ACCURACY)
        assert ok
        found = found.reshape(-1, 2)
        rvec, _ = cv2.Rodrigues(cam.R_world)
        uv, _ = cv2.projectPoints(corners.reshape(-1, 1, 3), rvec, cam.t_world, cam.K, cam.D)
        uv = uv.reshape(-1, 2)
        if np.linalg.norm(found[0] - uv[0]) > np.linalg.norm(found[0] - uv[-1]):
            found = found[::-1]
        assert np.abs(found - uv).max() < 0.35
        np.testing.assert_allclose(project(cam, corners), uv, atol=1e-6)
    # the stereo extrinsics chain the two camera poses (x_right = R x_left + T)
    x_left = corners @ left.R_world.T + left.t_world
    x_right = corners @ right.R_world.T + right.t_world
    np.testing.assert_allclose(x_left @ rig.R.T + rig.T, x_right, atol=1e-9)
    # depth of the left render at a corner's pixel = its z
    r = render_capture(rig, cap, rig.left, noise=False)
    u, v = (
        np.rint(uv[20]).astype(int)
        if False
        else np.rint(project(left, corners[20:21])[0]).astype(int)
    )
    assert r.depth_mm[v, u] == pytest.approx(x_left[20, 2], abs=1.5)


def test_spectral_model_follows_the_datasheets():
    qe = sensor_qe()
    peaks = {c: FINE_NM[np.argmax(qe[i])] for i, c in enumerate(COLOURS)}
    assert (
        abs(peaks["B"] - 460) <= 10 and abs(peaks["G"] - 530) <= 10 and abs(peaks["R"] - 600) <= 10
    )
    assert qe[:, FINE_NM >= 700].max() < 0.02  # IR cut
    for name, table in (("BG39", BG39_1MM), ("GG475", GG475_3MM)):
        wl = np.array([w for w in table if 380 <= w <= 730 and table[w] > 1e-3], float)
        got = filter_transmittance(name, wl)
        np.testing.assert_allclose(got, 0.91 * np.array([table[w] for w in wl]), rtol=1e-6)
    assert filter_transmittance("GG475", np.array([400.0, 450.0])).max() < 1e-3


def test_polarization_physics():
    n = np.float32(1.5)
    brewster = np.cos(np.arctan(n))
    rs, rp = fresnel(np.array([brewster, 1.0]), n)
    assert rp[0] < 1e-8 and rs[1] == pytest.approx(0.04, abs=1e-3)
    dolp = diffuse_dolp(np.cos(np.deg2rad([0.0, 45.0, 80.0])), n)
    assert dolp[0] == pytest.approx(0.0, abs=1e-7) and 0 < dolp[1] < dolp[2] < 0.35


@pytest.mark.parametrize("illuminant", ["A", "D65"])
def test_flip_scene_edges_invert_contrast_between_filters(illuminant):
    """The flip scene pairs blue and orange materials whose contrast inverts between cameras."""
    rig = make_rig({"size": "small", "illuminant": illuminant})
    pairs = flip_pairs(rig)
    assert len(pairs) >= 4
    cap = make_capture("scenes", "flip_02", rig, SEED)
    used = set(cap.materials)
    assert sum(b in used and w in used for b, w in pairs) >= 2
    lib = library()
    lum = {c: rig.cameras[c].response_fine.sum(axis=0) for c in ("bg", "y")}
    for b, w in pairs:
        assert lum["bg"] @ lib[b] > 1.15 * (lum["bg"] @ lib[w])
        assert lum["y"] @ lib[b] < (lum["y"] @ lib[w]) / 1.15


def _flat_fielded_patch_gains(rig, chart: str, camera: str) -> np.ndarray:
    """(patches, colours) measured / expected reflectance of a noiseless chart, flat-fielded."""
    cam = rig.cameras[camera]
    lib = library()
    white = render_capture(rig, make_capture("white", "w", rig, SEED), camera, noise=False)
    cap = make_capture("charts", chart, rig, SEED)
    s0 = render_capture(rig, cap, camera, noise=False).stokes[..., 0] / white.stokes[..., 0]
    expected = np.stack([cam.response_fine @ lib[m] for m in cap.info["patch_materials"]])
    expected /= cam.response_fine @ lib["lab/white diffuser"]
    uv = np.rint(project(cam, cap.info["patch_centres_world_mm"])).astype(int)
    measured = np.stack([s0[v - 5 : v + 5, u - 5 : u + 5].mean(axis=(0, 1)) for u, v in uv])
    return measured / expected


@pytest.mark.parametrize("camera", ["bg", "y"])
def test_charts_sit_in_the_white_target_plane_so_the_flat_field_corrects_them(rig, camera):
    """Both charts lie where the white target was: flat-fielded patches read their reflectance."""
    from spectropol.synth.rig import WHITE_TARGET_MM

    for chart in ("train", "test"):
        board = make_capture("charts", chart, rig, SEED).primitives[0]
        assert board.centre[2] == WHITE_TARGET_MM
        np.testing.assert_allclose(board.axes[:, 2], [0, 0, 1], atol=1e-12)
    train = _flat_fielded_patch_gains(rig, "train", camera)
    test = _flat_fielded_patch_gains(rig, "test", camera)
    # lighting/vignetting non-uniformity removed: < 1 % spread over all patches and colours
    assert train.max() / train.min() - 1 < 0.01
    # the two charts see the same overall gain (a global scale the calibration cannot tell
    # from reflectance)
    assert np.median(test) / np.median(train) == pytest.approx(1.0, abs=0.01)


def test_checkerboard_views_cover_the_image_periphery_of_both_cameras(rig):
    """Over the 14 views, inner corners come within 10 % of every border of both frames."""
    w, h = rig.image_size
    views = [make_capture("checkerboard", f"v{i:02d}", rig, SEED) for i in range(14)]
    for cam in rig.cameras.values():
        uv = np.concatenate([project(cam, v.info["corners_world_mm"]) for v in views])
        assert uv[:, 0].min() < 0.1 * w and uv[:, 0].max() > 0.9 * w, cam.name
        assert uv[:, 1].min() < 0.1 * h and uv[:, 1].max() > 0.9 * h, cam.name
        # every cell of a 5 x 5 grid over the frame holds corners (no extrapolated region)
        cells = np.zeros((5, 5), bool)
        cells[(uv[:, 1] * 5 // h).astype(int), (uv[:, 0] * 5 // w).astype(int)] = True
        assert cells.all(), (cam.name, cells)
    depths = [v.info["board_centre_mm"][2] for v in views]
    assert min(depths) < 600 < 1000 < max(depths)  # near (frame-filling) and far views
