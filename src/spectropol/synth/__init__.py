"""The physically based synthetic two-camera CPFA rig."""

from .plan import scene_names, session_plan

__all__ = ["scene_names", "session_plan"]
