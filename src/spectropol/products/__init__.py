"""Per-scene products: Stokes, reflectance, colour, and their files, computed in row tiles.

A *tile source* (``sources``) yields the normalised intensities of ``tile_rows`` image rows at a
time as (channel, angle, y, x) float32 plus a validity mask: ``FusedCube`` (a fused 24-channel
cube zarr) or ``spectropol.io.published.PublishedScene`` (the published Data TIFFs).

Modules, one job each: ``settings`` (config ``products:``, recipe, M), ``sources`` (tile
sources), ``compute`` (Stokes, reflectance, XYZ per tile, block by block), ``stores`` (the zarr
stores, written tile by tile), ``open_reflectance`` (``io.reflectance``: every reflectance
source of a scene, stored or rebuilt from Stokes), ``images`` (DoLP/AoLP colour maps,
preview), ``stage`` (one scene end to end: the ``scene_products`` rule).
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY: dict[str, str] = {
    "PRODUCT_FILES": "..io.paths",
    "product_paths": "..io.paths",
    "open_reflectance": "..io.reflectance",
    "BLOCK_PIXELS": ".compute",
    "GEMM_PIXELS": ".compute",
    "SceneArrays": ".compute",
    "Tile": ".compute",
    "iter_tiles": ".compute",
    "aolp_image": ".images",
    "colour_map": ".images",
    "dolp_image": ".images",
    "preview_image": ".images",
    "with_colour_bar": ".images",
    "DEFAULT_MIN_S0": ".settings",
    "ProductSettings": ".settings",
    "load_matrix": ".settings",
    "make_recipe": ".settings",
    "resolve_settings": ".settings",
    "FusedCube": ".sources",
    "TileSource": ".sources",
    "row_slices": ".sources",
    "build_scene_products": ".stage",
    "scene_products": ".stage",
    "write_images": ".stage",
    "SOURCES": ".stores",
    "STOKES_VARS": ".stores",
    "TiledZarr": ".stores",
}
"""Public name -> the module that defines it, imported on first use (PEP 562): a rule that
needs one product module (``depth``, the viewer) does not load colour-science and matplotlib
through ``compute`` (issue 16)."""

__all__ = [
    "BLOCK_PIXELS",
    "DEFAULT_MIN_S0",
    "GEMM_PIXELS",
    "PRODUCT_FILES",
    "SOURCES",
    "STOKES_VARS",
    "FusedCube",
    "ProductSettings",
    "SceneArrays",
    "Tile",
    "TileSource",
    "TiledZarr",
    "aolp_image",
    "build_scene_products",
    "colour_map",
    "dolp_image",
    "iter_tiles",
    "load_matrix",
    "make_recipe",
    "open_reflectance",
    "preview_image",
    "product_paths",
    "resolve_settings",
    "row_slices",
    "scene_products",
    "with_colour_bar",
    "write_images",
]


def __getattr__(name: str) -> Any:
    """Load a public name's module on first use."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
