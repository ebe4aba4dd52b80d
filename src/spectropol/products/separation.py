"""A scene's separated light in its products (``spectropol.preprocess.separation``).

The fused cube carries ``diffuse`` (channel, y, x) and ``specular`` (camera, y, x), separated
per camera before fusion and warped like the intensities (``stereo.fuse``); a cube without
them (and a published scene) is separated on each camera's half of the 24 channels, with the
white-balanced illuminant of normalised intensities.  The products add to stokes.zarr
``diffuse`` and ``specular``, to reflectance.zarr the source ``D`` (r_d = M D), and the images
``srgb_diffuse.png`` and ``specular.png`` (``io.paths.PRODUCT_FILES``).  Pixels labelled
``outside`` (``products.fusion``) are NaN and marked in the images like the other products.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.constants import ANGLES_DEG, CAMERAS, CHANNELS
from ..io.zarrio import LOSSLESS, Precision
from ..preprocess.separation import separate
from .fusion import OUTSIDE

SEPARATION_SOURCE = "D"
"""Reflectance source label of r_d = M D in reflectance.zarr (beside I and U)."""


@dataclass(frozen=True)
class SceneParts:
    """A scene's separated light on the product grid: ``diffuse`` (6 channels, H, W) and
    ``specular`` (camera, H, W) float32, ``cameras`` the labels of the specular rows."""

    diffuse: np.ndarray
    specular: np.ndarray
    cameras: tuple[str, ...]


def _split_cameras(cube: np.ndarray, illuminants: np.ndarray) -> SceneParts:
    """Separate each camera's half of a (6, 4, H, W) cube; illuminants (2, 3)."""
    h, w = cube.shape[2:]
    diffuse = np.empty((6, h, w), np.float32)
    specular = np.empty((2, h, w), np.float32)
    for k in range(2):
        half = np.moveaxis(cube[3 * k : 3 * k + 3], (0, 1), (2, 3))  # (H, W, 3, 4)
        parts = separate(half, illuminants[k])
        diffuse[3 * k : 3 * k + 3] = np.moveaxis(parts.diffuse, -1, 0)
        specular[k] = parts.specular
    return SceneParts(diffuse, specular, tuple(CAMERAS))


def published_parts(scene: Any) -> SceneParts:
    """Separation of a published scene (``io.published.PublishedScene``): per camera, on its
    normalised per-angle RGB pages, where the norm factors make the illuminant white (1, 1, 1)."""
    cube, valid = scene.tile(slice(0, scene.shape[0]))
    if not valid.all():
        cube = np.where(valid, cube, np.float32(np.nan))
    return _split_cameras(cube, np.ones((2, 3)))


def fused_parts(path: str | Path) -> SceneParts:
    """The separated light of a fused cube store: its ``diffuse``/``specular`` (separated per
    camera before fusion, the chain's default); a cube fused without them is separated on each
    camera's half, with a white-balanced illuminant assumed."""
    from ..io import read_zarr

    ds = read_zarr(path, ("intensity",), load=False)
    if "diffuse" in ds and "specular" in ds:
        diffuse = ds["diffuse"].transpose("channel", "y", "x").sel(channel=list(CHANNELS))
        specular = ds["specular"].transpose("camera", "y", "x")
        return SceneParts(
            np.asarray(diffuse.values, np.float32),
            np.asarray(specular.values, np.float32),
            tuple(str(c) for c in specular["camera"].values),
        )
    cube = ds["intensity"].transpose("channel", "angle", "y", "x")
    cube = cube.sel(channel=list(CHANNELS), angle=list(ANGLES_DEG)).values.astype(np.float32)
    return _split_cameras(cube, np.ones((2, 3)))


