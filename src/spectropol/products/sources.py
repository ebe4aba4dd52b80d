"""Tile sources: the normalised intensities of a scene, a range of image rows at a time."""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from ..core.constants import ANGLES_DEG, CHANNELS
from ..core.errors import InputError
from ..io import read_zarr
from .fusion import FusionTile, cube_labels, label_attrs


class TileSource(Protocol):
    """Row tiles of normalised intensities (channel, angle, y, x) in CHANNELS/ANGLES order.

    A source whose ``block_reads`` attribute is True (in-memory sources such as
    ``spectropol.io.published.PublishedScene``) costs only the rows asked for, so products read
    it a compute block at a time; others (zarr stores) are read once per tile.

    Attributes
    ----------
    shape : tuple of int
        Image size (rows, columns), px.
    """

    shape: tuple[int, int]

    def tile(self, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """(intensity (6, 4, h, W) float32, defined (h, W) bool) of image ``rows``: products
        are computed where ``defined``."""
        ...


class LabelledSource(TileSource, Protocol):
    """A tile source with a fusion label (``spectropol.products.fusion``); sources without one
    are labelled ``matched`` where defined, else ``outside``."""

    attrs: dict
    label_attrs: dict[str, dict]

    def labels(self, rows: slice) -> FusionTile:
        """Fusion label, confidence and flat-field validity of image ``rows``."""
        ...


class FusedCube:
    """A fused cube store ``results/cubes/scenes/<scene>.zarr`` read row tile by row tile.

    Products are defined on every pixel whose fusion label is not ``outside``
    (``spectropol.products.fusion``, which also labels older cubes without ``fusion``).
    ``attrs`` holds the cube's ``crop_origin`` [row, col] (rectified-left px), so that the
    products can be located in the rectified frame.

    Parameters
    ----------
    path : str or pathlib.Path
        A complete fused cube store: ``intensity`` (channel, angle, y, x) with the labels of
        ``CHANNELS`` x ``ANGLES_DEG`` (any order; tiles come in that order) and ``valid``
        (y, x); optional ``fusion``, ``confidence``, ``disparity`` (y, x).

    Attributes
    ----------
    shape : tuple of int
        (rows, columns), px.
    attrs : dict
        ``crop_origin`` and ``sha256_stereo.json`` when the cube has them.
    label_attrs : dict
        Attrs of the label variables (``fusion.label_attrs``).

    Raises
    ------
    InputError
        If the store is missing or incomplete, or a variable has other dims or labels.

    Examples
    --------
    >>> import tempfile
    >>> import xarray as xr
    >>> from spectropol.io import write_zarr
    >>> ds = xr.Dataset(
    ...     {"intensity": (("channel", "angle", "y", "x"), np.full((6, 4, 3, 5), 0.5, np.float32)),
    ...      "valid": (("y", "x"), np.ones((3, 5), bool))},
    ...     coords={"channel": list(CHANNELS), "angle": list(ANGLES_DEG)},
    ...     attrs={"crop_origin": [4, 2]})
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_zarr(ds, f"{folder}/scene.zarr")
    ...     cube = FusedCube(f"{folder}/scene.zarr")
    ...     intensity, defined = cube.tile(slice(0, 2))
    >>> cube.shape, cube.attrs, intensity.shape, bool(defined.all())
    ((3, 5), {'crop_origin': [4, 2]}, (6, 4, 2, 5), True)
    """

    block_reads = False

    def __init__(self, path: str | Path):
        ds = read_zarr(path, ("intensity", "valid"), load=False)
        da = ds["intensity"]
        if da.dims != ("channel", "angle", "y", "x"):
            raise InputError(
                f"intensity has dims {da.dims}, expected (channel, angle, y, x)",
                path=path,
                fix="rerun fuse_capture",
            )
        have_c = [str(c) for c in da["channel"].values]
        have_a = [int(a) for a in da["angle"].values]
        if sorted(have_c) != sorted(CHANNELS) or sorted(have_a) != sorted(ANGLES_DEG):
            raise InputError(
                f"cube labels {have_c} x {have_a} are not {CHANNELS} x {ANGLES_DEG}",
                path=path,
                fix="rerun fuse_capture",
            )
        self._ci = [have_c.index(c) for c in CHANNELS]
        self._ai = [have_a.index(a) for a in ANGLES_DEG]
        self._intensity = da.variable
        self._labels = {
            k: ds[k].variable for k in ("valid", "fusion", "confidence", "disparity") if k in ds
        }
        for name, var in self._labels.items():
            if var.dims != ("y", "x"):
                raise InputError(
                    f"{name} has dims {var.dims}, expected (y, x)",
                    path=path,
                    fix="rerun fuse_capture",
                )
        self.label_attrs = label_attrs(self._labels)
        self.attrs: dict = {}
        if "crop_origin" in ds.attrs:
            self.attrs["crop_origin"] = [int(v) for v in ds.attrs["crop_origin"]]
        if "sha256_stereo.json" in ds.attrs:
            self.attrs["sha256_stereo.json"] = str(ds.attrs["sha256_stereo.json"])
        self.shape: tuple[int, int] = (da.sizes["y"], da.sizes["x"])

    def labels(self, rows: slice) -> FusionTile:
        """Fusion label, confidence and flat-field validity of image ``rows``."""
        return cube_labels(self._labels, rows)

    def tile(self, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """(intensity (6, 4, h, W) float32, defined (h, W) bool: not ``outside``) of ``rows``."""
        cube = np.asarray(self._intensity[:, :, rows].values, dtype=np.float32)
        if self._ci != list(range(6)) or self._ai != list(range(4)):
            cube = cube[self._ci][:, self._ai]
        return cube, self.labels(rows).defined


def row_slices(height: int, tile_rows: int) -> list[slice]:
    """Consecutive row slices of ``tile_rows`` (the last one shorter).

    Parameters
    ----------
    height : int
        Image rows.
    tile_rows : int
        Rows per tile (> 0).

    Returns
    -------
    list of slice
        Covering ``0..height`` in order.

    Examples
    --------
    >>> row_slices(10, 4)
    [slice(0, 4, None), slice(4, 8, None), slice(8, 10, None)]
    """
    return [slice(r, min(r + tile_rows, height)) for r in range(0, height, tile_rows)]
