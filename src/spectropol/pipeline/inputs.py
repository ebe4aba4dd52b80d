"""Input functions of the rules, resolved from the run's Plan (used by the .smk files).

Kept here (not in the .smk) so the rule files hold only rules and the logic is testable.
Every path comes from ``spectropol.io.paths``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..core.constants import CAMERAS
from ..io.paths import RESULTS, root_of
from .plan import Plan

STEREO_JSON = str(RESULTS.stereo_json)
SETTINGS_KEYS: tuple[str, ...] = (
    "method", "intensity", "window_px", "patches", "exposure", "exposure_tolerance",
    "white_reflectance",
)  # fmt: skip


def chart_cubes(plan: Plan, chart: str, fused: bool) -> list[str]:
    """The fused cube of a chart, or both per-camera cubes (left first) without fusion."""
    if fused:
        return [str(RESULTS.fused("charts", chart))]
    return [
        str(RESULTS.cube("charts", chart, cam)) for cam in (plan.rig["left"], plan.rig["right"])
    ]


def chart_inputs(plan: Plan, chart: str, fused: bool) -> dict[str, Any]:
    """Captures, reference, optional patches.csv, stereo record (fused) and, for a synthetic
    session, the chart's truth store (patch centres).

    Parameters
    ----------
    plan : Plan
        The run's plan.
    chart : str
        Chart name.
    fused : bool
        Measure on the fused cube (else both per-camera cubes).

    Returns
    -------
    dict
        ``cubes`` (list of paths), ``reference``, and when they apply ``patches``, ``stereo``
        and ``truth``.

    Examples
    --------
    >>> from spectropol.pipeline import resolve_plan
    >>> plan = resolve_plan({"source": "synthetic", "synthetic": {"size": "small"}})
    >>> inputs = chart_inputs(plan, "train", fused=False)
    >>> inputs["cubes"]
    ['results/cubes/charts/train/bg.zarr', 'results/cubes/charts/train/y.zarr']
    >>> sorted(inputs)
    ['cubes', 'patches', 'reference', 'truth']
    """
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
    if plan.source != "synthetic":
        return None
    return str(RESULTS.synthetic_truth.capture("charts", chart))


def spectral_settings(
    config: Mapping[str, Any], rig: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The ``spectral`` config keys the measurement and the estimators read.

    ``white_reflectance`` left null (the default) is the rig's (``rig.yaml``
    ``white_reflectance``; the synthetic rig's white diffuser), else absent (the stage's 1.0).

    Parameters
    ----------
    config : mapping
        The workflow config.
    rig : mapping, optional
        The run's rig facts (``Plan.rig``).

    Returns
    -------
    dict
        The keys of ``SETTINGS_KEYS`` that ``spectral:`` gives (a null ``white_reflectance``
        resolved from ``rig`` or left out).

    Examples
    --------
    >>> spectral_settings({"spectral": {"method": "pinv", "train_chart": "cc24"}})
    {'method': 'pinv'}
    >>> spectral_settings({"spectral": {"white_reflectance": None}}, {"white_reflectance": 0.92})
    {'white_reflectance': 0.92}
    >>> spectral_settings({"spectral": {"white_reflectance": 0.99}}, {"white_reflectance": 0.92})
    {'white_reflectance': 0.99}
    """
    cfg = config.get("spectral", {}) or {}
    settings = {k: cfg[k] for k in SETTINGS_KEYS if k in cfg}
    if settings.get("white_reflectance") is None:
        settings.pop("white_reflectance", None)
        if (rig or {}).get("white_reflectance") is not None:
            settings["white_reflectance"] = float(rig["white_reflectance"])
    return settings


def scene_inputs(plan: Plan, scene: str) -> dict[str, str]:
    """Inputs of rule ``scene_products`` for ``scene``: the published pair + Misc files in
    published mode, else the fused cube, M.csv and M.zarr
    (whose attrs hold the reflectance uncertainty model).

    Parameters
    ----------
    plan : Plan
        The run's plan.
    scene : str
        Scene name.

    Returns
    -------
    dict of str to str
        Published: ``bg``, ``y`` and the Misc files; else ``cube``, ``matrix``, ``matrix_zarr``.

    Raises
    ------
    InputError
        If ``scene`` is not in the plan.

    Examples
    --------
    >>> from spectropol.pipeline import resolve_plan
    >>> plan = resolve_plan({"source": "synthetic", "synthetic": {"size": "small"}})
    >>> scene_inputs(plan, "flip_02")["cube"]
    'results/cubes/scenes/flip_02.zarr'
    >>> from spectropol.core.errors import InputError
    >>> try:
    ...     scene_inputs(plan, "nope")
    ... except InputError as err:
    ...     print(err.what)
    scene 'nope' is not in the synthetic session (it has scenes: specular_00, depths_01, ...)
    """
    plan.check_name("scenes", scene)
    if plan.source == "published":
        from ..io.published import data_path, misc_paths  # noqa: PLC0415 - published mode only

        inputs = {cam: str(data_path(plan.raw_dir, cam, scene)) for cam in CAMERAS}
        return inputs | {k: str(v) for k, v in misc_paths(plan.raw_dir).items()}
    return {
        "cube": str(RESULTS.fused("scenes", scene)),
        "matrix": str(RESULTS.spectral / "M.csv"),
        "matrix_zarr": str(RESULTS.spectral / "M.zarr"),
    }


def root_param(output_key: str | int, relative: str | Path) -> Callable[[Any, Any], str]:
    """A rule's params function: the root folder of output ``output_key`` (its first file, which
    lies at ``relative`` below the root, e.g. ``RawLayout("").flat("dark", "c", "n")``)."""

    def root(wildcards: Any, output: Any) -> str:
        files = output[output_key]
        return root_of(files if isinstance(files, str) else files[0], relative)

    return root
