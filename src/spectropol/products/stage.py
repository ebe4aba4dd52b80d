"""One scene's products: tiles computed, written to the zarr stores, then the images.

Stokes and reflectance tiles go into their zarr stores' row ranges (one chunk row per tile),
written by a background thread while the next tile is computed, so at most two tiles of the
36-band cube exist at a time. Colour is finished after the last tile from the kept XYZ, which
gives the published recipe its image-wide XYZ maximum without a second pass.

Image files (8-bit PNG): ``srgb.png`` / ``srgb_unpolarized.png`` (colour of r / r'; with the
published recipe each is divided by its own XYZ maximum, as the recipe is applied to r');
``dolp.png`` / ``aolp.png``: broadband DoLP/AoLP (the AoLP hue faded by DoLP) from the
channel-summed Stokes, NaN where the summed S0 is at or under ``sqrt(6) * min_s0`` (the floor
scaled with the noise of a sum of six channels); ``preview.png``. Every image paints ``outside``
pixels grey under a hatch (``images.FusionMarks``), none is black for want of data; only the
``preview.png`` montage also dims and hatches the low-confidence pixels (the stand-alone images
are the ones users publish; the viewer has the confidence as a layer).
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ..core.constants import CHANNELS
from ..io import atomic_path, write_png
from ..io.provenance import provenance_attrs
from ..io.reflectance import DEFAULT_PUBLISHED_SOURCES, stored_sources
from .colour import ColourRecipe
from .compute import ReflectanceUncertainty, SceneArrays, Tile, iter_tiles
from .images import FusionMarks, aolp_colours, aolp_image, colour_map, dolp_image, preview_image
from .polarimetry import dolp_aolp
from .separation import SceneParts, add_to_stores, fused_parts, published_parts, separation_images
from .settings import ProductSettings, load_matrix, make_recipe, resolve_settings
from .sources import FusedCube, TileSource
from .stores import TiledZarr, reflectance_dataset, stokes_dataset, store_chunks, store_precision

log = logging.getLogger(__name__)


def scene_products(
    source: TileSource,
    matrix: np.ndarray,
    settings: ProductSettings,
    outputs: Mapping[str, str | Path],
    recipe: ColourRecipe,
    attrs: Mapping[str, Any] | None = None,
    threads: int | None = None,
    uncertainty: ReflectanceUncertainty | None = None,
    separated: SceneParts | None = None,
    source_mode: str = "raw",
    reflectance_sources: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Compute and write every product of one scene to ``outputs`` (keys of PRODUCT_FILES).

    ``source_mode`` (``synthetic``, ``raw``, ``published``) chooses the stores' precision
    (``stores.store_precision``: published mode keeps the compared values lossless).
    ``reflectance_sources`` (config ``storage.reflectance_sources``; None: ``I``): the sources
    reflectance.zarr stores as 36-band cubes, beside M; the others are M times a stokes.zarr
    variable (``io.reflectance.open_reflectance``).

    ``uncertainty``: also write ``reflectance_std`` into reflectance.zarr.  ``separated``
    (``products.separation.SceneParts`` on the source's grid): also the diffuse/specular
    products (``add_to_stores``, ``separation_images``).

    Tiles are written by one background thread while the next tile is computed (two tile
    buffers) on ``threads`` threads (default: the process's cores). ``attrs`` go to both stores
    (a source's own ``attrs``, e.g. ``crop_origin``, come first) and the stores' ``fusion`` /
    ``confidence`` take the source's ``label_attrs`` when it has them. Returns a summary (shape,
    seconds, fraction of pixels with broadband DoLP, fraction of non-``outside`` pixels with
    every product value).

    Parameters
    ----------
    source : TileSource
        Normalised intensities of the scene.
    matrix : numpy.ndarray
        M (36, 6), reflectance per unit intensity.
    settings : ProductSettings
        Resolved ``products:`` settings.
    outputs : mapping of str to path
        Output path per key of ``PRODUCT_FILES`` (``stokes``, ``reflectance``, the PNGs; the
        separation keys when ``separated`` is given).
    recipe : ColourRecipe
        The colour recipe.
    attrs : mapping, optional
        Extra attrs of both stores (e.g. ``scene``, provenance).
    threads : int, optional
        Compute threads.
    uncertainty : ReflectanceUncertainty, optional
        Adds ``reflectance_std``.
    separated : SceneParts, optional
        Diffuse/specular parts on the source's grid.
    source_mode : str
        ``synthetic``, ``raw`` or ``published`` (the stores' precision).
    reflectance_sources : tuple of str, optional
        Reflectance sources stored as cubes (``io.reflectance.stored_sources``).

    Returns
    -------
    dict
        ``shape`` [H, W] px, ``seconds``, ``broadband_dolp_defined`` (fraction) and
        ``complete_share`` (fraction; NaN if every pixel is ``outside``).

    Raises
    ------
    InputError
        M not (36, 6) or not finite (``iter_tiles``).
    """
    t0 = time.perf_counter()
    h, w = source.shape
    kept_sources = stored_sources(reflectance_sources)
    attrs = dict(
        dict(getattr(source, "attrs", {})) | dict(attrs or {}),
        intensity=settings.intensity,
        recipe=recipe.name,
        aolp_interval="[-90, 90) deg",
        min_s0=settings.min_s0,
        nan_policy=f"DoLP/AoLP NaN where S0 <= min_s0 ({settings.min_s0:g}) or not finite",
        dolp_clipped="no: DoLP is the measured sqrt(S1^2 + S2^2) / S0 (noise can exceed 1)",
    )
    keep = SceneArrays.empty((h, w))
    tr = settings.tile_rows
    with contextlib.ExitStack() as stack:
        st_path = stack.enter_context(atomic_path(outputs["stokes"]))
        rf_path = stack.enter_context(atomic_path(outputs["reflectance"]))
        st_store, rf_store = (
            TiledZarr(p, store_chunks(k, tr, w), h, store_precision(k, source_mode))
            for p, k in ((st_path, "stokes"), (rf_path, "reflectance"))
        )

        labels = getattr(source, "label_attrs", None)
        complete = [0, 0]  # non-outside pixels, and those with every product value

        def write(tile: Tile) -> None:
            st_store.write(stokes_dataset(tile, w, attrs, settings.min_s0, labels))
            rf_store.write(reflectance_dataset(tile, w, attrs, labels, kept_sources, matrix))
            n, k = product_completeness(tile)
            complete[0] += n
            complete[1] += k

        pool = stack.enter_context(ThreadPoolExecutor(max_workers=1))
        pending: Future | None = None
        tiles = iter_tiles(source, matrix, recipe, settings, keep, 2, threads, uncertainty)
        for tile in tiles:
            if pending is not None:
                pending.result()  # frees the buffers the next tile is computed into
            pending = pool.submit(write, tile)
        if pending is not None:
            pending.result()
        if separated is not None:
            kept = {k: store_precision(k, source_mode) for k in ("stokes", "reflectance")}
            add_to_stores(
                st_path, rf_path, separated, matrix, precision=kept, store_d="D" in kept_sources
            )
        st_store.finish()
        rf_store.finish()
    spectra = keep.mean_spectra(matrix)
    title = str(attrs.get("scene", ""))
    defined = write_images(keep, spectra, recipe, outputs, title, settings.min_s0)
    if separated is not None:
        marks = FusionMarks.of(keep.fusion, keep.confidence).outside_only()
        separation_images(separated, matrix, recipe, outputs, marks)
    seconds = time.perf_counter() - t0
    share = complete[1] / complete[0] if complete[0] else float("nan")
    log.info(
        "products of %s (%d x %d) in %.1f s; %.2f %% of the non-outside pixels have every value",
        attrs.get("scene", "scene"),
        h,
        w,
        seconds,
        100 * share,
    )
    return {
        "shape": [h, w],
        "seconds": seconds,
        "broadband_dolp_defined": defined,
        "complete_share": share,
    }


