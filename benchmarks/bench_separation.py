"""Diffuse/specular separation benchmark on the synthetic rig (issue 14).

    python benchmarks/bench_separation.py [--size small|full] [--scenes 4] [--before main]
        [--chain] [--fused-column]

Per scene: both cameras are rendered as the session does (noisy raw frames; the left render
also gives the truth's diffuse part of S0 per channel), demosaicked and flat-fielded ideally
(dark level and the true vignetting), so a camera's illuminant colour is its response to a
white.  ``preprocess.separation.separate`` runs per camera on its 12-channel cube, and so does
``D_before``, the separation of ``--before`` (a git revision, default main) run in the same
process on the same cubes: the before/after of a change in one run.  The diffuse parts travel
through the fusion as the pipeline's cubes carry them (``diffuse`` beside ``intensity``, warped
alike by ``stereo.fuse``); two fusions per scene (the measured cubes with D, the saturation
masks with D_before) keep a full-size scene's memory bounded.  Fusion uses the true rig
(``from_rig``) and the true disparity (``--chain`` adds the chain as built: disparity matched by
the default method, scored on its own fused grid), so the tables isolate the separation.
M is the ridge fit of the rig's true responses over the material library (the same M for
every source).

Scored on the fused grid against the truth (``synth.truth``): reflectance RMSE of ``r = M S0``
(I), ``r' = M U`` (U, the method's baseline) and ``r_d = M D`` (D) against the true diffuse
reflectance: per pixel (``spectral.metrics.rmse`` over the 36 bands) with each estimate divided
by the pixel's true shading (true diffuse light / true albedo: a separation cannot fix shading),
mean and median over pixels, and also after the best per-pixel gain; per material kind by the
truth's specular share of S0 (matte <= 2 %, glossy > 10 %; the renderer has no metals); the
diffuse-intensity error of the non-saturated highlight pixels (share > 10 %): relative L1 over
the six channels, share within 10 %.  ``--fused-column`` adds ``D_fused`` (the separation on
each camera's half of the fused cube: where the separation runs was decided on it);
``oracle`` (the measurement less the true specular part) is what a perfect separation of the
noisy measurement reaches.  Seconds: separation of both cameras per scene (CPU, as the 4 s goal
is judged on a shared machine; wall and the load beside); memory: the peak resident memory of
a fresh process that loads one camera's cube and separates it.  Prints a table and writes
``benchmarks/out/separation.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import xarray as xr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_stereo import true_disparity  # noqa: E402

from spectropol.core.constants import ANGLES_DEG, CAMERAS, COLOURS, WAVELENGTHS_NM  # noqa: E402
from spectropol.preprocess.demosaic import demosaic_array  # noqa: E402
from spectropol.preprocess.separation import diffuse_cube, separate, unpolarized_baseline  # noqa: E402
from spectropol.spectral.estimators import fit_ridge  # noqa: E402
from spectropol.spectral.metrics import rmse  # noqa: E402
from spectropol.stereo import fuse  # noqa: E402
from spectropol.stereo.params import from_rig  # noqa: E402
from spectropol.stereo.rectify import rectify_maps  # noqa: E402
from spectropol.synth import make_capture, make_rig, scene_names  # noqa: E402
from spectropol.synth.materials import library  # noqa: E402
from spectropol.synth.render import camera_vignetting, frame_from_planes, render_stokes  # noqa: E402
from spectropol.synth.truth import _coarse, capture_truth, specular_share, truth_reflectance  # noqa: E402

OUT = Path(__file__).parent / "out" / "separation.json"
MATTE_MAX, GLOSSY_MIN = 0.02, 0.10
SOURCES = ("I", "U", "D")
COLUMNS = (*SOURCES, "D_before", "D_fused", "oracle")
CHAIN_SOURCES = (*SOURCES, "D_before")
SEPARATION_FILE = "src/spectropol/preprocess/separation.py"


def separation_at(rev: str):
    """``separate`` of ``preprocess/separation.py`` at git revision ``rev`` (the before column,
    measured in the same run), imported as a module of the installed package."""
    import importlib.util
    import subprocess
    import tempfile

    root = Path(__file__).resolve().parent.parent
    text = subprocess.run(
        ["git", "-C", str(root), "show", f"{rev}:{SEPARATION_FILE}"],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    path = Path(tempfile.mkdtemp()) / "separation_before.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("spectropol.preprocess._separation_before", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.separate


def flat_cube(raw: np.ndarray, cam, layout: str) -> np.ndarray:
    """Demosaicked, ideally flat-fielded cube (H, W, 3, 4) of one raw frame."""
    cube = demosaic_array(raw, None, layout, cam.sensor.bit_depth)
    return (cube - np.float32(cam.sensor.dark_level)) / camera_vignetting(cam)[..., None, None]


RIDGE_REL = 1e-3
"""Ridge lambda of the benchmark's M, relative to trace(I I^T) / 6.  The LOO choice on these
noise-free spectra is unregularised (2-norm ~160: a 1 % disagreement between the cameras
becomes a 0.5 reflectance swing); 1e-3 gives norm ~10 at 0.036 library RMSE."""


def ideal_matrix(rig) -> np.ndarray:
    """(36, 6) ridge M from the rig's true responses over the whole material library."""
    refl = _coarse(np.stack(list(library().values())))
    resp = np.concatenate([rig.cameras[c].response for c in CAMERAS])  # (6, 36), CHANNELS order
    i_arr = resp @ refl.T
    lam = RIDGE_REL * np.trace(i_arr @ i_arr.T) / len(i_arr)
    return fit_ridge(i_arr, refl.T, lam=lam).matrix


