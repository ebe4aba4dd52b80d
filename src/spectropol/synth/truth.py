"""Ground truth of a synthetic session, as labelled xarray datasets in the left camera's grid.

Per chart / scene capture (``<truth>/<kind>/<name>.zarr``), on the left camera's raw pixel
grid (y = row, x = column):

* ``depth_mm`` - z (left camera frame) of the surface seen by each pixel centre, NaN if none;
* ``right_x``, ``right_y`` - where that surface point lands in the right camera's raw frame
  (px, OpenCV projection with the true K, D, R, T); with ``depth_mm`` this gives the disparity
  under any rectification (see ``rectified_disparity``);
* ``occluded`` - True where the point is not visible in the right camera (hidden, outside its
  frame, or no surface);
* ``material_a``, ``material_b``, ``mix`` + ``reflectance`` (material, wavelength): the pixel's
  reflectance is ``(1 - mix) * R[a] + mix * R[b]`` (``truth_reflectance``);
* ``stokes`` (component = S0 S1 S2, channel, y, x; 12 mantissa bits) - incident Stokes of
  the six channels R_bg..B_y in full-scale units (after the lens PSF, before vignetting and
  polarizers): the left camera's from its own render, the right camera's as the light the
  right camera receives from the same surface point (its view direction, its polarizer
  frame), on the left grid;
* ``diffuse`` (channel, y, x; 12 mantissa bits, when rendered with the diffuse planes) - the
  diffuse (body) part of ``stokes`` S0 per channel, same units; the rest of S0 is specular
  (illuminant-coloured).  The true diffuse reflectance of a pixel is ``truth_reflectance``
  (the materials are diffuse reflectances), and its specular share is
  ``1 - diffuse / S0`` (``specular_share``);
* charts: ``patch_u``, ``patch_v`` (patch) true centres in left raw pixels, ``patch_reflectance``.

``rig.json`` / ``rig.zarr`` hold the rig (K, D, R, T, responses, vignetting, sensor constants).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from ..core.constants import CAMERA_FILTERS, CHANNELS, COLOURS, WAVELENGTHS_NM
from .captures import Capture
from .materials import library
from .optics import project, project_fast
from .render import camera_vignetting, cast
from .rig import Rig
from .sensor import fixed_pattern
from .spectra import FINE_NM, filter_transmittance

STOKES = ("S0", "S1", "S2")
ANGLE_CONVENTION = (
    "AoLP and polarizer angles are counter-clockwise from the +x (column) axis of each "
    "camera's image with rows pointing down: I(theta) = 0.5 (S0 + S1 cos 2theta + S2 sin 2theta)"
)


MANTISSA_BITS = 12
"""Stokes truth keeps this many float32 mantissa bits (relative error < 1.3e-4): ~6x smaller."""


def round_mantissa(a: np.ndarray, keep: int = MANTISSA_BITS) -> np.ndarray:
    """Round float32 values to ``keep`` mantissa bits (so they compress well), in place."""
    drop = 23 - keep
    u = a.view(np.uint32)
    u += np.uint32(1 << (drop - 1))
    u &= np.uint32((0xFFFFFFFF << drop) & 0xFFFFFFFF)
    return a


def _coarse(values: np.ndarray) -> np.ndarray:
    """Values on FINE_NM -> WAVELENGTHS_NM (the 10 nm samples)."""
    return np.stack([np.interp(WAVELENGTHS_NM, FINE_NM, v) for v in np.atleast_2d(values)])


def material_reflectance(capture: Capture) -> np.ndarray:
    """Reflectances (n_materials, 36) of a capture's materials on WAVELENGTHS_NM (the table
    that ``material_a`` / ``material_b`` index)."""
    return _coarse(capture.reflectance)


def visibility(
    rig: Rig, points: np.ndarray, capture: Capture
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Right-camera pixel (x, y) of world points (3, H, W) and visibility from the right."""
    right = rig.cameras[rig.right]
    h, w = points.shape[1:]
    flat = points.reshape(3, -1)
    ok = np.isfinite(flat[0])
    rx = np.full(h * w, np.nan, np.float32)
    ry = np.full(h * w, np.nan, np.float32)
    seen = np.zeros(h * w, bool)
    idx = np.flatnonzero(ok)
    if len(idx):
        pts = flat[:, idx]
        u, v = project_fast(right, pts)
        rx[idx], ry[idx] = u, v
        rw, rh = right.image_size
        inside = (u >= -0.5) & (u <= rw - 0.5) & (v >= -0.5) & (v <= rh - 0.5)
        origin = right.centre.astype(np.float32)
        vec = pts - origin[:, None]
        dist = np.sqrt(np.sum(vec * vec, axis=0))
        t, _ = cast(capture.primitives, origin, vec / dist)
        seen[idx] = inside & (t >= dist * np.float32(1 - 1e-5) - np.float32(0.05))
    return rx.reshape(h, w), ry.reshape(h, w), seen.reshape(h, w)


