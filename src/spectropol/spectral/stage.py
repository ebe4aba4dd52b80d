"""The two workflow steps, callable without Snakemake.

``calibrate_chart``: measure the training chart, fit M with ``spectral.method`` (None = the
project default), write ``M.csv`` (rows wavelength_nm, columns channels), ``M.zarr`` (labelled
DataArray ``M``; attrs include ``uncertainty_bias_per_energy``, the per-pixel uncertainty model
of ``calibrate_uncertainty`` that products turn into ``reflectance_std``) and
``patches_<chart>.csv``.  Given the flat-field masters it checks the chart's exposure against
the white frames' (``spectral.exposure``: report / correct / off; ``exposure_*`` attrs and the
log); given the session's dark and white frames too, it adds their noise model
(``noise_read`` / ``noise_shot`` attrs: the sensor term of ``reflectance_std``).

``evaluate_charts``: measure the test chart, evaluate every estimator with 6 and 3 channels on
it and by leave-one-out on the training patches, write ``metrics.csv``, ``patches_<chart>.csv``
and the PNG figures (spectra per patch of the train LOO and test predictions, per-patch metrics).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from ..core.constants import CHANNELS, WAVELENGTHS_NM
from ..core.errors import InputError
from ..io import read_zarr, write_csv, write_zarr
from .chart import measure_chart, read_patch_table, usable
from .estimators import DEFAULT_METHOD, calibrate_uncertainty, fit_matrix, resolve_method
from .evaluate import evaluate, summary
from .exposure import EXPOSURE_TOLERANCE, check_exposure, white_level
from .figures import channels_figure, metrics_figure, spectra_figure
from .noise import session_noise
from .reference import read_reference

LOG = logging.getLogger(__name__)


def _plain(value: object) -> object:
    """An attr value as zarr stores it: numbers as float, number lists as float lists, else str."""
    if isinstance(value, int | float | np.floating):
        return float(value)
    if isinstance(value, list | tuple | np.ndarray) and all(
        isinstance(v, int | float | np.floating) for v in value
    ):
        return [float(v) for v in value]
    return str(value)


def write_matrix(matrix: xr.DataArray, csv_path: str | Path, zarr_path: str | Path) -> None:
    """M as CSV (index wavelength_nm, one column per channel) and as a zarr DataArray.

    Both written atomically; the CSV with 9 significant digits, the zarr variable named ``M``
    with its attrs made JSON-plain (numbers, lists of numbers, else strings).

    Parameters
    ----------
    matrix : xarray.DataArray
        M (wavelength: 36, channel) from ``fit_matrix``.
    csv_path : str or pathlib.Path
        Target ``M.csv``.
    zarr_path : str or pathlib.Path
        Target ``M.zarr``.

    Examples
    --------
    >>> import tempfile
    >>> M = xr.DataArray(np.full((36, 6), 0.5), dims=("wavelength", "channel"),
    ...                  coords={"wavelength": WAVELENGTHS_NM, "channel": list(CHANNELS)},
    ...                  attrs={"method": "pinv"})
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_matrix(M, f"{folder}/M.csv", f"{folder}/M.zarr")
    ...     from_csv, from_zarr = read_matrix(f"{folder}/M.csv"), read_matrix(f"{folder}/M.zarr")
    >>> from_csv.shape, bool((from_csv == from_zarr).all()), from_zarr.attrs["method"]
    ((36, 6), True, 'pinv')
    """
    frame = pd.DataFrame(
        np.asarray(matrix),
        index=pd.Index(WAVELENGTHS_NM, name="wavelength_nm"),
        columns=[str(c) for c in matrix["channel"].values],
    )
    write_csv(csv_path, frame, float_format="%.9g")
    attrs = {k: _plain(v) for k, v in matrix.attrs.items()}
    write_zarr(matrix.assign_attrs(attrs).rename("M"), zarr_path)


def read_matrix(path: str | Path) -> xr.DataArray:
    """M (wavelength, channel) from ``M.zarr`` or ``M.csv``.

    Parameters
    ----------
    path : str or pathlib.Path
        ``*.zarr`` (read with its attrs) or a CSV as ``write_matrix`` writes it.

    Returns
    -------
    xarray.DataArray
        ``M`` float64 (wavelength: 36, channel), the CSV's columns reordered to ``CHANNELS``.

    Raises
    ------
    InputError
        Missing or incomplete store or file, or a CSV without the 36 wavelength rows and the
        six channel columns.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "M.csv"
    ...     _ = path.write_text("wavelength_nm,R_bg\\n380,0.1\\n")
    ...     try:
    ...         read_matrix(path)
    ...     except InputError as err:
    ...         print(err.what.split(" and ")[0])
    matrix table has columns ['R_bg']
    """
    path = Path(path)
    if path.suffix == ".zarr":
        return read_zarr(path, ("M",))["M"]
    if not path.is_file():
        raise InputError(
            "reconstruction matrix is missing", path=path, fix="run the spectral_calibration rule"
        )
    frame = pd.read_csv(path, index_col=0)
    missing = [c for c in CHANNELS if c not in frame.columns]
    if missing or not np.array_equal(frame.index.to_numpy(dtype=float), WAVELENGTHS_NM):
        raise InputError(
            f"matrix table has columns {list(frame.columns)} and rows {list(frame.index)[:3]}...",
            path=path,
            fix=f"expected wavelength rows 380..730 step 10 and columns {list(CHANNELS)}",
        )
    return xr.DataArray(
        frame[list(CHANNELS)].to_numpy(dtype=np.float64),  # columns found by label
        dims=("wavelength", "channel"),
        coords={"wavelength": WAVELENGTHS_NM, "channel": np.array(CHANNELS, dtype=object)},
        name="M",
    )


def calibrate_chart(
    captures: str | Path | list[str | Path],
    reference_csv: str | Path,
    settings: Mapping | None,
    out_csv: str | Path,
    out_zarr: str | Path,
    out_patches: str | Path,
    patches_csv: str | Path | None = None,
    stereo_json: str | Path | None = None,
    truth_zarr: str | Path | None = None,
    flatfield: Mapping[str, str | Path] | None = None,
    frames: Mapping[str, Mapping[str, list[str | Path]]] | None = None,
) -> xr.DataArray:
    """Measure the training chart, fit M, write M.csv, M.zarr and the patch table.

    Parameters
    ----------
    captures : str, pathlib.Path or list of them
        Fused cube, or the two per-camera cubes (``measure_chart``).
    reference_csv : str or pathlib.Path
        The chart's ``reference.csv``.
    settings : mapping or None
        Config ``spectral`` (``method``, ``intensity``, ``window_px``, ``patches``,
        ``exposure``, ``exposure_tolerance``, ``white_reflectance``).
    out_csv, out_zarr : str or pathlib.Path
        Targets of M (``write_matrix``).
    out_patches : str or pathlib.Path
        Target of the patch table (CSV).
    patches_csv, stereo_json, truth_zarr : str or pathlib.Path, optional
        Patch-centre sources (``locate_patches``).
    flatfield : mapping, optional
        Camera -> flat-field master zarr: enables the chart / white exposure check
        (``spectral.exposure.check_exposure``).
    frames : mapping, optional
        Camera -> ``{"dark": paths, "white": paths}`` raw frames (with ``flatfield``): the
        session noise model (``spectral.noise.session_noise``) in M's attrs.

    Returns
    -------
    xarray.DataArray
        M (wavelength: 36, channel: 6), attrs as ``fit_matrix`` plus ``n_patches``,
        ``default_method``, ``intensity``, ``window_px``, ``patch_source``,
        ``uncertainty_bias_per_energy`` and, when checked / measured, ``exposure_*``
        (``ExposureCheck.to_attrs``) and ``noise_read`` / ``noise_shot``.

    Raises
    ------
    InputError
        As ``read_reference``, ``measure_chart`` and ``fit_matrix``, or too few usable patches,
        or a bad ``spectral.exposure``.
    """
    settings = dict(settings or {})
    method = resolve_method(settings.get("method"))
    mode = str(settings.get("intensity", "half_sum"))
    reference = read_reference(reference_csv)
    table = measure_chart(captures, reference, settings, patches_csv, stereo_json, truth_zarr)
    intens, refl, names = usable(table, reference)
    extra: dict[str, object] = {}
    policy = str(settings.get("exposure", "report"))
    masters = None
    if flatfield is not None:
        # lazily: the noise model reads only a crop of the (5-MP) masters
        masters = {cam: read_zarr(p, ("white_mean", "dark_mean", "valid"), load=False)
                   for cam, p in flatfield.items()}  # fmt: skip
    if masters is not None and policy != "off":
        check, intens = check_exposure(
            intens, refl, white_level(masters, mode),
            float(settings.get("white_reflectance", 1.0)), policy,
            float(settings.get("exposure_tolerance", EXPOSURE_TOLERANCE)),
        )  # fmt: skip
        extra.update(check.to_attrs())
        ratios = ", ".join(f"{cam} {k:.3f}" for cam, k in check.camera_ratio.items())
        if check.mismatch:
            action = (
                "corrected (chart intensities divided by it)"
                if policy == "correct"
                else ("NOT corrected (set spectral.exposure: correct to divide it out)")
            )
            LOG.warning("chart / white exposure mismatch: ratio %s (tolerance %.2f); %s",
                        ratios, check.tolerance, action)  # fmt: skip
        else:
            LOG.info("chart / white exposure consistent: ratio %s", ratios)
    noise = None
    if masters is not None and frames is not None:
        noise = session_noise(frames, masters, mode)
        extra.update(noise.to_attrs())
        LOG.info("session noise model: %s", noise.to_attrs())
    matrix = fit_matrix(intens, refl, method, noise_model=noise)
    matrix.attrs.update(
        n_patches=len(names),
        default_method=DEFAULT_METHOD,
        intensity=mode,
        window_px=int(settings.get("window_px", 10)),
        patch_source=str(table["source"].iloc[0]),
        uncertainty_bias_per_energy=calibrate_uncertainty(intens, refl, method),
        **extra,
    )
    LOG.info("fitted M with %s on %d patches: %s", method, len(names), dict(matrix.attrs))
    write_csv(out_patches, table, index=False, float_format="%.7g")
    write_matrix(matrix, out_csv, out_zarr)
    return matrix


def evaluate_charts(
    train_patches: str | Path,
    test_captures: str | Path | list[str | Path],
    ref_train_csv: str | Path,
    ref_test_csv: str | Path,
    settings: Mapping | None,
    outputs: Mapping[str, str | Path],
    patches_csv: str | Path | None = None,
    stereo_json: str | Path | None = None,
    truth_zarr: str | Path | None = None,
) -> pd.DataFrame:
    """Evaluate every estimator; ``outputs`` keys: metrics, patches, spectra_train,
    spectra_test, metrics_train, metrics_test and optionally channels (3 versus 6 channels
    figure with the metrics table) (paths).  Returns the metrics table.

    Parameters
    ----------
    train_patches : str or pathlib.Path
        The training chart's patch table (``calibrate_chart``'s ``out_patches``).
    test_captures : str, pathlib.Path or list of them
        The test chart's cube(s) (``measure_chart``).
    ref_train_csv, ref_test_csv : str or pathlib.Path
        The two charts' ``reference.csv``.
    settings : mapping or None
        Config ``spectral``; ``method`` is the one shown next to ``pinv`` in the figures.
    outputs : mapping of str to path
        Output paths by the keys above.
    patches_csv, stereo_json, truth_zarr : str or pathlib.Path, optional
        Patch-centre sources of the test chart.

    Returns
    -------
    pandas.DataFrame
        The metrics table of ``evaluate`` (also written to ``outputs["metrics"]``).
    """
    settings = dict(settings or {})
    ref_train, ref_test = read_reference(ref_train_csv), read_reference(ref_test_csv)
    train = read_patch_table(train_patches)
    test = measure_chart(test_captures, ref_test, settings, patches_csv, stereo_json, truth_zarr)
    metrics, preds = evaluate(train, test, ref_train, ref_test)
    write_csv(outputs["patches"], test, index=False, float_format="%.7g")
    write_csv(outputs["metrics"], metrics, index=False, float_format="%.6g")
    chosen = resolve_method(settings.get("method"))
    shown = list(dict.fromkeys(["pinv", chosen]))
    for evaluation, key, label in (
        ("loo", "spectra_train", "training chart, leave-one-out"),
        ("test", "spectra_test", "test chart"),
    ):
        spectra_figure(
            {m: preds[(evaluation, m, 6)] for m in shown},
            outputs[key],
            f"estimated vs reference reflectance, {label}, 6 channels",
        )
    metrics_figure(metrics, "loo", outputs["metrics_train"])
    metrics_figure(metrics, "test", outputs["metrics_test"])
    if "channels" in outputs:
        channels_figure(metrics, outputs["channels"])
    LOG.info("mean metrics:\n%s", summary(metrics).to_string())
    return metrics
