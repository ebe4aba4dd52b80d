"""Session-level validation of a raw session before any work starts (Snakemake parse time).

Every frame's TIFF header is read with tifffile, without its pixel data: page count, shape,
dtype, and whether the image data the header points at lies inside the file (a truncated copy
ends before it).  Frame sizes are compared within each camera (frames differing from that
camera's most common size are listed) and between the two cameras.  Pixel values (at most
2^bit_depth - 1) need the pixels and stay in ``spectropol.io.read_raw_frame``.

``validate_session`` is the one entry point (the workflow plan calls it): folders and both
cameras' frames of every capture (``io.session.collect_session``), rig facts and their values
(``io.session.read_rig``: bit depth, left camera, mosaic layout, checkerboard), every frame's
header, and each chart's ``reference.csv`` (wavelengths, values) and ``patches.csv`` (centres
inside the left camera's frame) (``chart_problems``), all problems in one InputError. Problems
are collected, not raised one by one: ``raise_problems`` turns the list into one InputError
naming every file, what is wrong with it and what to do. Cost: one header read per frame (~0.5
ms), so a 140-frame session is checked in well under a second.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import tifffile

from ..core.constants import CAMERAS
from ..core.errors import InputError, raise_problems
from .chart_tables import read_patch_centres, read_reference
from .paths import RawLayout
from .session import Session, collect_session, read_rig

CORRUPT_FIX = "the file is truncated or corrupt; copy it again from the camera"


def frame_header(path: str | Path) -> tuple[tuple[int, ...] | None, list[InputError]]:
    """Shape of a raw frame from its TIFF header, and its problems (empty when it is fine).

    Checked: readable header, exactly one page, 2-D, uint16, size non-zero and a multiple of 4,
    image data inside the file.  The shape is None when the header is unreadable or not 2-D.
    Only the header is read, never the pixel data.

    Parameters
    ----------
    path : str or pathlib.Path
        A raw frame (TIFF).

    Returns
    -------
    shape : tuple of int or None
        (H, W) in pixels from the header.
    problems : list of InputError
        Every problem found, each naming ``path``.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np, tifffile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "bg.tif"
    ...     tifffile.imwrite(path, np.zeros((4, 6), np.uint8))
    ...     shape, problems = frame_header(path)
    ...     print(shape)
    ...     for problem in problems:
    ...         print(problem.what)
    (4, 6)
    raw frame has dtype uint8, expected uint16
    raw frame size (4, 6) is not a multiple of the 4x4 super-pixel
    """
    path = Path(path)
    try:
        with tifffile.TiffFile(path) as tif:
            n_pages = len(tif.pages)
            if n_pages == 0:
                return None, [
                    InputError(
                        "cannot read TIFF: it holds no image page", path=path, fix=CORRUPT_FIX
                    )
                ]
            page = tif.pages.first
            shape, dtype = tuple(page.shape), page.dtype
            end = max(
                (o + n for o, n in zip(page.dataoffsets, page.databytecounts, strict=False)),
                default=0,
            )
            size = tif.filehandle.size
    except Exception as exc:  # tifffile raises many types on corrupt files
        what = f"cannot read TIFF header ({type(exc).__name__}: {exc})"
        return None, [InputError(what, path=path, fix=CORRUPT_FIX)]
    problems = []
    if n_pages != 1:
        problems.append(
            InputError(
                f"raw frame has {n_pages} pages, expected exactly one",
                path=path,
                fix="store one 2-D mosaic per file",
            )
        )
    if len(shape) != 2:
        problems.append(
            InputError(
                f"raw frame has shape {shape}, expected a 2-D mosaic",
                path=path,
                fix="store the undemosaicked sensor image, one channel",
            )
        )
    if dtype != np.uint16:
        problems.append(
            InputError(
                f"raw frame has dtype {dtype}, expected uint16",
                path=path,
                fix="save the sensor values as 16-bit unsigned integers",
            )
        )
    if len(shape) == 2 and 0 in shape:
        problems.append(InputError(f"raw frame is empty: size {shape}", path=path, fix=CORRUPT_FIX))
    elif len(shape) == 2 and (shape[0] % 4 or shape[1] % 4):
        problems.append(
            InputError(
                f"raw frame size {shape} is not a multiple of the 4x4 super-pixel",
                path=path,
                fix="do not crop raw frames, or crop to multiples of 4",
            )
        )
    if end > size:
        problems.append(
            InputError(
                f"TIFF is truncated: {size} bytes, its image data ends at byte {end}",
                path=path,
                fix=CORRUPT_FIX,
            )
        )
    return (shape if len(shape) == 2 else None), problems


def frame_problems(
    frames: dict[str, Iterable[str | Path]], root: str | Path | None = None
) -> list[InputError]:
    """Header problems of every frame, and size mismatches; ``frames`` keyed by camera.

    ``root`` (the session folder) is named by the between-camera size mismatch.  Each
    camera's most common frame size is its size; frames of another size are listed, and the
    two cameras' sizes must agree.

    Parameters
    ----------
    frames : dict of str to iterable of path
        Frame paths keyed by camera.
    root : str or pathlib.Path, optional
        The session folder.

    Returns
    -------
    list of InputError
        Every header problem (``frame_header``) and size mismatch; empty when all is fine.

    Examples
    --------
    >>> import tempfile
    >>> import tifffile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     a, b = Path(folder) / "a.tif", Path(folder) / "b.tif"
    ...     tifffile.imwrite(a, np.zeros((8, 8), np.uint16))
    ...     tifffile.imwrite(b, np.zeros((8, 12), np.uint16))
    ...     print(frame_problems({"bg": [a], "y": [a]}, folder))
    ...     print(frame_problems({"bg": [a], "y": [b]}, folder)[0].what)
    []
    the cameras' frames differ in size: bg (8, 8) (e.g. .../a.tif), y (8, 12) (e.g. .../b.tif)
    """
    return frame_sizes(frames, root)[0]


def frame_sizes(
    frames: dict[str, Iterable[str | Path]], root: str | Path | None = None
) -> tuple[list[InputError], dict[str, tuple[int, ...]]]:
    """``frame_problems`` and each camera's most common frame shape (rows, columns)."""
    problems: list[InputError] = []
    shapes: dict[str, dict[Path, tuple[int, ...]]] = {}
    for cam, paths in frames.items():
        shapes[cam] = {}
        for path in paths:
            shape, found = frame_header(path)
            problems += found
            if shape is not None:
                shapes[cam][Path(path)] = shape
    common: dict[str, tuple[int, ...]] = {}
    for cam, by_path in shapes.items():
        if not by_path:
            continue
        common[cam] = Counter(by_path.values()).most_common(1)[0][0]
        n_common = sum(s == common[cam] for s in by_path.values())
        problems += [
            InputError(
                f"frame size {shape} differs from the {common[cam]} of the other "
                f"{n_common} frames of camera {cam!r}",
                path=path,
                fix="all frames of both cameras must have the same size; retake or remove it",
            )
            for path, shape in by_path.items()
            if shape != common[cam]
        ]
    if len(set(common.values())) > 1:
        sizes = ", ".join(
            f"{cam} {shape} (e.g. {next(p for p, s in shapes[cam].items() if s == shape)})"
            for cam, shape in common.items()
        )
        problems.append(
            InputError(
                f"the cameras' frames differ in size: {sizes}",
                path=root,
                fix="both cameras must deliver full frames of the same sensor size",
            )
        )
    return problems, common