def capture_truth(
    rig: Rig,
    capture: Capture,
    planes: dict[str, np.ndarray],
    depth: np.ndarray,
    hits: dict[str, np.ndarray],
) -> xr.Dataset:
    """Truth dataset of one capture; ``planes[camera]`` = (3, 3, H, W) Stokes on the left grid."""
    h, w = depth.shape
    rx, ry, seen = visibility(rig, hits["p"], capture)
    stokes = np.empty((3, len(CHANNELS), h, w), np.float32)
    for ci, ch in enumerate(CHANNELS):
        colour, cam = ch.split("_")
        stokes[:, ci] = planes[cam][COLOURS.index(colour)]
    round_mantissa(stokes)
    extra = {}
    if "diffuse" in hits:  # render_stokes(..., diffuse=True): one (3, H, W) per camera
        diffuse = np.empty((len(CHANNELS), h, w), np.float32)
        for ci, ch in enumerate(CHANNELS):
            colour, cam = ch.split("_")
            diffuse[ci] = hits["diffuse"][cam][COLOURS.index(colour)]
        extra["diffuse"] = (
            ("channel", "y", "x"),
            round_mantissa(diffuse),
            {"units": "full scale", "long_name": "diffuse part of S0 (incident, per channel)"},
        )
    lib = library()
    refl = _coarse(np.stack([lib[m] for m in capture.materials]))
    yx = ("y", "x")
    ds = xr.Dataset(
        {
            "depth_mm": (yx, depth, {"units": "mm", "long_name": "z in the left camera frame"}),
            "right_x": (yx, rx, {"units": "px", "long_name": "column in the right raw frame"}),
            "right_y": (yx, ry, {"units": "px", "long_name": "row in the right raw frame"}),
            "occluded": (yx, ~seen, {"long_name": "not visible in the right camera"}),
            "material_a": (yx, hits["mat_a"], {"long_name": "index into material (-1 = none)"}),
            "material_b": (yx, hits["mat_b"], {"long_name": "index into material (-1 = none)"}),
            "mix": (yx, hits["mix"], {"long_name": "weight of material_b"}),
            "reflectance": (("material", "wavelength"), refl.astype(np.float32), {"units": "1"}),
            "stokes": (
                ("component", "channel", "y", "x"),
                stokes,
                {
                    "units": "full scale",
                    "convention": ANGLE_CONVENTION,
                    "precision": f"float32 rounded to {MANTISSA_BITS} mantissa bits",
                },
            ),
            **extra,
        },
        coords={
            "y": np.arange(h),
            "x": np.arange(w),
            "channel": np.array(CHANNELS, dtype=object),
            "component": np.array(STOKES, dtype=object),
            "material": np.array(capture.materials, dtype=object),
            "wavelength": ("wavelength", WAVELENGTHS_NM, {"units": "nm"}),
        },
        attrs={
            "kind": capture.kind,
            "name": capture.name,
            "camera_grid": rig.left,
            "left": rig.left,
            "right": rig.right,
            "stokes_note": "incident light after the lens PSF, before vignetting and polarizers",
            **{k: v for k, v in capture.info.items() if isinstance(v, (str, int, float))},
        },
    )
    if capture.kind == "charts":
        names = capture.info["patch_names"]
        uv = project(rig.cameras[rig.left], capture.info["patch_centres_world_mm"])
        prefl = _coarse(np.stack([lib[m] for m in capture.info["patch_materials"]]))
        ds = ds.assign_coords(patch=np.array(names, dtype=object))
        ds["patch_u"] = ("patch", uv[:, 0], {"units": "px", "long_name": "left raw column"})
        ds["patch_v"] = ("patch", uv[:, 1], {"units": "px", "long_name": "left raw row"})
        ds["patch_reflectance"] = (("patch", "wavelength"), prefl.astype(np.float32))
        ds.attrs["patch_mm"] = float(capture.info["patch_mm"])
    return ds


