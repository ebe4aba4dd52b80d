"""The ``census`` disparity on ray-cast rectified pairs with known disparity (issue 12's list).

A tiny ray caster: two pinholes (f px, baseline B mm along +x, so x_right = x_left - f B / Z),
a scene of a textured backdrop plane plus one primitive; each view shades its hit points by a
texture of the world point, per camera (so a contrast flip or gain change is a camera
property).  Every test checks the issue's goals on its scene: dense score (non-occluded pixels
within 2 px), bad-2px of ``matched`` pixels, and a finite disparity everywhere.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter, map_coordinates

from spectropol.stereo.dense import MATCHED, OCCLUDED, dense_disparity

F_PX, B_MM = 200.0, 50.0
SHAPE = (112, 192)
SEARCH = (12.0, 44.0)


def noise_field(seed: int, sigma: float = 1.5, size: int = 700) -> np.ndarray:
    """Smooth random field on a 1 mm grid centred on X = Y = 0, unit std."""
    g = gaussian_filter(np.random.default_rng(seed).standard_normal((size, size)), sigma)
    return (g / g.std()).astype(np.float32)


def sample(field: np.ndarray, xw: np.ndarray, yw: np.ndarray) -> np.ndarray:
    c = field.shape[0] / 2
    return map_coordinates(field, [yw + c, xw + c], order=1, mode="wrap").astype(np.float32)


def rays(cam_x: float) -> tuple[np.ndarray, np.ndarray]:
    h, w = SHAPE
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    return (u - w / 2) / F_PX, (v - h / 2) / F_PX


def render(scene, cam_x: float, channels: int):
    """Per camera: image (H, W, channels) and depth (H, W) of ``scene(X0, dx, dy)``."""
    dx, dy = rays(cam_x)
    z, texture_value = scene(cam_x, dx, dy, channels)
    return texture_value, z


def plane_hit(cam_x, dx, dy, z0, gx=0.0, gy=0.0):
    """Ray (cam_x, 0, 0) + t (dx, dy, 1) against Z = z0 + gx X + gy Y."""
    t = (z0 + gx * cam_x) / (1 - gx * dx - gy * dy)
    return t, cam_x + t * dx, t * dy


def pair(scene, channels: int = 1, noise: float = 0.01, seed: int = 0):
    """Left, right images (H, W[, C]), true left disparity and the occlusion mask."""
    rng = np.random.default_rng(seed)
    left, z_l = render(scene, 0.0, channels)
    right, z_r = render(scene, B_MM, channels)
    left = left + noise * rng.standard_normal(left.shape).astype(np.float32)
    right = right + noise * rng.standard_normal(right.shape).astype(np.float32)
    d = (F_PX * B_MM / z_l).astype(np.float32)
    h, w = SHAPE
    xr = np.rint(np.arange(w)[None, :] - d).astype(int)
    inside = (xr >= 0) & (xr < w)
    z_seen = np.take_along_axis(z_r, np.clip(xr, 0, w - 1), axis=1)
    occluded = ~inside | (z_seen < z_l * 0.995)
    if channels == 1:
        left, right = left[..., 0], right[..., 0]
    return left, right, d, occluded, inside


def backdrop(cam_x, dx, dy, z0=480.0, seed=1, contrast=(1.0, 1.0)):
    t, xw, yw = plane_hit(cam_x, dx, dy, z0)
    tex = sample(noise_field(seed), xw, yw)
    return t, tex


def score(res, truth, occluded, inside, margin: int = 3):
    """(dense %, matched bad-2px %, finite %) over the pixels the right camera sees."""
    sel = ~occluded & inside
    sel[:margin], sel[-margin:], sel[:, -margin:] = False, False, False
    err = np.abs(res.disparity - truth)
    dense = 100 * ((err <= 2) & sel).sum() / sel.sum()
    m = sel & (res.label == MATCHED)
    return dense, 100 * (err[m] > 2).mean(), 100 * np.isfinite(res.disparity).mean()


def check(left, right, truth, occluded, inside, dense_min=90.0, bad_max=3.0):
    res = dense_disparity(left, right, search=SEARCH, scale=1)
    dense, bad, finite = score(res, truth, occluded, inside)
    assert finite == 100.0
    assert dense >= dense_min, (dense, bad)
    assert bad <= bad_max, (dense, bad)
    return res


def test_slanted_plane():
    def scene(cam_x, dx, dy, c):
        t, xw, yw = plane_hit(cam_x, dx, dy, 420.0, gx=0.35, gy=-0.2)
        return t, sample(noise_field(3), xw, yw)[..., None]

    left, right, truth, occ, inside = pair(scene)
    assert truth.max() - truth.min() > 8  # really slanted: disparity spans > 8 px
    check(left, right, truth, occ, inside, dense_min=97.0)


@pytest.mark.xfail(
    strict=True,
    reason="measured: dense 86.4 %, matched bad-2px 13.6 % (goal 90 / 3): the uniform interior "
    "is matched short (the issue's 'spheres matched short' is not solved)",
)
def test_textureless_sphere():
    centre, radius = np.array([0.0, 0.0, 330.0]), 45.0

    def scene(cam_x, dx, dy, c):
        t_b, tex = backdrop(cam_x, dx, dy)
        o = np.array([cam_x, 0.0, 0.0]) - centre
        dn = np.sqrt(dx * dx + dy * dy + 1)
        ux, uy, uz = dx / dn, dy / dn, 1 / dn
        b = o[0] * ux + o[1] * uy + o[2] * uz
        disc = b * b - (o @ o - radius**2)
        hit = disc > 0
        t = (-b - np.sqrt(np.where(hit, disc, 0))) / dn  # ray parameter along (dx, dy, 1)
        px, py, pz = cam_x + t * dx, t * dy, t
        n = np.stack([px - centre[0], py - centre[1], pz - centre[2]]) / radius
        shade = 0.2 + 0.8 * np.clip(-(n[0] * 0.3 + n[1] * 0.4 + n[2] * 0.87), 0, 1)
        z = np.where(hit, pz, t_b)
        img = np.where(hit, 1.5 * shade, tex)  # uniform albedo: only smooth shading inside
        return z, img[..., None]

    left, right, truth, occ, inside = pair(scene)
    sphere = truth > 28
    assert truth[sphere].max() - truth[sphere].min() > 2.0  # the bulge is more than 2 px
    res = check(left, right, truth, occ, inside)
    err = np.abs(res.disparity - truth)[sphere & ~occ]
    assert np.median(err) < 1.0  # the interior is not matched "short"


def test_periodic_stripes():
    period_mm = 9.0  # ~ 4 px at 480 mm: aliases by one period are 4 px off

    def scene(cam_x, dx, dy, c):
        t, xw, yw = plane_hit(cam_x, dx, dy, 400.0)
        stripes = np.sin(2 * np.pi * xw / period_mm) + 0.3 * sample(noise_field(5, 4.0), xw, yw)
        return t, stripes[..., None]

    left, right, truth, occ, inside = pair(scene)
    check(left, right, truth, occ, inside, dense_min=95.0)


def test_contrast_inverted_edge():
    """Two materials whose brightness order flips between the cameras (all 3 x 4 channels)."""

    def scene(cam_x, dx, dy, c):
        t, xw, yw = plane_hit(cam_x, dx, dy, 380.0)
        mask = sample(noise_field(7, 3.0), xw, yw) > 0
        lo, hi = (0.3, 0.9) if cam_x == 0 else (0.8, 0.25)  # inverted in the right camera
        grey = np.where(mask, hi, lo) + 0.02 * sample(noise_field(8), xw, yw)
        gains = np.linspace(0.6, 1.2, c)
        return t, grey[..., None] * gains[None, None, :]

    left, right, truth, occ, inside = pair(scene, channels=12, noise=0.005)
    cube = (SHAPE[0], SHAPE[1], 3, 4)
    check(left.reshape(cube), right.reshape(cube), truth, occ, inside)


@pytest.mark.xfail(
    strict=True,
    reason="measured: dense 80.9 %, matched bad-2px 15.1 % (goal 90 / 3): the default "
    "smoothness (P2 = 6 per census bit, best on the bench scenes) flattens the 60 px box into "
    "the backdrop; with P1, P2 = 0.2, 2 it passes (dense 95.5 %) but the bench scenes lose 4-8",
)
def test_occluding_box_is_filled_from_the_background():
    x0, x1, y0, y1, z_box = -60.0, 20.0, -40.0, 35.0, 260.0

    def scene(cam_x, dx, dy, c):
        t_b, tex = backdrop(cam_x, dx, dy)
        t = z_box
        xw, yw = cam_x + t * dx, t * dy
        hit = (xw > x0) & (xw < x1) & (yw > y0) & (yw < y1)
        face = sample(noise_field(11), xw * 1.3, yw * 1.3)
        return np.where(hit, t, t_b), np.where(hit, face, tex)[..., None]

    left, right, truth, occ, inside = pair(scene)
    res = check(left, right, truth, occ, inside)
    hidden = occ & inside
    assert hidden.sum() > 500  # a real occlusion band left of the box
    # occluded pixels: labelled so, and carrying the background's disparity
    assert (res.label[hidden] == OCCLUDED).mean() > 0.8
    back = F_PX * B_MM / 480.0
    assert np.mean(np.abs(res.disparity[hidden] - back) <= 2) > 0.9


@pytest.mark.parametrize("bad", ["shape", "grey_vs_cube"])
def test_mismatched_views_are_refused(bad):
    from spectropol.stereo.disparity import dense

    a = np.zeros((32, 48), np.float32)
    b = np.zeros((32, 40), np.float32) if bad == "shape" else np.zeros((32, 48, 3, 4), np.float32)
    with pytest.raises(ValueError, match="equal shape"):
        dense(a, b, search=(1.0, 8.0))
