"""Diffuse/specular separation (spectropol.preprocess.separation) on pixel sets with known parts."""

from pathlib import Path

import numpy as np
import pytest

from spectropol.core.fresnel import diffuse_dolp, fresnel
from spectropol.preprocess.separation import REFERENCE_WIDTH_PX, separate, unpolarized_baseline
from spectropol.products import open_reflectance

ANGLES = np.radians([0, 45, 90, 135])
WHITE = np.array([0.7, 1.3, 0.6], np.float32)  # a camera's response to a white


def _cube(s0, s1, s2, eta=1.0):
    """(..., 3, 4) polarizer intensities 0.5 (S0 + S1 cos 2t + S2 sin 2t) of Stokes (..., 3)."""
    c, s = np.cos(2 * ANGLES), np.sin(2 * ANGLES)
    return (0.5 * (s0[..., None] + eta * (s1[..., None] * c + s2[..., None] * s))).astype(
        np.float32
    )


def _scene(h=48, w=64, seed=0):
    """Two body colours in vertical stripes, viewing angle rising to the right (deg 20..70)."""
    rng = np.random.default_rng(seed)
    body = np.where(
        (np.arange(w) // 16 % 2 == 0)[None, :, None], [0.55, 0.30, 0.12], [0.10, 0.25, 0.50]
    )
    body = np.broadcast_to(body, (h, w, 3)) * WHITE * (0.8 + 0.2 * rng.random((h, 1, 1)))
    theta = np.radians(np.linspace(20, 70, w))[None, :].repeat(h, 0)
    phi = np.radians(30.0)  # plane of emission / incidence, the same everywhere
    return body.astype(np.float64), theta, phi


def test_pure_diffuse_patch_is_left_unchanged():
    body, theta, phi = _scene()
    rho_d = diffuse_dolp(np.cos(theta), 1.5)[..., None]
    s1, s2 = body * rho_d * np.cos(2 * phi), body * rho_d * np.sin(2 * phi)
    cube = _cube(body, s1, s2)
    out = separate(cube, WHITE)
    np.testing.assert_allclose(out.diffuse, body, rtol=1e-5, atol=1e-6)
    assert np.all(out.specular == 0)
    # the baseline U removes the diffuse polarization (up to ~10 % here): the separation keeps it
    u = unpolarized_baseline(cube)
    assert np.max(np.abs(u - body) / body) > 0.05


def test_dichromatic_pixels_with_known_specular_share_are_recovered():
    body, theta, phi = _scene(seed=1)
    h, w = theta.shape
    yy, xx = np.mgrid[0:h, 0:w]
    # a smooth highlight: specular (illuminant units) up to 60 % of the diffuse mean
    spec = (
        0.6 * body.mean(-1) / WHITE.mean() * np.exp(-((yy - h / 2) ** 2 + (xx % 16 - 8) ** 2) / 40)
    )
    rho_d = diffuse_dolp(np.cos(theta), 1.5)
    rs, rp = fresnel(np.cos(theta), 1.5)
    rho_s = (rs - rp) / (rs + rp) * 0.6  # the model's depolarization of rough surfaces
    s0 = body + spec[..., None] * WHITE
    # diffuse parallel, specular perpendicular to the plane: opposite signs of (S1, S2)
    pol = body * rho_d[..., None] - (spec * rho_s)[..., None] * WHITE
    cube = _cube(s0, pol * np.cos(2 * phi), pol * np.sin(2 * phi))
    out = separate(cube, WHITE)
    share_true = spec * WHITE.sum() / s0.sum(-1)
    lit = share_true > 0.10
    assert lit.sum() > 300
    err = np.abs(out.diffuse - body).sum(-1) / body.sum(-1)
    assert np.mean(err[lit] <= 0.10) >= 0.9  # diffuse within 10 % on >= 90 % of highlight pixels
    # where the highlight is clearly polarized (viewing angle >= 35 deg) its size is recovered;
    # nearer normal incidence the floors (noise, rho_min) make it an underestimate by design
    steep = lit & (theta >= np.radians(35))
    ratio = out.specular[steep] / spec[steep]
    assert 0.85 <= np.median(ratio) <= 1.02
    assert np.all(out.specular[lit] <= 1.05 * spec[lit])  # never more than the truth
    # the baseline leaves most of this highlight in
    u_err = np.abs(unpolarized_baseline(cube) - body).sum(-1) / body.sum(-1)
    assert np.median(u_err[lit]) > 3 * np.median(err[lit])


def _core_scene(body_colour, seed=0, h=64, w=96, noise=0.002):
    """A flat body with two round highlights (up to 1.5 x the diffuse light): polarized on
    their flanks (DoLP 0.8 perpendicular to the diffuse one), unpolarized in their cores (normal
    incidence there), read noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    body = np.broadcast_to(np.asarray(body_colour) * WHITE, (h, w, 3)).astype(np.float64)
    body = body * (0.9 + 0.1 * (xx / w))[..., None]  # a little shading
    spec = np.zeros((h, w))
    spec_pol = np.zeros((h, w))
    for cy, cx in ((24, 28), (40, 66)):
        r2 = (yy - cy) ** 2 + (xx - cx) ** 2
        blob = 1.5 * body.mean(-1) / WHITE.mean() * np.exp(-r2 / 12)
        spec += blob
        spec_pol += blob * 0.8 * (1 - np.exp(-r2 / 3))
    s0 = body + spec[..., None] * WHITE
    pol = body * 0.01 - spec_pol[..., None] * WHITE
    cube = _cube(s0, pol, 0 * pol) + rng.normal(0, noise, (h, w, 3, 4)).astype(np.float32)
    return cube, body, spec


@pytest.mark.parametrize(
    "colour", [[0.55, 0.30, 0.12], [0.35, 0.35, 0.35]], ids=["chromatic", "grey"]
)
def test_unpolarized_highlight_cores_take_the_rims_diffuse_light(colour):
    cube, body, spec = _core_scene(colour)
    # 8 px on this 96-px-wide frame (the sizes are in pixels of the reference width)
    out = separate(cube, WHITE, core_radius=8 * REFERENCE_WIDTH_PX / cube.shape[1])
    share = spec * WHITE.sum() / (body.sum(-1) + spec * WHITE.sum())
    core = share > 0.10
    assert core.sum() > 60
    err = np.abs(out.diffuse - body).sum(-1) / body.sum(-1)
    assert np.mean(err[core] <= 0.10) >= 0.8  # diffuse within 10 % on >= 80 % of the cores
    # polarization alone (no core or veil step) cannot see the cores: they stay in its diffuse light
    alone = separate(cube, WHITE, core_radius=0, veil_radius=0)
    err0 = np.abs(alone.diffuse - body).sum(-1) / body.sum(-1)
    centre = share > 0.5
    assert np.median(err0[centre]) > 2 * np.median(err[centre])
    # and nothing is invented away from the cores
    far = share < 1e-4
    assert np.median(err[far]) < 0.01
    assert np.mean(out.specular[far] * WHITE.mean() / body[far].mean(-1) > 0.02) < 0.01


def test_a_clipped_core_keeps_the_rims_diffuse_light():
    """Polarizer channels clipped at the sensor's full scale: the core's colours no longer
    follow the model; its diffuse light is the rim's, never above the measured light."""
    cube, body, spec = _core_scene([0.55, 0.30, 0.12])
    clipped = np.minimum(cube, np.float32(0.45))
    sat = (clipped >= np.float32(0.45)).any((-1, -2))
    assert sat.sum() >= 4
    out = separate(clipped, WHITE, core_radius=8 * REFERENCE_WIDTH_PX / clipped.shape[1])
    s0 = 0.5 * clipped.sum(-1)
    assert (out.diffuse <= s0 * (1 + 1e-6) + 1e-7).all()  # no negative specular
    err = np.abs(out.diffuse[sat] - body[sat]).sum(-1) / body[sat].sum(-1)
    assert np.median(err) < 0.10  # polarization alone leaves > 30 % there
    alone = separate(clipped, WHITE, core_radius=0, veil_radius=0)
    assert np.median(np.abs(alone.diffuse[sat] - body[sat]).sum(-1) / body[sat].sum(-1)) > 0.3


def test_an_unpolarized_highlight_on_a_grey_body_is_filled():
    """No polarized flanks at all (a lamp beside the camera) on a grey body: the blob is strong
    and white enough to be a highlight by itself, and its diffuse light is the rim's."""
    cube, body, spec = _core_scene([0.35, 0.35, 0.35])
    s0 = body + spec[..., None] * WHITE
    noise = np.random.default_rng(0).normal(0, 0.002, cube.shape).astype(np.float32)
    cube = _cube(s0, body * 0.01, 0 * body) + noise
    out = separate(cube, WHITE, core_radius=8 * REFERENCE_WIDTH_PX / cube.shape[1])
    share = spec * WHITE.sum() / s0.sum(-1)
    core = share > 0.10
    assert core.sum() > 60
    err = np.abs(out.diffuse - body).sum(-1) / body.sum(-1)
    assert np.mean(err[core] <= 0.10) >= 0.8
    assert np.median(err[share < 1e-4]) < 0.01  # nothing invented around it


def _veiled_disc(h=64, w=96, seed=3):
    """A chromatic disc (shaded) under a veil: the room mirrored by a glossy surface, zero where
    it faces the camera and 40 % of the diffuse light at its rim, polarized (DoLP 0.5)
    perpendicular to the weak diffuse polarization."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.clip(np.hypot(yy - h / 2, xx - w / 2) / 30, 0, 1)
    body = np.asarray([0.55, 0.30, 0.12]) * WHITE * (1 - 0.3 * r**2)[..., None]
    veil = 0.4 * body.mean(-1) / WHITE.mean() * r**2  # illuminant units
    s0 = body + veil[..., None] * WHITE
    pol = body * 0.02 * r[..., None] - (veil * 0.5)[..., None] * WHITE
    cube = _cube(s0, pol, 0 * pol) + rng.normal(0, 0.002, (h, w, 3, 4)).astype(np.float32)
    return cube, body, veil * WHITE.sum() / s0.sum(-1)


def test_a_veil_on_a_chromatic_body_is_removed():
    cube, body, share = _veiled_disc()
    radius = 40 * REFERENCE_WIDTH_PX / cube.shape[1]  # sizes are in reference-width pixels
    out = separate(cube, WHITE, veil_radius=radius)
    veiled = share > 0.10
    assert veiled.sum() > 2000
    err = np.abs(out.diffuse - body).sum(-1) / body.sum(-1)
    assert np.mean(err[veiled] <= 0.10) >= 0.8
    assert np.median(err[share < 0.01]) < 0.015  # the unveiled centre is kept
    # the polarization alone removes only part of it (the veil is half polarized)
    alone = separate(cube, WHITE, veil_radius=0)
    err0 = np.abs(alone.diffuse - body).sum(-1) / body.sum(-1)
    assert np.mean(err0[veiled] <= 0.10) < 0.2


def test_a_paler_material_of_the_same_hue_keeps_its_whiteness():
    """A saturated and a pale stripe of the same hue, both with a 15 % polarized sheen: the
    pale one must not take the saturated one's whiteness (that would remove half its light)."""
    rng = np.random.default_rng(4)
    h, w = 64, 96
    xx = np.arange(w)[None, :].repeat(h, 0)
    sat = np.asarray([0.55, 0.30, 0.12])
    pale = 0.4 * sat + 0.6 * sat.mean()
    body = np.where((xx < w // 2)[..., None], sat, pale) * WHITE
    sheen = 0.15 * body.mean(-1) / WHITE.mean()
    s0 = body + sheen[..., None] * WHITE
    pol = body * 0.01 - (sheen * 0.6)[..., None] * WHITE
    cube = _cube(s0, pol, 0 * pol) + rng.normal(0, 0.002, (h, w, 3, 4)).astype(np.float32)
    out = separate(cube, WHITE, veil_radius=40 * REFERENCE_WIDTH_PX / w)
    err = np.abs(out.diffuse - body).sum(-1) / body.sum(-1)
    pale_px = err[:, w // 2 + 4 :]
    assert np.median(pale_px) < 0.10  # at most the sheen left in (0.16 with its whiteness lost)
    assert pale_px.max() < 0.2
    assert (out.diffuse <= 0.5 * cube.sum(-1) + 1e-6).all()


def test_noisy_matte_wall_keeps_zero_specular():
    """A grey matte wall (the case B cannot be measured on) with shot-like noise (2 % per
    polarizer channel): no speckles.  The reference width, so the sizes are the product's."""
    rng = np.random.default_rng(7)
    h, w = 96, REFERENCE_WIDTH_PX
    body = np.broadcast_to(0.3 * WHITE, (h, w, 3)).astype(np.float64)
    pol = body * 0.01
    cube = _cube(body, pol, 0 * pol)
    cube = cube + rng.normal(0, 1, cube.shape).astype(np.float32) * np.sqrt(1e-5 + 2e-4 * cube)
    out = separate(cube, WHITE)
    share = out.specular * WHITE.mean() / body.mean(-1)
    assert np.mean(share > 0.02) < 0.002  # fewer than 0.2 % of the pixels carry a highlight
    assert np.abs(out.diffuse.mean((0, 1)) / body[0, 0] - 1).max() < 0.01


def test_a_whiter_texture_blob_is_not_a_highlight():
    """A brighter, whiter blob of another material (not the rim's colour plus white) is kept."""
    h, w = 64, 96
    yy, xx = np.mgrid[0:h, 0:w]
    blob = ((yy - 32) ** 2 + (xx - 48) ** 2) <= 16
    body = np.where(blob[..., None], [0.30, 0.60, 0.50], [0.55, 0.30, 0.12]) * WHITE
    cube = _cube(body, body * 0.01, 0 * body)
    out = separate(cube, WHITE, core_radius=8 * REFERENCE_WIDTH_PX / w)
    np.testing.assert_allclose(out.diffuse[blob], body[blob], rtol=0.02)
    assert np.all(out.specular[blob] == 0)


def test_nan_pixels_stay_nan_and_bad_illuminant_is_refused():
    body, theta, phi = _scene(h=16, w=32)
    cube = _cube(body, 0 * body, 0 * body)
    cube[3, 4] = np.nan
    out = separate(cube, WHITE)
    assert np.isnan(out.diffuse[3, 4]).all() and np.isnan(out.specular[3, 4])
    assert np.isfinite(out.diffuse[5, 5]).all()
    with pytest.raises(ValueError, match="positive"):
        separate(cube, np.array([1.0, 0.0, 1.0]))


def _published_db(root, bg_cube, y_cube, norm):
    """A one-scene database in the published layout: Data/{bg,y}_toy.tif (float32 per-angle RGB
    pages = norm x intensity) and synthetic Misc files."""
    import colour
    import scipy.io
    import tifffile

    (root / "Data").mkdir(parents=True)
    for cam, cube, k in (("bg", bg_cube, 0), ("y", y_cube, 3)):
        pages = np.moveaxis(cube, -1, 0) * norm[k : k + 3]  # (4, H, W, 3)
        tifffile.imwrite(
            root / "Data" / f"{cam}_toy.tif", pages.astype(np.float32), photometric="rgb"
        )
    misc = root / "Misc"
    misc.mkdir()
    rng = np.random.default_rng(5)
    m_s = rng.normal(0.1, 0.05, (36, 6))
    scipy.io.savemat(misc / "M_s.mat", {"M_s": m_s})
    scipy.io.savemat(misc / "norm_factors.mat", {"norm_factors": norm.reshape(1, 6)})
    wl = np.arange(360, 831, 5)
    cmf = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"][wl]
    np.savetxt(misc / "ciexyz31.csv", np.column_stack([wl, cmf]), delimiter=",", fmt="%.12g")
    return m_s


def test_published_mode_writes_the_separation_products(tmp_path):
    import cv2
    import xarray as xr

    from spectropol import products
    from spectropol.io import published as pub

    white = np.ones(3, np.float32)  # the norm factors white-balance the published pages
    cubes, truth = [], []
    for seed in (2, 3):
        body, theta, phi = _scene(h=40, w=48, seed=seed)
        body = body / WHITE  # white-balanced body colours
        h, w = theta.shape
        yy, xx = np.mgrid[0:h, 0:w]
        spec = 0.5 * body.mean(-1) * np.exp(-((yy - 20) ** 2 + (xx % 16 - 8) ** 2) / 30)
        spec[:, :16] = 0  # the first stripe is matte
        rho_d = diffuse_dolp(np.cos(theta), 1.5)
        rs, rp = fresnel(np.cos(theta), 1.5)
        rho_s = (rs - rp) / (rs + rp) * 0.6
        s0 = body + spec[..., None] * white
        pol = body * rho_d[..., None] - (spec * rho_s)[..., None] * white
        cubes.append(_cube(s0, pol * np.cos(2 * phi), pol * np.sin(2 * phi)))
        truth.append((body, spec))
    norm = np.array([0.3, 0.5, 0.4, 0.45, 0.35, 0.25])
    db = tmp_path / "db"
    m_s = _published_db(db, cubes[0], cubes[1], norm)
    misc = {k: str(v) for k, v in pub.misc_paths(db).items()}
    inputs = {cam: str(pub.data_path(db, cam, "toy")) for cam in ("bg", "y")} | misc
    outputs = products.product_paths("toy", tmp_path / "products")
    products.build_scene_products(inputs, outputs, {"tile_rows": 16}, "published", "toy")

    st = xr.open_zarr(outputs["stokes"])
    diffuse = st["diffuse"].transpose("y", "x", "channel").values
    body = np.concatenate([truth[0][0], truth[1][0]], axis=-1)
    spec = np.stack([truth[0][1], truth[1][1]], axis=-1)
    s0 = st["S0"].transpose("y", "x", "channel").values
    matte = (spec == 0).all(-1)
    np.testing.assert_allclose(diffuse[matte], s0[matte], rtol=1e-5)  # matte left unchanged
    lit = (spec.sum(-1) / body.mean(-1) / 2) > 0.2
    err_d = np.abs(diffuse[lit] - body[lit]).sum(-1) / body[lit].sum(-1)
    err_i = np.abs(s0[lit] - body[lit]).sum(-1) / body[lit].sum(-1)
    assert np.median(err_d) < 0.3 * np.median(err_i)
    assert st["specular"].dims == ("camera", "y", "x")
    assert list(st["camera"].values) == ["bg", "y"]
    # published mode's default stores no cube (storage.published_reflectance_sources: [])
    assert "reflectance" not in xr.open_zarr(outputs["reflectance"]).data_vars
    refl = open_reflectance(Path(outputs["reflectance"]).parent)  # I, U, D: M x stokes.zarr
    assert not refl["stored"].values.any()
    assert list(refl["source"].values) == ["I", "U", "D"]
    r_d = refl.sel(source="D").transpose("y", "x", "wavelength").values
    np.testing.assert_allclose(r_d, diffuse @ m_s.T, rtol=1e-4, atol=1e-6)
    for key in ("srgb_diffuse", "specular"):
        img = cv2.imread(outputs[key])
        assert img.shape == (40, 48, 3)
    spec_img = cv2.imread(outputs["specular"])[..., 0]
    assert spec_img[lit].mean() > spec_img[matte].mean() + 20  # highlights are bright there
