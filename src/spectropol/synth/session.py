"""Write a whole synthetic raw session (contract layout) and its ground truth.

Raw folder: ``rig.yaml``, ``dark/<cam>/dNN.tif``, ``white/<cam>/wNN.tif``,
``checkerboard/<cam>/vNN.tif``, ``charts/<chart>/{bg,y}.tif`` + ``reference.csv`` +
``patches.csv``, ``scenes/<scene>/{bg,y}.tif``.  Truth folder: ``rig.json``, ``rig.zarr``,
``checkerboard.json`` (board poses and true corner pixels), ``charts/<chart>.zarr``,
``scenes/<scene>.zarr`` (see ``truth``).

Jobs (one capture, both cameras) run in a process pool; every file is written atomically and
every random stream is seeded from (session seed, capture, camera, frame), so the same config
gives the same bytes whatever the worker count.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import tifffile
import yaml

from ..constants import CAMERAS, WAVELENGTHS_NM
from ..io import atomic_path, write_csv, write_json, write_text, write_zarr
from .captures import BOARD, make_capture
from .materials import library
from .optics import project
from .plan import session_plan
from .render import frame_from_planes, render_stokes
from .rig import Rig, make_rig, resolve_config
from .spectra import FINE_NM
from .truth import capture_truth, rig_dataset, rig_json

log = logging.getLogger(__name__)

MP_START = "forkserver"
"""Start method of the worker processes."""


def write_frame(path: str | Path, raw: np.ndarray) -> None:
    """Write one raw mosaic as an uncompressed single-page uint16 TIFF, atomically."""
    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, raw, photometric="minisblack", metadata=None)


def _rig_yaml(rig: Rig) -> str:
    facts = {
        "left": rig.left,
        "bit_depth": rig.bit_depth,
        "layout": rig.layout,
        "checkerboard": {
            "columns": BOARD["columns"],
            "rows": BOARD["rows"],
            "square_mm": float(BOARD["square_mm"]),
        },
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


def _job_flat(rig: Rig, raw_dir: Path, kind: str, names: list[str], seed: int) -> None:
    """Dark or white frames: one render per camera, one noise draw per frame."""
    for cam_name in CAMERAS:
        cam = rig.cameras[cam_name]
        capture = make_capture(kind, kind, rig, seed)
        if capture.primitives:
            (planes,), _, _ = render_stokes(rig, capture, cam)
        else:
            planes = np.zeros((3, 3, *cam.shape), np.float32)
        for i, name in enumerate(names):
            raw, _ = frame_from_planes(rig, capture, cam, planes, True, i)
            write_frame(raw_dir / kind / cam_name / f"{name}.tif", raw)


def _job_checkerboard(rig: Rig, raw_dir: Path, view: str, seed: int) -> dict[str, Any]:
    capture = make_capture("checkerboard", view, rig, seed)
    corners_px = {}
    for cam_name in CAMERAS:
        cam = rig.cameras[cam_name]
        (planes,), _, _ = render_stokes(rig, capture, cam)
        raw, _ = frame_from_planes(rig, capture, cam, planes, True, 0)
        write_frame(raw_dir / "checkerboard" / cam_name / f"{view}.tif", raw)
        corners_px[cam_name] = project(cam, capture.info["corners_world_mm"])
    return {
        "board_R": capture.info["board_R"],
        "board_centre_mm": capture.info["board_centre_mm"],
        "corners_world_mm": capture.info["corners_world_mm"],
        "corners_px": corners_px,
    }


def _job_capture(rig: Rig, raw_dir: Path, truth_dir: Path, kind: str, name: str, seed: int) -> None:
    """A chart or scene: both frames, plus the truth on the left camera's grid."""
    capture = make_capture(kind, name, rig, seed)
    left, right = rig.cameras[rig.left], rig.cameras[rig.right]
    (pl_right,), _, _ = render_stokes(rig, capture, right)
    raw, _ = frame_from_planes(rig, capture, right, pl_right, True, 0)
    write_frame(raw_dir / kind / name / f"{right.name}.tif", raw)
    del pl_right  # bound the memory of full-size frames
    (pl_left, pl_right_on_left), depth, hits = render_stokes(rig, capture, left, (left, right))
    raw, _ = frame_from_planes(rig, capture, left, pl_left, True, 0)
    write_frame(raw_dir / kind / name / f"{left.name}.tif", raw)
    planes = {left.name: pl_left, right.name: pl_right_on_left}
    del pl_left, pl_right_on_left
    ds = capture_truth(rig, capture, planes, depth, hits)
    del planes
    chunks = {"y": 512, "x": 612} if rig.size == "full" else None
    write_zarr(ds, truth_dir / kind / f"{name}.zarr", chunks=chunks)
    if kind == "charts":
        reference, patches = _chart_tables(rig, capture.info)
        write_csv(
            raw_dir / kind / name / "reference.csv", reference, index=False, float_format="%.6f"
        )
        write_csv(raw_dir / kind / name / "patches.csv", patches, index=False, float_format="%.3f")


