"""Demosaicking benchmark on the synthetic rig's ground truth.

    python benchmarks/bench_demosaic.py [--size small|full] [--scenes 4] [--cameras bg,y]
                                        [--threads 2]

Renders the synthetic scenes (``spectropol.synth``) through each camera once: the noisy raw
frame and the noiseless one (the same expected mosaic, only quantised), with the truth
``Rendered.clean`` (noiseless expected value of every colour x angle).  On the same frames, in
the same run, it scores ``bilinear``, the project default (``eari``) and polanalyser's
``demosaicing(..., COLOR_PolarRGB)`` (optional ``bench`` extra), after verifying on a known
image which of polanalyser's outputs is which (colour, angle) channel.

Metrics over the pixels whose truth is valid (all 12 channels above the black level and below
0.98 of full scale, 8-px border excluded), intensities minus the black level, full scale = 1:

* CPSNR: 10 log10(1 / MSE) over the 12 channels;  S0 PSNR: the same for S0 = sum(I) / 2;
* DoLP RMSE where the true S0 > 0.02;  AoLP MAE (deg) where also the true DoLP > 0.1;
* seconds per frame (wall clock; median and minimum over all frames of both conditions; the
  polanalyser call alone, ours ``demosaic_array``; the goal check uses the minima, which are
  robust to the load of other processes on a shared machine) and peak RSS (VmHWM) of a fresh
  subprocess demosaicking one frame (imports and the raw frame included).  All methods run with
  the same OpenCV thread count (``--threads``, default 2; polanalyser uses OpenCV too).

Prints one table per condition (noiseless, noisy) and the goal check of the issue (noisy,
default vs polanalyser); writes ``benchmarks/out/demosaic.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from spectropol.core.constants import ANGLES_DEG, COLOURS
from spectropol.core.layouts import mosaic
from spectropol.preprocess.demosaic import demosaic_array

OUT = Path(__file__).parent / "out" / "demosaic.json"
FULL = 4095.0
BORDER = 8
SATURATION = 0.98
S0_MIN = 0.02
DOLP_MIN = 0.1
METHODS = ("polanalyser", "bilinear", "eari")
GOALS = {"cpsnr_db": 1.5, "dolp_ratio": 0.85, "aolp_deg": 1.0, "time_ratio": 4.0, "mem_gb": 1.5}


def polanalyser_mapping() -> list[tuple[int, int, int, int]]:
    """Verify polanalyser's channel order on a known image.

    Returns (output index, BGR plane, colour index, angle index) for all 12 channels; raises
    if its outputs are not a permutation of the IMX250MYR channels.
    """
    import polanalyser as pa

    values = (np.arange(12, dtype=np.float32).reshape(3, 4) + 1) * 300.0
    cube = np.broadcast_to(values / FULL, (32, 32, 3, 4)).astype(np.float32)
    raw = np.round(mosaic(cube, "IMX250MYR") * FULL).astype(np.uint16)
    outs = pa.demosaicing(raw, pa.COLOR_PolarRGB)
    mapping, seen = [], set()
    for k, img in enumerate(outs):
        for plane in range(3):
            v = float(np.median(img[8:-8, 8:-8, plane]))
            ci, ai = np.unravel_index(int(np.argmin(np.abs(values - v))), values.shape)
            if abs(values[ci, ai] - v) > 1 or (ci, ai) in seen:
                raise RuntimeError(f"polanalyser output {k} plane {plane} matches no channel")
            seen.add((ci, ai))
            mapping.append((k, plane, int(ci), int(ai)))
    return mapping


def run_method(name: str, raw: np.ndarray, mapping) -> tuple[np.ndarray, float]:
    """Demosaic ``raw`` with one method: cube (H, W, 3, 4) full-scale float32, seconds."""
    if name == "polanalyser":
        import polanalyser as pa

        t0 = time.perf_counter()
        outs = pa.demosaicing(raw, pa.COLOR_PolarRGB)
        dt = time.perf_counter() - t0
        cube = np.empty((*raw.shape, len(COLOURS), len(ANGLES_DEG)), np.float32)
        for k, plane, ci, ai in mapping:
            cube[..., ci, ai] = outs[k][..., plane] * np.float32(1 / FULL)
        return cube, dt
    t0 = time.perf_counter()
    cube = demosaic_array(raw, name, "IMX250MYR", 12)
    return cube, time.perf_counter() - t0


def _stokes(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return c.sum(-1) / 2, c[..., 0] - c[..., 2], c[..., 1] - c[..., 3]


def metrics(est: np.ndarray, truth: np.ndarray, dark: float, rows: int = 256) -> dict:
    """Scores of one estimate against the truth (see module doc), accumulated in row blocks."""
    acc = dict.fromkeys(("se", "n", "se0", "sed", "nd", "aea", "na"), 0.0)
    h = truth.shape[0]
    for r0 in range(BORDER, h - BORDER, rows):
        sl = (slice(r0, min(r0 + rows, h - BORDER)), slice(BORDER, -BORDER))
        t = truth[sl].astype(np.float64)
        e = est[sl].astype(np.float64) - dark
        ok = ((t > dark) & (t < SATURATION)).all(axis=(2, 3))
        t -= dark
        acc["se"] += float(((e - t) ** 2)[ok].sum())
        acc["n"] += float(ok.sum()) * 12
        (e0, e1, e2), (t0, t1, t2) = _stokes(e), _stokes(t)
        acc["se0"] += float(((e0 - t0) ** 2)[ok].sum())
        m = ok[..., None] & (t0 > S0_MIN)
        dolp_t = np.hypot(t1, t2) / np.maximum(t0, 1e-9)
        dolp_e = np.clip(np.hypot(e1, e2) / np.maximum(e0, 1e-9), 0, 1)
        acc["sed"] += float(((dolp_e - dolp_t) ** 2)[m].sum())
        acc["nd"] += float(m.sum())
        ma = m & (dolp_t > DOLP_MIN)
        d_aolp = 0.5 * (np.arctan2(e2, e1) - np.arctan2(t2, t1))
        d_aolp = np.abs((d_aolp + np.pi / 2) % np.pi - np.pi / 2)
        acc["aea"] += float(d_aolp[ma].sum())
        acc["na"] += float(ma.sum())
    return {
        "cpsnr_db": 10 * np.log10(acc["n"] / acc["se"]),
        "s0_psnr_db": 10 * np.log10(acc["n"] / 12 / acc["se0"]),
        "dolp_rmse": float(np.sqrt(acc["sed"] / acc["nd"])),
        "aolp_mae_deg": float(np.degrees(acc["aea"] / max(acc["na"], 1))),
        "n_pixels": int(acc["n"] // 12),
        "n_aolp_pixels": int(acc["na"]),
    }


def peak_memory(method: str, raw_path: Path, threads: int) -> dict:
    """Peak RSS (GB) of a fresh process demosaicking one frame, and its increase over load."""
    out = subprocess.run(
        [
            sys.executable,
            __file__,
            "--child",
            method,
            "--raw",
            str(raw_path),
            "--threads",
            str(threads),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _vm_gb(key: str) -> float:
    """A /proc/self/status memory figure (VmHWM: peak RSS, VmRSS: current) in GiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 2**20  # kB -> GiB
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 2**20


