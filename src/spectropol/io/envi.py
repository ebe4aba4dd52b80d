"""ENVI export of reflectance cubes (``.hdr`` + ``.img``), as Spectral Python, ENVI and QGIS
(GDAL) read them.

One file pair per reflectance source of ``reflectance.zarr`` (``I`` = r, ``U`` = r', ``D`` =
r_d when the separation exists): ``<scene>_<label>.img`` holds the 36 bands as float32,
little-endian (``byte order = 0``), **band-sequential (BSQ)**: each band is one contiguous
image, the layout of the zarr store (wavelength, y, x), so the file is written tile by tile
in bounded memory without a transpose; every ENVI reader accepts BSQ, and SPy maps it with
``open_image(...).open_memmap()``. The header gives ``wavelength`` (nm), ``wavelength units =
Nanometers``, ``band names``, ``data ignore value`` (NaN marks pixels without a value) and the
provenance of the cube.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path, write_text

ENVI_FLOAT32 = 4
"""ENVI ``data type`` code of 32-bit IEEE float."""

SOURCE_LABELS: dict[str, str] = {"I": "r", "U": "r_prime", "D": "r_d"}
"""File-name label of each reflectance source."""


def envi_header(
    shape: tuple[int, int, int],
    wavelengths_nm: Sequence[float],
    description: str,
    band_names: Sequence[str] | None = None,
    extra: Mapping[str, str] | None = None,
) -> str:
    """Text of an ENVI header of a float32 little-endian BSQ cube of ``shape`` (bands, y, x)."""
    bands, lines, samples = shape
    if len(wavelengths_nm) != bands:
        raise ValueError(f"{len(wavelengths_nm)} wavelengths for {bands} bands")
    names = list(band_names or [f"{w:g} nm" for w in wavelengths_nm])
    fields = {
        "description": "{" + description.replace("{", "(").replace("}", ")") + "}",
        "samples": str(samples),
        "lines": str(lines),
        "bands": str(bands),
        "header offset": "0",
        "file type": "ENVI Standard",
        "data type": str(ENVI_FLOAT32),
        "interleave": "bsq",
        "byte order": "0",
        "data ignore value": "NaN",
        "wavelength units": "Nanometers",
        "wavelength": "{" + ", ".join(f"{w:g}" for w in wavelengths_nm) + "}",
        "band names": "{" + ", ".join(names) + "}",
    }
    fields.update(extra or {})
    return "ENVI\n" + "".join(f"{k} = {v}\n" for k, v in fields.items())


def write_envi(
    stem: str | Path,
    tiles: Any,
    shape: tuple[int, int, int],
    wavelengths_nm: Sequence[float],
    description: str,
    extra: Mapping[str, str] | None = None,
) -> tuple[Path, Path]:
    """Write ``<stem>.img`` and ``<stem>.hdr`` (atomically) from row tiles.

    Parameters
    ----------
    stem
        Path without suffix.
    tiles
        Iterable of (row0, block) with block (bands, rows, x) float values of rows
        ``row0:row0 + rows``, covering every row.
    shape
        (bands, lines, samples).
    wavelengths_nm
        Band centre wavelengths (nm).
    description
        Header description.
    extra
        Further header fields (name -> ENVI value text).

    Returns
    -------
    (Path, Path)
        The ``.img`` and ``.hdr`` paths.
    """
    stem = Path(stem)
    img, hdr = stem.with_suffix(".img"), stem.with_suffix(".hdr")
    with atomic_path(img) as tmp:
        cube = np.memmap(tmp, dtype="<f4", mode="w+", shape=shape)
        for row0, block in tiles:
            block = np.asarray(block)
            cube[:, row0 : row0 + block.shape[1], :] = block
        cube.flush()
        del cube
    write_text(hdr, envi_header(shape, wavelengths_nm, description, extra=extra))
    return img, hdr


def export_reflectance(
    reflectance_zarr: str | Path,
    out_dir: str | Path,
    scene: str,
    sources: Sequence[str] | None = None,
    tile_rows: int = 256,
) -> list[Path]:
    """ENVI files of every reflectance source of one scene (stored in ``reflectance.zarr`` or
    M times its ``stokes.zarr`` variable: ``io.reflectance.open_reflectance``).

    Parameters
    ----------
    reflectance_zarr
        ``results/products/<scene>/reflectance.zarr`` (or the scene's folder).
    out_dir
        Folder of the files ``<scene>_<label>.{img,hdr}`` (label: ``SOURCE_LABELS``).
    scene
        Scene name (file names and description).
    sources
        Sources to export (default: every source the scene has).
    tile_rows
        Rows read and written at a time (bounds memory: 36 x tile_rows x width float32).

    Returns
    -------
    list of Path
        The ``.hdr`` files written.
    """
    from .reflectance import open_reflectance

    var = open_reflectance(reflectance_zarr, list(sources) if sources else None)
    ds = var  # crop_origin in its attrs
    wanted = [str(s) for s in var["source"].values]
    wavelengths = [float(v) for v in var["wavelength"].values]
    bands, h, w = var.sizes["wavelength"], var.sizes["y"], var.sizes["x"]
    written = []
    for src in wanted:
        one = var.sel(source=src)
        tiles = (
            (r0, one.isel(y=slice(r0, min(r0 + tile_rows, h))).values.astype(np.float32))
            for r0 in range(0, h, tile_rows)
        )
        label = SOURCE_LABELS.get(src, src)
        extra = {"spectropol source": src, "reflectance scale factor": "1"}
        if "crop_origin" in ds.attrs:
            extra["spectropol crop origin"] = (
                "{" + ", ".join(map(str, ds.attrs["crop_origin"])) + "}"
            )
        desc = f"spectropol reflectance {label} of scene {scene} (source {src}), factor 0..1"
        _, hdr = write_envi(
            Path(out_dir) / f"{scene}_{label}", tiles, (bands, h, w), wavelengths, desc, extra
        )
        written.append(hdr)
    return written
