"""Reader of the published spectropolarimetric database (Data/ TIFFs and Misc/ files).

Layout (see the database README)::

    Data/bg_<scene>.tif   4 pages (0, 45, 90, 135 deg), each an RGB image, BG39 camera
    Data/y_<scene>.tif    the same for the GG475 camera, pixel-aligned with bg
    Misc/M_s.mat          M_s (36 x 6): reconstruction matrix, 380..730 nm step 10 x channels
    Misc/norm_factors.mat norm_factors (1 x 6): per-channel normalisation
    Misc/ciexyz31.csv     CIE 1931 2-degree CMFs, no header: nm, x, y, z (5-nm steps)

The published transform's first step is done here (``PublishedScene.tile``): stack the six
channels R_bg G_bg B_bg R_y G_y B_y, scale integer pages by their type's maximum (float pages
as they are), replace +inf by 1, divide channel c by ``norm_factors[c]``. The TIFFs are held in
their own sample type (at most ~250 MB for two float32 1330 x 1920 scenes); float32 conversion
happens per row tile.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io
import tifffile

from ..core.constants import ANGLES_DEG, CAMERAS, WAVELENGTHS_NM
from ..core.errors import InputError

PUBLISHED_SCENES: tuple[str, ...] = (
    "mini_balls plastic_bottle metallic_bottle candies chart_b chart_r chart_w cisors "
    "colorchecker cutter electronic inkwell painting_1 painting_2 pens plastic_1 plier polarizer "
    "resin_balls screwdriver tape toy_1 toy_2 toy_3 vernier wood_1 wood_2 wood_3"
).split()
"""The 28 scene names in the published order (discovery lists these first, in this order)."""

MISC_FILES: dict[str, str] = {
    "M_s": "Misc/M_s.mat",
    "norm_factors": "Misc/norm_factors.mat",
    "cmfs": "Misc/ciexyz31.csv",
}
"""Misc file of each published parameter, relative to the database root."""

_DATA_NAME = re.compile(r"^(bg|y)_(.+)\.tif$")
_SCENE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_]*$")


def data_path(published_dir: str | Path, camera: str, scene: str) -> Path:
    """Path of ``Data/<camera>_<scene>.tif``."""
    return Path(published_dir) / "Data" / f"{camera}_{scene}.tif"


def misc_paths(published_dir: str | Path) -> dict[str, Path]:
    """Paths of the Misc files, keyed as in ``MISC_FILES``."""
    return {key: Path(published_dir) / rel for key, rel in MISC_FILES.items()}


def discover_scenes(published_dir: str | Path) -> list[str]:
    """Scenes with both ``Data/bg_<scene>.tif`` and ``Data/y_<scene>.tif``.

    Known names come first in the published order, other names after them, sorted. Raises
    InputError when Data/ is missing or empty, a file has no partner, or a name is unusable.
    """
    data = Path(published_dir) / "Data"
    if not data.is_dir():
        raise InputError(
            "published database has no Data/ folder",
            path=data,
            fix="point published_dir at the folder holding Data/ and Misc/",
        )
    found: dict[str, set[str]] = {}
    for path in sorted(data.iterdir()):
        match = _DATA_NAME.match(path.name)
        if not match or not path.is_file():
            continue
        camera, scene = match.groups()
        if not _SCENE_NAME.match(scene):
            raise InputError(
                f"scene name {scene!r} has characters other than letters, digits and '_'",
                path=path,
                fix="rename the file (the scene name becomes a path and a wildcard)",
            )
        found.setdefault(scene, set()).add(camera)
    for scene, cams in found.items():
        if len(cams) != len(CAMERAS):
            have = next(iter(cams))
            lack = next(c for c in CAMERAS if c not in cams)
            raise InputError(
                f"scene {scene!r} has no {lack}_{scene}.tif partner",
                path=data_path(published_dir, have, scene),
                fix=f"add Data/{lack}_{scene}.tif or remove this file",
            )
    if not found:
        raise InputError(
            "Data/ holds no bg_<scene>.tif / y_<scene>.tif pair",
            path=data,
            fix="download the database's Data/ files (or a subset of scene pairs)",
        )
    order = {name: i for i, name in enumerate(PUBLISHED_SCENES)}
    return sorted(found, key=lambda s: (order.get(s, len(order)), s))


def read_published_tiff(path: str | Path) -> np.ndarray:
    """The 4 RGB pages of a Data TIFF as (angle, y, x, colour) in the file's own sample type."""
    path = Path(path)
    if not path.is_file():
        raise InputError("published Data file is missing", path=path, fix="check published_dir")
    try:
        with tifffile.TiffFile(path) as tif:
            pages = [page.asarray() for page in tif.pages]
            axes = [page.axes for page in tif.pages]
    except Exception as exc:  # tifffile raises many types on corrupt files
        raise InputError(
            f"cannot read TIFF ({type(exc).__name__}: {exc})",
            path=path,
            fix="the file is truncated or corrupt; download it again",
        ) from None
    if len(pages) != len(ANGLES_DEG):
        raise InputError(
            f"TIFF has {len(pages)} pages, expected 4 (0, 45, 90, 135 deg)",
            path=path,
            fix="use the published multipage files unchanged",
        )
    if any(a not in ("YXS", "SYX") for a in axes):
        raise InputError(
            f"TIFF page layouts {axes} are not RGB images (expected YXS or SYX)",
            path=path,
            fix="use the published multipage RGB files unchanged",
        )
    # the sample axis comes from the tags, never guessed from the shape
    pages = [np.moveaxis(p, 0, -1) if a == "SYX" else p for p, a in zip(pages, axes, strict=True)]
    if any(p.ndim != 3 or p.shape[-1] != 3 or p.shape != pages[0].shape for p in pages):
        raise InputError(
            f"TIFF pages have shapes {[p.shape for p in pages]}, expected 4 equal RGB images",
            path=path,
            fix="use the published multipage files unchanged",
        )
    if pages[0].dtype.kind not in "uif":
        raise InputError(f"TIFF sample type {pages[0].dtype} is not numeric", path=path)
    return np.stack(pages)


