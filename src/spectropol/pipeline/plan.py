"""What the Snakemake workflow builds, resolved from its config (used by common.smk).

Kept in the package so that it is tested and so that notebooks can ask the same questions.
"""

from __future__ import annotations

import contextlib
import io
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.constants import CAMERAS
from ..core.errors import InputError
from ..io.paths import RESULTS, RawLayout

SYNTHETIC_RAW = str(RESULTS.synthetic_raw.root)
SYNTHETIC_TRUTH = str(RESULTS.synthetic_truth.root)


@dataclass
class Plan:
    """The captures and rig facts of one workflow run.

    Made by ``resolve_plan``; the rules' input functions ask it for paths.

    Parameters
    ----------
    source : str
        ``synthetic``, ``raw`` or ``published``.
    raw_dir : pathlib.Path
        The raw session root (the database root in published mode).
    rig : dict
        Rig facts (``left``, ``right``, and for raw/synthetic ``bit_depth``, ``layout``,
        ``checkerboard``).
    dark, white : dict of str to list of str
        Dark and white frame paths per camera.
    checkerboard : list of str
        Checkerboard view names.
    charts, scenes : list of str
        Chart and scene names.

    Examples
    --------
    >>> plan = resolve_plan({"source": "synthetic",
    ...                      "synthetic": {"size": "small", "n_scenes": 1, "n_dark": 1}})
    >>> plan.frame("scenes", "specular_00", "bg")
    'results/synthetic/raw/scenes/specular_00/bg.tif'
    >>> plan.dark["bg"], plan.charts
    (['results/synthetic/raw/dark/bg/d00.tif'], ['train', 'test'])
    """

    source: str
    raw_dir: Path
    rig: dict[str, Any]
    dark: dict[str, list[str]] = field(default_factory=dict)
    white: dict[str, list[str]] = field(default_factory=dict)
    checkerboard: list[str] = field(default_factory=list)
    charts: list[str] = field(default_factory=list)
    scenes: list[str] = field(default_factory=list)

    def check_name(self, kind: str, name: str) -> None:
        """InputError when ``name`` is not a capture of ``kind`` (checkerboard, charts, scenes).

        Input functions call this (through ``frame``), so that a target of an unknown scene,
        e.g. ``results/products/nope/srgb.png``, fails at once with the names that exist.
        """
        names = getattr(self, kind, None)
        if names is None:
            raise InputError(
                f"unknown capture kind {kind!r}", fix="use checkerboard, charts, scenes"
            )
        if name not in names:
            where = {"raw": f"{self.raw_dir}/{kind}", "published": f"{self.raw_dir}/Data"}
            single = {"checkerboard": "checkerboard view", "charts": "chart", "scenes": "scene"}
            raise InputError(
                f"{single[kind]} {name!r} is not in the {self.source} session "
                f"(it has {kind}: {', '.join(names) or 'none'})",
                path=where.get(self.source),
                fix=f"ask for one of those, or add the capture {name!r} "
                + ("(synthetic.scene_names)" if self.source == "synthetic" else "to the session"),
            )

    def check_targets(self, targets: Iterable[str], workdir: str | Path = ".") -> None:
        """InputError for a requested target of a capture not in the plan (``target_capture``).

        Called when the workflow is parsed (common.smk, with Snakemake's targets), so that
        ``snakemake results/products/nope/srgb.png`` stops with one line naming the scenes
        that exist, before Snakemake builds the DAG.
        """
        for target in targets:
            found = target_capture(target, workdir)
            if found is not None:
                self.check_name(*found)

    @property
    def raw(self) -> RawLayout:
        """The raw session's layout (raw and synthetic sources)."""
        return RawLayout(self.raw_dir)

    def frame(self, kind: str, name: str, camera: str) -> str:
        """Raw frame path of capture ``kind/name`` (kind: checkerboard, charts, scenes).

        InputError when the capture is not in the plan (``check_name``).
        """
        self.check_name(kind, name)
        return str(self.raw.frame(kind, name, camera))

    def reference(self, chart: str) -> str:
        """Path of a chart's reference reflectance table."""
        return str(self.raw.reference(chart))

    def patches(self, chart: str) -> str:
        """Path of a chart's optional patch-centre table."""
        return str(self.raw.patches(chart))

    def raw_frames(self) -> list[str]:
        """Every raw frame of the session."""
        out = []
        for cam in CAMERAS:
            out += self.dark[cam] + self.white[cam]
            out += [self.frame("checkerboard", v, cam) for v in self.checkerboard]
            out += [self.frame("charts", c, cam) for c in self.charts]
            out += [self.frame("scenes", s, cam) for s in self.scenes]
        return out


def command_line_targets(argv: Sequence[str] | None = None) -> list[str]:
    """The targets of the ``snakemake`` command line this process runs (``sys.argv``), parsed
    by Snakemake's own argument parser; empty when the process is not the snakemake command
    (e.g. the API) or the line does not parse.

    Snakemake gives the workflow its targets only after parsing it (``workflow.dag_settings``
    is None while common.smk runs), so this is how the targets can be checked before the DAG.
    """
    argv = list(sys.argv if argv is None else argv)
    if not argv or "snakemake" not in Path(argv[0]).as_posix():
        return []
    try:
        from snakemake.cli import get_argument_parser  # noqa: PLC0415 - inside snakemake only

        with contextlib.redirect_stderr(io.StringIO()):
            args = get_argument_parser().parse_args(argv[1:])
    except (SystemExit, Exception):  # noqa: BLE001 - an unparsable line checks nothing
        return []
    return [str(t) for t in (getattr(args, "targets", None) or [])]


