"""Check a raw session or a published database exactly as the workflow would, without Snakemake.

The same functions, so the same messages:

1. the config (``spectropol.config.load_config``: the schema the workflow validates);
2. before any work (Snakemake parse time): ``spectropol.workflow.resolve_plan`` - folders,
   ``rig.yaml``, every frame's TIFF header, frame sizes (raw), ``Data/`` pairs (published) -
   and the names of requested scenes (``Plan.check_name``, the rules' input functions);
3. the pixels, as the rules read them (skipped with ``pixels=False``): raw - each camera's dark
   and white stacks (``read_raw_stack``, ``master_dark``, ``master_white``: values above
   2^bit_depth - 1, saturated or dark whites) and every other frame (``read_raw_frame``);
   published - each scene's pair (``PublishedScene``: pages, layouts, sizes) and the Misc files
   (``read_misc``).

4. raw, when step 3 passes: the checkerboard in every view as ``checkerboard_corners``
   detects it and the solve as ``stereo_calibration`` runs it (``_boards``): views where
   either camera misses the board are listed; too few usable views, or (``rms_policy:
   fail``) an RMS above ``stereo.max_rms_px``, is a problem with the rule's message, and with
   ``warn`` the RMS is the rule's warning;
5. raw, with that calibration: each chart's patch windows in the fused cube it implies
   (``_chart_windows``): a window leaving it is the rule's warning (the rule drops the patch).

Problems of step 3 are collected per frame set, scene and Misc file, so every one is listed.
Step 3 runs only when step 2 passes, as in the workflow (which reads no pixel before).
``spectropol info`` prints the RMS against ``stereo.max_rms_px`` after a build too.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.constants import CAMERAS
from ..core.errors import InputError
from ..pipeline.config import load_config
from ..pipeline.plan import Plan, resolve_plan


@dataclass
class CheckReport:
    """What ``check_input`` found: the problems (InputError each) and what it checked."""

    source: str
    problems: list[InputError] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when no problem was found."""
        return not self.problems


def detect_source(directory: str | Path) -> str:
    """``published`` for a folder holding ``Data/`` or ``Misc/`` (the published layout), else
    ``raw``."""
    root = Path(directory)
    return "published" if (root / "Data").is_dir() or (root / "Misc").is_dir() else "raw"


def _expand(err: InputError) -> list[InputError]:
    """The single problems of a combined InputError (``raise_problems``), or the error."""
    return list(getattr(err, "problems", None) or [err])


def _workflow_plan(config: Mapping[str, Any]) -> Plan:
    """The workflow's check before any work: its plan (InputError listing every problem).

    The one call site of the session validation, so that it follows the workflow's entry point.
    """
    return resolve_plan(config)


def _collect(problems: list[InputError], step: Callable[[], Any]) -> Any:
    try:
        return step()
    except InputError as err:
        problems.extend(_expand(err))
        return None


