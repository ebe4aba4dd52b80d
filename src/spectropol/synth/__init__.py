"""The physically based synthetic two-camera CPFA rig.

``make_rig`` builds the rig (geometry, spectral responses, lighting, sensor), ``make_capture``
the 3-D content of one frame set, ``render_capture`` renders it through one camera, and
``simulate_session`` writes a whole raw session in the contract layout plus its ground truth.
"""

from .captures import Capture, make_capture, scene_recipe
from .plan import SIZES, scene_names, session_plan
from .render import Rendered, render_capture
from .rig import Camera, Rig, make_rig
from .session import simulate_session

__all__ = [
    "SIZES",
    "Camera",
    "Capture",
    "Rendered",
    "Rig",
    "make_capture",
    "make_rig",
    "render_capture",
    "scene_names",
    "scene_recipe",
    "session_plan",
    "simulate_session",
]