def to_unit(pages: np.ndarray) -> np.ndarray:
    """float32 pages: integers divided by their type's maximum, floats as is, +inf -> 1."""
    if pages.dtype.kind in "ui":
        return pages.astype(np.float32) * np.float32(1.0 / np.iinfo(pages.dtype).max)
    out = pages.astype(np.float32, copy=True)
    out[np.isposinf(out)] = 1.0
    return out


def _mat_variable(path: Path, name: str, shape: tuple[int, ...]) -> np.ndarray:
    if not path.is_file():
        raise InputError("published Misc file is missing", path=path, fix="check published_dir")
    try:
        content = scipy.io.loadmat(path)
    except Exception as exc:
        raise InputError(
            f"cannot read .mat file ({type(exc).__name__}: {exc})", path=path
        ) from None
    if name not in content:
        raise InputError(f"variable {name!r} is absent", path=path, fix="use the published file")
    value = np.asarray(content[name], dtype=np.float64)
    if value.squeeze().shape != shape:
        raise InputError(f"{name} has shape {value.shape}, expected {shape}", path=path)
    return value.reshape(shape)


def read_cmf_csv(path: str | Path) -> np.ndarray:
    """The headerless CMF table (n, 4): nm, x, y, z."""
    path = Path(path)
    if not path.is_file():
        raise InputError("published Misc file is missing", path=path, fix="check published_dir")
    try:
        table = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise InputError(f"CMF table is not numeric CSV ({exc})", path=path) from None
    if table.shape[1] != 4 or not set(WAVELENGTHS_NM.tolist()) <= set(table[:, 0].tolist()):
        raise InputError(
            f"CMF table has shape {table.shape}; expected columns nm,x,y,z covering 380..730 nm",
            path=path,
        )
    return table


@dataclass(frozen=True)
class PublishedMisc:
    """The published parameters: ``M_s`` (36, 6), ``norm_factors`` (6,), ``cmf_table`` (n, 4)."""

    M_s: np.ndarray
    norm_factors: np.ndarray
    cmf_table: np.ndarray


def read_misc(m_s: str | Path, norm_factors: str | Path, cmfs: str | Path) -> PublishedMisc:
    """Read the three Misc files (paths as from ``misc_paths``)."""
    norms = _mat_variable(Path(norm_factors), "norm_factors", (6,))
    if not np.all(np.isfinite(norms) & (norms > 0)):
        raise InputError(f"norm_factors {norms} must be positive", path=norm_factors)
    return PublishedMisc(_mat_variable(Path(m_s), "M_s", (36, 6)), norms, read_cmf_csv(cmfs))


class PublishedScene:
    """One published scene as a tile source of normalised intensities (channel, angle, y, x).

    The pages are in memory, so any rows cost only themselves (``block_reads``)."""

    block_reads = True

    def __init__(self, bg: str | Path, y: str | Path, norm_factors: np.ndarray):
        self.pages = {"bg": read_published_tiff(bg), "y": read_published_tiff(y)}
        if self.pages["bg"].shape != self.pages["y"].shape:
            raise InputError(
                f"bg and y images differ in size: {self.pages['bg'].shape[1:3]} vs "
                f"{self.pages['y'].shape[1:3]}",
                path=y,
                fix="the two files of a scene must be the registered published pair",
            )
        self.shape: tuple[int, int] = tuple(self.pages["bg"].shape[1:3])
        self._norm = np.asarray(norm_factors, dtype=np.float64).reshape(6)

    def tile(self, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """(intensity (6, 4, h, W) float32 normalised, valid (h, W) bool: all samples finite)."""
        h = len(range(*rows.indices(self.shape[0])))
        cube = np.empty((6, 4, h, self.shape[1]), np.float32)
        for k, cam in enumerate(CAMERAS):
            pages = self.pages[cam][:, rows]  # (4, h, W, 3) in the file's type
            for c in range(3):
                ch = 3 * k + c
                if pages.dtype.kind in "ui":  # x / type max / norm in one float32 multiply
                    factor = 1.0 / (np.iinfo(pages.dtype).max * self._norm[ch])
                    np.multiply(pages[..., c], np.float32(factor), out=cube[ch], casting="unsafe")
                else:
                    cube[ch] = to_unit(pages[..., c])
                    cube[ch] /= np.float32(self._norm[ch])
        if all(p.dtype.kind in "ui" for p in self.pages.values()):  # integers: always finite
            return cube, np.ones(cube.shape[2:], bool)
        return cube, np.isfinite(cube).all(axis=(0, 1))