def target_capture(target: str, workdir: str | Path = ".") -> tuple[str, str] | None:
    """(kind, name) of the capture a target path belongs to, or None (a rule name, or a file
    of no single capture).

    Recognised: ``results/products/<scene>/...`` (kind ``scenes``) and
    ``results/cubes/<kind>/<name>.zarr``, ``<name>_disparity.png``, ``<name>/<camera>.zarr``;
    relative to ``workdir`` (absolute paths inside it too).
    """
    path = Path(target)
    if path.is_absolute():
        try:
            path = path.relative_to(Path(workdir).resolve())
        except ValueError:
            return None
    parts = path.parts
    products = RESULTS.products.parts
    if len(parts) > len(products) + 1 and parts[: len(products)] == products:
        return "scenes", parts[len(products)]
    cubes = RESULTS.fused("k", "n").parent.parent.parts
    if len(parts) >= len(cubes) + 2 and parts[: len(cubes)] == cubes:
        kind, rest = parts[len(cubes)], parts[len(cubes) + 1 :]
        if kind not in ("checkerboard", "charts", "scenes"):
            return None
        if len(rest) > 1:
            return kind, rest[0]
        for suffix in (".zarr", "_disparity.png"):
            if rest[0].endswith(suffix):
                return kind, rest[0][: -len(suffix)]
    return None


def _synthetic_plan(config: Mapping[str, Any]) -> Plan:
    # names only: spectropol.synth.plan loads neither the renderer nor colour-science
    from ..synth.plan import RIG_FACTS, flat_names, session_plan  # noqa: PLC0415

    syn = config.get("synthetic", {})
    sp = session_plan(syn)
    rig = dict(RIG_FACTS, left=syn.get("left", "bg"))
    rig.update({k: v for k, v in (config.get("rig") or {}).items() if v is not None})
    rig["right"] = next(c for c in CAMERAS if c != rig["left"])
    raw = RESULTS.synthetic_raw
    plan = Plan(
        "synthetic",
        raw.root,
        rig,
        checkerboard=sp["checkerboard"],
        charts=sp["charts"],
        scenes=sp["scenes"],
    )
    for cam in CAMERAS:
        for kind in ("dark", "white"):
            frames = [str(raw.flat(kind, cam, n)) for n in flat_names(kind, syn)]
            getattr(plan, kind)[cam] = frames
    return plan


def _raw_plan(config: Mapping[str, Any]) -> Plan:
    """Plan of a raw session, validated before any work (``io.validate.validate_session``:
    folders, rig.yaml and every frame's TIFF header); one InputError lists all problems."""
    from ..io.validate import validate_session  # noqa: PLC0415 - raw mode only

    raw_dir = config.get("raw_dir")
    if not raw_dir:
        raise InputError(
            "config 'raw_dir' is not set", fix="pass --config raw_dir=/path/to/session"
        )
    spectral = config.get("spectral", {})
    charts = (spectral.get("train_chart", "train"), spectral.get("test_chart", "test"))
    session, rig = validate_session(
        raw_dir,
        config.get("rig"),
        required_charts=charts,
        patch_source=str(spectral.get("patches", "auto")),
    )
    plan = Plan(
        "raw",
        Path(raw_dir),
        rig,
        checkerboard=session.checkerboard,
        charts=session.charts,
        scenes=session.scenes,
    )
    for cam in CAMERAS:
        plan.dark[cam] = [str(p) for p in session.dark[cam]]
        plan.white[cam] = [str(p) for p in session.white[cam]]
    return plan


def resolve_plan(config: Mapping[str, Any]) -> Plan:
    """Resolve config into a Plan; InputError for a bad source or session.

    ``synthetic``: names from ``synthetic:`` (no file is read); ``raw``: ``raw_dir`` checked by
    ``spectropol.io.validate_session`` (folders, rig facts, every frame header); ``published``:
    the scenes found under ``published_dir`` (left camera from ``rig.left``, default ``y``).

    Parameters
    ----------
    config : mapping
        The workflow config.

    Returns
    -------
    Plan
        The run's captures and rig facts.

    Raises
    ------
    InputError
        Unknown ``source``, ``raw_dir`` / ``published_dir`` not set, or every problem of a raw
        session in one error.

    Examples
    --------
    >>> plan = resolve_plan({"source": "synthetic",
    ...                      "synthetic": {"size": "small", "n_scenes": 1, "n_dark": 1}})
    >>> plan.source, plan.rig["left"], plan.rig["right"], plan.scenes
    ('synthetic', 'bg', 'y', ['specular_00'])
    """
    source = config.get("source", "synthetic")
    if source == "synthetic":
        return _synthetic_plan(config)
    if source == "raw":
        return _raw_plan(config)
    if source == "published":
        from ..io.published import discover_scenes  # noqa: PLC0415 - published mode only

        published_dir = config.get("published_dir")
        if not published_dir:
            raise InputError(
                "config 'published_dir' is not set",
                fix="pass --config published_dir=/path/to/database",
            )
        rig = {"left": (config.get("rig") or {}).get("left") or "y"}
        rig["right"] = next(c for c in CAMERAS if c != rig["left"])
        return Plan("published", Path(published_dir), rig, scenes=discover_scenes(published_dir))
    raise InputError(f"config 'source' is {source!r}", fix="use synthetic, raw or published")
