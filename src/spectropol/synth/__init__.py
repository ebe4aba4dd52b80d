"""The physically based synthetic two-camera CPFA rig.

``make_rig`` builds the rig (geometry, spectral responses, lighting, sensor), ``make_capture``
the 3-D content of one frame set, ``render_capture`` renders it through one camera, and
``simulate_session`` writes a whole raw session in the contract layout plus its ground truth,
piece by piece (``simulate_rig``, ``simulate_flat``, ``simulate_checkerboard``,
``simulate_capture``, ``merge_checkerboard_truth``; one workflow job each).

The names load on first use (module ``__getattr__``): the workflow's parse imports
``spectropol.synth.plan`` (scene names only), which must not load the renderer, the material
library or colour-science (about 2-7 s of every dry run otherwise).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .captures import Capture, make_capture, scene_recipe
    from .plan import SIZES, rig_config, scene_names, session_plan
    from .render import Rendered, render_capture
    from .rig import Camera, Rig, make_rig
    from .session import (
        merge_checkerboard_truth,
        simulate_capture,
        simulate_checkerboard,
        simulate_flat,
        simulate_rig,
        simulate_session,
    )

_MODULE_OF: dict[str, str] = {
    "Capture": "captures",
    "make_capture": "captures",
    "scene_recipe": "captures",
    "SIZES": "plan",
    "scene_names": "plan",
    "session_plan": "plan",
    "Rendered": "render",
    "render_capture": "render",
    "Camera": "rig",
    "Rig": "rig",
    "make_rig": "rig",
    "merge_checkerboard_truth": "session",
    "rig_config": "plan",
    "simulate_capture": "session",
    "simulate_checkerboard": "session",
    "simulate_flat": "session",
    "simulate_rig": "session",
    "simulate_session": "session",
}
"""Submodule of each public name."""

__all__ = [
    "SIZES",
    "Camera",
    "Capture",
    "Rendered",
    "Rig",
    "make_capture",
    "make_rig",
    "merge_checkerboard_truth",
    "render_capture",
    "rig_config",
    "scene_names",
    "scene_recipe",
    "session_plan",
    "simulate_capture",
    "simulate_checkerboard",
    "simulate_flat",
    "simulate_rig",
    "simulate_session",
]


def __getattr__(name: str) -> Any:
    """The public ``name`` from its submodule, imported on first use."""
    if name in _MODULE_OF:
        return getattr(importlib.import_module(f".{_MODULE_OF[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
