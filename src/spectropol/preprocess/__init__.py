"""Layer 2: raw mosaics -> flat-fielded 12-channel cubes per camera.

``demosaic`` (mosaic interpolation), ``flatfield`` (master dark/white, correction; the
rules' entry points ``master_dark``, ``master_white``, ``preprocess_frame``), ``figures``,
``separation`` (diffuse/specular parts of a scene's per-camera cube, ``add_separation``).
"""

from .flatfield import correct, demosaic_frame, master_dark, master_white, preprocess_frame

__all__ = ["correct", "demosaic_frame", "master_dark", "master_white", "preprocess_frame"]
