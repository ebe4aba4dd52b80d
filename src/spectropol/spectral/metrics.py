"""Reflectance-estimation metrics, per patch, on a 0..1 reflectance scale.

For reference r and estimate r_hat (36 samples, 380..730 nm step 10):

* ``rmse``        sqrt(mean((r - r_hat)^2)).
* ``gfc``         the method's "GFC": 1 - ||r - r_hat||_2 / 36.  On the 0..1 scale used here
  ||e||_2 = 6 RMSE, so gfc = 1 - RMSE / 6 (it would differ on a 0..100 scale).
* ``gfc_cosine``  the standard goodness-of-fit coefficient |r . r_hat| / (||r|| ||r_hat||).
* ``de2000``      CIEDE2000 between the CIELAB colours of r and r_hat under CIE D65 with the
  CIE 1931 2-degree observer (colour-science: spectrum -> XYZ by integration on the 10 nm grid
  -> Lab relative to the white r = 1 under the same illuminant -> delta_E CIE 2000).  Estimates
  are not clipped.

``aggregate`` gives mean, median and 95th percentile of each metric.
"""

from __future__ import annotations

from functools import lru_cache

import colour
import numpy as np
import pandas as pd

from ..core.constants import WAVELENGTHS_NM

METRICS: tuple[str, ...] = ("rmse", "gfc", "gfc_cosine", "de2000")
STATISTICS: tuple[str, ...] = ("mean", "median", "p95")


def rmse(ref: np.ndarray, est: np.ndarray) -> np.ndarray:
    """Per-patch RMSE (N,) of (36, N) reflectances (reflectance units, 0..1).

    Parameters
    ----------
    ref, est
        Reference and estimated reflectances, (wavelength, patch).

    Returns
    -------
    numpy.ndarray
        RMSE per patch over the wavelengths.

    Examples
    --------
    >>> rmse(np.zeros((36, 2)), np.full((36, 2), 0.1)).round(3).tolist()
    [0.1, 0.1]
    """
    return np.sqrt(np.mean((np.asarray(ref) - np.asarray(est)) ** 2, axis=0))


def gfc_method(ref: np.ndarray, est: np.ndarray) -> np.ndarray:
    """The method's GFC (N,): 1 - ||r - r_hat||_2 / 36 (0..1 reflectance scale).

    Parameters
    ----------
    ref, est : array_like
        Reference and estimated reflectances (36, N), (wavelength, patch), 0..1.

    Returns
    -------
    numpy.ndarray
        (N,) GFC, 1 for a perfect estimate (= 1 - RMSE / 6 on this scale).

    Examples
    --------
    >>> gfc_method(np.ones((36, 1)), np.ones((36, 1))).tolist()
    [1.0]
    >>> gfc_method(np.zeros((36, 1)), np.full((36, 1), 0.1)).round(4).tolist()
    [0.9833]
    """
    return 1.0 - np.linalg.norm(np.asarray(ref) - np.asarray(est), axis=0) / WAVELENGTHS_NM.size