def _s0(fused_intensity: np.ndarray) -> np.ndarray:
    return 0.5 * fused_intensity.sum(axis=1)  # (6, h, w)


def _fused_u(intensity: np.ndarray) -> np.ndarray:
    """U per channel (6, h, w) of a fused intensity (6, 4, h, w)."""
    cube = np.moveaxis(intensity, 1, -1)  # (6, h, w, 4)
    return np.moveaxis(unpolarized_baseline(np.moveaxis(cube, 0, -2)), -1, 0)


def _rmse(est: np.ndarray, ref: np.ndarray, gain: bool) -> np.ndarray:
    """Per-pixel RMSE over bands (``spectral.metrics.rmse``) of (n, 36) estimates divided by the
    true shading, optionally after the best per-pixel gain."""
    if gain:
        g = (est * ref).sum(1) / np.maximum((est * est).sum(1), 1e-12)
        est = est * g[:, None]
    return rmse(ref.T, est.T)


def grid_truth(rig, params, fused, saturated) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels of a fused grid scored against the truth: mask ``ok`` (valid, inside the left raw
    frame, not saturated) and the nearest raw-left pixel (rows, cols) of each such pixel."""
    r0, c0 = fused.attrs["crop_origin"]
    h, w = fused.sizes["y"], fused.sizes["x"]
    mx, my = rectify_maps(params, "left")
    cols = np.rint(mx[r0 : r0 + h, c0 : c0 + w]).astype(int)
    rows = np.rint(my[r0 : r0 + h, c0 : c0 + w]).astype(int)
    inside = (rows >= 0) & (rows < rig.image_size[1]) & (cols >= 0) & (cols < rig.image_size[0])
    ok = fused["valid"].values & inside & ~saturated
    return ok, rows[ok], cols[ok]


def _sat_cube(mask: np.ndarray) -> np.ndarray:
    return np.repeat(np.repeat(mask[..., None, None], 3, 2), 4, 3)


def _with_parts(cube: np.ndarray, parts) -> xr.Dataset:
    """A per-camera cube (H, W, 3, 4) with its separated parts, as ``add_separation`` stores it
    (views, no copies): ``fuse`` warps ``diffuse`` and ``specular`` like the intensities."""
    return xr.Dataset(
        {
            "intensity": (("y", "x", "colour", "angle"), cube),
            "diffuse": (("y", "x", "colour"), parts.diffuse),
            "specular": (("y", "x"), parts.specular),
        },
        coords={"colour": list(COLOURS), "angle": list(ANGLES_DEG)},
    )


def job_peak_mb(cube: np.ndarray, white: np.ndarray) -> float:
    """Peak resident memory (MB) of a fresh process that loads one camera's cube and separates
    it: what a preprocessing job adds for the separation, with the interpreter and libraries."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        np.save(Path(tmp) / "cube.npy", cube)
        np.save(Path(tmp) / "white.npy", white)
        code = (
            "import numpy as np\n"
            "from spectropol.preprocess.separation import separate\n"
            f"c = np.load({str(Path(tmp) / 'cube.npy')!r})\n"
            f"w = np.load({str(Path(tmp) / 'white.npy')!r})\n"
            "separate(c, w)\n"
            # VmHWM: this process's peak (ru_maxrss keeps the forking parent's across exec)
            "hwm = [v for v in open('/proc/self/status') if v.startswith('VmHWM')][0]\n"
            "print(int(hwm.split()[1]) / 1024)\n"
        )
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return float(out.stdout.decode().split()[-1])


