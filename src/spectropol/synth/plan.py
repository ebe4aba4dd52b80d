"""What a synthetic session holds, known before it is simulated (for the workflow DAG).

Also the synthetic rig's facts (``RIG_FACTS``: bit depth, mosaic layout, checkerboard; the
``rig.yaml`` the simulator writes) and the one definition of its checkerboard (``BOARD``).
Light on purpose: the workflow plan imports it without the renderer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..core.constants import CAMERAS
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

DEFAULTS: dict[str, Any] = {
    "size": "full",
    "seed": 2026,
    "illuminant": "A",
    "extinction_ratio": 200.0,
    "baseline_mm": 80.0,
    "vergence_deg": 2.0,
    "left": "bg",
}
"""The synthetic rig's config keys (``synthetic:``) and their defaults."""


def resolve_config(cfg: Mapping[str, Any] | None) -> dict[str, Any]:
    """Config ``synthetic:`` with defaults filled and values checked (InputError)."""
    out = dict(DEFAULTS)
    out.update({k: v for k, v in (cfg or {}).items() if v is not None})
    if out["size"] not in SIZES:
        raise InputError(f"synthetic.size is {out['size']!r}", fix=f"use one of {sorted(SIZES)}")
    if out["left"] not in CAMERAS:
        raise InputError(f"synthetic.left is {out['left']!r}", fix=f"use one of {CAMERAS}")
    if str(out["illuminant"]).upper() not in ("A", "D65"):
        raise InputError(f"synthetic.illuminant is {out['illuminant']!r}", fix="use A or D65")
    if float(out["extinction_ratio"]) <= 1.0:
        raise InputError("synthetic.extinction_ratio must be > 1", fix="e.g. 200")
    if not 20.0 <= float(out["baseline_mm"]) <= 200.0:
        raise InputError("synthetic.baseline_mm must be within 20..200", fix="e.g. 80")
    if not 0.0 <= float(out["vergence_deg"]) <= 8.0:
        raise InputError("synthetic.vergence_deg must be within 0..8", fix="e.g. 2")
    return out


def rig_config(cfg: Mapping[str, Any] | None) -> dict[str, Any]:
    """The config ``synthetic:`` keys every piece depends on, defaults filled and checked.

    The other keys (``n_scenes``, ``scene_names``, ``n_checkerboard``, ``n_dark``, ``n_white``)
    only say which pieces exist, never what a piece holds.

    Parameters
    ----------
    cfg : mapping or None
        Config ``synthetic:``.

    Returns
    -------
    dict
        The keys of ``DEFAULTS`` (size, seed, illuminant, extinction_ratio, baseline_mm mm,
        vergence_deg deg, left), defaults filled.

    Raises
    ------
    InputError
        A value out of range.

    Examples
    --------
    >>> keys = rig_config({"size": "small", "n_scenes": 9})
    >>> keys["size"], keys["seed"], keys["left"], "n_scenes" in keys
    ('small', 2026, 'bg', False)
    """
    resolved = resolve_config(cfg)
    return {key: resolved[key] for key in DEFAULTS}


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
