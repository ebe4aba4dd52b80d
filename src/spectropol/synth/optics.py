"""Camera optics: OpenCV-model projection, per-pixel rays, vignetting.

Projection follows OpenCV exactly (``cv2.projectPoints`` with D = k1, k2, p1, p2, k3), so a 3-D
point lands where OpenCV predicts from the true K, D, R, T.  Rays are the inverse: pixel
coordinates (pixel centres at integers, u = column) are undistorted by fixed-point iteration
(converges to < 1e-6 px for the rig's mild distortion) and normalised.

Vignetting = natural ``cos^4`` fall-off of the field angle times a mechanical term
``1 - s * r^2`` (r = radius from a slightly decentred point, 1 at the frame corner).
"""

from __future__ import annotations

import functools

import numpy as np

from .rig import Camera

NODE_STEP = 8
"""Pixel spacing of the exact undistortion nodes of ``camera_rays``."""


def distort(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Apply OpenCV distortion to normalised coordinates (n, 2)."""
    k1, k2, p1, p2, k3 = (float(v) for v in d[:5])
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=1)


def undistort(xy_d: np.ndarray, d: np.ndarray, iterations: int = 12) -> np.ndarray:
    """Invert ``distort`` by fixed-point iteration (n, 2) -> (n, 2)."""
    k1, k2, p1, p2, k3 = (float(v) for v in d[:5])
    xd, yd = xy_d[:, 0], xy_d[:, 1]
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xd - dx) / radial
        y = (yd - dy) / radial
    return np.stack([x, y], axis=1)


def world_to_camera(cam: Camera, p: np.ndarray) -> np.ndarray:
    """World points (n, 3) -> camera coordinates (n, 3)."""
    return p @ cam.R_world.T + cam.t_world


def project(cam: Camera, p_world: np.ndarray) -> np.ndarray:
    """Pixel coordinates (n, 2) (u = column, v = row) of world points, OpenCV model."""
    pc = world_to_camera(cam, np.asarray(p_world, dtype=np.float64))
    xy = pc[:, :2] / pc[:, 2:3]
    xy_d = distort(xy, cam.D)
    k = cam.K
    u = k[0, 0] * xy_d[:, 0] + k[0, 1] * xy_d[:, 1] + k[0, 2]
    v = k[1, 1] * xy_d[:, 1] + k[1, 2]
    return np.stack([u, v], axis=1)


def project_fast(cam: Camera, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``project`` for many world points (3, n) in float32 (error < 1e-3 px): u, v each (n,)."""
    r = cam.R_world.astype(np.float32)
    t = cam.t_world.astype(np.float32)
    pc = [r[i, 0] * p[0] + r[i, 1] * p[1] + r[i, 2] * p[2] + t[i] for i in range(3)]
    x, y = pc[0] / pc[2], pc[1] / pc[2]
    k1, k2, p1, p2, k3 = (float(v) for v in cam.D[:5])
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    fx, s, cx, fy, cy = (float(cam.K[i, j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2)))
    return fx * xd + s * yd + cx, fy * yd + cy


def sample_positions(n: int, supersample: int = 1) -> np.ndarray:
    """Pixel coordinates of ``s`` samples per pixel along an axis of ``n`` pixels, (n*s,)."""
    offs = (np.arange(supersample) + 0.5) / supersample - 0.5
    return (np.arange(n)[:, None] + offs[None, :]).ravel()


def _node_rays(cam: Camera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Exact undistorted normalised (x, y) on the grid u x v, shape (2, len(v), len(u))."""
    uu, vv = np.meshgrid(u, v)
    k = cam.K
    y = (vv - k[1, 2]) / k[1, 1]
    x = (uu - k[0, 2] - k[0, 1] * y) / k[0, 0]
    xy = undistort(np.stack([x.ravel(), y.ravel()], axis=1), cam.D)
    return xy.T.reshape(2, *uu.shape)


def _lerp_weights(pos: np.ndarray, start: float, step: int) -> tuple[np.ndarray, np.ndarray]:
    f = (pos - start) / step
    i0 = np.floor(f).astype(np.int64)
    return i0, (f - i0).astype(np.float64)


@functools.lru_cache(maxsize=4)
def camera_rays(cam: Camera, supersample: int = 1) -> np.ndarray:
    """Unit ray directions in camera coordinates, (3, H*s, W*s) float32 (cached, read-only).

    The undistortion is exact on nodes every ``NODE_STEP`` pixels and bilinear in between
    (the map is a smooth polynomial: the interpolation error is < 1e-3 px).
    """
    w, h = cam.image_size
    step = NODE_STEP
    un = np.arange(-1.0, w + step, step)
    vn = np.arange(-1.0, h + step, step)
    nodes = _node_rays(cam, un, vn)
    iu, fu = _lerp_weights(sample_positions(w, supersample), -1.0, step)
    iv, fv = _lerp_weights(sample_positions(h, supersample), -1.0, step)
    out = np.empty((3, len(iv), len(iu)), np.float32)
    for c in range(2):
        rows = nodes[c][:, iu] * (1 - fu) + nodes[c][:, iu + 1] * fu  # along x, on node rows
        out[c] = rows[iv] * (1 - fv)[:, None] + rows[iv + 1] * fv[:, None]
    norm = np.sqrt(out[0] * out[0] + out[1] * out[1] + np.float32(1.0))
    out[0] /= norm
    out[1] /= norm
    np.divide(np.float32(1.0), norm, out=out[2])
    out.flags.writeable = False
    return out


def vignetting(cam: Camera) -> np.ndarray:
    """Relative illumination (H, W) float32, 1 at the optical axis."""
    dz = camera_rays(cam, 1)[2]
    w, h = cam.image_size
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    cu = cam.K[0, 2] + cam.vignetting_centre[0] * w
    cv = cam.K[1, 2] + cam.vignetting_centre[1] * h
    r2 = ((u - cu) ** 2 + (v - cv) ** 2) / (0.25 * (w * w + h * h))
    return (dz**4 * (1.0 - cam.vignetting_strength * r2)).astype(np.float32)