def run_scene(
    rig, name: str, seed: int, matrix: np.ndarray, chain: bool, separate_before,
    fused_column: bool,
) -> dict:  # fmt: skip
    cap = make_capture("scenes", name, rig, seed)
    left, right = rig.cameras[rig.left], rig.cameras[rig.right]
    (pl_r,), depth_r, _ = render_stokes(rig, cap, right)
    raw_r, _ = frame_from_planes(rig, cap, right, pl_r, True, 0)
    del pl_r
    (pl_l, pl_rl), depth_l, hits = render_stokes(rig, cap, left, (left, right), diffuse=True)
    raw_l, _ = frame_from_planes(rig, cap, left, pl_l, True, 0)
    hits["diffuse"] = dict(zip((left.name, right.name), hits["diffuse"], strict=True))
    truth = capture_truth(rig, cap, {left.name: pl_l, right.name: pl_rl}, depth_l, hits)
    del pl_l, pl_rl, hits
    raws = {left.name: raw_l, right.name: raw_r}
    cubes = {c: flat_cube(raws[c], rig.cameras[c], rig.layout) for c in raws}
    full = 2**left.sensor.bit_depth - 1
    kernel = np.ones((5, 5), np.uint8)
    sat = {c: cv2.dilate((raws[c] >= 0.98 * full).astype(np.uint8), kernel) for c in raws}
    del raws, raw_l, raw_r
    white = {c: rig.cameras[c].response_fine.sum(axis=1) for c in cubes}

    t0, c0 = time.perf_counter(), time.process_time()
    seps = {c: separate(cubes[c], white[c]) for c in cubes}
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    t1, c1 = time.perf_counter(), time.process_time()
    seps_before = {c: separate_before(cubes[c], white[c]) for c in cubes}
    seconds_before, cpu_before = time.perf_counter() - t1, time.process_time() - c1
    peak_mb = job_peak_mb(cubes[left.name], white[left.name])

    params = from_rig(
        left.K, left.D, right.K, right.D, rig.R, rig.T, rig.image_size, left=rig.left,
        right=rig.right,
    )  # fmt: skip
    d_true, occ = true_disparity(rig, params, depth_l, depth_r)
    d_given = np.where(occ, np.nan, d_true).astype(np.float32)
    # two fusions: the measured cubes with the separation's diffuse light, and the saturation
    # masks (as cubes) with the before separation's diffuse light
    fused = fuse({c: _with_parts(cubes[c], seps[c]) for c in cubes}, params, disparity_map=d_given)
    satf = fuse(
        {c: _with_parts(_sat_cube(sat[c]), seps_before[c]) for c in cubes},
        params, disparity_map=d_given,
    )  # fmt: skip
    saturated = satf["intensity"].values.max(axis=(0, 1)) > 0
    ok, rr, cc = grid_truth(rig, params, fused, saturated)
    inten = fused["intensity"].values
    px = {
        "I": _s0(inten)[:, ok].T,  # (n, 6)
        "U": _fused_u(inten)[:, ok].T,
        "D": fused["diffuse"].values[:, ok].T,
        "D_before": satf["diffuse"].values[:, ok].T,
    }
    del satf
    if fused_column:  # the separation on each camera's half of the fused cube instead
        fused_d = np.empty((6, ok.sum()), np.float32)
        for k, c in enumerate(CAMERAS):
            half = np.moveaxis(inten[3 * k : 3 * k + 3], (0, 1), (2, 3))  # (h, w, 3, 4)
            fused_d[3 * k : 3 * k + 3] = np.moveaxis(separate(half, white[c]).diffuse, -1, 0)[:, ok]
        px["D_fused"] = fused_d.T
    del fused, inten
    # truth on the fused grid (nearest raw-left pixel of each rectified pixel)
    ref = truth_reflectance(truth, rr, cc)
    share = specular_share(truth, rr, cc)
    d_true_px = truth["diffuse"].values[:, rr, cc].T  # (n, 6)
    has = np.isfinite(ref).all(1) & np.isfinite(share) & (d_true_px.sum(1) > 0.01)
    kinds = {"matte": has & (share <= MATTE_MAX), "glossy": has & (share > GLOSSY_MIN)}
    kinds["metal"] = np.zeros_like(has)  # no conductors in the synthetic renderer
    # a perfect separation of the measured light: the measurement less the true specular part
    px["oracle"] = px["I"] - (truth["stokes"].values[0][:, rr, cc].T - d_true_px)
    out: dict = {
        "seconds_both_cameras": seconds,
        "cpu_seconds_both_cameras": cpu,
        "seconds_both_cameras_before": seconds_before,
        "cpu_seconds_both_cameras_before": cpu_before,
        "load_1min": os.getloadavg()[0],
        "peak_mb_one_camera": peak_mb,
    }
    # the true shading (irradiance) of each pixel: true diffuse light / true albedo
    resp = np.concatenate([rig.cameras[c].response for c in CAMERAS])
    with np.errstate(invalid="ignore", divide="ignore"):
        irr = d_true_px.sum(1) / (np.nan_to_num(ref) @ resp.T).sum(1)
    refl = {k: v @ matrix.T / irr[:, None] for k, v in px.items()}
    for kind, sel in kinds.items():
        row: dict = {"n": int(sel.sum())}
        for src, r in refl.items():
            if sel.any():
                err = _rmse(r[sel], ref[sel], False)
                row[f"rmse_{src}"] = float(np.mean(err))
                row[f"rmse_median_{src}"] = float(np.median(err))
                row[f"rmse_gain_{src}"] = float(np.mean(_rmse(r[sel], ref[sel], True)))
        out[kind] = row
    hl = kinds["glossy"]
    for src in px:
        e = np.abs(px[src][hl] - d_true_px[hl]).sum(1) / d_true_px[hl].sum(1)
        out.setdefault("highlight", {})[f"within10_{src}"] = float(np.mean(e <= 0.10))
        out["highlight"][f"median_relerr_{src}"] = float(np.median(e))
    if chain:
        out["chain_as_built"] = score_chain(
            rig, params, cubes, {"D": seps, "D_before": seps_before}, sat, truth, matrix
        )
    return out


