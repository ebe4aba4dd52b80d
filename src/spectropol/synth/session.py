"""Write a synthetic raw session (contract layout) and its ground truth, one piece at a time.

Raw folder: ``rig.yaml``, ``dark/<cam>/dNN.tif``, ``white/<cam>/wNN.tif``,
``checkerboard/<cam>/vNN.tif``, ``charts/<chart>/{bg,y}.tif`` + ``reference.csv`` +
``patches.csv``, ``scenes/<scene>/{bg,y}.tif``.  Truth folder: ``rig.json``, ``rig.zarr``,
``checkerboard/<view>.json`` (board pose and true corner pixels of one view),
``checkerboard.json`` (all views, ``merge_checkerboard_truth``), ``charts/<chart>.zarr``,
``scenes/<scene>.zarr`` (see ``truth``).

Every piece has a public writer (``simulate_rig``, ``simulate_flat``, ``simulate_checkerboard``,
``simulate_capture``) that the workflow runs as one job; ``simulate_session`` runs them all in a
process pool.  A piece depends only on ``rig_config(cfg)`` (plus the frame count of the flats)
and its own name: every random stream is seeded from (session seed, capture, camera, frame), so
its bytes are the same whatever other captures the session has and whatever the worker count.
Every file is written atomically.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import tifffile
import yaml

from ..core.constants import CAMERAS, WAVELENGTHS_NM
from ..core.errors import InputError
from ..io import atomic_path, write_csv, write_json, write_text, write_zarr
from ..io.paths import RawLayout, TruthLayout
from .captures import make_capture
from .materials import library
from .optics import project
from .plan import BOARD, RIG_FACTS, flat_names, session_plan
from .render import frame_from_planes, render_stokes
from .rig import Rig, make_rig, resolve_config
from .spectra import FINE_NM
from .truth import capture_truth, rig_dataset, rig_json

log = logging.getLogger(__name__)

MP_START = "forkserver"
"""Start method of the worker processes of ``simulate_session``."""

CAPTURES: tuple[str, ...] = ("charts", "scenes")
"""Capture kinds with two frames and a truth store."""


def write_frame(path: str | Path, raw: np.ndarray) -> None:
    """Write one raw mosaic as an uncompressed single-page uint16 TIFF, atomically."""
    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, raw, photometric="minisblack", metadata=None)


def _rig_yaml(rig: Rig) -> str:
    facts = {
        "left": rig.left,
        "bit_depth": rig.bit_depth,
        "layout": rig.layout,
        "checkerboard": dict(RIG_FACTS["checkerboard"]),
        "white_reflectance": RIG_FACTS["white_reflectance"],
        "source": "spectropol.synth (simulated)",
        "size": rig.size,
        "seed": rig.seed,
    }
    return yaml.safe_dump(facts, sort_keys=False)


def _chart_tables(rig: Rig, info: dict[str, Any]) -> tuple[pd.DataFrame, pd.DataFrame]:
    lib = library()
    cols = {"wavelength_nm": WAVELENGTHS_NM}
    for name, mat in zip(info["patch_names"], info["patch_materials"], strict=True):
        cols[name] = np.interp(WAVELENGTHS_NM, FINE_NM, lib[mat])
    uv = project(rig.cameras[rig.left], info["patch_centres_world_mm"])
    patches = pd.DataFrame({"name": info["patch_names"], "u": uv[:, 0], "v": uv[:, 1]})
    return pd.DataFrame(cols), patches


def simulate_rig(raw_dir: str | Path, truth_dir: str | Path, cfg: Mapping[str, Any] | None) -> None:
    """Rig facts ``raw_dir/rig.yaml`` and rig truth ``truth_dir/rig.json``, ``rig.zarr``.

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The simulated raw session root.
    truth_dir : str or pathlib.Path
        The truth root.
    cfg : mapping or None
        Config ``synthetic:``.
    """
    rig = make_rig(cfg)
    truth = TruthLayout(truth_dir)
    write_json(truth.rig_json, rig_json(rig))
    write_zarr(rig_dataset(rig), truth.rig_zarr)
    write_text(RawLayout(raw_dir).rig, _rig_yaml(rig))


def simulate_flat(
    raw_dir: str | Path,
    kind: str,
    cfg: Mapping[str, Any] | None,
    cameras: Iterable[str] = CAMERAS,
) -> list[Path]:
    """Dark or white frames ``raw_dir/<kind>/<cam>/<name>.tif`` of ``cameras``; their paths.

    One render per camera (none for dark), one noise draw per frame; the frame count is
    ``n_dark`` / ``n_white`` of ``cfg``.

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The simulated raw session root.
    kind : str
        ``dark`` or ``white``.
    cfg : mapping or None
        Config ``synthetic:``.
    cameras : iterable of str
        Cameras to simulate.

    Returns
    -------
    list of pathlib.Path
        The frames written, camera by camera.
    """
    names = flat_names(kind, cfg)
    rig = make_rig(cfg)
    capture = make_capture(kind, kind, rig, rig.seed)
    written = []
    for cam_name in cameras:
        cam = rig.camera(cam_name)
        if capture.primitives:
            (planes,), _, _ = render_stokes(rig, capture, cam)
        else:
            planes = np.zeros((3, 3, *cam.shape), np.float32)
        for i, name in enumerate(names):
            raw, _ = frame_from_planes(rig, capture, cam, planes, True, i)
            path = RawLayout(raw_dir).flat(kind, cam_name, name)
            write_frame(path, raw)
            written.append(path)
    return written


def simulate_checkerboard(
    raw_dir: str | Path, truth_dir: str | Path, view: str, cfg: Mapping[str, Any] | None
) -> dict[str, Any]:
    """One checkerboard view: ``raw_dir/checkerboard/<cam>/<view>.tif`` of both cameras and
    ``truth_dir/checkerboard/<view>.json`` (board pose, world corners in mm, corner pixels).

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The simulated raw session root.
    truth_dir : str or pathlib.Path
        The truth root.
    view : str
        View name (``v00`` ..).
    cfg : mapping or None
        Config ``synthetic:``.

    Returns
    -------
    dict
        ``board_R``, ``board_centre_mm``, ``corners_world_mm`` and ``corners_px`` (per camera,
        (N, 2) px), as written to the truth file.
    """
    rig = make_rig(cfg)
    capture = make_capture("checkerboard", view, rig, rig.seed)
    corners_px = {}
    for cam_name in CAMERAS:
        cam = rig.cameras[cam_name]
        (planes,), _, _ = render_stokes(rig, capture, cam)
        raw, _ = frame_from_planes(rig, capture, cam, planes, True, 0)
        write_frame(RawLayout(raw_dir).frame("checkerboard", view, cam_name), raw)
        corners_px[cam_name] = project(cam, capture.info["corners_world_mm"])
    board = {
        "board_R": capture.info["board_R"],
        "board_centre_mm": capture.info["board_centre_mm"],
        "corners_world_mm": capture.info["corners_world_mm"],
        "corners_px": corners_px,
    }
    write_json(
        TruthLayout(truth_dir).checkerboard_view(view),
        {"view": view, "square_mm": BOARD["square_mm"], **board},
    )
    return board


def merge_checkerboard_truth(view_files: Iterable[str | Path], out: str | Path) -> None:
    """Collect per-view truth files (``simulate_checkerboard``) into ``out``:
    ``{"square_mm": .., "views": {view: {board_R, board_centre_mm, corners_world_mm,
    corners_px}}}`` in the order given.

    Parameters
    ----------
    view_files : iterable of path
        Per-view truth files.
    out : str or pathlib.Path
        The merged JSON (written atomically).

    Raises
    ------
    InputError
        A file that is not a view truth file, or views of different ``square_mm``.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     for view in ("v00", "v01"):
    ...         record = {"view": view, "square_mm": 25.0, "board_centre_mm": [0, 0, 600]}
    ...         _ = (Path(folder) / f"{view}.json").write_text(json.dumps(record))
    ...     merge_checkerboard_truth([Path(folder) / "v01.json", Path(folder) / "v00.json"],
    ...                              Path(folder) / "checkerboard.json")
    ...     merged = json.loads((Path(folder) / "checkerboard.json").read_text())
    >>> merged["square_mm"], list(merged["views"]), merged["views"]["v00"]
    (25.0, ['v01', 'v00'], {'board_centre_mm': [0, 0, 600]})
    """
    views: dict[str, Any] = {}
    square_mm = None
    for path in view_files:
        try:
            record = json.loads(Path(path).read_text(encoding="utf-8"))
            view, square = record.pop("view"), record.pop("square_mm")
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(
                f"not a checkerboard view truth file ({exc})",
                path=path,
                fix="rerun its simulate_checkerboard job",
            ) from exc
        if square_mm is not None and square != square_mm:
            raise InputError(
                f"square_mm {square} differs from the other views' {square_mm}",
                path=path,
                fix="simulate all views with the same rig",
            )
        square_mm, views[view] = square, record
    write_json(out, {"square_mm": square_mm, "views": views})


def simulate_capture(
    raw_dir: str | Path,
    truth_dir: str | Path,
    kind: str,
    name: str,
    cfg: Mapping[str, Any] | None,
) -> None:
    """A chart or scene (``kind`` charts or scenes): both frames ``raw_dir/<kind>/<name>/``,
    the truth ``truth_dir/<kind>/<name>.zarr`` on the left camera's grid, and for a chart
    ``reference.csv`` and ``patches.csv`` beside its frames.

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The simulated raw session root.
    truth_dir : str or pathlib.Path
        The truth root.
    kind : str
        ``charts`` or ``scenes``.
    name : str
        Capture name.
    cfg : mapping or None
        Config ``synthetic:``.

    Raises
    ------
    InputError
        Unknown ``kind`` or a bad config.
    """
    if kind not in CAPTURES:
        raise InputError(f"unknown capture kind {kind!r}", fix=f"use one of {list(CAPTURES)}")
    raw, truth = RawLayout(raw_dir), TruthLayout(truth_dir)
    rig = make_rig(cfg)
    capture = make_capture(kind, name, rig, rig.seed)
    left, right = rig.cameras[rig.left], rig.cameras[rig.right]
    (pl_right,), _, _ = render_stokes(rig, capture, right)
    raw_frame, _ = frame_from_planes(rig, capture, right, pl_right, True, 0)
    write_frame(raw.frame(kind, name, right.name), raw_frame)
    del pl_right  # bound the memory of full-size frames
    (pl_left, pl_right_on_left), depth, hits = render_stokes(
        rig, capture, left, (left, right), diffuse=True
    )
    hits["diffuse"] = dict(zip((left.name, right.name), hits["diffuse"], strict=True))
    raw_frame, _ = frame_from_planes(rig, capture, left, pl_left, True, 0)
    write_frame(raw.frame(kind, name, left.name), raw_frame)
    planes = {left.name: pl_left, right.name: pl_right_on_left}
    del pl_left, pl_right_on_left
    ds = capture_truth(rig, capture, planes, depth, hits)
    del planes
    chunks = {"y": 512, "x": 612} if rig.size == "full" else None
    write_zarr(ds, truth.capture(kind, name), chunks=chunks)
    if kind == "charts":
        reference, patches = _chart_tables(rig, capture.info)
        write_csv(raw.reference(name), reference, index=False, float_format="%.6f")
        write_csv(raw.patches(name), patches, index=False, float_format="%.3f")


def _worker_init() -> None:
    """Pool workers: one OpenCV thread each (the pool already fills the cores)."""
    import cv2

    cv2.setNumThreads(1)


def _run(job: tuple) -> float:
    """Run one job; the CPU seconds it took (this process, all threads)."""
    func, args = job
    cpu = time.process_time()
    func(*args)
    return time.process_time() - cpu


def simulate_session(
    raw_dir: str | Path,
    truth_dir: str | Path,
    cfg: Mapping[str, Any] | None = None,
    workers: int | None = None,
) -> dict[str, Any]:
    """Simulate the session of config ``synthetic:`` into ``raw_dir`` (+ truth in ``truth_dir``).

    Runs every piece's writer; ``workers`` = processes (default: min(2, CPUs)).  Returns a
    summary (frame counts and the CPU seconds of all jobs, ``cpu_s``).

    Parameters
    ----------
    raw_dir : str or pathlib.Path
        The raw session root to write (layout ``RawLayout``).
    truth_dir : str or pathlib.Path
        The truth root (layout ``TruthLayout``).
    cfg : mapping, optional
        Config ``synthetic:``.
    workers : int, optional
        Worker processes (1: in this process).

    Returns
    -------
    dict
        ``cpu_s``, ``raw_dir``, ``truth_dir``, ``size``, ``dark``, ``white``, ``checkerboard``
        (counts), ``charts`` and ``scenes`` (names).

    Raises
    ------
    InputError
        A bad config.
    """
    cfg = resolve_config(cfg)
    raw_dir, truth_dir = Path(raw_dir), Path(truth_dir)
    plan = session_plan(cfg)
    jobs: list[tuple] = []
    # expensive jobs first so the pool stays busy
    for kind, names in (("scenes", plan["scenes"]), ("charts", plan["charts"])):
        jobs += [(simulate_capture, (raw_dir, truth_dir, kind, n, cfg)) for n in names]
    jobs += [(simulate_checkerboard, (raw_dir, truth_dir, v, cfg)) for v in plan["checkerboard"]]
    jobs += [(simulate_flat, (raw_dir, kind, cfg)) for kind in ("white", "dark")]
    jobs += [(simulate_rig, (raw_dir, truth_dir, cfg))]
    workers = workers or min(2, os.cpu_count() or 1)
    log.info("simulating %d jobs (%s, seed %s) with %d workers", len(jobs), cfg["size"],
             cfg["seed"], workers)  # fmt: skip
    if workers > 1:
        # forkserver: workers fork from a clean server, never from a parent whose zarr/asyncio
        # threads hold locks (a plain fork after a zarr write can deadlock the child)
        ctx = multiprocessing.get_context(MP_START)
        if MP_START == "forkserver":
            ctx.set_forkserver_preload(["spectropol.synth.session"])
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init) as pool:
            cpu = list(pool.map(_run, jobs))
    else:
        cpu = [_run(job) for job in jobs]
    truth = TruthLayout(truth_dir)
    views = [truth.checkerboard_view(v) for v in plan["checkerboard"]]
    merge_checkerboard_truth(views, truth.checkerboard)
    return {
        "cpu_s": round(sum(cpu), 2),
        "raw_dir": str(raw_dir),
        "truth_dir": str(truth_dir),
        "size": cfg["size"],
        "dark": plan["n_dark"],
        "white": plan["n_white"],
        "checkerboard": len(plan["checkerboard"]),
        "charts": plan["charts"],
        "scenes": plan["scenes"],
    }
