"""Per-pixel reflectance error budget on the synthetic rig, against the renderer's truth.

    python benchmarks/bench_reflectance.py [--size small|full] [--scenes 4] [--pixels 60000]

One session of the synthetic rig (``spectropol.synth``, seed 2026): dark / white frames, the
``train`` chart and the default scenes are rendered with sensor noise, demosaicked (project
default) and flat-fielded as the workflow does; M is fitted on the train chart (10 px windows at
the true patch centres) with each method.  Stereo uses the rig's true calibration (so the
budget isolates matching, not calibration).  Per scene pixel, in the fused (rectified-left)
grid, ``r = M I`` is scored for

a. the chain as built: the right camera warped by the project's disparity (``fuse``);
b. the right camera warped by the TRUE disparity (``fuse(..., disparity_map=)``);
c. b's pixels with noise-free, ideally demosaicked and flat-fielded intensities: the renderer's
   incident S0 of all six channels on the left grid divided by the white target's irradiance
   at the pixel, in b's units (one gain per channel: the median ratio to b over all pixels);
d. the pooled least-squares oracle: the one M fitted on b's intensities of all bench scenes
   together (the floor of any single linear M on these pixels).

The truth a linear reconstruction can reach per pixel is the **reflectance factor**
``r_true x E(p) / E_white(p)``: the material's reflectance times the ratio of the irradiance at
the surface point to the white target's irradiance at the same pixel (the flat field divides by
the latter; a single snapshot cannot tell shading from albedo).  ``E`` comes from a render of the
scene with every specular term switched off (so ``S0_diffuse = E x albedo``).  The line "vs
material reflectance" scores the chain against ``r_true`` itself (shading included).

Pixels scored: the surface is visible in both cameras, the truth material is constant over
5 x 5 raw pixels (no edges), nothing saturates, and the pixel is *diffuse*: specular light is
< 10 % of S0 in every channel of both cameras.  Material kinds: ``textured`` (a non-uniform
texture), ``glossy`` (Beckmann roughness < 0.25), ``matte`` (the rest); the rig has no metals
(reported as 0 pixels).  At most ``--pixels`` random pixels per scene are kept; CIEDE2000 (D65,
CIE 1931 2 deg, colour-science) on at most 3000 of them per scene and kind.

Methods: ``pinv``, the old default (``wiener``, landed commit 7df9a29), the default and
``bayes``, all fitted on the same train chart; the ``test`` chart's patch-mean RMSE and
CIEDE2000 per method are printed too (goal: the default's CIEDE2000 < 1.2).

Prints one table (mean per-pixel RMSE, mean CIEDE2000, share of pixels with RMSE <= 0.05) per
scene, material kind, stage and method, the stage shares a-b, b-c, c-d, and writes
benchmarks/out/reflectance.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from spectropol.core.constants import CAMERAS, CHANNELS
from spectropol.preprocess.demosaic import demosaic
from spectropol.preprocess.flatfield import correct
from spectropol.spectral import DEFAULT_METHOD, calibrate_uncertainty, fit_matrix, posterior_std
from spectropol.spectral.metrics import de2000
from spectropol.spectral.noise import NoiseModel, session_noise
from spectropol.stereo import fuse
from spectropol.stereo.params import from_rig
from spectropol.stereo.rectify import rectify_maps
from spectropol.synth import make_capture, make_rig, render_capture, scene_names
from spectropol.synth.materials import library
from spectropol.synth.optics import camera_rays
from spectropol.synth.render import cast, frame_from_planes, render_stokes
from spectropol.synth.textures import Uniform
from spectropol.synth.truth import capture_truth, truth_reflectance

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_spectral import _masters, measure  # noqa: E402
from bench_stereo import true_disparity  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "reflectance.json"
OLD_DEFAULT = "wiener"
"""The default of landed commit 7df9a29 (the issue's baseline)."""
KINDS = ("matte", "glossy", "metal", "textured")
STAGES = ("a", "b", "c", "d")
SPECULAR_SHARE = 0.1
GLOSSY_ROUGHNESS = 0.25
SATURATION = 0.9
RMSE_OK = 0.05
DE_PIXELS = 3000


def bench_noise(rig, masters, n: int = 4) -> NoiseModel:
    """The workflow's noise model (``spectral.noise.session_noise``) from ``n`` dark and ``n``
    white frames per camera rendered independently of the masters' (seeds 100 + i)."""
    frames = {
        camera: {
            kind: [render_capture(rig, make_capture(kind, f"{prefix}{i:02d}", rig, 0), camera,
                                  True, 100 + i).raw for i in range(n)]
            for kind, prefix in (("dark", "d"), ("white", "w"))
        }
        for camera in CAMERAS
    }  # fmt: skip
    return session_noise(frames, masters)


def _half_sum(per_angle: np.ndarray) -> np.ndarray:
    """Half-sum intensity over the angle axis 1: (channel, 4, ...) -> (channel, ...)."""
    return 0.5 * per_angle.sum(axis=1)


def _diffuse_only(capture):
    """The capture with every specular term off (S0 = irradiance x albedo)."""
    prims = tuple(dataclasses.replace(p, specular=0.0) for p in capture.primitives)
    return dataclasses.replace(capture, primitives=prims)


def _kind_map(rig, capture) -> np.ndarray:
    """Material kind index into KINDS per left raw pixel (-1 = no surface)."""
    cam = rig.cameras[rig.left]
    h, w = cam.shape
    d = (cam.R_world.T @ camera_rays(cam, 1).reshape(3, -1)).astype(np.float32)
    _, idx = cast(capture.primitives, cam.centre.astype(np.float32), d)
    kinds = []
    for p in capture.primitives:
        if any(not isinstance(t, Uniform) for t in p.textures()):
            kinds.append(KINDS.index("textured"))
        elif p.roughness < GLOSSY_ROUGHNESS:
            kinds.append(KINDS.index("glossy"))
        else:
            kinds.append(KINDS.index("matte"))
    lut = np.array(kinds + [-1], np.int16)
    return lut[idx].reshape(h, w), idx.reshape(h, w)


def _white_irradiance(rig) -> np.ndarray:
    """Irradiance (H, W) of the white target seen by each left pixel (noise-free render)."""
    cam = rig.cameras[rig.left]
    cap = make_capture("white", "w00", rig, 0)
    (planes,), _, _ = render_stokes(rig, cap, cam)
    white = library()["lab/white diffuser"]
    g = 1
    return planes[g, 0] / float(cam.response_fine[g] @ white)


def _constant(a: np.ndarray, k: int = 5) -> np.ndarray:
    """True where ``a`` (int) is the same over the k x k window."""
    f = a.astype(np.float32)
    kern = np.ones((k, k), np.uint8)
    return cv2.erode(f, kern) == cv2.dilate(f, kern)


def scene_pixels(rig, masters, params, name: str, e_white: np.ndarray, n_max: int, rng):
    """Intensities of stages a, b, c (6, n), truths (36, n) and labels of one scene's pixels."""
    left, right = rig.cameras[rig.left], rig.cameras[rig.right]
    cap = make_capture("scenes", name, rig, rig.seed)
    (pl_right,), depth_right, _ = render_stokes(rig, cap, right)
    raw_r, _ = frame_from_planes(rig, cap, right, pl_right, True, 0)
    del pl_right
    (pl_left, pl_rl), depth, hits = render_stokes(rig, cap, left, (left, right))
    raw_l, _ = frame_from_planes(rig, cap, left, pl_left, True, 0)
    truth = capture_truth(rig, cap, {left.name: pl_left, right.name: pl_rl}, depth, hits)
    (dl, drl), _, _ = render_stokes(rig, _diffuse_only(cap), left, (left, right))
    kind, prim = _kind_map(rig, cap)
    cubes = {}
    for cam_name, raw in ((left.name, raw_l), (right.name, raw_r)):
        cube = demosaic(raw, None, rig.layout, rig.bit_depth)
        cubes[cam_name] = correct(cube, masters[cam_name])
    d_true, occ = true_disparity(rig, params, depth, depth_right)
    fused = {"a": fuse(cubes, params), "b": fuse(cubes, params, disparity_map=d_true)}
    del cubes
    # per raw-left pixel masks
    s0 = np.concatenate([pl_left[:, 0], pl_rl[:, 0]])  # (6, H, W) incident S0, full scale
    s0_diff = np.concatenate([dl[:, 0], drl[:, 0]])
    pol = np.concatenate([np.hypot(pl[:, 1], pl[:, 2]) for pl in (pl_left, pl_rl)])
    peak = 0.5 * (s0 + pol).max(axis=0)
    spec_share = ((s0 - s0_diff) / np.maximum(s0, 1e-6)).max(axis=0)
    ok_raw = (
        _constant(truth["material_a"].values) & _constant(truth["material_b"].values)
        & _constant(prim) & (kind >= 0) & ~truth["occluded"].values
        & (peak < SATURATION) & np.isfinite(depth)
    )  # fmt: skip
    diffuse_raw = spec_share < SPECULAR_SHARE
    # rectified-left pixel -> raw-left pixel (nearest), on the common crop of a and b
    mx, my = rectify_maps(params, "left")
    ra, ca = fused["a"].attrs["crop_origin"]
    rb, cb = fused["b"].attrs["crop_origin"]
    r0, c0 = max(ra, rb), max(ca, cb)
    h = min(ra + fused["a"].sizes["y"], rb + fused["b"].sizes["y"]) - r0
    w = min(ca + fused["a"].sizes["x"], cb + fused["b"].sizes["x"]) - c0
    rows, cols = np.mgrid[r0 : r0 + h, c0 : c0 + w]
    ux = np.rint(mx[rows, cols]).astype(int)
    uy = np.rint(my[rows, cols]).astype(int)
    hh, ww = depth.shape
    inside = (ux >= 0) & (ux < ww) & (uy >= 0) & (uy < hh)
    ux, uy = np.clip(ux, 0, ww - 1), np.clip(uy, 0, hh - 1)
    va = fused["a"]["valid"].values[r0 - ra : r0 - ra + h, c0 - ca : c0 - ca + w]
    vb = fused["b"]["valid"].values[r0 - rb : r0 - rb + h, c0 - cb : c0 - cb + w]
    # intensities present in all 24 channels of both stages (fuse leaves NaN where a
    # camera does not see the pixel, e.g. label "outside", even where ``valid`` holds)
    finite = np.ones_like(va)
    for stage, (fr, fc) in (("a", (ra, ca)), ("b", (rb, cb))):
        cube = fused[stage]["intensity"].values[:, :, r0 - fr : r0 - fr + h, c0 - fc : c0 - fc + w]
        finite &= np.isfinite(cube).all(axis=(0, 1))
    keep = inside & va & vb & ok_raw[uy, ux] & diffuse_raw[uy, ux]
    n_nan = int((keep & ~finite).sum())
    if n_nan:
        print(f"    {name}: {n_nan} otherwise scored pixels hold NaN intensities: not scored")
    keep &= finite
    sel = np.flatnonzero(keep)
    if sel.size > n_max:
        sel = np.sort(rng.choice(sel, n_max, replace=False))
    yy, xx = np.unravel_index(sel, keep.shape)
    out = {}
    for stage, (fr, fc) in (("a", (ra, ca)), ("b", (rb, cb))):
        cube = fused[stage]["intensity"].values  # (6, 4, h, w)
        out[stage] = _half_sum(cube[:, :, yy + r0 - fr, xx + c0 - fc]).astype(np.float64)
    py, px = uy.ravel()[sel], ux.ravel()[sel]
    r_true = truth_reflectance(truth, py, px).T  # (36, n)
    g = 1
    resp_g = left.response[g]  # (36,) coarse response of the left camera's G
    irr = s0_diff[g][py, px] / np.maximum(resp_g @ r_true, 1e-9)
    shading = irr / e_white[py, px]
    out["ideal"] = s0[:, py, px].astype(np.float64) / e_white[py, px]
    out["ideal_diffuse"] = s0_diff[:, py, px].astype(np.float64) / e_white[py, px]
    out["r_true"] = r_true
    out["target"] = r_true * shading
    out["shading"] = shading
    out["kind"] = kind[py, px]
    out["depth_mm"] = depth[py, px]
    out["specular_share"] = spec_share[py, px]
    return out


DEPTH_BINS_MM = (0.0, 500.0, 600.0, 700.0, np.inf)
SECOND_GAINS = (0.98, 1.02)


def _rms_error(est: np.ndarray, target: np.ndarray) -> float:
    """Mean over pixels of the RMS error over wavelengths."""
    return float(np.sqrt(np.mean((est - target) ** 2, axis=0)).mean())


def transfer_diagnostics(rig, scenes, gain, i_train, r_train, matrices) -> dict:
    """Figures that locate the chart-to-scene transfer loss (printed and in the JSON).

    * normalisation: the train chart's flat-fielded intensities over their ideal value
      (``response @ r``: the chart lies in the white plane) per channel, against the scenes'
      ``gain`` (b over ideal): equal = the chart and the scenes share exposure and white level;
    * geometry: the scenes' log(y / bg) of b over ideal per depth bin, minus the chart's: the
      relative camera gain that the flat field of one white plane leaves at other depths;
    * sensitivity: each M's train-chart RMSE with the second camera's channels scaled by
      ``SECOND_GAINS`` (1 = as measured);
    * specular: the default M's mean RMSE of stage c with and without the specular light
      (``ideal_diffuse``: the same render with every specular term off).
    """
    resp = np.concatenate([rig.cameras[c].response for c in CAMERAS])
    chart_gain = np.median(i_train / (resp @ r_train), axis=1)
    half = len(CHANNELS) // 2

    def log_y_bg(ratio: np.ndarray) -> np.ndarray:
        return np.log(ratio[half:].mean(axis=0) / ratio[:half].mean(axis=0))

    chart_ly = float(log_y_bg(chart_gain[:, None])[0])
    ratio = np.concatenate([s["b"] / s["ideal"] for s in scenes.values()], axis=1)
    depth = np.concatenate([s["depth_mm"] for s in scenes.values()])
    ly = log_y_bg(ratio)
    by_depth = {}
    for lo, hi in zip(DEPTH_BINS_MM[:-1], DEPTH_BINS_MM[1:], strict=True):
        m = (depth >= lo) & (depth < hi)
        if m.any():
            by_depth[f"{lo:.0f}-{hi:.0f}"] = {"pixels": int(m.sum()),
                                               "log_y_bg_minus_chart": float(np.median(ly[m]))
                                               - chart_ly}  # fmt: skip
    scale = np.ones((len(CHANNELS), 1))
    sensitivity = {}
    for method, mat in matrices.items():
        row = {}
        for g in (*SECOND_GAINS, 1.0):
            scale[half:] = g
            row[f"{g:g}"] = _rms_error(mat @ (i_train * scale), r_train)
        sensitivity[method] = row
    mat = matrices[DEFAULT_METHOD]
    spec = {
        key: float(np.mean([_rms_error(mat @ (s[src] * gain[:, None]), s["target"])
                            for s in scenes.values()]))
        for key, src in (("c", "ideal"), ("c_without_specular", "ideal_diffuse"))
    }  # fmt: skip
    out = {"chart_gain": chart_gain.tolist(), "scene_gain": gain.tolist(),
           "log_y_bg_by_depth": by_depth, "chart_rmse_second_camera_gain": sensitivity,
           "specular_default_rmse": spec}  # fmt: skip
    print("normalisation: b / ideal per channel, train chart "
          + " ".join(f"{v:.4f}" for v in chart_gain) + "; scenes "
          + " ".join(f"{v:.4f}" for v in gain))  # fmt: skip
    print("geometry: scenes' log(y/bg) of b / ideal minus the chart's, by depth (mm): "
          + ", ".join(f"{k} {v['log_y_bg_minus_chart']:+.4f} ({v['pixels']} px)"
                      for k, v in by_depth.items()))  # fmt: skip
    print("sensitivity: train-chart RMSE with the second camera x "
          + "/".join(f"{g:g}" for g in (*SECOND_GAINS, 1.0)) + ": "
          + ", ".join(f"{m} " + "/".join(f"{v:.4f}" for v in r.values())
                      for m, r in sensitivity.items()))  # fmt: skip
    print(f"specular: {DEFAULT_METHOD} stage c RMSE {spec['c']:.4f}, without the specular "
          f"light {spec['c_without_specular']:.4f}")  # fmt: skip
    return out


def metrics(target: np.ndarray, est: np.ndarray, kinds: np.ndarray, rng) -> dict:
    """Per kind (and 'all'): pixels, mean per-pixel RMSE, mean CIEDE2000, share RMSE <= 0.05."""
    err = np.sqrt(np.mean((est - target) ** 2, axis=0))
    out = {}
    for name in (*KINDS, "all"):
        m = np.ones(kinds.size, bool) if name == "all" else kinds == KINDS.index(name)
        n = int(m.sum())
        if n == 0:
            out[name] = {"pixels": 0, "rmse": np.nan, "de2000": np.nan, "share_ok": np.nan}
            continue
        idx = np.flatnonzero(m)
        sub = idx if n <= DE_PIXELS else rng.choice(idx, DE_PIXELS, replace=False)
        out[name] = {
            "pixels": n,
            "rmse": float(err[m].mean()),
            "de2000": float(np.mean(de2000(target[:, sub], est[:, sub]))),
            "share_ok": float(np.mean(err[m] <= RMSE_OK)),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=("small", "full"), default="full")
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--pixels", type=int, default=60000, help="max scored pixels per scene")
    ap.add_argument("--window", type=int, default=10)
    args = ap.parse_args()
    load = os.getloadavg()
    t0 = time.perf_counter()
    cfg = {"size": args.size, "seed": 2026, "n_scenes": args.scenes}
    rig = make_rig(cfg)
    rng = np.random.default_rng(0)
    masters = {cam: _masters(rig, cam) for cam in CAMERAS}
    lc, rc = rig.cameras[rig.left], rig.cameras[rig.right]
    params = from_rig(lc.K, lc.D, rc.K, rc.D, rig.R, rig.T, lc.image_size,
                      left=rig.left, right=rig.right)  # fmt: skip
    train, r_train, _ = measure(rig, "train", 0, masters, args.window)
    i_train = train[list(CHANNELS)].to_numpy().T
    methods = list(dict.fromkeys(("pinv", OLD_DEFAULT, DEFAULT_METHOD, "bayes")))
    noise = bench_noise(rig, masters)
    print("noise model (6 channels): read " + " ".join(f"{v:.2e}" for v in noise.read)
          + ", shot " + " ".join(f"{v:.2e}" for v in noise.shot))  # fmt: skip
    fitted = {m: fit_matrix(i_train, r_train, m, noise_model=noise) for m in methods}
    matrices = {m: f.values for m, f in fitted.items()}
    test, r_test, _ = measure(rig, "test", 0, masters, args.window)
    i_test = test[list(CHANNELS)].to_numpy().T
    test_chart = {m: {"rmse": float(np.sqrt(np.mean((mat @ i_test - r_test) ** 2, axis=0)).mean()),
                      "de2000": float(np.mean(de2000(r_test, mat @ i_test)))}
                  for m, mat in matrices.items()}  # fmt: skip
    print(
        "test chart (patch means, same session): "
        + ", ".join(
            f"{m} RMSE {v['rmse']:.4f} dE00 {v['de2000']:.3f}" for m, v in test_chart.items()
        )
    )
    bias = calibrate_uncertainty(i_train, r_train, DEFAULT_METHOD)
    e_white = _white_irradiance(rig)
    scenes = {}
    for name in scene_names(cfg):
        scenes[name] = scene_pixels(rig, masters, params, name, e_white, args.pixels, rng)
        print(f"  {name}: {scenes[name]['kind'].size} pixels "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    # c: ideal intensities in b's units (one gain per channel, median ratio over all pixels)
    i_b = np.concatenate([s["b"] for s in scenes.values()], axis=1)
    i_id = np.concatenate([s["ideal"] for s in scenes.values()], axis=1)
    gain = np.median(i_b / i_id, axis=1)
    for s in scenes.values():
        s["c"] = s["ideal"] * gain[:, None]
    diagnostics = transfer_diagnostics(rig, scenes, gain, i_train, r_train, matrices)
    # is b - c sensor noise? its per-channel variance against the session noise model's
    resid_var = np.var(i_b - i_id * gain[:, None], axis=1)
    model_var = noise.variance(np.median(i_b, axis=1))
    print("b - c per-pixel intensity variance / noise-model variance (median level): "
          + " ".join(f"{v:.1f}" for v in resid_var / model_var))  # fmt: skip
    # d: the pooled least-squares oracle on b's intensities
    target_all = np.concatenate([s["target"] for s in scenes.values()], axis=1)
    oracle = fit_matrix(i_b, target_all, "pinv").values  # R pinv(I), on the scene pixels
    rows = []
    for name, s in scenes.items():
        for method in methods:
            for stage in ("a", "b", "c"):
                est = matrices[method] @ s[stage]
                for k, v in metrics(s["target"], est, s["kind"], rng).items():
                    rows.append({"scene": name, "kind": k, "stage": stage, "method": method, **v})
            est = matrices[method] @ s["a"]
            for k, v in metrics(s["r_true"], est, s["kind"], rng).items():
                rows.append({"scene": name, "kind": k, "stage": "a_vs_material",
                             "method": method, **v})  # fmt: skip
        for k, v in metrics(s["target"], oracle @ s["b"], s["kind"], rng).items():
            rows.append({"scene": name, "kind": k, "stage": "d", "method": "oracle", **v})
    table = pd.DataFrame(rows)
    # uncertainty: share of pixels whose true RMS error is within 2 sigma, per kind
    cover = []
    for name, s in scenes.items():
        for stage in ("a", "b"):
            est = matrices[DEFAULT_METHOD] @ s[stage]
            err = np.sqrt(np.mean((est - s["target"]) ** 2, axis=0))
            inside = err <= 2 * posterior_std(matrices[DEFAULT_METHOD], s[stage], bias, noise)
            for k, kind in enumerate(KINDS):
                m = s["kind"] == k
                cover.append({"scene": name, "stage": stage, "kind": kind, "pixels": int(m.sum()),
                              "inside": int(inside[m].sum())})  # fmt: skip
    cover = pd.DataFrame(cover)
    pooled = cover.groupby(["stage", "kind"])[["pixels", "inside"]].sum()
    pooled["within_2sigma"] = pooled.inside / pooled.pixels.where(pooled.pixels > 0)
    elapsed = time.perf_counter() - t0
    print(
        f"reflectance budget: size={args.size}, {len(scenes)} scenes, <= {args.pixels} px "
        f"per scene, elapsed {elapsed:.0f} s, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    print("truth = reflectance factor r_true x E/E_white (a_vs_material: r_true); diffuse px")
    show = table[table.pixels > 0].set_index(["scene", "kind", "stage", "method"])
    print(show.to_string(float_format=lambda v: f"{v:.4f}"))
    allk = table[(table.kind == "all")]
    mean = allk.groupby(["stage", "method"])[["rmse", "de2000", "share_ok"]].mean()
    print("mean over scenes (all kinds):")
    print(mean.to_string(float_format=lambda v: f"{v:.4f}"))
    print(f"uncertainty ({DEFAULT_METHOD}, b = {bias:.3g} from the train chart's LOO): share "
          "of pixels with RMSE <= 2 sigma, pooled over scenes (goal 0.90..0.98)")  # fmt: skip
    print(pooled.to_string(float_format=lambda v: f"{v:.3f}"))
    d = mean.loc[("d", "oracle"), "rmse"]
    shares = {}
    for method in methods:
        a, b, c = (mean.loc[(st, method), "rmse"] for st in ("a", "b", "c"))
        shares[method] = {"a-b": a - b, "b-c": b - c, "c-d": c - d}
        print(f"stage shares {method}: a-b {a - b:+.4f}, b-c {b - c:+.4f}, c-d {c - d:+.4f}"
              f" (d {d:.4f})")  # fmt: skip
    per = allk.set_index(["scene", "stage", "method"])["rmse"]
    ratio = {n: per[(n, "b", DEFAULT_METHOD)] / per[(n, "d", "oracle")] for n in scenes}
    goals = {
        "transfer_b_over_oracle": mean.loc[("b", DEFAULT_METHOD), "rmse"] / d,
        "transfer_worst_scene": max(ratio.values()),
        "chain_a_rmse_mean": mean.loc[("a", DEFAULT_METHOD), "rmse"],
        "chain_a_rmse_worst_scene": max(per[(n, "a", DEFAULT_METHOD)] for n in scenes),
        "chain_a_de2000_mean": mean.loc[("a", DEFAULT_METHOD), "de2000"],
        "test_chart_de2000": test_chart[DEFAULT_METHOD]["de2000"],
    }
    print("goals (default " + DEFAULT_METHOD + "): "
          + ", ".join(f"{k} {v:.3f}" for k, v in goals.items())
          + "  [want <= 1.25, <= 1.5, <= 0.04, <= 0.06, <= 2.0, < 1.2]")  # fmt: skip
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "size": args.size, "scenes": list(scenes), "pixels_per_scene_max": args.pixels,
        "elapsed_s": elapsed, "loadavg": load, "methods": methods,
        "default_method": DEFAULT_METHOD, "old_default": OLD_DEFAULT,
        "channel_gain_c": gain.tolist(),
        "b_minus_c_variance": resid_var.tolist(), "noise_model_variance": model_var.tolist(),
        "stage_shares_rmse": shares, "goals": goals, "test_chart": test_chart,
        "transfer_diagnostics": diagnostics,
        "transfer_ratio_per_scene": ratio, "uncertainty_bias_per_energy": bias,
        "noise_model": noise.to_attrs(),
        "coverage": json.loads(pooled.reset_index().to_json(orient="records")),
        "coverage_per_scene": json.loads(cover.to_json(orient="records")),
        "rows": json.loads(table.to_json(orient="records")),
    }, indent=2) + "\n")  # fmt: skip
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
