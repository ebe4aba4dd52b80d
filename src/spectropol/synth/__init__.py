"""The physically based synthetic two-camera CPFA rig.

``make_rig`` builds the rig (geometry, spectral responses, lighting, sensor), ``make_capture``
the 3-D content of one frame set, ``render_capture`` renders it through one camera, and
``simulate_session`` writes a whole raw session in the contract layout plus its ground truth,
piece by piece (``simulate_rig``, ``simulate_flat``, ``simulate_checkerboard``,
``simulate_capture``, ``merge_checkerboard_truth``; one workflow job each).
"""

from .captures import Capture, make_capture, scene_recipe
from .plan import SIZES, scene_names, session_plan
from .render import Rendered, render_capture
from .rig import Camera, Rig, make_rig
from .session import (
    merge_checkerboard_truth,
    rig_config,
    simulate_capture,
    simulate_checkerboard,
    simulate_flat,
    simulate_rig,
    simulate_session,
)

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
