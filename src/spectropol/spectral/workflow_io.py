"""Inputs of the spectral rules, resolved from the run's Plan (used by spectral.smk).

Kept here (not in the .smk) so the rule file holds only rules and the logic is testable.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from ..workflow import SYNTHETIC_TRUTH, Plan

STEREO_JSON = "results/calibration/stereo.json"
SETTINGS_KEYS: tuple[str, ...] = ("method", "intensity", "window_px", "patches")


def chart_cubes(plan: Plan, chart: str, fused: bool) -> list[str]:
    """The fused cube of a chart, or both per-camera cubes (left first) without fusion."""
    if fused:
        return [f"results/cubes/charts/{chart}.zarr"]
    return [
        f"results/cubes/charts/{chart}/{cam}.zarr" for cam in (plan.rig["left"], plan.rig["right"])
    ]


def chart_inputs(plan: Plan, chart: str, fused: bool) -> dict[str, Any]:
    """Captures, reference, optional patches.csv, stereo record (fused) and, for a synthetic
    session, the chart's truth store (patch centres)."""
    inputs: dict[str, Any] = {
        "cubes": chart_cubes(plan, chart, fused),
        "reference": plan.reference(chart),
    }
    if plan.source == "synthetic" or os.path.exists(plan.patches(chart)):
        inputs["patches"] = plan.patches(chart)
    if fused:
        inputs["stereo"] = STEREO_JSON
    truth = chart_truth(plan, chart)
    if truth is not None:
        inputs["truth"] = truth
    return inputs


def chart_truth(plan: Plan, chart: str) -> str | None:
    """The synthetic truth store of a chart (patch centres); None for a real session."""
    return f"{SYNTHETIC_TRUTH}/charts/{chart}.zarr" if plan.source == "synthetic" else None


def spectral_settings(config: Mapping[str, Any]) -> dict[str, Any]:
    """The ``spectral`` config keys the measurement and the estimators read."""
    cfg = config.get("spectral", {}) or {}
    return {k: cfg[k] for k in SETTINGS_KEYS if k in cfg}