def product_completeness(tile: Tile) -> tuple[int, int]:
    """(non-``outside`` pixels, those with every product value) of ``tile``: S0, S1, S2, U
    finite in every channel, hence r = M S0 and r' = M U in every band and the colours (M is
    finite); DoLP/AoLP are NaN by design where S0 sits at the noise floor, so they do not
    count."""
    inside = tile.labels.defined
    st = tile.stokes
    finite = inside.copy()
    for values in (st.s0, st.s1, st.s2, st.u):
        finite &= np.isfinite(values).all(axis=0)
    return int(inside.sum()), int(finite.sum())


def write_images(
    keep: SceneArrays,
    spectra: np.ndarray,
    recipe: ColourRecipe,
    outputs: Mapping[str, str | Path],
    title: str,
    min_s0: float = 0.0,
) -> float:
    """Write the PNG products; returns the fraction of pixels with a broadband DoLP.

    Parameters
    ----------
    keep : SceneArrays
        The scene's whole-image results (``iter_tiles``).
    spectra : numpy.ndarray
        (2, 36) mean r and r' (``SceneArrays.mean_spectra``).
    recipe : ColourRecipe
        The colour recipe (XYZ -> sRGB).
    outputs : mapping of str to path
        Paths of ``srgb``, ``srgb_unpolarized``, ``dolp``, ``aolp`` and ``preview``.
    title : str
        Preview title.
    min_s0 : float
        Per-channel S0 floor; the broadband floor is ``sqrt(6) * min_s0``.

    Returns
    -------
    float
        Fraction of pixels where the broadband DoLP is defined.
    """
    marks = FusionMarks.of(keep.fusion, keep.confidence)
    srgb8 = [recipe.to_srgb8(keep.xyz[k]) for k in range(2)]
    no_value = [~np.isfinite(keep.xyz[k]).all(axis=0) for k in range(2)]
    dolp, aolp, defined = dolp_aolp(*keep.s012, min_s0=math.sqrt(len(CHANNELS)) * min_s0)

    # coloured once, marked twice (FusionMarks.apply copies)
    dolp_base = colour_map(dolp, 0.0, 1.0, "viridis")
    aolp_base = aolp_colours(aolp, dolp)

    def marked(m: FusionMarks) -> dict[str, np.ndarray]:
        return {
            "sRGB": m.apply(srgb8[0], no_value[0]),
            "sRGB, unpolarized part": m.apply(srgb8[1], no_value[1]),
            "DoLP (0..1)": dolp_image(dolp, m, base=dolp_base),
            "AoLP (-90..90 deg)": aolp_image(aolp, dolp, m, base=aolp_base),
        }

    # the stand-alone images mark only `outside`; the montage also the low-confidence pixels
    product = marked(marks.outside_only())
    write_png(outputs["srgb"], product["sRGB"])
    write_png(outputs["srgb_unpolarized"], product["sRGB, unpolarized part"])
    write_png(outputs["dolp"], product["DoLP (0..1)"])
    write_png(outputs["aolp"], product["AoLP (-90..90 deg)"])
    del product
    preview = preview_image(marked(marks), keep.s012[0], spectra, title, marks)
    write_png(outputs["preview"], preview)
    return float(defined.mean())


