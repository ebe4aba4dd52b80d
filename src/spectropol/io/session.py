"""Raw session discovery (the raw-folder contract) and rig facts from ``rig.yaml``.

The layout of a session root is ``spectropol.io.paths.RawLayout``'s; at least the train and
test charts, each with ``reference.csv``.  ``spectropol.io.validate.validate_session`` adds the
frame header checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..core.constants import CAMERAS
from ..core.errors import InputError, raise_problems
from .paths import FRAME_SUFFIXES, RawLayout

RIG_KEYS = ("left", "bit_depth", "layout", "checkerboard")


def rig_problems(rig: Mapping[str, Any], path: str | Path | None = None) -> list[InputError]:
    """Every problem of the rig facts ``rig`` (merged rig.yaml and config ``rig:``).

    Checked without pixels: the keys of ``RIG_KEYS`` are present, ``left`` is a camera,
    ``bit_depth`` an integer 8..16, ``layout`` a known mosaic layout (or a mapping declaring
    one, ``spectropol.core.layouts.get_layout``) and ``checkerboard`` a board whose corner
    order is unambiguous (``spectropol.stereo.board.board_from_rig``: integer inner-corner
    counts, one odd and one even, each >= 3, ``square_mm`` > 0).
    """
    from ..core.layouts import get_layout  # noqa: PLC0415 - numpy only

    missing = [k for k in RIG_KEYS if k not in rig]
    problems = []
    if missing:
        problems.append(
            InputError(
                f"rig facts missing: {missing}",
                path=path,
                fix="write them in rig.yaml or give them under config 'rig:'",
            )
        )
    if "left" in rig and rig["left"] not in CAMERAS:
        problems.append(
            InputError(f"rig 'left' is {rig['left']!r}", path=path, fix=f"use one of {CAMERAS}")
        )
    depth = rig.get("bit_depth")
    if "bit_depth" in rig and (
        not isinstance(depth, int) or isinstance(depth, bool) or not 8 <= depth <= 16
    ):
        problems.append(
            InputError(f"rig 'bit_depth' is {depth!r}", path=path, fix="use an integer 8..16")
        )
    if "layout" in rig:
        try:
            get_layout(rig["layout"])
        except InputError as exc:
            problems.append(InputError(f"rig 'layout': {exc.what}", path=path, fix=exc.fix))
    if "checkerboard" in rig:
        problems += board_problems(rig["checkerboard"], path)
    return problems


def board_problems(board: Any, path: str | Path | None = None) -> list[InputError]:
    """Problems of a rig's ``checkerboard`` entry (see ``rig_problems``)."""
    fix = "give {columns: <inner corners>, rows: <inner corners>, square_mm: <size>}"
    if not isinstance(board, Mapping) or not {"columns", "rows", "square_mm"} <= set(board):
        return [InputError(f"rig 'checkerboard' is {board!r}", path=path, fix=fix)]
    columns, rows, square = board["columns"], board["rows"], board["square_mm"]
    counts_ok = all(isinstance(n, int) and not isinstance(n, bool) for n in (columns, rows))
    if not counts_ok or not isinstance(square, int | float) or isinstance(square, bool):
        return [InputError(f"rig 'checkerboard' is {dict(board)!r}", path=path, fix=fix)]
    if (columns + rows) % 2 == 0 or min(columns, rows) < 3 or square <= 0:
        return [
            InputError(
                f"checkerboard {columns}x{rows} inner corners, square {square} mm cannot be "
                "oriented",
                path=path,
                fix="use a board with one odd and one even inner-corner count >= 3 (e.g. 9 x 6) "
                "and square_mm > 0",
            )
        ]
    return []


