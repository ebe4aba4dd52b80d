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

from ..io.paths import PRODUCT_FILES, product_paths
from ..io.reflectance import open_reflectance
from .compute import BLOCK_PIXELS, GEMM_PIXELS, SceneArrays, Tile, iter_tiles
from .images import aolp_image, colour_map, dolp_image, preview_image, with_colour_bar
from .settings import (
    DEFAULT_MIN_S0,
    ProductSettings,
    load_matrix,
    make_recipe,
    resolve_settings,
)
from .sources import FusedCube, TileSource, row_slices
from .stage import build_scene_products, scene_products, write_images
from .stores import SOURCES, STOKES_VARS, TiledZarr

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