def _on_grid(fused, full_shape: tuple[int, int], target):
    """The ``intensity`` of ``fused`` (a fused cube on its own crop) on ``target``'s crop: placed
    on the full rectified frame by ``crop_origin`` and cut to the target's (NaN elsewhere)."""
    inten = fused["intensity"].values
    canvas = np.full((*inten.shape[:-2], *full_shape), np.nan, np.float32)
    r0, c0 = fused.attrs["crop_origin"]
    canvas[..., r0 : r0 + inten.shape[-2], c0 : c0 + inten.shape[-1]] = inten
    t0, u0 = target.attrs["crop_origin"]
    th, tw = target.sizes["y"], target.sizes["x"]
    return canvas[..., t0 : t0 + th, u0 : u0 + tw]


def score_chain(rig, params, cubes, seps: dict, sat: dict, truth, matrix) -> dict:
    """The chain as built: fused with the disparity the default method matches, scored on its
    own grid (its crop) against the truth, per kind: mean per-pixel RMSE of r / true shading."""
    built = fuse(cubes, params)
    d_full = np.full(params.shape, np.nan, np.float32)
    br0, bc0 = built.attrs["crop_origin"]
    bh, bw = built.sizes["y"], built.sizes["x"]
    d_full[br0 : br0 + bh, bc0 : bc0 + bw] = built["disparity"].values
    satf = fuse({c: _sat_cube(m) for c, m in sat.items()}, params, disparity_map=d_full)
    sat_b = _on_grid(satf, params.shape, built)  # NaN (not fused there) counts as saturated
    ok, rr, cc = grid_truth(
        rig, params, built, ~(np.nan_to_num(sat_b, nan=1).max(axis=(0, 1)) == 0)
    )
    ref = truth_reflectance(truth, rr, cc)
    share = specular_share(truth, rr, cc)
    d_true_px = truth["diffuse"].values[:, rr, cc].T
    est = {"I": _s0(built["intensity"].values)[:, ok].T}
    est["U"] = _fused_u(built["intensity"].values)[:, ok].T
    for src, parts in seps.items():
        dif = fuse(
            {c: diffuse_cube(p.diffuse) for c, p in parts.items()}, params, disparity_map=d_full
        )
        est[src] = _s0(_on_grid(dif, params.shape, built))[:, ok].T
    resp = np.concatenate([rig.cameras[c].response for c in CAMERAS])
    with np.errstate(invalid="ignore", divide="ignore"):
        irr = d_true_px.sum(1) / (np.nan_to_num(ref) @ resp.T).sum(1)
    has = np.isfinite(ref).all(1) & np.isfinite(share) & (d_true_px.sum(1) > 0.01)
    rows: dict = {}
    for kind, sel in (
        ("matte", has & (share <= MATTE_MAX)),
        ("glossy", has & (share > GLOSSY_MIN)),
    ):
        good = sel & np.all([np.isfinite(v).all(1) for v in est.values()], axis=0)
        row: dict = {"n": int(good.sum())}
        for src, v in est.items():
            r = v[good] @ matrix.T / irr[good, None]
            row[f"rmse_{src}"] = float(np.mean(_rmse(r, ref[good], False))) if good.any() else None
        rows[kind] = row
    return rows


