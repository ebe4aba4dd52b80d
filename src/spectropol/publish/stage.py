"""Release folder: products, calibration, a checksummed catalog, provenance, and an export of
the database in the published layout (Data/{bg,y}_<scene>.tif, Misc/M_s.mat,
Misc/norm_factors.mat, Misc/ciexyz31.csv) so that tools written for the published database
read ours.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import scipy.io
import tifffile
import xarray as xr

from .. import __version__
from ..core.constants import CAMERAS, CHANNELS, COLOURS
from ..io.atomic import atomic_path, write_csv, write_text
from ..io.provenance import config_hash, git_revision
from ..io.provenance import file_sha256 as sha256_file
from ..io.zarrio import read_zarr

CITATION = (
    "Snapshot spectropolarimetric imaging with two colour-polarization filter array cameras "
    "behind Schott BG39 and GG475 filters (the method and its published 28-scene database); "
    "demosaicking after Morimatsu, Monno, Tanaka and Okutomi, ICIP 2020 / IEEE Sensors J. 2021."
)


def sha256_array(values: np.ndarray) -> str:
    """Hex sha256 of an array's decoded values (C order), independent of the store's codecs."""
    return hashlib.sha256(np.ascontiguousarray(values).tobytes()).hexdigest()


SHA_BLOCK_BYTES = 768 * 2**20
"""Most bytes :func:`sha256_lazy` reads at once (the full-size 36-band cube of one source is
720 MB: its chunks, which hold whole spectra, are decoded once)."""


def sha256_lazy(da: xr.DataArray, block_bytes: int = SHA_BLOCK_BYTES) -> str:
    """:func:`sha256_array` of a (lazily opened) variable, read in C-order slabs of at most
    ``block_bytes``: the C-order bytes of the array are those of consecutive blocks along its
    leading axes, so the digest is the same and memory stays at one slab."""
    shape, item = da.shape, da.dtype.itemsize
    lead = 0  # leading axes to iterate over, so that one slab of the rest fits the budget
    while lead < len(shape) and int(np.prod(shape[lead:])) * item > block_bytes:
        lead += 1
    if lead == 0:
        return sha256_array(da.values)
    step = max(1, block_bytes // (int(np.prod(shape[lead:])) * item))
    digest = hashlib.sha256()
    for index in np.ndindex(*shape[: lead - 1]):
        for start in range(0, shape[lead - 1], step):
            block = da[(*index, slice(start, start + step))].values
            digest.update(np.ascontiguousarray(block).tobytes())
    return digest.hexdigest()


def catalog(release_dir: str | Path, scenes: Iterable[str]) -> pd.DataFrame:
    """One row per product of each scene in a release: every zarr variable, image and other
    file of ``products/<scene>/`` (viewer.html, points.ply) and the scene's ENVI files under
    ``envi/`` when the release has them (:func:`envi_rows`).

    Columns: scene, product, path (relative to the release), shape, dtype, sha256 (of the
    decoded values for zarr variables, of the file bytes for every other file).
    """
    import cv2

    root = Path(release_dir)
    rows: list[dict[str, Any]] = []
    for scene in scenes:
        folder = root / "products" / scene
        for item in sorted(folder.iterdir()):
            rel = item.relative_to(root).as_posix()
            if item.suffix == ".zarr":
                ds = read_zarr(item, load=False)  # a slab at a time (sha256_lazy)
                for var in sorted(ds.data_vars):
                    rows.append(
                        dict(
                            scene=scene,
                            product=f"{item.stem}/{var}",
                            path=rel,
                            shape="x".join(map(str, ds[var].shape)),
                            dtype=str(ds[var].dtype),
                            sha256=sha256_lazy(ds[var]),
                        )
                    )
            elif item.suffix == ".png":
                image = cv2.imread(str(item), cv2.IMREAD_UNCHANGED)
                rows.append(
                    dict(
                        scene=scene,
                        product=item.stem,
                        path=rel,
                        shape="x".join(map(str, image.shape)),
                        dtype=str(image.dtype),
                        sha256=sha256_file(item),
                    )
                )
            elif item.is_file():  # viewer.html, points.ply: the file's bytes
                rows.append(
                    dict(scene=scene, product=item.stem, path=rel, shape="", dtype="",
                         sha256=sha256_file(item))
                )  # fmt: skip
        rows += envi_rows(root, scene)
    return pd.DataFrame(rows, columns=["scene", "product", "path", "shape", "dtype", "sha256"])


def envi_rows(release_dir: str | Path, scene: str) -> list[dict[str, Any]]:
    """Catalog rows of a scene's ENVI files in ``<release>/envi/`` (none when the release has
    no ENVI export, ``products.envi_release: false``).

    One row per file: the image ``envi_<label>`` (shape bands x lines x samples and dtype from
    its header) and its header ``envi_<label>_header``; sha256 of the file bytes.
    """
    from ..io.envi import SOURCE_LABELS

    root = Path(release_dir)
    rows: list[dict[str, Any]] = []
    for label in SOURCE_LABELS.values():
        header = root / "envi" / f"{scene}_{label}.hdr"
        image = header.with_suffix(".img")
        if not header.is_file():
            continue
        fields = _envi_fields(header)
        shape = "x".join(fields.get(k, "?") for k in ("bands", "lines", "samples"))
        dtype = {"4": "float32"}.get(fields.get("data type", ""), f"ENVI {fields.get('data type')}")
        for path, product, shp, typ in (
            (image, f"envi_{label}", shape, dtype),
            (header, f"envi_{label}_header", "", "text"),
        ):
            if path.is_file():
                rows.append(
                    dict(scene=scene, product=product, path=path.relative_to(root).as_posix(),
                         shape=shp, dtype=typ, sha256=sha256_file(path))
                )  # fmt: skip
    return rows


def _envi_fields(header: Path) -> dict[str, str]:
    """``key = value`` fields of an ENVI header (single-line values; braces kept)."""
    fields = {}
    for line in header.read_text(encoding="ascii", errors="replace").splitlines():
        key, sep, value = line.partition("=")
        if sep:
            fields[key.strip().lower()] = value.strip()
    return fields


def dependency_versions() -> dict[str, str]:
    """Installed version of every runtime dependency of spectropol (``importlib.metadata``).

    Returns
    -------
    dict
        Distribution name (as pyproject.toml spells it) -> version; "not installed" if absent.
    """
    import re
    from importlib import metadata

    out: dict[str, str] = {}
    for req in metadata.requires("spectropol") or []:
        if "extra ==" in req:
            continue
        name = re.match(r"[A-Za-z0-9_.\-]+", req).group(0)
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def provenance(config: Mapping[str, Any], repo: str | Path) -> dict[str, Any]:
    """Package version, git revision, config hash, date (UTC) and dependency versions of a
    build.

    Parameters
    ----------
    config : mapping
        The run's config (hashed as canonical JSON, sorted keys).
    repo : str or pathlib.Path
        The git checkout whose ``HEAD`` is recorded.

    Returns
    -------
    dict
        ``package``, ``version``, ``git_revision`` (None outside git), ``config_sha256``,
        ``date_utc`` (ISO 8601, ``Z``), ``python`` and ``dependencies`` (name -> version).

    Examples
    --------
    >>> record = provenance({"source": "synthetic"}, ".")
    >>> sorted(record)
    ['config_sha256', 'date_utc', 'dependencies', 'git_revision', 'package', 'python', 'version']
    >>> record["config_sha256"] == provenance({"source": "synthetic"}, ".")["config_sha256"]
    True
    """
    import platform

    return {
        "package": "spectropol",
        "version": __version__,
        "git_revision": git_revision(repo) or "unknown",
        "config_sha256": config_hash(config),
        "date_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "python": platform.python_version(),
        "dependencies": dependency_versions(),
    }


def cmf_table() -> np.ndarray:
    """CIE 1931 2-degree CMFs, 360..830 nm step 5, rows (wavelength, x, y, z) (colour-science)."""
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    wl = np.arange(360, 831, 5)
    return np.column_stack([wl, cmfs[wl]])


def export_published_layout(
    fused: Mapping[str, str | Path], matrix: xr.DataArray, left: str, out_dir: str | Path
) -> None:
    """Write fused cubes and M in the published database layout.

    Data/<camera>_<scene>.tif: 4 pages (0, 45, 90, 135 deg), each float32 RGB (H, W, 3) of that
    camera's channels, registered to the left camera; pixels without a value (``outside`` the right
    camera's view) are 0, every other pixel keeps its fused value, as the products do.
    Misc/M_s.mat: ``M_s`` (36 x 6, channel order R_bg..B_y); Misc/norm_factors.mat: ones (1 x 6),
    as our cubes are already flat-field normalised; Misc/ciexyz31.csv: the CMF table.

    Parameters
    ----------
    fused : mapping of str to path
        Fused cube stores keyed by scene.
    matrix : xarray.DataArray
        M (wavelength, channel).
    left : str
        The left camera, recorded in the TIFFs' metadata.
    out_dir : str or pathlib.Path
        Folder receiving ``Data/`` and ``Misc/`` (each file written atomically).

    Raises
    ------
    InputError
        If a fused cube store is missing or incomplete.
    """
    out = Path(out_dir)
    for scene, path in fused.items():
        ds = read_zarr(path, ("intensity",))
        for cam in CAMERAS:
            labels = [f"{c}_{cam}" for c in COLOURS]
            cube = ds["intensity"].sel(channel=labels).transpose("angle", "y", "x", "channel")
            pages = np.nan_to_num(cube.values.astype(np.float32), nan=0.0)
            with atomic_path(out / "Data" / f"{cam}_{scene}.tif") as tmp:
                tifffile.imwrite(
                    tmp,
                    pages,
                    photometric="rgb",
                    planarconfig="contig",
                    metadata={"left_camera": left, "pages_deg": [0, 45, 90, 135]},
                )
    m = matrix.transpose("wavelength", "channel").sel(channel=list(CHANNELS)).values
    with atomic_path(out / "Misc" / "M_s.mat") as tmp:
        scipy.io.savemat(tmp, {"M_s": m.astype(np.float64)})
    with atomic_path(out / "Misc" / "norm_factors.mat") as tmp:
        scipy.io.savemat(tmp, {"norm_factors": np.ones((1, len(CHANNELS)))})
    with atomic_path(out / "Misc" / "ciexyz31.csv") as tmp:
        np.savetxt(tmp, cmf_table(), delimiter=",", fmt=["%d", "%.6e", "%.6e", "%.6e"])


def copy_tree(src: str | Path, dst: str | Path) -> None:
    """Copy a file or directory into the release atomically."""
    src, dst = Path(src), Path(dst)
    with atomic_path(dst) as tmp:
        if src.is_dir():
            shutil.copytree(src, tmp)
        else:
            shutil.copy2(src, tmp)


def release_readme(prov: Mapping[str, Any], scenes: Iterable[str]) -> str:
    """Text of the release README: contents, provenance and citation."""
    scene_list = ", ".join(scenes)
    lines = [
        "# spectropol release",
        "",
        "Products of a spectropol build (see catalog.csv for every file with shape, dtype and",
        "sha256; zarr variables are hashed over their decoded values).",
        "",
        "- `products/<scene>/`: stokes.zarr, reflectance.zarr, sRGB and polarization previews",
        "- `calibration/`: flat-field masters, stereo.json, spectral matrix and metrics",
        "- `published_layout/`: the same database in the published layout (Data/, Misc/)",
        "- `products/<scene>/viewer.html`: interactive viewer (open from disk, no server)",
        "- `products/<scene>/depth.zarr`, `points.ply`: depth (mm) and coloured point cloud",
        "- `envi/<scene>_<r|r_prime|r_d>.hdr/.img`: reflectance as ENVI (float32, BSQ, nm)",
        "",
        f"Scenes: {scene_list}",
        "",
        "## Provenance",
        *[f"- {k}: {v}" for k, v in prov.items() if k != "dependencies"],
        "- dependencies: " + ", ".join(f"{k} {v}" for k, v in prov.get("dependencies", {}).items()),
        "",
        "## Citation",
        CITATION,
        "",
    ]
    return "\n".join(lines)


def write_release_readme(path: str | Path, prov: Mapping[str, Any], scenes: list[str]) -> None:
    """Write the release README and a machine-readable provenance.json beside it."""
    write_text(path, release_readme(prov, scenes))
    write_text(Path(path).with_name("provenance.json"), json.dumps(dict(prov), indent=2) + "\n")


def write_catalog(release_dir: str | Path, scenes: list[str]) -> pd.DataFrame:
    """Build and write ``catalog.csv`` of a release; returns it.

    Parameters
    ----------
    release_dir : str or pathlib.Path
        The release folder (``products/<scene>/`` inside).
    scenes : list of str
        Scenes to list.

    Returns
    -------
    pandas.DataFrame
        One row per product (``catalog``): scene, product, path, shape, dtype, sha256.
    """
    table = catalog(release_dir, scenes)
    write_csv(Path(release_dir) / "catalog.csv", table, index=False)
    return table


def build_release(
    out_dir: str | Path,
    scenes: list[str],
    products_dir: str | Path,
    calibration: Mapping[str, str | Path],
    config: Mapping[str, Any],
    repo: str | Path,
    fused: Mapping[str, str | Path] | None = None,
    matrix_path: str | Path | None = None,
    left: str = "bg",
    envi: bool = False,
) -> pd.DataFrame:
    """Assemble a self-contained release folder; returns its catalog.

    ``envi``: also write every scene's reflectance as ENVI files under ``envi/``
    (``spectropol.io.envi.export_reflectance``).

    ``calibration`` maps names inside ``calibration/`` to source files or stores. When
    ``fused`` cubes and ``matrix_path`` are given, the database is also exported in the
    published layout under ``published_layout/``. The whole folder is built under a temporary
    name and renamed at the end, so a killed build leaves no release that looks complete.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The release folder (replaced if it exists).
    scenes : list of str
        Scenes whose ``<products_dir>/<scene>/`` folders are copied.
    products_dir : str or pathlib.Path
        The products folder.
    calibration : mapping of str to path
        Calibration files or stores by their name inside ``calibration/``.
    config : mapping
        The run's config (provenance).
    repo : str or pathlib.Path
        The git checkout (provenance).
    fused : mapping of str to path, optional
        Fused cubes by scene, for the published layout.
    matrix_path : str or pathlib.Path, optional
        M (``M.csv`` or ``M.zarr``), for the published layout.
    left : str
        The left camera.
    envi : bool
        Also export reflectance as ENVI.

    Returns
    -------
    pandas.DataFrame
        The release's catalog (also written as ``catalog.csv``); README.md and
        provenance.json are written beside it.
    """
    from ..spectral import read_matrix

    with atomic_path(out_dir) as tmp:
        tmp.mkdir(parents=True)
        for scene in scenes:
            copy_tree(Path(products_dir) / scene, tmp / "products" / scene)
        for name, src in calibration.items():
            copy_tree(src, tmp / "calibration" / name)
        if fused and matrix_path is not None:
            export_published_layout(fused, read_matrix(matrix_path), left, tmp / "published_layout")
        if envi:
            from ..io.envi import export_reflectance

            for scene in scenes:
                store = tmp / "products" / scene / "reflectance.zarr"
                export_reflectance(store, tmp / "envi", scene)
        table = write_catalog(tmp, scenes)
        write_release_readme(tmp / "README.md", provenance(config, repo), scenes)
    return table