def add_to_stores(
    stokes_path: str | Path,
    reflectance_path: str | Path,
    parts: SceneParts,
    matrix: np.ndarray,
    block_rows: int = 256,
    precision: Mapping[str, Mapping[str, Precision]] | None = None,
    store_d: bool = True,
) -> None:
    """Add the separation to a scene's open (not yet consolidated) product stores.

    ``store_d`` (config ``storage.reflectance_sources`` holds ``D``): also store r_d = M D as a
    reflectance.zarr source; otherwise it is M times stokes.zarr's ``diffuse`` on read
    (``io.reflectance.open_reflectance``).

    ``precision``: by store (``stokes``, ``reflectance``) and variable, the stored
    :class:`~spectropol.io.zarrio.Precision` (default lossless): ``diffuse`` / ``specular``
    and r_d take their store's entries for ``diffuse``, ``specular`` and ``reflectance``.

    stokes.zarr gets ``diffuse`` (channel, y, x) and ``specular`` (camera, y, x);
    reflectance.zarr's ``reflectance`` gets a third source ``D``: r_d = M D, in row blocks.
    Pixels labelled ``outside`` in the store's ``fusion`` are NaN, like the other products.
    """
    import zarr

    group = zarr.open_group(stokes_path, mode="r+")
    h, w = parts.diffuse.shape[1:]
    if group["fusion"].shape != (h, w):
        raise ValueError(f"separation is {(h, w)}, the products are {group['fusion'].shape}")
    defined = np.asarray(group["fusion"][...]) != OUTSIDE
    diffuse, specular = parts.diffuse, parts.specular
    if not defined.all():
        diffuse = np.where(defined, diffuse, np.float32(np.nan))
        specular = np.where(defined, specular, np.float32(np.nan))
    comp = group["S0"].compressors
    kept = {k: dict((precision or {}).get(k, {})) for k in ("stokes", "reflectance")}
    for name, dims, values, chunks, attrs in (
        ("diffuse", ("channel", "y", "x"), diffuse, group["S0"].chunks, DIFFUSE_ATTRS),
        ("specular", ("camera", "y", "x"), specular, (1, *group["S0"].chunks[1:]), SPECULAR_ATTRS),
    ):
        arr = group.create_array(
            name, shape=values.shape, dtype="float32", chunks=chunks, compressors=comp,
            dimension_names=dims, fill_value=np.nan,
        )  # fmt: skip
        stored = kept["stokes"].get(name, LOSSLESS)
        arr[...] = stored.round(values)
        arr.attrs.update(attrs)
        if not stored.lossless:
            arr.attrs["stored_precision"] = stored.describe(attrs.get("units", ""))
    cams = group.create_array(
        "camera", shape=(len(parts.cameras),), dtype=str, dimension_names=("camera",)
    )
    cams[...] = np.array(parts.cameras, dtype=object)
    if not store_d:
        return
    rgroup = zarr.open_group(reflectance_path, mode="r+")
    r_kept = kept["reflectance"].get("reflectance", LOSSLESS)
    if "reflectance" not in rgroup:
        _empty_reflectance(rgroup, h, w, comp)
        if not r_kept.lossless:
            rgroup["reflectance"].attrs["stored_precision"] = r_kept.describe()
    refl, src = rgroup["reflectance"], rgroup["source"]
    n = src.shape[0]
    labels = [str(v) for v in src[...]]
    refl.resize((n + 1, *refl.shape[1:]))
    src.resize((n + 1,))
    src[...] = np.array([*labels, SEPARATION_SOURCE], dtype=object)
    src.attrs["description"] = (
        str(src.attrs.get("description", "")) + "; D: r_d = M D (diffuse part, separation)"
    )
    m = np.asarray(matrix, np.float32)
    arr = refl.with_config({"write_empty_chunks": True})
    for r0 in range(0, h, block_rows):
        r1 = min(h, r0 + block_rows)
        block = m @ diffuse[:, r0:r1].reshape(6, -1)
        arr[n, :, r0:r1, :] = r_kept.round(block.reshape(len(m), r1 - r0, w))


def _empty_reflectance(group: Any, h: int, w: int, compressors: Any) -> None:
    """An empty ``reflectance`` (0 sources, wavelength, y, x) and ``source`` in ``group`` (no
    I / U cube stored), for r_d to be appended to."""
    bands = group["wavelength"].shape[0]
    arr = group.create_array(
        "reflectance", shape=(0, bands, h, w), dtype="float32",
        chunks=(1, bands, *group["fusion"].chunks), compressors=compressors,
        dimension_names=("source", "wavelength", "y", "x"), fill_value=np.nan,
    )  # fmt: skip
    arr.attrs.update({"units": "1", "long_name": "spectral reflectance factor"})
    group.create_array("source", shape=(0,), dtype=str, dimension_names=("source",))


DIFFUSE_ATTRS = {
    "units": "1",
    "long_name": "diffuse part of S0 (spectropol.preprocess.separation)",
    "description": "normalised intensity (flat-field white ~ 1)",
}
SPECULAR_ATTRS = {
    "units": "1",
    "long_name": "specular part of S0 per camera, in illuminant units",
    "description": "the specular S0 of a channel is this times the camera's white level there",
}


def separation_images(
    parts: SceneParts,
    matrix: np.ndarray,
    recipe: Any,
    outputs: Mapping[str, str | Path],
    marks: Any = None,
) -> None:
    """Write ``srgb_diffuse.png`` and ``specular.png``.

    Parameters
    ----------
    parts
        The scene's separated light on the product grid.
    matrix
        M (36 bands, 6 channels).
    recipe
        The colour recipe of srgb.png (``products.colour.ColourRecipe``).
    outputs
        Output paths keyed as ``io.paths.PRODUCT_FILES``.
    marks
        ``products.images.FusionMarks`` of the scene (outside / low confidence), painted like
        on the other images; pixels without a value are plain grey.

    Notes
    -----
    ``srgb_diffuse.png`` is the colour of r_d; ``specular.png`` the cameras' mean specular
    intensity (1 = a white's full level), sRGB-encoded grey.
    """
    from ..io import write_png
    from .colour import encode_srgb8

    h, w = parts.diffuse.shape[1:]
    xyz = (recipe.xyz_from_intensity(matrix) @ parts.diffuse.reshape(6, -1)).reshape(3, h, w)
    srgb = recipe.to_srgb8(xyz)
    spec = parts.specular
    finite = np.isfinite(spec)
    mean = np.where(finite, spec, 0).sum(0) / np.maximum(finite.sum(0), 1)
    grey = encode_srgb8(np.where(finite.any(0), mean, np.float32(0)))
    specular = np.repeat(grey[..., None], 3, axis=-1)
    if marks is not None:
        srgb = marks.apply(srgb, ~np.isfinite(xyz).all(axis=0))
        specular = marks.apply(specular, ~finite.any(0))
    write_png(outputs["srgb_diffuse"], srgb)
    write_png(outputs["specular"], specular)