def summarise(scenes: dict) -> dict:
    """Pixel-weighted means over scenes of every per-kind figure."""
    total: dict = {}
    for kind in ("matte", "glossy", "metal", "highlight"):
        rows = [s[kind] for s in scenes.values()]
        if kind == "highlight":
            wts = [s["glossy"]["n"] for s in scenes.values()]
        else:
            wts = [r["n"] for r in rows]
        keys = sorted({k for r in rows for k in r if k != "n"})
        agg = {"n": int(sum(r.get("n", 0) for r in rows))} if kind != "highlight" else {}
        for key in keys:
            vals = [(r[key], wt) for r, wt in zip(rows, wts, strict=True) if key in r and wt]
            if not vals:
                continue
            agg[key] = float(sum(v * wt for v, wt in vals) / sum(wt for _, wt in vals))
        total[kind] = agg
    return total


def goals(total: dict, seconds: float, peak_mb: float) -> dict:
    g, m = total["glossy"], total["matte"]
    return {
        "glossy_D_40pct_below_U": g["rmse_D"] <= 0.6 * g["rmse_U"],
        "glossy_D_60pct_below_I": g["rmse_D"] <= 0.4 * g["rmse_I"],
        "matte_D_within_5pct_of_I": m["rmse_D"] <= 1.05 * m["rmse_I"],
        "highlight_within10_on_80pct": total["highlight"]["within10_D"] >= 0.8,
        "seconds_le_4": seconds <= 4.0,
        "memory_le_2500mb": peak_mb <= 2500,
    }


