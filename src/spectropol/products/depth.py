"""Depth of a scene from its fused disparity and the stereo calibration, and a coloured point
cloud.

The fused cube's ``disparity`` (px, rectified, ``x_left - x_right``) lives on the rectified-left
grid cropped at ``crop_origin`` = [row, col]. A cube pixel (x, y) is the rectified pixel
(x + col, y + row), so the reprojection matrix of the crop is ``Q @ T`` with T the translation
by the crop origin, and ``cv2.reprojectImageTo3D`` gives points in the *rectified* left camera
frame (mm, as T of the calibration). They are rotated back into the *left camera frame* by
``R1^T`` (``R1`` rotates left camera coordinates into the rectified frame), the frame of the
synthetic truth's ``depth_mm``: ``Z`` is the depth along the left camera's optical axis.

``depth.zarr``: ``X``, ``Y``, ``Z`` (y, x) float32 mm, NaN where the disparity is unknown or not
positive, plus the cube's ``fusion`` label and ``confidence`` when it has them.
``points.ply``: binary little-endian PLY, one vertex per finite point (float32 x, y, z mm;
uint8 red, green, blue from ``srgb.png``), every ``step``-th pixel so that at most
``max_points`` vertices are written.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import xarray as xr

from ..core.errors import InputError
from ..io.atomic import atomic_path
from ..io.zarrio import LENGTH_MM, read_zarr, write_zarr
from ..stereo.params import StereoParams, load_params

MAX_POINTS: int = 1_500_000
"""Most vertices of a point cloud (22 MB); denser scenes are sampled every ``step`` pixels."""

LABEL_VARIABLES: tuple[str, ...] = ("fusion", "confidence")
"""Fused-cube variables carried into depth.zarr when present."""


def crop_q(params: StereoParams, crop_origin: tuple[int, int] | list[int]) -> np.ndarray:
    """Reprojection matrix (4, 4) of cube pixels: ``Q`` after shifting by ``crop_origin``."""
    shift = np.eye(4)
    shift[0, 3] = float(crop_origin[1])
    shift[1, 3] = float(crop_origin[0])
    return np.asarray(params.Q, np.float64) @ shift


def points_from_disparity(
    disparity: np.ndarray,
    params: StereoParams | str | Path,
    crop_origin: tuple[int, int] | list[int] = (0, 0),
) -> np.ndarray:
    """3-D points (h, w, 3) float32 mm in the left camera frame of a cube's disparity.

    Parameters
    ----------
    disparity
        (h, w) px, rectified ``x_left - x_right`` on the cube grid; NaN where unknown.
    params
        Stereo calibration (``stereo.json``).
    crop_origin
        [row, col] of the cube's first pixel in rectified-left px.

    Returns
    -------
    numpy.ndarray
        (h, w, 3) X, Y, Z (mm); NaN where the disparity is not finite or not positive.
    """
    p = load_params(params)
    d = np.asarray(disparity, np.float32)
    good = np.isfinite(d) & (d > 0)
    xyz = cv2.reprojectImageTo3D(np.where(good, d, 1.0).astype(np.float32), crop_q(p, crop_origin))
    r1 = np.asarray(p.R1, np.float32)
    xyz = xyz.reshape(-1, 3) @ r1  # row vectors: (R1^T X)^T = X^T R1
    xyz = xyz.reshape(*d.shape, 3)
    xyz[~good] = np.nan
    return xyz


def depth_dataset(cube: xr.Dataset, params: StereoParams | str | Path) -> xr.Dataset:
    """depth.zarr of a fused cube (module doc): X, Y, Z mm and the fusion label if present."""
    if "disparity" not in cube:
        raise InputError("fused cube has no 'disparity' variable", fix="rerun fuse_capture")
    origin = cube.attrs.get("crop_origin", [0, 0])
    xyz = points_from_disparity(cube["disparity"].values, params, origin)
    frame = "left camera frame (R1^T of the rectified frame), mm"
    data: dict[str, Any] = {
        name: (
            ("y", "x"),
            np.ascontiguousarray(xyz[..., k]),
            {"units": "mm", "long_name": f"{name} in the {frame}"},
        )
        for k, name in enumerate(("X", "Y", "Z"))
    }
    data["Z"][2]["long_name"] = "depth along the left camera's optical axis"
    for name in LABEL_VARIABLES:
        if name in cube:
            data[name] = (("y", "x"), cube[name].values, dict(cube[name].attrs))
    attrs = {
        "crop_origin": [int(v) for v in origin],
        "frame": frame,
        "method": "cv2.reprojectImageTo3D with Q shifted by crop_origin, rotated by R1^T",
    }
    h, w = cube.sizes["y"], cube.sizes["x"]
    coords = {"y": ("y", np.arange(h), {"units": "px"}), "x": ("x", np.arange(w), {"units": "px"})}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def point_step(n_pixels: int, max_points: int = MAX_POINTS) -> int:
    """Sampling step (rows and columns) keeping at most ``max_points`` of ``n_pixels``."""
    return max(1, math.ceil(math.sqrt(n_pixels / max_points)))


def write_ply(path: str | Path, xyz: np.ndarray, rgb: np.ndarray, comment: str = "") -> int:
    """Write a binary little-endian PLY of points (n, 3) mm with colours (n, 3) uint8.

    Returns the number of vertices written.
    """
    xyz = np.asarray(xyz, np.float32).reshape(-1, 3)
    rgb = np.asarray(rgb, np.uint8).reshape(-1, 3)
    vertex = np.empty(
        len(xyz),
        dtype=[
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
        ],
    )
    for k, name in enumerate(("x", "y", "z")):
        vertex[name] = xyz[:, k]
    for k, name in enumerate(("red", "green", "blue")):
        vertex[name] = rgb[:, k]
    lines = ["ply", "format binary_little_endian 1.0"]
    lines += [f"comment {c}" for c in comment.splitlines() if c]
    lines += [f"element vertex {len(vertex)}"]
    lines += [f"property float {n}" for n in ("x", "y", "z")]
    lines += [f"property uchar {n}" for n in ("red", "green", "blue")]
    lines += ["end_header"]
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(("\n".join(lines) + "\n").encode("ascii"))
        fh.write(vertex.tobytes())
    return len(vertex)


def scene_depth(
    cube_path: str | Path,
    stereo_json: str | Path,
    srgb_png: str | Path,
    depth_zarr: str | Path,
    ply_path: str | Path,
    max_points: int = MAX_POINTS,
) -> dict[str, Any]:
    """Write one scene's depth.zarr and points.ply (the ``scene_depth`` rule); a summary.

    The summary: shape, finite fraction, median and 1st/99th percentile of Z (mm), points.
    """
    cube = read_zarr(cube_path, ("disparity",), load=False)
    keep = ["disparity", *[v for v in LABEL_VARIABLES if v in cube]]
    cube = cube[keep].load()
    ds = depth_dataset(cube, stereo_json)
    ds = ds.assign({v: LENGTH_MM.apply(ds[v]) for v in "XYZ"})  # as stored: PLY = zarr
    write_zarr(ds, depth_zarr, chunks={"y": 256})
    srgb = cv2.imread(str(srgb_png), cv2.IMREAD_COLOR)
    if srgb is None:
        raise InputError("sRGB image is missing or unreadable", path=srgb_png, fix="rerun products")
    h, w = cube.sizes["y"], cube.sizes["x"]
    if srgb.shape[:2] != (h, w):
        raise InputError(
            f"sRGB image is {srgb.shape[:2]}, the fused cube {(h, w)}",
            path=srgb_png,
            fix="rebuild the scene's products from this cube",
        )
    step = point_step(h * w, max_points)
    xyz = np.stack([ds[v].values[::step, ::step] for v in ("X", "Y", "Z")], axis=-1)
    rgb = srgb[::step, ::step, ::-1]
    finite = np.isfinite(xyz).all(axis=-1)
    comment = f"spectropol point cloud, mm, left camera frame, every {step} px\nsRGB colours"
    n = write_ply(ply_path, xyz[finite], rgb[finite], comment)
    z = ds["Z"].values
    zf = z[np.isfinite(z)]
    stats = np.percentile(zf, [1, 50, 99]).tolist() if zf.size else [math.nan] * 3
    return {
        "shape": [int(h), int(w)],
        "finite_fraction": float(zf.size / z.size),
        "z_mm_p1_p50_p99": [round(v, 1) for v in stats],
        "points": n,
        "step": step,
    }
