"""Stereo stage: checkerboard calibration, rectification, disparity and the fused cube.

Public API (usable without Snakemake):

* :func:`calibrate` - rig calibration from checkerboard images of both cameras;
* :func:`rectify` - an image (H, W, ...) of one camera onto the rectified grid;
* :func:`disparity` - ``robust`` (default), ``census`` or ``sgbm`` disparity of a rectified pair;
* :func:`fuse` - the 24-channel cube of a capture;
* :func:`raw_to_fused` - left-camera raw pixel coordinates -> fused-cube coordinates.

Calibration and rectification need only OpenCV and numpy, and are imported with the package.
Matching and fusion (numba kernels, xarray) load on first use of ``disparity``, ``fuse``,
``DEFAULT_METHOD`` or ``METHODS``, so a checkerboard job does not pay for them (issue 16).

``fuse`` and ``disparity`` are both functions of this package and submodules of the same name.
The package attribute is always the function, as with an eager ``from .fuse import fuse``: the
import system's binding of a submodule to its parent is skipped for these two names
(:class:`_StereoPackage`), and the submodules are reached as ``sys.modules`` entries
(``from spectropol.stereo.fuse import ...``).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

from .board import Board, board_from_rig, find_corners
from .calibrate import calibrate, calibrate_corners
from .params import StereoParams, from_rig, load_params
from .rectify import raw_to_fused, rectify, rectify_points, search_range

_LAZY: dict[str, tuple[str, str]] = {
    "DEFAULT_METHOD": ("disparity", "DEFAULT_METHOD"),
    "METHODS": ("disparity", "METHODS"),
    "disparity": ("disparity", "disparity"),
    "fuse": ("fuse", "fuse"),
}
"""Public name -> (submodule, attribute) of what loads on first use."""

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


def __getattr__(name: str) -> Any:
    """Load a matching or fusion name on first use (PEP 562)."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = getattr(importlib.import_module(f"{__name__}.{module}"), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _StereoPackage(types.ModuleType):
    """This package's module type: the names ``fuse`` and ``disparity`` stay the functions."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return  # the import system binding a submodule: the public name is the function
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _StereoPackage
