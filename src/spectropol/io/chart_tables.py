"""Readers of a chart's ``reference.csv`` (spectrometer reflectances) and ``patches.csv`` (centres).

``reference.csv``: header ``wavelength_nm,<patch name>,...``, one row per wavelength (nm, any
grid, increasing), reflectance on a 0..1 scale.  The table is resampled onto
``constants.WAVELENGTHS_NM`` (380..730 nm step 10) by linear interpolation; the input grid must
cover 380..730 nm (no extrapolation).

``patches.csv``: header ``name,u,v``; ``u`` = column, ``v`` = row, in the LEFT camera's raw pixel
coordinates (pixel centres at integers).  Names must match the reference columns.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from ..core.constants import WAVELENGTHS_NM
from ..core.errors import InputError

REFERENCE_FIX = "header wavelength_nm,<patch>,..., one row of numbers per wavelength"
NEGATIVE_TOLERANCE = -0.05
"""Lowest reference reflectance accepted (spectrometer noise on dark patches)."""


def resample_reflectance(
    wavelengths_nm: np.ndarray, values: np.ndarray, path: str | Path | None = None
) -> np.ndarray:
    """Linearly resample reflectances ``values`` (L, N) on ``wavelengths_nm`` (L,) to (36, N).

    Parameters
    ----------
    wavelengths_nm : array_like
        (L,) strictly increasing wavelengths, nm, covering 380..730 nm.
    values : array_like
        (L, N) reflectances, 0..1.
    path : str or pathlib.Path, optional
        Named by errors.

    Returns
    -------
    numpy.ndarray
        (36, N) float64 on ``WAVELENGTHS_NM`` (380..730 nm step 10).

    Raises
    ------
    InputError
        Row count mismatch, wavelengths not increasing, or not covering 380..730 nm.

    Examples
    --------
    >>> out = resample_reflectance([300.0, 800.0], [[0.0], [1.0]])
    >>> out.shape, out[[0, -1], 0].round(3).tolist()
    ((36, 1), [0.16, 0.86])
    """
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    if wl.ndim != 1 or vals.shape[0] != wl.size:
        raise InputError(
            f"reflectance table has {wl.size} wavelengths for {vals.shape[0]} rows",
            path=path,
            fix="give one row per wavelength",
        )
    if np.any(np.diff(wl) <= 0):
        raise InputError(
            "wavelength_nm must be strictly increasing",
            path=path,
            fix="sort the rows by wavelength and remove duplicates",
        )
    lo, hi = WAVELENGTHS_NM[0], WAVELENGTHS_NM[-1]
    if wl[0] > lo or wl[-1] < hi:
        raise InputError(
            f"wavelengths {wl[0]:g}..{wl[-1]:g} nm do not cover {lo}..{hi} nm",
            path=path,
            fix="measure (or extrapolate yourself) the full 380..730 nm range",
        )
    out = np.empty((WAVELENGTHS_NM.size, vals.shape[1]))
    for j in range(vals.shape[1]):
        out[:, j] = np.interp(WAVELENGTHS_NM, wl, vals[:, j])
    return out


def read_reference(path: str | Path) -> xr.DataArray:
    """Reference reflectances, DataArray (wavelength: 36, patch: N), 0..1, float64.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``reference.csv`` (module docstring), resampled by ``resample_reflectance``.

    Returns
    -------
    xarray.DataArray
        ``reflectance`` (wavelength nm, patch names in column order); attrs ``units`` "1",
        ``long_name``, ``source``.

    Raises
    ------
    InputError
        Missing or unparsable file, no ``wavelength_nm`` column or no patch, duplicate names,
        non-numeric or non-finite values, values above 2 (percent), or a grid not covering
        380..730 nm.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "reference.csv"
    ...     _ = path.write_text("wavelength_nm,white,grey\\n380,0.9,0.2\\n730,0.9,0.4\\n")
    ...     ref = read_reference(path)
    >>> ref.dims, ref.shape, ref.patch.values.tolist()
    (('wavelength', 'patch'), (36, 2), ['white', 'grey'])
    >>> ref.sel(patch="grey").values[[0, -1]].round(3).tolist()
    [0.2, 0.4]
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(
            "reference reflectance table is missing",
            path=path,
            fix="add reference.csv (header wavelength_nm,<patch>,...)",
        )
    try:
        table = pd.read_csv(path)
    except Exception as exc:  # pandas raises several parser error types
        raise InputError(
            f"reference.csv cannot be parsed ({exc})", path=path, fix=REFERENCE_FIX
        ) from None
    if "wavelength_nm" not in table.columns or table.shape[1] < 2:
        raise InputError(
            f"header is {list(table.columns)[:4]}...",
            path=path,
            fix="first column wavelength_nm, then one column per patch",
        )
    names = [str(c) for c in table.columns if c != "wavelength_nm"]
    if len(set(names)) != len(names):
        raise InputError(
            "duplicate patch names in the header", path=path, fix="name each patch once"
        )
    try:
        values = table[names].to_numpy(dtype=np.float64)
        wl = table["wavelength_nm"].to_numpy(dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"non-numeric entries ({exc})", path=path, fix=REFERENCE_FIX) from None
    if not np.all(np.isfinite(values)):
        raise InputError(
            "reference holds empty or non-finite values",
            path=path,
            fix="give a number for every patch at every wavelength",
        )
    if values.min() < NEGATIVE_TOLERANCE:
        raise InputError(
            f"reflectances go down to {values.min():g}, below 0",
            path=path,
            fix="give reflectance on a 0..1 scale (noise above "
            f"{NEGATIVE_TOLERANCE:g} is accepted); check the column order",
        )
    if values.max() > 2.0:
        raise InputError(
            f"reflectances reach {values.max():g}: looks like percent",
            path=path,
            fix="give reflectance on a 0..1 scale",
        )
    return xr.DataArray(
        resample_reflectance(wl, values, path),
        dims=("wavelength", "patch"),
        coords={"wavelength": WAVELENGTHS_NM, "patch": np.array(names, dtype=object)},
        attrs={"units": "1", "long_name": "reference reflectance", "source": str(path)},
        name="reflectance",
    )


