"""Stereo stage: checkerboard calibration, rectification, disparity and the fused cube.

Public API (usable without Snakemake):

* :func:`calibrate` - rig calibration from checkerboard images of both cameras;
* :func:`rectify` - an image (H, W, ...) of one camera onto the rectified grid;
* :func:`disparity` - ``robust`` (default), ``census`` or ``sgbm`` disparity of a rectified pair;
* :func:`fuse` - the 24-channel cube of a capture;
* :func:`raw_to_fused` - left-camera raw pixel coordinates -> fused-cube coordinates.
"""

from .board import Board, board_from_rig, find_corners
from .calibrate import calibrate, calibrate_corners
from .disparity import DEFAULT_METHOD, METHODS, disparity
from .fuse import fuse
from .params import StereoParams, from_rig, load_params
from .rectify import raw_to_fused, rectify, rectify_points, search_range

__all__ = [
    "DEFAULT_METHOD",
    "METHODS",
    "Board",
    "StereoParams",
    "board_from_rig",
    "calibrate",
    "calibrate_corners",
    "disparity",
    "find_corners",
    "from_rig",
    "fuse",
    "load_params",
    "raw_to_fused",
    "rectify",
    "rectify_points",
    "search_range",
]