def gfc_cosine(ref: np.ndarray, est: np.ndarray) -> np.ndarray:
    """Standard GFC (N,): |r . r_hat| / (||r|| ||r_hat||); NaN where a spectrum is zero.

    Parameters
    ----------
    ref, est
        Reference and estimated reflectances, (wavelength, patch).

    Returns
    -------
    numpy.ndarray
        Cosine similarity per patch, 1 for proportional spectra.

    Examples
    --------
    >>> gfc_cosine(np.ones((36, 2)), np.stack([np.full(36, 0.5), np.zeros(36)], 1)).tolist()
    [1.0, nan]
    """
    ref, est = np.asarray(ref, dtype=np.float64), np.asarray(est, dtype=np.float64)
    num = np.abs(np.sum(ref * est, axis=0))
    den = np.linalg.norm(ref, axis=0) * np.linalg.norm(est, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


@lru_cache(maxsize=1)
def _colorimetry() -> tuple[
    colour.MultiSpectralDistributions, colour.SpectralDistribution, np.ndarray
]:
    shape = colour.SpectralShape(int(WAVELENGTHS_NM[0]), int(WAVELENGTHS_NM[-1]), 10)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    illuminant = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    white = colour.msds_to_XYZ(
        np.ones((1, WAVELENGTHS_NM.size)), cmfs, illuminant, method="Integration", shape=shape
    )[0]
    return cmfs, illuminant, white


def reflectance_to_lab(refl: np.ndarray) -> np.ndarray:
    """CIELAB (N, 3) of reflectances (36, N) under D65, CIE 1931 2-degree observer.

    Parameters
    ----------
    refl : array_like
        Reflectances (36, N) on ``WAVELENGTHS_NM``, 0..1 (not clipped).

    Returns
    -------
    numpy.ndarray
        (N, 3) L*, a*, b*, relative to the perfect white (r = 1) under D65.

    Examples
    --------
    >>> reflectance_to_lab(np.ones((36, 1))).round(6).tolist()
    [[100.0, 0.0, 0.0]]
    """
    cmfs, illuminant, white = _colorimetry()
    xyz = colour.msds_to_XYZ(
        np.asarray(refl, dtype=np.float64).T,
        cmfs,
        illuminant,
        method="Integration",
        shape=cmfs.shape,
    )
    return colour.XYZ_to_Lab(xyz / white[1], colour.XYZ_to_xy(white / white[1]))


def de2000(ref: np.ndarray, est: np.ndarray) -> np.ndarray:
    """Per-patch CIEDE2000 (N,) between reference and estimated reflectance, D65 / 2 deg.

    Parameters
    ----------
    ref, est : array_like
        Reference and estimated reflectances (36, N), 0..1 (not clipped).

    Returns
    -------
    numpy.ndarray
        (N,) delta E 2000 of their CIELAB colours (``reflectance_to_lab``).

    Examples
    --------
    >>> ref = np.full((36, 2), 0.5)
    >>> est = np.stack([np.full(36, 0.5), np.full(36, 0.4)], axis=1)
    >>> de2000(ref, est).round(2).tolist()
    [0.0, 4.94]
    """
    return np.asarray(
        colour.delta_E(reflectance_to_lab(ref), reflectance_to_lab(est), method="CIE 2000")
    )


def patch_metrics(ref: np.ndarray, est: np.ndarray, names: list[str] | None = None) -> pd.DataFrame:
    """DataFrame indexed by patch name with one column per metric in METRICS.

    Parameters
    ----------
    ref, est : array_like
        Reference and estimated reflectances (36, N), 0..1.
    names : list of str, optional
        Patch names (default ``"0"``, ``"1"``, ...).

    Returns
    -------
    pandas.DataFrame
        Index ``patch``; columns ``rmse``, ``gfc``, ``gfc_cosine`` (1), ``de2000`` (delta E).

    Examples
    --------
    >>> ref = np.full((36, 2), 0.5)
    >>> est = np.stack([np.full(36, 0.5), np.full(36, 0.4)], axis=1)
    >>> table = patch_metrics(ref, est, ["a", "b"])
    >>> table.columns.tolist()
    ['rmse', 'gfc', 'gfc_cosine', 'de2000']
    >>> table.loc["b"].round(3).tolist()
    [0.1, 0.983, 1.0, 4.943]
    """
    ref = np.asarray(ref, dtype=np.float64)
    est = np.asarray(est, dtype=np.float64)
    index = names if names is not None else [str(i) for i in range(ref.shape[1])]
    return pd.DataFrame(
        {
            "rmse": rmse(ref, est),
            "gfc": gfc_method(ref, est),
            "gfc_cosine": gfc_cosine(ref, est),
            "de2000": de2000(ref, est),
        },
        index=pd.Index(index, name="patch"),
    )


def aggregate(per_patch: pd.DataFrame) -> pd.DataFrame:
    """Mean, median and 95th percentile (rows) of each metric column.

    Parameters
    ----------
    per_patch : pandas.DataFrame
        One row per patch, one column per metric (``patch_metrics``).

    Returns
    -------
    pandas.DataFrame
        Rows ``mean``, ``median``, ``p95`` (pandas' linear-interpolated quantile), the same
        columns.

    Examples
    --------
    >>> import pandas as pd
    >>> stats = aggregate(pd.DataFrame({"rmse": [0.0, 0.1]}))
    >>> stats.index.tolist(), stats["rmse"].round(3).tolist()
    (['mean', 'median', 'p95'], [0.05, 0.05, 0.095])
    """
    return pd.DataFrame(
        {"mean": per_patch.mean(), "median": per_patch.median(), "p95": per_patch.quantile(0.95)},
    ).T.rename_axis("patch")
