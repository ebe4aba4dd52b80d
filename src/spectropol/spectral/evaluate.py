"""Honest evaluation of every estimator: on the independent test chart and by leave-one-out.

For each method in ``estimators.METHODS`` and each channel set (6 channels; the 3 channels
R_bg G_bg B_bg of the BG39 camera alone, the method's comparison), M is fitted on the training
chart and applied to the test chart (``evaluation = test``); ``loo`` predicts each training
patch from an M fitted on the other patches (hyper-parameters re-chosen in every fold).
The long table has per-patch rows (``kind = patch``) and mean / median / p95 rows
(``kind = aggregate``) of the metrics in ``metrics.METRICS``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import xarray as xr

from ..core.constants import CHANNELS
from .chart import usable
from .estimators import METHODS, estimate, loo_predict
from .metrics import METRICS, aggregate, patch_metrics

CHANNEL_SETS: dict[int, tuple[str, ...]] = {6: CHANNELS, 3: CHANNELS[:3]}
"""Channel sets compared: all six, and the BG39 camera's R G B."""

METRIC_COLUMNS: tuple[str, ...] = ("evaluation", "method", "channels", "kind", "patch", *METRICS)


@dataclass
class Prediction:
    """Reference and estimated reflectance (36, N) of one evaluation."""

    names: list[str]
    reference: np.ndarray
    estimate: np.ndarray


def _rows(pm: pd.DataFrame, evaluation: str, method: str, k: int) -> pd.DataFrame:
    parts = []
    for kind, frame in (("patch", pm), ("aggregate", aggregate(pm))):
        frame = frame.reset_index()
        frame.insert(0, "kind", kind)
        parts.append(frame)
    out = pd.concat(parts, ignore_index=True)
    out.insert(0, "channels", k)
    out.insert(0, "method", method)
    out.insert(0, "evaluation", evaluation)
    return out[list(METRIC_COLUMNS)]


def evaluate(
    train: pd.DataFrame,
    test: pd.DataFrame,
    ref_train: xr.DataArray,
    ref_test: xr.DataArray,
    methods: Sequence[str] = METHODS,
    channel_sets: dict[int, tuple[str, ...]] | None = None,
) -> tuple[pd.DataFrame, dict[tuple[str, str, int], Prediction]]:
    """Metrics table (METRIC_COLUMNS) and predictions keyed by (evaluation, method, channels).

    Per channel set and method: M fitted on the training patches and applied to the test
    patches (``test``), and leave-one-out on the training patches (``loo``); module docstring.

    Parameters
    ----------
    train, test : pandas.DataFrame
        Patch tables (``measure_chart``) of the training and test charts; patches without a
        finite measurement are left out.
    ref_train, ref_test : xarray.DataArray
        Their reference reflectances (wavelength, patch), 0..1.
    methods : sequence of str
        Estimators to evaluate.
    channel_sets : dict of int to tuple of str, optional
        Channel sets keyed by their size (default ``CHANNEL_SETS``).

    Returns
    -------
    metrics : pandas.DataFrame
        Long table with columns ``METRIC_COLUMNS``.
    predictions : dict
        ``Prediction`` (names, reference, estimate (36, N)) keyed by
        (evaluation, method, channel count).

    Raises
    ------
    InputError
        Fewer usable patches than channels + 2, or a patch not in the reference.
    """
    channel_sets = CHANNEL_SETS if channel_sets is None else channel_sets
    tables, preds = [], {}
    for k, chans in channel_sets.items():
        i_tr, r_tr, n_tr = usable(train, ref_train, chans)
        i_te, r_te, n_te = usable(test, ref_test, chans)
        for method in methods:
            m = estimate(i_tr, r_tr, method).matrix
            runs = {
                "test": Prediction(n_te, r_te, m @ i_te),
                "loo": Prediction(n_tr, r_tr, loo_predict(i_tr, r_tr, method)),
            }
            for evaluation, pred in runs.items():
                preds[(evaluation, method, k)] = pred
                pm = patch_metrics(pred.reference, pred.estimate, pred.names)
                tables.append(_rows(pm, evaluation, method, k))
    return pd.concat(tables, ignore_index=True), preds


def summary(metrics: pd.DataFrame, statistic: str = "mean") -> pd.DataFrame:
    """One row per (evaluation, channels, method) with the ``statistic`` of every metric.

    Parameters
    ----------
    metrics : pandas.DataFrame
        The long table of ``evaluate``.
    statistic : str
        ``mean``, ``median`` or ``p95``.

    Returns
    -------
    pandas.DataFrame
        Indexed by (evaluation, channels, method), sorted; one column per metric in METRICS.

    Examples
    --------
    >>> metrics = pd.DataFrame({"evaluation": "test", "method": ["pinv", "wiener"],
    ...     "channels": 6, "kind": "aggregate", "patch": "mean", "rmse": [0.04, 0.03],
    ...     "gfc": [0.99, 0.995], "gfc_cosine": [0.98, 0.99], "de2000": [2.0, 1.5]})
    >>> table = summary(metrics)
    >>> table.index.tolist(), table["rmse"].tolist()
    ([('test', 6, 'pinv'), ('test', 6, 'wiener')], [0.04, 0.03])
    """
    agg = metrics[(metrics["kind"] == "aggregate") & (metrics["patch"] == statistic)]
    return agg.set_index(["evaluation", "channels", "method"])[list(METRICS)].sort_index()


def improvement(
    metrics: pd.DataFrame,
    method: str,
    baseline: str = "pinv",
    evaluation: str = "test",
    channels: int = 6,
) -> float:
    """Relative reduction of mean RMSE of ``method`` versus ``baseline`` (0.3 = 30 % lower).

    Parameters
    ----------
    metrics : pandas.DataFrame
        The long table of ``evaluate``.
    method, baseline : str
        The estimators compared.
    evaluation : str
        ``test`` or ``loo``.
    channels : int
        Channel-set size.

    Returns
    -------
    float
        ``1 - rmse(method) / rmse(baseline)`` of the mean RMSEs; NaN if the baseline's is 0.

    Examples
    --------
    >>> metrics = pd.DataFrame({"evaluation": "test", "method": ["pinv", "wiener"],
    ...     "channels": 6, "kind": "aggregate", "patch": "mean", "rmse": [0.04, 0.03],
    ...     "gfc": [0.99, 0.995], "gfc_cosine": [0.98, 0.99], "de2000": [2.0, 1.5]})
    >>> round(improvement(metrics, "wiener"), 6)
    0.25
    """
    table = summary(metrics)
    base = float(table.loc[(evaluation, channels, baseline), "rmse"])
    value = float(table.loc[(evaluation, channels, method), "rmse"])
    return float(np.nan) if base == 0 else 1.0 - value / base
