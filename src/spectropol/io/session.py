"""Raw session discovery (the raw-folder contract) and rig facts from ``rig.yaml``.

Layout of a session root::

    rig.yaml                                  left, bit_depth, layout, checkerboard
    dark/<camera>/*.tif   white/<camera>/*.tif
    checkerboard/<camera>/<view>.tif          same view names for both cameras
    charts/<chart>/<camera>.tif               at least train and test, with reference.csv
    scenes/<scene>/<camera>.tif
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..constants import CAMERAS
from ..errors import InputError
from ..validate import raise_problems

RIG_KEYS = ("left", "bit_depth", "layout", "checkerboard")


def load_rig(raw_dir: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Rig facts from ``<raw_dir>/rig.yaml``; non-null ``overrides`` (config ``rig:``) win."""
    path = Path(raw_dir) / "rig.yaml"
    rig: dict[str, Any] = {}
    if path.is_file():
        try:
            loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
        except yaml.YAMLError as exc:
            raise InputError(f"rig.yaml is not valid YAML ({exc})", path=path) from None
        if not isinstance(loaded, dict):
            raise InputError("rig.yaml must be a mapping", path=path, fix="see config/README.md")
        rig.update(loaded)
    for key, value in (overrides or {}).items():
        if value is not None:
            rig[key] = value
    missing = [k for k in RIG_KEYS if k not in rig]
    if missing:
        raise InputError(
            f"rig facts missing: {missing}",
            path=path,
            fix="write them in rig.yaml or give them under config 'rig:'",
        )
    if rig["left"] not in CAMERAS:
        raise InputError(f"rig 'left' is {rig['left']!r}", path=path, fix=f"use one of {CAMERAS}")
    if not isinstance(rig["bit_depth"], int) or not 8 <= rig["bit_depth"] <= 16:
        raise InputError(
            f"rig 'bit_depth' is {rig['bit_depth']!r}", path=path, fix="use an integer 8..16"
        )
    board = rig["checkerboard"]
    if not isinstance(board, Mapping) or not {"columns", "rows", "square_mm"} <= set(board):
        raise InputError(
            f"rig 'checkerboard' is {board!r}",
            path=path,
            fix="give {columns: <inner corners>, rows: <inner corners>, square_mm: <size>}",
        )
    rig["right"] = next(c for c in CAMERAS if c != rig["left"])
    return rig


@dataclass
class Session:
    """What a raw session folder holds: frame paths per set and camera."""

    root: Path
    dark: dict[str, list[Path]] = field(default_factory=dict)
    white: dict[str, list[Path]] = field(default_factory=dict)
    checkerboard: list[str] = field(default_factory=list)
    charts: list[str] = field(default_factory=list)
    scenes: list[str] = field(default_factory=list)

    def frame(self, kind: str, name: str, camera: str) -> Path:
        """Path of the frame of capture ``kind/name`` for ``camera``."""
        if kind == "checkerboard":
            return self.root / "checkerboard" / camera / f"{name}.tif"
        return self.root / kind / name / f"{camera}.tif"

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
    frames = sorted(folder.glob("*.tif")) + sorted(folder.glob("*.tiff"))
    if not frames:
        problems.append(
            InputError(
                f"{what} folder holds no .tif frames",
                path=folder,
                fix=f"put the {what} frames there as .tif files; {README}",
            )
        )
    return frames


def _capture_names(folder: Path, what: str, problems: list[InputError]) -> list[str]:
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
            if not (folder / name / f"{cam}.tif").is_file():
                problems.append(
                    InputError(
                        f"{what} capture {name!r} has no frame for camera {cam!r}",
                        path=folder / name / f"{cam}.tif",
                        fix="each capture needs bg.tif and y.tif",
                    )
                )
    return names


def collect_session(
    raw_dir: str | Path, required_charts: tuple[str, ...] = ()
) -> tuple[Session, list[InputError]]:
    """Discover a raw session; returns it with every missing or inconsistent part found.

    Folders only (no file is opened); ``spectropol.validate`` checks the frames themselves.
    """
    root = Path(raw_dir)
    if not root.is_dir():
        return Session(root=root), [
            InputError("raw session folder does not exist", path=root, fix="set raw_dir")
        ]
    problems: list[InputError] = []
    session = Session(root=root)
    for cam in CAMERAS:
        session.dark[cam] = _frames(root / "dark" / cam, "dark", problems)
        session.white[cam] = _frames(root / "white" / cam, "white", problems)
    views = {
        cam: [p.stem for p in _frames(root / "checkerboard" / cam, "checkerboard", problems)]
        for cam in CAMERAS
    }
    if all(views.values()) and sorted(views["bg"]) != sorted(views["y"]):
        only = sorted(set(views["bg"]) ^ set(views["y"]))
        problems.append(
            InputError(
                f"checkerboard views differ between cameras: {only} are in one camera only",
                path=root / "checkerboard",
                fix="keep the same view names for both cameras",
            )
        )
    session.checkerboard = sorted(set(views["bg"]) & set(views["y"]))
    session.charts = _capture_names(root / "charts", "charts", problems)
    for chart in required_charts if session.charts else ():  # else reported above
        if chart not in session.charts:
            problems.append(
                InputError(
                    f"chart {chart!r} is missing (have {session.charts})",
                    path=root / "charts" / chart,
                    fix="capture it or set spectral.train_chart / spectral.test_chart",
                )
            )
        elif not (root / "charts" / chart / "reference.csv").is_file():
            problems.append(
                InputError(
                    f"chart {chart!r} has no reference.csv",
                    path=root / "charts" / chart / "reference.csv",
                    fix="add the spectrometer reflectances (header wavelength_nm,<patch>,...)",
                )
            )
    session.scenes = _capture_names(root / "scenes", "scenes", problems)
    return session, problems


def scan_session(raw_dir: str | Path, required_charts: tuple[str, ...] = ()) -> Session:
    """Discover a raw session; one InputError lists every missing or inconsistent part."""
    session, problems = collect_session(raw_dir, required_charts)
    raise_problems(problems, raw_dir)
    return session
