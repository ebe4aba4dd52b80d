"""What a synthetic session holds, known before it is simulated (for the workflow DAG)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

SIZES: dict[str, tuple[int, int]] = {"full": (2048, 2448), "small": (512, 612)}
"""Frame size (rows, columns) per ``synthetic.size``."""

SCENE_KINDS: tuple[str, ...] = ("specular", "depths", "flip", "texture")
"""Scene recipes, cycled: strong specular highlights; several depths with colour edges;
colour edges whose contrast flips between the BG39 and GG475 cameras; textured mix."""


def scene_names(cfg: Mapping[str, Any]) -> list[str]:
    """Scene names of a synthetic session: ``scene_names`` if given, else ``<kind>_<i>``."""
    names = cfg.get("scene_names")
    if names:
        return [str(n) for n in names]
    n = int(cfg.get("n_scenes", 4))
    return [f"{SCENE_KINDS[i % len(SCENE_KINDS)]}_{i:02d}" for i in range(n)]


def session_plan(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Names of every frame set of the synthetic session described by config ``synthetic:``."""
    return {
        "shape": SIZES[cfg.get("size", "full")],
        "n_dark": int(cfg.get("n_dark", 4)),
        "n_white": int(cfg.get("n_white", 4)),
        "checkerboard": [f"v{i:02d}" for i in range(int(cfg.get("n_checkerboard", 14)))],
        "charts": ["train", "test"],
        "scenes": scene_names(cfg),
    }