def _raw_pixels(plan: Plan, config: Mapping[str, Any], report: CheckReport) -> None:
    from ..core.layouts import DEFAULT_LAYOUT
    from ..io import read_raw_frame, read_raw_stack
    from ..preprocess.flatfield import master_dark, master_white

    bit_depth = int(plan.rig["bit_depth"])
    layout = plan.rig.get("layout", DEFAULT_LAYOUT)
    method = config.get("demosaic", {}).get("method", "eari")
    saturation = config.get("flatfield", {}).get("white_saturation", 0.98)
    problems = report.problems
    masters: dict[str, Any] = {}
    for cam in CAMERAS:
        darks = _collect(problems, lambda cam=cam: read_raw_stack(plan.dark[cam], bit_depth))
        dark = None
        if darks is not None:
            dark = _collect(problems, lambda f=darks: master_dark(f, method, layout, bit_depth))
        shape = None if dark is None else dark["dark_raw"].shape
        whites = _collect(
            problems, lambda c=cam, s=shape: read_raw_stack(plan.white[c], bit_depth, s)
        )
        if whites is not None and dark is not None:
            first = str(plan.white[cam][0])
            master = _collect(
                problems,
                lambda w=whites, d=dark, f=first: master_white(w, d, saturation, path=f),
            )
            if master is not None:
                masters[cam] = master
        del darks, whites
        report.checked.append(f"{cam}: {len(plan.dark[cam])} dark, {len(plan.white[cam])} white")
        frames = [plan.frame("checkerboard", v, cam) for v in plan.checkerboard]
        frames += [plan.frame("charts", c, cam) for c in plan.charts]
        frames += [plan.frame("scenes", s, cam) for s in plan.scenes]
        for path in frames:
            _collect(problems, lambda p=path, s=shape: read_raw_frame(p, bit_depth, s))
        report.checked.append(f"{cam}: {len(frames)} capture frames")
    if not problems:
        params = _boards(plan, config, masters, report)
        if params is not None:
            _collect(problems, lambda: _chart_windows(plan, config, params, report))


def _boards(
    plan: Plan, config: Mapping[str, Any], masters: Mapping[str, Any], report: CheckReport
) -> Any:
    """The checkerboard in every view, and the calibration solve, as ``checkerboard_corners``
    and ``stereo_calibration`` run them: each frame flat-fielded with its camera's master
    (``read_board_image``), corners by ``detect_view`` as the rule runs it, then
    ``calibrate_views`` (too few usable views, or an RMS above ``stereo.max_rms_px`` with
    ``rms_policy: fail``, is a problem with the rule's message; with ``warn`` the RMS is a
    warning).  One view at a time, so memory stays at two grey frames.  Returns the
    calibration (StereoParams) or None."""
    from ..stereo.board import board_from_rig
    from ..stereo.board_image import board_flat
    from ..stereo.calibrate import detect_view, usable_views
    from ..stereo.stage import calibrate_views, read_board_image

    left, right = plan.rig["left"], plan.rig["right"]
    board = _collect(report.problems, lambda: board_from_rig(plan.rig))
    if board is None or not plan.checkerboard:
        return None
    views: dict[str, dict] = {}
    flats = {cam: board_flat(masters[cam]) for cam in (left, right)}
    for view in plan.checkerboard:
        grey = {
            cam: read_board_image(plan.frame("checkerboard", view, cam), flats[cam])
            for cam in (left, right)
        }
        views[view] = detect_view(
            grey[left], grey[right], board, left=left, right=right, coarse=True
        )
    found, _, skipped = usable_views({v: r["corners"] for v, r in views.items()}, left, right)
    folder = Path(plan.frame("checkerboard", plan.checkerboard[0], left)).parents[1]
    stereo_cfg = config.get("stereo", {})
    n_problems = len(report.problems)
    params = _collect(report.problems, lambda: calibrate_views(views, plan.rig, stereo_cfg, folder))
    note = f"; skipped (as the calibration will): {skipped}" if skipped else ""
    report.checked.append(
        f"checkerboard: board found in both cameras in {len(found)} of "
        f"{len(plan.checkerboard)} views{note}"
    )
    if params is not None:
        report.checked.append(f"stereo calibration: RMS {params.rms:.3f} px")
        if "rms_warning" in params.extra:
            report.warnings.append(f"{folder}: {params.extra['rms_warning']}")
    elif len(report.problems) == n_problems:
        return None
    return params