def truth_reflectance(ds: xr.Dataset, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """True reflectance (n, 36) at left pixels (rows, cols); NaN where no surface."""
    a = ds["material_a"].values[rows, cols]
    b = ds["material_b"].values[rows, cols]
    m = ds["mix"].values[rows, cols][:, None]
    table = ds["reflectance"].values
    out = (1 - m) * table[np.maximum(a, 0)] + m * table[np.maximum(b, 0)]
    out[a < 0] = np.nan
    return out


def specular_share(ds: xr.Dataset, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """True specular share of S0 (n,) summed over the six channels at left pixels (rows, cols).

    Needs the ``diffuse`` variable; NaN where the summed S0 is not positive.
    """
    s0 = ds["stokes"].values[0][:, rows, cols].sum(axis=0)
    dif = ds["diffuse"].values[:, rows, cols].sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(s0 > 0, 1.0 - dif / s0, np.nan)


def rectified_disparity(
    ds: xr.Dataset, k_left: np.ndarray, d_left: np.ndarray, r1: np.ndarray, p1: np.ndarray,
    p2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """True rectified-left position (x, y) and disparity of each left raw pixel (H, W) each.

    ``r1``, ``p1``, ``p2`` as from ``cv2.stereoRectify``; disparity = x_left - x_right in
    rectified pixels (positive), NaN where there is no surface.
    """
    import cv2

    h, w = ds.sizes["y"], ds.sizes["x"]
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    pts = np.stack([uu.ravel(), vv.ravel()], axis=1).reshape(-1, 1, 2)
    norm = cv2.undistortPointsIter(
        pts,
        k_left,
        d_left,
        None,
        None,
        (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12),
    ).reshape(-1, 2)
    z = ds["depth_mm"].values.ravel().astype(np.float64)
    xyz = np.stack([norm[:, 0] * z, norm[:, 1] * z, z], axis=1) @ np.asarray(r1).T
    zr = xyz[:, 2]
    xl = p1[0, 0] * xyz[:, 0] / zr + p1[0, 2]
    yl = p1[1, 1] * xyz[:, 1] / zr + p1[1, 2]
    xr_ = (p2[0, 0] * xyz[:, 0] + p2[0, 3]) / zr + p2[0, 2]
    return xl.reshape(h, w), yl.reshape(h, w), (xl - xr_).reshape(h, w)


def rig_json(rig: Rig) -> dict[str, Any]:
    """Rig parameters as plain data (rig.json)."""
    cams = {}
    for name, cam in rig.cameras.items():
        fp = fixed_pattern(cam)
        s = cam.sensor
        cams[name] = {
            "filter": cam.filter,
            "K": cam.K,
            "D": cam.D,
            "R_world": cam.R_world,
            "t_world_mm": cam.t_world,
            "centre_mm": cam.centre,
            "exposure": cam.exposure,
            "vignetting_strength": cam.vignetting_strength,
            "vignetting_centre": list(cam.vignetting_centre),
            "sensor": {
                "bit_depth": s.bit_depth,
                "full_well_e": s.full_well_e,
                "gain_e_per_dn": s.gain_e_per_dn,
                "read_noise_e": s.read_noise_e,
                "dark_offset_dn": s.dark_offset_dn,
                "dsnu_dn": s.dsnu_dn,
                "column_fpn_dn": s.column_fpn_dn,
                "prnu": s.prnu,
                "hot_pixels_rc": np.stack([fp.hot_rows, fp.hot_cols], axis=1),
                "hot_pixels_dn": fp.hot_dn,
            },
        }
    return {
        "left": rig.left,
        "right": rig.right,
        "image_size": list(rig.image_size),
        "size": rig.size,
        "seed": rig.seed,
        "R": rig.R,
        "T": rig.T,
        "T_units": "mm",
        "convention": "OpenCV: x_right = R x_left + T; world frame = left camera frame",
        "cameras": cams,
        "illuminant": rig.illuminant,
        "extinction_ratio": rig.extinction_ratio,
        "eta": rig.eta,
        "polarization_convention": ANGLE_CONVENTION,
        "lights": [{"position_mm": li.position, "power": li.power} for li in rig.lights],
        "ambient": rig.ambient,
        "psf_sigma_um": rig.psf_sigma_um,
        "pixel_um": rig.pixel_um,
        "supersample": rig.supersample,
        "bit_depth": rig.bit_depth,
        "layout": rig.layout,
    }


def rig_dataset(rig: Rig) -> xr.Dataset:
    """Spectral responses, filters, QE, illuminant and vignetting maps (rig.zarr)."""
    names = list(rig.cameras)
    w, h = rig.image_size
    resp = np.stack([rig.cameras[n].response for n in names])
    resp_fine = np.stack([rig.cameras[n].response_fine for n in names])
    filters = np.stack([filter_transmittance(CAMERA_FILTERS[n]) for n in names])
    vig = np.stack([camera_vignetting(rig.cameras[n]) for n in names])
    cam_coord = np.array(names, dtype=object)
    colours = np.array(COLOURS, dtype=object)
    return xr.Dataset(
        {
            "response": (
                ("camera", "colour", "wavelength"),
                resp,
                {"units": "full scale per unit reflectance", "note": "S0 = response @ r"},
            ),
            "response_fine": (("camera", "colour", "wavelength_fine"), resp_fine),
            "filter_transmittance": (("camera", "wavelength_fine"), filters),
            "qe": (("colour", "wavelength_fine"), rig.qe),
            "illuminant": (("wavelength_fine",), rig.illuminant_spd, {"name": rig.illuminant}),
            "vignetting": (("camera", "y", "x"), vig),
        },
        coords={
            "camera": cam_coord,
            "colour": colours,
            "wavelength": ("wavelength", WAVELENGTHS_NM, {"units": "nm"}),
            "wavelength_fine": ("wavelength_fine", FINE_NM, {"units": "nm"}),
            "y": np.arange(h),
            "x": np.arange(w),
        },
        attrs={"left": rig.left, "right": rig.right},
    )