def _child(method: str, raw_path: str, threads: int) -> None:
    import cv2

    cv2.setNumThreads(threads)
    mapping = polanalyser_mapping() if method == "polanalyser" else None
    raw = np.load(raw_path)
    base = _vm_gb("VmRSS")
    run_method(method, raw, mapping)
    peak = _vm_gb("VmHWM")  # per process image, not inherited across exec like ru_maxrss
    print(json.dumps({"peak_rss_gb": peak, "increase_gb": peak - base}))


def frames(size: str, n_scenes: int, cameras: list[str]):
    """Yield (label, noisy raw, noiseless raw, truth, black level) per scene and camera."""
    from spectropol.synth import make_capture, make_rig, render_capture, scene_names
    from spectropol.synth.sensor import quantise

    rig = make_rig({"size": size})
    for name in scene_names({"n_scenes": n_scenes}):
        capture = make_capture("scenes", name, rig, 2026)
        for camera in cameras:
            r = render_capture(rig, capture, camera, noise=True)
            clean_raw = quantise(r.extra["mosaic"], 12)
            yield f"{name}/{camera}", r.raw, clean_raw, r.clean, float(r.dark_level)


def _table(title: str, summary: dict) -> str:
    head = f"{'method':<12} {'CPSNR dB':>9} {'S0 PSNR':>8} {'DoLP RMSE':>10} {'AoLP deg':>9}"
    lines = [title, head + f" {'s/frame':>8} {'min s':>6} {'peak GB':>8}"]
    for m, s in summary.items():
        lines.append(
            f"{m:<12} {s['cpsnr_db']:9.2f} {s['s0_psnr_db']:8.2f} {s['dolp_rmse']:10.4f} "
            f"{s['aolp_mae_deg']:9.2f} {s['s_per_frame']:8.2f} {s['s_per_frame_min']:6.2f} "
            f"{s.get('peak_rss_gb', 0):8.2f}"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", choices=("small", "full"), default="full")
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--cameras", default="bg,y")
    ap.add_argument("--threads", type=int, default=2, help="OpenCV threads (all methods)")
    ap.add_argument("--child")
    ap.add_argument("--raw")
    args = ap.parse_args()
    if args.child:
        _child(args.child, args.raw, args.threads)
        return
    import cv2

    cv2.setNumThreads(args.threads)
    print(f"OpenCV threads: {cv2.getNumThreads()}")
    mapping = polanalyser_mapping()
    print(
        "polanalyser channel mapping verified:",
        [(k, p, COLOURS[c], ANGLES_DEG[a]) for k, p, c, a in mapping],
    )
    per_frame: list[dict] = []
    times: dict[str, list[float]] = {m: [] for m in METHODS}
    tmp = Path(tempfile.mkdtemp(prefix="bench_demosaic_"))
    mem_raw = tmp / "raw.npy"
    for label, noisy, clean_raw, truth, dark in frames(
        args.size, args.scenes, args.cameras.split(",")
    ):
        if not mem_raw.exists():
            np.save(mem_raw, noisy)
        for cond, raw in (("noiseless", clean_raw), ("noisy", noisy)):
            for m in METHODS:
                est, dt = run_method(m, raw, mapping)
                times[m].append(dt)
                per_frame.append(
                    {
                        "frame": label,
                        "condition": cond,
                        "method": m,
                        "seconds": dt,
                        **metrics(est, truth, dark),
                    }
                )
                del est
            print(
                f"{label} {cond}: "
                + ", ".join(
                    f"{r['method']} {r['cpsnr_db']:.2f} dB" for r in per_frame[-len(METHODS) :]
                )
            )
    memory = {m: peak_memory(m, mem_raw, args.threads) for m in METHODS}
    mem_raw.unlink()
    tmp.rmdir()
    load = os.getloadavg()
    summary: dict[str, dict] = {}
    for cond in ("noiseless", "noisy"):
        summary[cond] = {}
        for m in METHODS:
            rows = [r for r in per_frame if r["condition"] == cond and r["method"] == m]
            summary[cond][m] = {
                k: float(np.mean([r[k] for r in rows]))
                for k in ("cpsnr_db", "s0_psnr_db", "dolp_rmse", "aolp_mae_deg")
            }
            summary[cond][m]["s_per_frame"] = float(np.median(times[m]))
            summary[cond][m]["s_per_frame_min"] = float(np.min(times[m]))
            summary[cond][m].update(memory[m])
        print()
        print(
            _table(
                f"{cond} ({args.size}, {len(rows)} frames, {args.threads} OpenCV threads, "
                f"load {load[0]:.1f})",
                summary[cond],
            )
        )
    noisy, base = summary["noisy"]["eari"], summary["noisy"]["polanalyser"]
    goals = {
        "cpsnr_gain_db": noisy["cpsnr_db"] - base["cpsnr_db"],
        "dolp_rmse_ratio": noisy["dolp_rmse"] / base["dolp_rmse"],
        "aolp_gain_deg": base["aolp_mae_deg"] - noisy["aolp_mae_deg"],
        "time_ratio": noisy["s_per_frame_min"] / base["s_per_frame_min"],
        "time_ratio_median": noisy["s_per_frame"] / base["s_per_frame"],
        "peak_rss_gb": noisy["peak_rss_gb"],
    }
    passed = {
        "cpsnr_gain_db": goals["cpsnr_gain_db"] >= GOALS["cpsnr_db"],
        "dolp_rmse_ratio": goals["dolp_rmse_ratio"] <= GOALS["dolp_ratio"],
        "aolp_gain_deg": goals["aolp_gain_deg"] >= GOALS["aolp_deg"],
        "time_ratio": goals["time_ratio"] <= GOALS["time_ratio"],
        "peak_rss_gb": goals["peak_rss_gb"] <= GOALS["mem_gb"],
    }
    print("\ngoals (noisy, eari vs polanalyser):")
    for k, v in goals.items():
        verdict = ("PASS" if passed[k] else "FAIL") if k in passed else "(info)"
        print(f"  {k:<18} {v:8.3f}  {verdict}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    from spectropol.io import write_json

    write_json(
        OUT,
        {
            "size": args.size,
            "cameras": args.cameras,
            "scenes": args.scenes,
            "loadavg": load,
            "cpu_count": os.cpu_count(),
            "opencv_threads": args.threads,
            "summary": summary,
            "goals": goals,
            "goals_passed": passed,
            "per_frame": per_frame,
            "polanalyser_mapping": mapping,
        },
    )
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
