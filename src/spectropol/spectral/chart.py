"""One chart capture -> a patch table (positions, pixel counts, six channel means).

``measure_chart`` opens the capture (a fused cube, or the two per-camera cubes while the fused
cube is not available), locates the patches (``positions.locate_patches``) and measures them
(``patches.measure_capture``).  The table has one row per reference patch, columns
``PATCH_COLUMNS``: ``row``/``col`` are the window centre in the capture grid (per-camera input:
the left camera's), ``u``/``v`` the raw left-camera centre when patches.csv gave it.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from ..core.constants import CHANNELS
from ..core.errors import InputError
from .patches import ChartCapture, measure_capture, open_capture
from .positions import is_fused, locate_patches
from .reference import read_patch_centres

LOG = logging.getLogger(__name__)
PATCH_COLUMNS: tuple[str, ...] = ("name", "row", "col", "u", "v", "source", "n_pixels", *CHANNELS)


def _measure_one(
    capture: ChartCapture,
    names: list[str],
    reference: np.ndarray,
    settings: Mapping,
    sources: Mapping[str, str | Path | None],
    role: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    window = int(settings.get("window_px", 10))
    centres, source = locate_patches(
        capture, names, str(settings.get("patches", "auto")), sources["csv"], sources["stereo"],
        sources["truth"], reference, window, role,
    )  # fmt: skip
    mode = str(settings.get("intensity", "half_sum"))
    # the fused cube is cropped to the stereo overlap: patches beyond it are unmeasured
    outside = "nan" if role == "fused" else "error"
    means, counts = measure_capture(capture, centres, window, mode, names, outside)
    return centres, means, counts, source


def measure_chart(
    captures: str | Path | Sequence[str | Path],
    reference: xr.DataArray,
    settings: Mapping | None = None,
    patches_csv: str | Path | None = None,
    stereo_json: str | Path | None = None,
    truth_zarr: str | Path | None = None,
) -> pd.DataFrame:
    """Patch table of a chart: measure every patch of ``reference`` in the capture.

    ``captures``: the fused cube path, or ``[left, right]`` per-camera cube paths (named
    ``<camera>.zarr``); ``settings``: config ``spectral`` (window_px, intensity, patches);
    ``truth_zarr``: the synthetic truth of this chart (``<truth>/charts/<chart>.zarr``).

    Centres come from ``locate_patches`` per capture; the fused cube's windows leaving its
    crop give NaN (a warning), a per-camera cube's raise.  ``n_pixels`` is the smallest count
    over the captures.

    Parameters
    ----------
    captures : str, pathlib.Path or sequence of them
        Fused cube store, or the two per-camera stores, left first.
    reference : xarray.DataArray
        Reference reflectances (wavelength, patch) (``read_reference``); its patch names.
    settings : mapping, optional
        Config ``spectral`` (``window_px``, ``intensity``, ``patches``).
    patches_csv, stereo_json, truth_zarr : str or pathlib.Path, optional
        Patch-centre sources (``locate_patches``).

    Returns
    -------
    pandas.DataFrame
        One row per patch, columns ``PATCH_COLUMNS``: ``name``, ``row``/``col`` (px in the
        first capture), ``u``/``v`` (patches.csv, NaN without), ``source``, ``n_pixels`` and
        the mean normalised intensity of each channel R_bg .. B_y.

    Raises
    ------
    InputError
        If the captures do not give all six channels, or as ``open_capture`` /
        ``locate_patches`` / ``measure_patches``.
    """
    settings = settings or {}
    paths = [Path(captures)] if isinstance(captures, str | Path) else [Path(p) for p in captures]
    names = [str(n) for n in reference["patch"].values]
    refl = np.asarray(reference)
    sources = {"csv": patches_csv, "stereo": stereo_json, "truth": truth_zarr}
    parts = []
    for k, path in enumerate(paths):
        capture = open_capture(path, camera=None if len(paths) == 1 else path.stem)
        role = "fused" if is_fused(capture) else ("left", "right")[min(k, 1)]
        parts.append((capture.channels, *_measure_one(capture, names, refl, settings, sources,
                                                       role)))  # fmt: skip
    labels = [c for p in parts for c in p[0]]
    means = np.vstack([p[2] for p in parts])
    missing = [c for c in CHANNELS if c not in labels]
    if missing:
        raise InputError(
            f"captures {[str(p) for p in paths]} lack channels {missing}",
            fix="give the fused cube or both per-camera cubes",
        )
    means = means[[labels.index(c) for c in CHANNELS]]
    counts = np.min(np.vstack([p[3] for p in parts]), axis=0)
    table = pd.DataFrame({"name": names, "row": parts[0][1][:, 0], "col": parts[0][1][:, 1]})
    table["u"], table["v"] = np.nan, np.nan
    if patches_csv is not None and Path(patches_csv).is_file():
        uv = read_patch_centres(patches_csv, names)
        table["u"], table["v"] = uv["u"].to_numpy(), uv["v"].to_numpy()
    table["source"] = "+".join(dict.fromkeys(p[4] for p in parts))
    table["n_pixels"] = counts
    for i, ch in enumerate(CHANNELS):
        table[ch] = means[i]
    bad = table.loc[table["n_pixels"] == 0, "name"].tolist()
    if bad:
        LOG.warning("patches without a usable pixel (saturated/masked): %s", bad)
    return table[list(PATCH_COLUMNS)]


def read_patch_table(path: str | Path) -> pd.DataFrame:
    """A patch table written by the calibration rule (``patches_<chart>.csv``).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV written from ``measure_chart``'s table.

    Returns
    -------
    pandas.DataFrame
        The table, ``name`` as str.

    Raises
    ------
    InputError
        If the file is missing or lacks a column of ``PATCH_COLUMNS``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("patch table is missing", path=path, fix="rerun spectral_calibration")
    table = pd.read_csv(path)
    missing = [c for c in PATCH_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(f"patch table lacks columns {missing}", path=path)
    table["name"] = table["name"].astype(str)
    return table


def usable(
    table: pd.DataFrame, reference: xr.DataArray, channels: Sequence[str] = CHANNELS
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Intensities (K, N), reflectances (36, N) and names of the patches measured (finite)."""
    ok = np.all(np.isfinite(table[list(channels)].to_numpy()), axis=1)
    names = table.loc[ok, "name"].tolist()
    missing = [n for n in names if n not in set(reference["patch"].values)]
    if missing:
        raise InputError(f"patches {missing} are not in the reference")
    if len(names) < len(channels) + 2:
        failed = table.loc[~ok, "name"].tolist()
        raise InputError(
            f"only {len(names)} of {len(table)} patches have usable pixels; without: {failed}",
            fix="check the patch positions and the capture's valid mask / saturation there",
        )
    intens = table.loc[ok, list(channels)].to_numpy(dtype=np.float64).T
    refl = np.asarray(reference.sel(patch=names), dtype=np.float64)
    return intens, refl, names
