"""Labels and grids shared by every stage (the data contract)."""

from __future__ import annotations

import numpy as np

CAMERAS: tuple[str, ...] = ("bg", "y")
"""Camera names: ``bg`` behind the Schott BG39, ``y`` behind the Schott GG475."""

CAMERA_FILTERS: dict[str, str] = {"bg": "BG39", "y": "GG475"}
"""The filter in front of each camera (the rig's one statement of it)."""

COLOURS: tuple[str, ...] = ("R", "G", "B")
"""Colour filter labels of one CPFA camera."""

ANGLES_DEG: tuple[int, ...] = (0, 45, 90, 135)
"""Polarizer angles (deg), the ``angle`` coordinate of every cube."""

CUBE_DIMS: tuple[str, ...] = ("colour", "angle", "y", "x")
"""Dimension order of every per-camera cube and flat-field master: band-major, like the fused
cube's ``(channel, angle, y, x)``, so one band's image is one contiguous block (one chunk)."""

CUBE_CHUNKS: dict[str, int] = {"colour": 1, "angle": 1}
"""zarr chunks of the per-camera stores (``write_zarr(..., chunks=CUBE_CHUNKS)``): one band's
whole image per chunk; 2-D variables (``valid``, ``dark_raw``, ``specular``) are one chunk."""

CHANNELS: tuple[str, ...] = tuple(f"{c}_{cam}" for cam in CAMERAS for c in COLOURS)
"""The six spectral channels, always in this order: R_bg G_bg B_bg R_y G_y B_y."""

WAVELENGTHS_NM: np.ndarray = np.arange(380, 731, 10, dtype=np.int64)
"""Reflectance wavelength grid (nm): 380..730 step 10, 36 samples."""

CAPTURE_KINDS: tuple[str, ...] = ("checkerboard", "charts", "scenes")
"""Capture folders of a raw session (beside ``dark`` and ``white``)."""


def channel_labels(camera: str) -> list[str]:
    """The three spectral channel labels of one camera, e.g. ``['R_bg', 'G_bg', 'B_bg']``."""
    if camera not in CAMERAS:
        raise ValueError(f"unknown camera {camera!r}; expected one of {CAMERAS}")
    return [f"{c}_{camera}" for c in COLOURS]