def build_scene_products(
    inputs: Mapping[str, str],
    outputs: Mapping[str, str],
    products_cfg: Mapping[str, Any] | None,
    source: str,
    scene: str,
    spectral_intensity: str | None = None,
    threads: int | None = None,
    storage_cfg: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``scene_products`` rule: open the inputs of ``source`` mode and write the products.

    Published mode inputs: ``bg``, ``y``, ``M_s``, ``norm_factors``, ``cmfs`` (database files);
    otherwise ``cube`` (fused cube zarr) and ``matrix`` (M.csv, fitted with
    ``spectral_intensity``), optionally ``matrix_zarr`` (M.zarr: its uncertainty model adds
    ``reflectance_std``). ``threads``: compute threads (the rule's ``threads:``).

    Parameters
    ----------
    inputs : mapping of str to str
        Input paths by the keys above.
    outputs : mapping of str to str
        Output paths (``scene_products``).
    products_cfg : mapping or None
        Config ``products:`` (``resolve_settings``).
    source : str
        The run's source (``published``, ``raw``, ``synthetic``).
    scene : str
        Scene name, recorded in the stores' attrs.
    spectral_intensity : str, optional
        Config ``spectral.intensity``.
    threads : int, optional
        Compute threads.
    storage_cfg : mapping, optional
        Config ``storage:`` (``reflectance_sources``; published mode
        ``published_reflectance_sources``, default none).

    Returns
    -------
    dict
        The summary of ``scene_products``.

    Raises
    ------
    InputError
        Bad settings or inputs (``resolve_settings``, the readers, ``scene_products``).
    """
    from ..io import published

    settings = resolve_settings(products_cfg, source, spectral_intensity)
    storage = storage_cfg or {}
    uncertainty = None
    if source == "published":
        # lossless inputs: a stored r cube would be the largest product
        published_sources = storage.get("published_reflectance_sources")
        sources = (
            DEFAULT_PUBLISHED_SOURCES
            if published_sources is None
            else stored_sources(published_sources)
        )
        misc = published.read_misc(inputs["M_s"], inputs["norm_factors"], inputs["cmfs"])
        scene_src: TileSource = published.PublishedScene(
            inputs["bg"], inputs["y"], misc.norm_factors
        )
        matrix, recipe = misc.M_s, make_recipe(settings, misc.cmf_table)
        attrs = provenance_attrs({"M_s.mat": inputs["M_s"]})
        parts = published_parts(scene_src)
    else:
        sources = stored_sources(storage.get("reflectance_sources"))
        scene_src = FusedCube(inputs["cube"])
        matrix, recipe = load_matrix(inputs["matrix"]), make_recipe(settings)
        cube_attrs = scene_src.attrs
        attrs = provenance_attrs(
            {"M.csv": inputs["matrix"]}, crop_origin=cube_attrs.get("crop_origin")
        )
        if "sha256_stereo.json" in cube_attrs:
            attrs["sha256_stereo.json"] = cube_attrs["sha256_stereo.json"]
        if inputs.get("matrix_zarr"):
            from ..spectral import read_matrix

            m_attrs = read_matrix(inputs["matrix_zarr"]).attrs
            uncertainty = ReflectanceUncertainty.from_attrs(m_attrs, matrix)
        parts = fused_parts(inputs["cube"])
    attrs.update(scene=scene, source=source)
    return scene_products(
        scene_src, matrix, settings, outputs, recipe, attrs, threads, uncertainty, parts, source,
        sources,
    )  # fmt: skip