def read_patch_centres(path: str | Path, names: list[str] | None = None) -> pd.DataFrame:
    """Patch centres from ``patches.csv``: DataFrame indexed by name with float columns u, v.

    With ``names`` (the reference's patches), rows are returned in that order and every name
    must be present.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``patches.csv`` (``name,u,v``; u = column, v = row, left-camera raw px).
    names : list of str, optional
        Patch names to return, in order.

    Returns
    -------
    pandas.DataFrame
        Index ``name``; float64 columns ``u``, ``v`` (px).

    Raises
    ------
    InputError
        Missing or unparsable file, another header, a non-finite centre, or a name of
        ``names`` without a row.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "patches.csv"
    ...     _ = path.write_text("name,u,v\\nwhite,10,20.5\\ngrey,30,20.5\\n")
    ...     centres = read_patch_centres(path, ["grey", "white"])
    >>> centres.index.tolist(), centres["u"].tolist(), centres["v"].tolist()
    (['grey', 'white'], [30.0, 10.0], [20.5, 20.5])
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(
            "patch-centre table is missing",
            path=path,
            fix="add patches.csv (name,u,v) or set spectral.patches to detect",
        )
    try:
        table = pd.read_csv(path)
    except Exception as exc:
        raise InputError(
            f"patches.csv cannot be parsed ({exc})", path=path, fix="a CSV with header name,u,v"
        ) from None
    if list(table.columns[:3]) != ["name", "u", "v"]:
        raise InputError(f"header is {list(table.columns)}", path=path, fix="use name,u,v")
    table["name"] = table["name"].astype(str)
    table = table.set_index("name")[["u", "v"]].astype(np.float64)
    if not np.all(np.isfinite(table.to_numpy())):
        raise InputError(
            "non-finite patch centre", path=path, fix="give a number u and v for every patch"
        )
    if names is not None:
        missing = [n for n in names if n not in table.index]
        if missing:
            raise InputError(
                f"patches {missing} of the reference have no centre",
                path=path,
                fix="give one row per reference column",
            )
        table = table.loc[list(names)]
    return table