def _chart_windows(plan: Plan, config: Mapping[str, Any], params: Any, report: CheckReport) -> None:
    """Each chart's patch windows in its fused cube, as ``spectral_calibration`` measures them:
    the ``patches.csv`` centres (left raw px) mapped by ``raw_to_fused`` into the cube that
    ``fuse`` will make (``fused_frame``: its crop and shape from the calibration alone), with
    ``spectral.window_px``.  A window leaving the cube is the rule's warning (the rule drops
    that patch), naming the patches.csv to fix.  Only for ``spectral.patches`` ``csv``/``auto``
    with a patches.csv (``truth`` and ``detect`` centres exist only after a build)."""
    from ..io.chart_tables import read_patch_centres, read_reference
    from ..io.paths import RawLayout
    from ..spectral.patches import window_outside, windows_inside
    from ..spectral.positions import raw_to_fused
    from ..stereo.fuse import fused_frame

    spectral = config.get("spectral", {})
    if spectral.get("patches", "auto") not in ("auto", "csv"):
        return
    window = int(spectral.get("window_px", 10))
    origin, shape = fused_frame(params)
    layout = RawLayout(plan.raw_dir)
    n_charts = 0
    for chart in plan.charts:
        patches = layout.patches(chart)
        if not patches.is_file():
            continue
        names = [str(n) for n in read_reference(layout.reference(chart))["patch"].values]
        table = read_patch_centres(patches, names)
        uv = table[["u", "v"]].to_numpy()
        rc = raw_to_fused(uv, params, origin)
        inside = windows_inside(rc, window, shape)
        for k in np.flatnonzero(~inside):
            name = str(table.index[k])
            report.warnings.append(window_outside(name, tuple(rc[k]), shape, patches))
        n_charts += 1
    if n_charts:
        report.checked.append(
            f"chart patch windows ({window} px) in the {shape[0]}x{shape[1]} fused cube: "
            f"{n_charts} chart(s)"
        )


def _published_pixels(plan: Plan, scenes: Sequence[str], report: CheckReport) -> None:
    from ..io.published import PublishedScene, data_path, misc_paths, read_misc

    paths = misc_paths(plan.raw_dir)
    misc = _collect(
        report.problems, lambda: read_misc(paths["M_s"], paths["norm_factors"], paths["cmfs"])
    )
    report.checked.append("Misc: M_s.mat, norm_factors.mat, ciexyz31.csv")
    norms = misc.norm_factors if misc is not None else [1.0] * 6
    for scene in scenes:
        bg, y = (data_path(plan.raw_dir, cam, scene) for cam in CAMERAS)
        _collect(report.problems, lambda bg=bg, y=y: PublishedScene(bg, y, norms))
    report.checked.append(f"{len(scenes)} scenes (both Data files each)")


def check_input(
    directory: str | Path,
    source: str | None = None,
    config_files: Iterable[str | Path] = (),
    overrides: Mapping[str, Any] | None = None,
    scenes: Sequence[str] = (),
    pixels: bool = True,
) -> CheckReport:
    """Check a raw session or a published database as the workflow would (module doc).

    Parameters
    ----------
    directory
        The raw session root or the published database root.
    source
        ``raw`` or ``published`` (default: ``detect_source``).
    config_files
        Config files merged over the defaults, as ``snakemake --configfile``.
    overrides
        Config values merged last, as ``snakemake --config``.
    scenes
        Scene names to look up as a target would (default: none; pixel checks cover all).
    pixels
        Also read the pixels as the rules do (step 3).

    Returns
    -------
    CheckReport
    """
    source = source or detect_source(directory)
    key = "raw_dir" if source == "raw" else "published_dir"
    merged = dict(overrides or {}, source=source, **{key: str(directory)})
    report = CheckReport(source)
    config = _collect(report.problems, lambda: load_config(*config_files, overrides=merged))
    if config is None:
        return report
    report.checked.append("config")
    plan = _collect(report.problems, lambda: _workflow_plan(config))
    if plan is None:
        return report
    report.checked.append(f"{source} session layout and headers ({len(plan.scenes)} scenes)")
    for scene in scenes:
        _collect(report.problems, lambda s=scene: plan.check_name("scenes", s))
    if report.problems or not pixels:
        return report
    if source == "raw":
        _raw_pixels(plan, config, report)
    else:
        _published_pixels(plan, list(plan.scenes), report)
    return report