def centres_outside(
    uv: np.ndarray, width: int, height: int, path: str | Path | None = None
) -> InputError | None:
    """The error for patch centres (N, 2) (u = column, v = row) outside a left raw frame of
    ``width`` x ``height`` px (pixel centres at integers), or None when all lie inside.

    The one test of this fact: at parse time on ``patches.csv`` (``chart_problems``) and when
    the spectral stage maps the centres (``spectropol.spectral.positions``).
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    bad = (
        (uv[:, 0] < -0.5) | (uv[:, 1] < -0.5) | (uv[:, 0] > width - 0.5) | (uv[:, 1] > height - 0.5)
    )
    if not bad.any():
        return None
    return InputError(
        f"{int(bad.sum())} patch centres lie outside the {width}x{height} left raw frame",
        path=path,
        fix="patch centres are (u=column, v=row) in left-camera raw pixels",
    )


def chart_problems(
    session: Session, left_shape: tuple[int, ...] | None, patch_source: str = "auto"
) -> list[InputError]:
    """Problems of every chart's tables, found without pixels.

    ``reference.csv`` is parsed and resampled as the spectral stage does
    (``spectropol.spectral.reference.read_reference``: header, numbers, wavelengths increasing
    and covering 380..730 nm, reflectance 0..1).  ``patches.csv``, when it exists and
    ``patch_source`` (config ``spectral.patches``) may use it (``auto``, ``csv``), is read with
    the reference's patch names and its centres must lie inside the left camera's frame
    (``left_shape``, rows x columns; skipped when the frame size is unknown).
    """
    problems: list[InputError] = []
    layout = RawLayout(session.root)
    for chart in session.charts:
        names = None
        ref_path = layout.reference(chart)
        if ref_path.is_file():
            try:
                names = [str(n) for n in read_reference(ref_path)["patch"].values]
            except InputError as exc:
                problems.append(exc)
        patches = layout.patches(chart)
        if patch_source not in ("auto", "csv") or not patches.is_file():
            continue
        try:
            uv = read_patch_centres(patches, names)[["u", "v"]].to_numpy()
        except InputError as exc:
            problems.append(exc)
            continue
        if left_shape is not None:
            outside = centres_outside(uv, int(left_shape[1]), int(left_shape[0]), patches)
            if outside is not None:
                problems.append(outside)
    return problems


def session_frames(session: Session) -> dict[str, list[Path]]:
    """Every existing frame of a scanned session, keyed by camera."""
    out: dict[str, list[Path]] = {}
    for cam in CAMERAS:
        paths = list(session.dark.get(cam, [])) + list(session.white.get(cam, []))
        paths += [session.frame("checkerboard", v, cam) for v in session.checkerboard]
        paths += [session.frame("charts", c, cam) for c in session.charts]
        paths += [session.frame("scenes", s, cam) for s in session.scenes]
        out[cam] = [p for p in paths if p.is_file()]
    return out


def validate_session(
    raw_dir: str | Path,
    rig_overrides: Mapping[str, Any] | None = None,
    required_charts: tuple[str, ...] = (),
    patch_source: str = "auto",
) -> tuple[Session, dict[str, Any]]:
    """Check a raw session before any work: folders, rig facts, every frame's TIFF header and
    the charts' tables (``chart_problems``).

    Parameters
    ----------
    raw_dir
        Session root in the raw layout (``spectropol.io.paths.RawLayout``).
    rig_overrides
        Config ``rig:``; its non-null values win over ``rig.yaml``.
    required_charts
        Chart names that must exist with a ``reference.csv`` (train and test chart).
    patch_source
        Config ``spectral.patches``: ``patches.csv`` is checked when it may be used.

    Returns
    -------
    session, rig
        The discovered ``Session`` and the rig facts (``load_rig``, with ``right``).

    Raises
    ------
    InputError
        One error listing every problem found (``raise_problems``).

    Examples
    --------
    An empty folder: eight missing folders and the missing rig facts, in one error:

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     try:
    ...         validate_session(folder)
    ...     except InputError as err:
    ...         print(len(err.problems), err.problems[-1].what)
    9 rig facts missing: ['left', 'bit_depth', 'layout', 'checkerboard']
    """
    session, problems = collect_session(raw_dir, required_charts=required_charts)
    if not session.root.is_dir():
        raise_problems(problems, raw_dir)
    rig, rig_found = read_rig(raw_dir, rig_overrides)
    problems += rig_found
    found, shapes = frame_sizes(session_frames(session), root=raw_dir)
    problems += found
    problems += chart_problems(session, shapes.get(rig.get("left")), patch_source)
    raise_problems(problems, raw_dir)
    return session, rig