def _worker_init() -> None:
    """Pool workers: one OpenCV thread each (the pool already fills the cores)."""
    import cv2

    cv2.setNumThreads(1)


def _job_rig(rig: Rig, raw_dir: Path, truth_dir: Path) -> None:
    """Rig facts (rig.yaml) and rig truth (rig.json, rig.zarr)."""
    write_json(truth_dir / "rig.json", rig_json(rig))
    write_zarr(rig_dataset(rig), truth_dir / "rig.zarr")
    write_text(raw_dir / "rig.yaml", _rig_yaml(rig))


def _run(job: tuple) -> tuple[Any, float]:
    """Run one job; its result and the CPU seconds it took (this process, all threads)."""
    func, args = job
    cpu = time.process_time()
    out = func(*args)
    return out, time.process_time() - cpu


def simulate_session(
    raw_dir: str | Path,
    truth_dir: str | Path,
    cfg: Mapping[str, Any] | None = None,
    workers: int | None = None,
) -> dict[str, Any]:
    """Simulate the session of config ``synthetic:`` into ``raw_dir`` (+ truth in ``truth_dir``).

    ``workers`` = processes (default: min(2, CPUs)).  Returns a summary (frame counts and the
    CPU seconds of all jobs, ``cpu_s``).
    """
    cfg = resolve_config(cfg)
    raw_dir, truth_dir = Path(raw_dir), Path(truth_dir)
    rig = make_rig(cfg)
    plan = session_plan(cfg)
    seed = int(cfg["seed"])
    jobs: list[tuple] = []
    # expensive jobs first so the pool stays busy
    for kind, names in (("scenes", plan["scenes"]), ("charts", plan["charts"])):
        jobs += [(_job_capture, (rig, raw_dir, truth_dir, kind, n, seed)) for n in names]
    jobs += [(_job_checkerboard, (rig, raw_dir, v, seed)) for v in plan["checkerboard"]]
    darks = [f"d{i:02d}" for i in range(plan["n_dark"])]
    whites = [f"w{i:02d}" for i in range(plan["n_white"])]
    jobs += [(_job_flat, (rig, raw_dir, "white", whites, seed))]
    jobs += [(_job_flat, (rig, raw_dir, "dark", darks, seed))]
    jobs += [(_job_rig, (rig, raw_dir, truth_dir))]
    workers = workers or min(2, os.cpu_count() or 1)
    log.info("simulating %d jobs (%s, seed %d) with %d workers", len(jobs), rig.size, seed, workers)
    if workers > 1:
        # forkserver: workers fork from a clean server, never from a parent whose zarr/asyncio
        # threads hold locks (a plain fork after a zarr write can deadlock the child)
        ctx = multiprocessing.get_context(MP_START)
        if MP_START == "forkserver":
            ctx.set_forkserver_preload(["spectropol.synth.session"])
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init) as pool:
            results = list(pool.map(_run, jobs))
    else:
        results = [_run(job) for job in jobs]
    n_cap = len(plan["scenes"]) + len(plan["charts"])
    views = [out for out, _ in results[n_cap : n_cap + len(plan["checkerboard"])]]
    boards = dict(zip(plan["checkerboard"], views, strict=True))
    write_json(truth_dir / "checkerboard.json", {"square_mm": BOARD["square_mm"], "views": boards})
    return {
        "cpu_s": round(sum(cpu for _, cpu in results), 2),
        "raw_dir": str(raw_dir),
        "truth_dir": str(truth_dir),
        "size": rig.size,
        "dark": len(darks),
        "white": len(whites),
        "checkerboard": len(plan["checkerboard"]),
        "charts": plan["charts"],
        "scenes": plan["scenes"],
    }
