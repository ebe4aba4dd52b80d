"""File-level entry points of the stereo stage (used by the workflow scripts).

``detect_view_files`` turns one checkerboard view's raw frames of both cameras into grey images -
each raw pixel flat-fielded with its own channel's master (``stereo.board_image``: no demosaic;
the master reduced once per camera by ``board_flat``, rule ``board_flatfield``) - and finds the
board's corners, detected at half resolution and refined at full (``find_corners(coarse=True)``;
one job per view: a new view detects only that view); ``calibrate_views`` solves the
calibration from every view's corners; ``calibrate_session`` does both in one process.
``fuse_files`` reads the per-camera cubes and the calibration and fuses one capture.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import InputError
from ..io import read_zarr
from ..io.provenance import flag_attrs, provenance_attrs
from .board import board_from_rig
from .board_image import BOARD_FLAT_VARIABLES, board_flat, board_image
from .calibrate import detect_view, solve
from .params import StereoParams, load_params

if TYPE_CHECKING:
    import xarray as xr

log = logging.getLogger(__name__)

FUSED_VARIABLES = ("intensity", "disparity", "valid")


def read_board_image(frame: str | Path, flat: xr.Dataset) -> np.ndarray:
    """Grey calibration image (H, W) float32 of one raw frame (``board_image.board_image``).

    Parameters
    ----------
    frame : str or pathlib.Path
        The raw frame (TIFF) in DN.
    flat : xarray.Dataset
        The camera's ``board_flat`` (its ``bit_depth`` and frame size are the frame's).

    Returns
    -------
    numpy.ndarray
        (H, W) float32 reflectance relative to the white target, NaN where the master is
        invalid.
    """
    from ..io import read_raw_frame

    raw = read_raw_frame(frame, int(flat.attrs["bit_depth"]), flat["gain"].shape)
    return board_image(raw, flat, str(frame))


def read_board_flat(path: str | Path) -> xr.Dataset:
    """A camera's board flat (rule ``board_flatfield``), validated and loaded."""
    return read_zarr(path, BOARD_FLAT_VARIABLES)


def detect_view_files(
    frames: Mapping[str, str | Path],
    flats: Mapping[str, xr.Dataset],
    rig: Mapping[str, Any],
) -> dict[str, Any]:
    """Corners of one checkerboard view (the ``checkerboard_corners`` rule), JSON-ready.

    Parameters
    ----------
    frames
        The view's raw frame path by camera.
    flats
        Board flat by camera (``board_image.board_flat`` of the camera's flat-field master;
        ``read_board_flat``).
    rig
        Rig facts (``left``, ``right``, ``checkerboard``).

    Returns
    -------
    dict
        ``image_size`` [width, height] px; ``corners`` {camera: [[x, y], ...] px or None
        where the board is not found} (``calibrate.detect_view``); ``frames`` {camera: path}.
    """
    left, right = rig["left"], rig["right"]
    images = {cam: read_board_image(frames[cam], flats[cam]) for cam in (left, right)}
    found = detect_view(
        images[left], images[right], board_from_rig(rig), left=left, right=right, coarse=True
    )
    corners = {
        cam: None if c is None else np.asarray(c, float).round(4).tolist()
        for cam, c in found["corners"].items()
    }
    return {"image_size": found["image_size"], "corners": corners, "frames": dict(frames)}


def calibrate_views(
    views: Mapping[str, Mapping[str, Any]],
    rig: Mapping[str, Any],
    stereo_cfg: Mapping[str, Any],
    folder: str | Path | None = None,
) -> StereoParams:
    """Solve the stereo calibration from every view's :func:`detect_view_files` record.

    Camera roles come from ``rig['left']`` / ``rig['right']``; thresholds from config
    ``stereo`` (``min_views``, ``max_rms_px``, ``rms_policy``); ``folder`` (the checkerboard
    folder) is named in an InputError.
    """
    try:
        params = solve(
            views,
            board_from_rig(rig),
            left=rig["left"],
            right=rig["right"],
            min_views=int(stereo_cfg.get("min_views", 8)),
            max_rms_px=float(stereo_cfg.get("max_rms_px", 0.5)),
            rms_policy=str(stereo_cfg.get("rms_policy", "warn")),
        )
    except InputError as err:  # name the checkerboard folder the views came from
        raise InputError(err.what, path=folder, fix=err.fix) from None
    log.info(
        "stereo RMS %.4f px, baseline %.3f mm, views used %d, skipped %s",
        params.rms,
        params.baseline_mm,
        len(params.extra["views_used"]),
        params.extra["views_skipped"],
    )
    return params


def calibrate_session(
    frames: Mapping[str, Mapping[str, str | Path]],
    flatfields: Mapping[str, str | Path],
    rig: Mapping[str, Any],
    stereo_cfg: Mapping[str, Any],
) -> StereoParams:
    """Calibrate from ``frames[camera][view]`` raw paths and ``flatfields[camera]`` master
    paths in one process: each master reduced once (``board_flat``), :func:`detect_view_files`
    per view, then :func:`calibrate_views`."""
    left, right = rig["left"], rig["right"]
    if sorted(frames[left]) != sorted(frames[right]):
        only = sorted(set(frames[left]) ^ set(frames[right]))
        raise InputError(
            f"checkerboard views {only} exist in one camera only",
            fix="keep the same view names for both cameras",
        )
    flats = {
        cam: board_flat(read_zarr(flatfields[cam], ("dark", "white", "dark_raw", "valid")))
        for cam in (left, right)
    }
    views = {
        v: detect_view_files({c: frames[c][v] for c in (left, right)}, flats, rig)
        for v in sorted(frames[left])
    }
    folder = Path(next(iter(frames[left].values()))).parents[1] if frames[left] else None
    return calibrate_views(views, rig, stereo_cfg, folder)


def fuse_files(
    cubes: Mapping[str, str | Path], stereo_json: str | Path, stereo_cfg: Mapping[str, Any]
) -> xr.Dataset:
    """Fuse the cube stores ``cubes[camera]`` with ``stereo.json`` (config ``stereo``)."""
    from .fuse import fuse  # noqa: PLC0415 - matching loads numba: not for checkerboard jobs

    params = load_params(stereo_json)
    # lazily: fuse reads each array once, in the layout it needs (not a second in-memory copy)
    data = {cam: read_zarr(path, ("intensity", "valid"), load=False) for cam, path in cubes.items()}
    depth = stereo_cfg.get("depth_range_mm", (350.0, 1000.0))
    ds = fuse(data, params, method=stereo_cfg.get("method"), depth_range_mm=tuple(depth))
    ds.attrs["sources"] = {cam: str(path) for cam, path in cubes.items()}
    ds.attrs["stereo_calibration"] = str(stereo_json)
    ds.attrs.update(
        provenance_attrs({"stereo.json": stereo_json}, crop_origin=ds.attrs.get("crop_origin"))
    )
    ds["valid"].attrs.update(flag_attrs("valid", "invalid"))
    ds["angle"].attrs.setdefault("units", "deg")
    return ds


def check_fused(ds: xr.Dataset, path: str | Path) -> None:
    """Raise InputError unless the fused store at ``path`` holds a usable cube."""
    from ..io import validate_zarr

    validate_zarr(path, FUSED_VARIABLES)
    if not bool(np.asarray(ds["valid"]).any()):
        raise InputError(
            "fused cube has no valid pixel",
            path=path,
            fix="check stereo.depth_range_mm and the calibration",
        )
