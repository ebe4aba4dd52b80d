"""What a synthetic session holds, known before it is simulated (for the workflow DAG).

Also the synthetic rig's facts (``RIG_FACTS``: bit depth, mosaic layout, checkerboard; the
``rig.yaml`` the simulator writes) and the one definition of its checkerboard (``BOARD``).
Light on purpose: the workflow plan imports it without the renderer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..core.errors import InputError
from ..core.layouts import DEFAULT_LAYOUT

BOARD: dict[str, float] = {"columns": 9, "rows": 6, "square_mm": 25.0, "border_mm": 22.0}
"""The synthetic checkerboard: inner corners, square size (mm), white border (mm)."""

BIT_DEPTH: int = 12
"""ADC bit depth of the synthetic cameras."""

LAYOUT: str = DEFAULT_LAYOUT
"""Mosaic layout of the synthetic cameras (``spectropol.core.layouts``)."""

WHITE_REFLECTANCE = 0.92
"""Reflectance of the synthetic rig's white diffuser (flat over 380-730 nm), the white frames'
target; written to ``rig.yaml`` as ``white_reflectance``."""

RIG_FACTS: dict[str, Any] = {
    "white_reflectance": WHITE_REFLECTANCE,
    "bit_depth": BIT_DEPTH,
    "layout": LAYOUT,
    "checkerboard": {k: BOARD[k] for k in ("columns", "rows", "square_mm")},
}
"""The synthetic session's rig facts (``rig.yaml`` without ``left``)."""

FLATS: dict[str, str] = {"dark": "d", "white": "w"}
"""Flat-field frame kinds and the prefix of their frame names (``d00``, ``w00``, ..)."""

SIZES: dict[str, tuple[int, int]] = {"full": (2048, 2448), "small": (512, 612)}
"""Frame size (rows, columns) per ``synthetic.size``."""

SCENE_KINDS: tuple[str, ...] = ("specular", "depths", "flip", "texture")
"""Scene recipes, cycled: strong specular highlights; several depths with colour edges;
colour edges whose contrast flips between the BG39 and GG475 cameras; textured mix."""


def scene_names(cfg: Mapping[str, Any]) -> list[str]:
    """Scene names of a synthetic session: ``scene_names`` if given, else ``<kind>_<i>``.

    Parameters
    ----------
    cfg : mapping
        Config ``synthetic:`` (``scene_names`` or ``n_scenes``, default 4).

    Returns
    -------
    list of str
        The names; generated ones cycle through ``SCENE_KINDS``.

    Examples
    --------
    >>> scene_names({"n_scenes": 5})
    ['specular_00', 'depths_01', 'flip_02', 'texture_03', 'specular_04']
    >>> scene_names({"scene_names": ["a", "b"]})
    ['a', 'b']
    """
    names = cfg.get("scene_names")
    if names:
        return [str(n) for n in names]
    n = int(cfg.get("n_scenes", 4))
    return [f"{SCENE_KINDS[i % len(SCENE_KINDS)]}_{i:02d}" for i in range(n)]


def session_plan(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Names of every frame set of the synthetic session described by config ``synthetic:``.

    Parameters
    ----------
    cfg : mapping
        Config ``synthetic:`` (``size``, ``n_dark``, ``n_white``, ``n_checkerboard``, scenes).

    Returns
    -------
    dict
        ``shape`` (rows, columns) px, ``n_dark``, ``n_white``, ``checkerboard`` (view names),
        ``charts`` (train, test) and ``scenes``.

    Examples
    --------
    >>> plan = session_plan({"size": "small", "n_checkerboard": 2, "n_scenes": 1})
    >>> plan["shape"], plan["checkerboard"], plan["charts"], plan["scenes"]
    ((512, 612), ['v00', 'v01'], ['train', 'test'], ['specular_00'])
    """
    return {
        "shape": SIZES[cfg.get("size", "full")],
        "n_dark": int(cfg.get("n_dark", 4)),
        "n_white": int(cfg.get("n_white", 4)),
        "checkerboard": [f"v{i:02d}" for i in range(int(cfg.get("n_checkerboard", 14)))],
        "charts": ["train", "test"],
        "scenes": scene_names(cfg),
    }


def flat_names(kind: str, cfg: Mapping[str, Any] | None) -> list[str]:
    """Frame names (``d00``.. or ``w00``..) of the dark or white frames of config ``cfg``."""
    if kind not in FLATS:
        raise InputError(f"unknown flat-field kind {kind!r}", fix=f"use one of {list(FLATS)}")
    n = session_plan(cfg or {})[f"n_{kind}"]
    return [f"{FLATS[kind]}{i:02d}" for i in range(n)]