def read_rig(
    raw_dir: str | Path, overrides: Mapping[str, Any] | None = None
) -> tuple[dict[str, Any], list[InputError]]:
    """Rig facts from ``<raw_dir>/rig.yaml`` with non-null ``overrides`` (config ``rig:``), and
    every problem of them (``rig_problems``); ``right`` is set when ``left`` is valid."""
    path = RawLayout(raw_dir).rig
    rig: dict[str, Any] = {}
    if path.is_file():
        try:
            loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError as exc:
            return rig, [InputError(f"rig.yaml is not valid YAML ({exc})", path=path)]
        if not isinstance(loaded, dict):
            return rig, [
                InputError("rig.yaml must be a mapping", path=path, fix="see config/README.md")
            ]
        rig.update(loaded)
    for key, value in (overrides or {}).items():
        if value is not None:
            rig[key] = value
    problems = rig_problems(rig, path)
    if rig.get("left") in CAMERAS:
        rig["right"] = next(c for c in CAMERAS if c != rig["left"])
    return rig, problems


def load_rig(raw_dir: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Rig facts from ``<raw_dir>/rig.yaml``; non-null ``overrides`` (config ``rig:``) win.

    A missing ``rig.yaml`` is allowed when ``overrides`` give every fact.

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The raw session root.
    overrides : mapping, optional
        Config ``rig:``; keys whose value is None are ignored.

    Returns
    -------
    dict
        ``left`` (camera name), ``bit_depth`` (int), ``layout``, ``checkerboard``
        (``columns``, ``rows`` inner corners, ``square_mm`` mm), any further keys given, and
        ``right``, the other camera.

    Raises
    ------
    InputError
        Every problem of the rig facts (``rig_problems``) in one error.

    Examples
    --------
    >>> rig = load_rig("no-such-session", {"left": "bg", "bit_depth": 12, "layout": "IMX250MYR",
    ...     "checkerboard": {"columns": 9, "rows": 6, "square_mm": 20.0}})
    >>> rig["left"], rig["right"], rig["bit_depth"]
    ('bg', 'y', 12)
    """
    rig, problems = read_rig(raw_dir, overrides)
    raise_problems(problems, RawLayout(raw_dir).rig, "problems in the rig facts")
    return rig


@dataclass
class Session:
    """What a raw session folder holds: frame paths per set and camera.

    Made by ``scan_session`` (or ``collect_session``); names, not frames, for the captures.

    Parameters
    ----------
    root : pathlib.Path
        The session root.
    dark, white : dict of str to list of pathlib.Path
        Dark and white frame paths keyed by camera.
    checkerboard : list of str
        Checkerboard view names present for both cameras.
    charts, scenes : list of str
        Chart and scene names (sub-folder names).

    Examples
    --------
    >>> session = Session(Path("raw"), charts=["train", "test"], scenes=["s1"])
    >>> session.frame("scenes", "s1", "y").as_posix()
    'raw/scenes/s1/y.tif'
    """

    root: Path
    dark: dict[str, list[Path]] = field(default_factory=dict)
    white: dict[str, list[Path]] = field(default_factory=dict)
    checkerboard: list[str] = field(default_factory=list)
    charts: list[str] = field(default_factory=list)
    scenes: list[str] = field(default_factory=list)

    def frame(self, kind: str, name: str, camera: str) -> Path:
        """Path of the frame of capture ``kind/name`` for ``camera``."""
        return RawLayout(self.root).frame(kind, name, camera)

    def summary(self) -> str:
        """One line per set: what the session holds."""
        lines = [f"session {self.root}"]
        for cam in CAMERAS:
            lines.append(f"  {cam}: {len(self.dark[cam])} dark, {len(self.white[cam])} white")
        lines.append(f"  checkerboard views: {len(self.checkerboard)}")
        lines.append(f"  charts: {', '.join(self.charts)}")
        lines.append(f"  scenes: {', '.join(self.scenes)}")
        return "\n".join(lines)


README = "see the raw session layout in config/README.md"


def _frames(folder: Path, what: str, problems: list[InputError]) -> list[Path]:
    if not folder.is_dir():
        problems.append(InputError(f"{what} folder is missing", path=folder, fix=README))
        return []
    frames = [p for suffix in FRAME_SUFFIXES for p in sorted(folder.glob(f"*{suffix}"))]
    if not frames:
        problems.append(
            InputError(
                f"{what} folder holds no .tif frames",
                path=folder,
                fix=f"put the {what} frames there as .tif files; {README}",
            )
        )
    return frames


def _capture_names(layout: RawLayout, what: str, problems: list[InputError]) -> list[str]:
    folder = layout.kind_dir(what)
    if not folder.is_dir():
        problems.append(InputError(f"{what} folder is missing", path=folder, fix=README))
        return []
    names = sorted(p.name for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not names:
        problems.append(
            InputError(
                f"{what} folder holds no captures",
                path=folder,
                fix=f"add one sub-folder per capture holding bg.tif and y.tif; {README}",
            )
        )
    for name in names:
        for cam in CAMERAS:
            if not layout.frame(what, name, cam).is_file():
                problems.append(
                    InputError(
                        f"{what} capture {name!r} has no frame for camera {cam!r}",
                        path=layout.frame(what, name, cam),
                        fix="each capture needs bg.tif and y.tif",
                    )
                )
    return names


def collect_session(
    raw_dir: str | Path, required_charts: tuple[str, ...] = ()
) -> tuple[Session, list[InputError]]:
    """Discover a raw session; returns it with every missing or inconsistent part found.

    Folders only (no file is opened); ``spectropol.io.validate`` checks the frames themselves.
    """
    root = Path(raw_dir)
    if not root.is_dir():
        return Session(root=root), [
            InputError("raw session folder does not exist", path=root, fix="set raw_dir")
        ]
    problems: list[InputError] = []
    session = Session(root=root)
    layout = RawLayout(root)
    for cam in CAMERAS:
        session.dark[cam] = _frames(layout.flat_dir("dark", cam), "dark", problems)
        session.white[cam] = _frames(layout.flat_dir("white", cam), "white", problems)
    views = {
        cam: [p.stem for p in _frames(layout.checkerboard_dir(cam), "checkerboard", problems)]
        for cam in CAMERAS
    }
    if all(views.values()) and sorted(views["bg"]) != sorted(views["y"]):
        only = sorted(set(views["bg"]) ^ set(views["y"]))
        problems.append(
            InputError(
                f"checkerboard views differ between cameras: {only} are in one camera only",
                path=layout.kind_dir("checkerboard"),
                fix="keep the same view names for both cameras",
            )
        )
    session.checkerboard = sorted(set(views["bg"]) & set(views["y"]))
    session.charts = _capture_names(layout, "charts", problems)
    for chart in required_charts if session.charts else ():  # else reported above
        if chart not in session.charts:
            problems.append(
                InputError(
                    f"chart {chart!r} is missing (have {session.charts})",
                    path=layout.capture_dir("charts", chart),
                    fix="capture it or set spectral.train_chart / spectral.test_chart",
                )
            )
        elif not layout.reference(chart).is_file():
            problems.append(
                InputError(
                    f"chart {chart!r} has no reference.csv",
                    path=layout.reference(chart),
                    fix="add the spectrometer reflectances (header wavelength_nm,<patch>,...)",
                )
            )
    session.scenes = _capture_names(layout, "scenes", problems)
    return session, problems


def scan_session(raw_dir: str | Path, required_charts: tuple[str, ...] = ()) -> Session:
    """Discover a raw session; one InputError lists every missing or inconsistent part.

    Folders only (``collect_session``): the dark, white and checkerboard folders of both
    cameras hold ``.tif`` frames, the checkerboard view names agree between cameras, every
    chart and scene folder has a frame per camera, and each required chart exists with its
    ``reference.csv``.  No frame is opened (``spectropol.io.validate`` checks headers).

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The session root (layout ``RawLayout``).
    required_charts : tuple of str
        Charts that must exist (the training and test charts).

    Returns
    -------
    Session
        What the folder holds.

    Raises
    ------
    InputError
        One error naming every problem found (``raise_problems``).

    Examples
    --------
    An empty folder: both cameras' dark, white and checkerboard folders and the charts and
    scenes folders are missing, all in one error:

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     try:
    ...         scan_session(folder)
    ...     except InputError as err:
    ...         print(len(err.problems), err.problems[0].what)
    8 dark folder is missing
    """
    session, problems = collect_session(raw_dir, required_charts)
    raise_problems(problems, raw_dir)
    return session