def table(result: dict) -> str:
    t = result["total"]
    lines = [
        f"separation benchmark, size {result['size']}, {len(result['scenes'])} scenes "
        "(true disparity; mean per-pixel RMSE of r / true shading; median; gain-matched)",
        f"{'kind':8s} {'n':>9s} " + " ".join(f"{'r_' + s:>22s}" for s in COLUMNS),
    ]
    for kind in ("matte", "glossy", "metal"):
        row = t[kind]
        cells = []
        for s in COLUMNS:
            if f"rmse_{s}" in row:
                cells.append(
                    f"{row[f'rmse_{s}']:.4f} {row[f'rmse_median_{s}']:.4f} "
                    f"{row[f'rmse_gain_{s}']:.4f}"
                )
            else:
                cells.append("-")
        lines.append(f"{kind:8s} {row['n']:9d} " + " ".join(f"{c:>22s}" for c in cells))
    hl = t["highlight"]
    lines.append(
        "highlight pixels, diffuse within 10 %: "
        + ", ".join(
            f"{s} {100 * hl[f'within10_{s}']:.1f} %" for s in COLUMNS if f"within10_{s}" in hl
        )
    )
    lines.append(
        f"seconds per scene (both cameras): wall mean {result['seconds_mean']:.2f}, "
        f"max {result['seconds_max']:.2f}; CPU mean {result['cpu_seconds_mean']:.2f}, max "
        f"{result['cpu_seconds_max']:.2f} (1-min load {result['load_1min']:.1f}); peak memory "
        f"of a process separating one camera {result['peak_mb']:.0f} MB"
    )
    g = t["glossy"]
    for src in ("D", "D_before"):
        if f"rmse_{src}" in g:
            lines.append(
                f"glossy r_{src}: {100 * (1 - g[f'rmse_{src}'] / g['rmse_U']):.1f} % below r' "
                f"(goal 40 %), {100 * (1 - g[f'rmse_{src}'] / g['rmse_I']):.1f} % below r "
                f"(goal 60 %); matte r_{src} / r = "
                f"{t['matte'][f'rmse_{src}'] / t['matte']['rmse_I']:.3f} (goal <= 1.05)"
            )
    lines.append(
        "CPU seconds per scene of the before separation: mean "
        f"{result['cpu_seconds_before_mean']:.2f}"
    )
    if "chain_total" in result:
        for kind, row in result["chain_total"].items():
            lines.append(
                f"chain as built, {kind}: n {row['n']}, "
                + ", ".join(f"r_{s} {row[f'rmse_{s}']:.4f}" for s in CHAIN_SOURCES)
            )
    lines.append(
        "goals: "
        + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in result["goals"].items())
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=("small", "full"), default="full")
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--chain", action="store_true", help="also score the chain as built")
    parser.add_argument(
        "--fused-column",
        action="store_true",
        help="also the separation run on the fused cube (D_fused; one more full-frame pass)",
    )
    parser.add_argument(
        "--before", default="main", help="git revision of the separation in the before column"
    )
    args = parser.parse_args()
    separate_before = separation_at(args.before)
    cfg = {"size": args.size, "seed": args.seed, "n_scenes": args.scenes}
    rig = make_rig(cfg)
    matrix = ideal_matrix(rig)
    scenes = {}
    for name in scene_names(cfg)[: args.scenes]:
        scenes[name] = run_scene(
            rig, name, args.seed, matrix, args.chain, separate_before, args.fused_column
        )
        print(f"  {name}: {scenes[name]['seconds_both_cameras']:.2f} s", flush=True)
    total = summarise(scenes)
    secs = [s["seconds_both_cameras"] for s in scenes.values()]
    peak = max(s["peak_mb_one_camera"] for s in scenes.values())
    result = {
        "size": args.size,
        "wavelengths_nm": [int(WAVELENGTHS_NM[0]), int(WAVELENGTHS_NM[-1])],
        "load_1min": os.getloadavg()[0],
        "scenes": scenes,
        "total": total,
        "seconds_mean": float(np.mean(secs)),
        "seconds_max": float(np.max(secs)),
        "cpu_seconds_mean": float(
            np.mean([s["cpu_seconds_both_cameras"] for s in scenes.values()])
        ),
        "cpu_seconds_max": float(np.max([s["cpu_seconds_both_cameras"] for s in scenes.values()])),
        "peak_mb": peak,
        "cpu_seconds_before_mean": float(
            np.mean([s["cpu_seconds_both_cameras_before"] for s in scenes.values()])
        ),
    }
    if args.chain:
        chain_rows: dict = {}
        for kind in ("matte", "glossy"):
            rows = [s["chain_as_built"][kind] for s in scenes.values() if "chain_as_built" in s]
            if rows:
                n = sum(r["n"] for r in rows)
                chain_rows[kind] = {"n": n} | {
                    f"rmse_{s}": float(
                        sum(r[f"rmse_{s}"] * r["n"] for r in rows if r["n"]) / max(n, 1)
                    )
                    for s in CHAIN_SOURCES
                }
        result["chain_total"] = chain_rows
    result["goals"] = goals(total, result["cpu_seconds_max"], peak)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2))
    print(table(result))


if __name__ == "__main__":
    main()
