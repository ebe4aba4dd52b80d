"""Stereo benchmark on the synthetic rig: calibration accuracy and disparity quality.

    python benchmarks/bench_stereo.py [--size small|full] [--views 14] [--scenes 4]

Renders the synthetic checkerboard views and scenes (``spectropol.synth``, noisy raw frames),
demosaics them with the project default and flat-fields them ideally (dark level and the true
vignetting), then measures, against the rig's true K, D, R, T:

* calibration: RMS reprojection error, focal length (%), principal point (px), baseline (%),
  and the rectified row error of held-out points (true 3-D points over the left image at
  400..900 mm, projected by the true rig, rectified with the estimate; mean and 95th pct, and
  the 95th pct within half the half-diagonal of the centre, where the boards' corners reach);
* per scene, for ``sgbm`` and the default in the same run: bad-1px and bad-2px rates over the
  non-occluded pixels with an estimate (pixels whose true depth lies outside the configured
  ``stereo.depth_range_mm`` are not scored; e.g. the table's near edge), density (estimated /
  non-occluded), the dense score (fraction of non-occluded pixels estimated within 2 px:
  missing counts as bad), and seconds per pair for ``fuse`` (rectify + disparity + warp of all
  24 channels);
* per scene and method, the effect on the products (``product_metrics``, a second table): the
  share of the pixels not ``outside`` (fusion label; older cubes: no disparity) that have every
  product value (all 24 intensities finite, so S0..U, r and r' are), and the reflectance error:
  RMSE of r = M S0 between the cube fused with the estimated disparity and the same cube fused
  with the true disparity (``fuse(..., disparity_map=truth)``), over the diffuse scored pixels
  (true broadband DoLP < ``DIFFUSE_DOLP`` and no colour above ``DIFFUSE_S0``), M the ridge fit of
  the spectral model's ColorChecker (``spectropol.synth.spectral_toy``); and the issue's
  product ratio: the RMSE of r = M S0 against the *true* reflectance (material truth of the
  left camera's pixel) with the estimated disparity over the same RMSE with the true disparity,
  M the least-squares fit of the true reflectance on the true-disparity cube's S0 over the
  scene's diffuse scored pixels (one M per scene, the same for every method: the ratio isolates
  the disparity's effect from the spectral model's).

True disparity lives on the rectified-left grid of the *estimated* calibration: each rectified
pixel's raw-left source and true depth give a 3-D point, the true rig projects it into the right
camera, and the estimated rectification of that point gives x_right.  A pixel is occluded when
the right camera's true depths around that point (3 x 3 pixels) do not bracket its depth
there (0.5 % tolerance).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import cv2
import numpy as np

from spectropol.preprocess.demosaic import demosaic_array
from spectropol.products.fusion import cube_labels
from spectropol.spectral.estimators import fit_ridge
from spectropol.stereo import DEFAULT_METHOD, calibrate, fuse, rectify_points
from spectropol.stereo.board import board_from_rig
from spectropol.stereo.dense import dense_disparity
from spectropol.stereo.rectify import UNDISTORT_CRITERIA, rectify_maps
from spectropol.synth import make_capture, make_rig, render_capture, scene_names, session_plan
from spectropol.synth.spectral_toy import reflectances, responses
from spectropol.synth.truth import material_reflectance

OUT = Path(__file__).parent / "out" / "stereo.json"
METHODS = ("sgbm", "robust", "census")
"""Methods in one run: the baseline ``sgbm`` (as landed: unknown pixels stay unknown), the
default ``robust`` and ``census`` (both completed by ``fuse``); ``--methods`` chooses."""
BASELINE = "sgbm"
DEPTH_RANGE_MM = (350.0, 1000.0)
"""config stereo.depth_range_mm default; pixels whose true depth lies outside are not scored."""
DIFFUSE_DOLP = 0.1
"""Pixels whose true broadband DoLP (left camera, incident) is below this count as diffuse..."""
DIFFUSE_S0 = 0.9
"""...if no colour's true S0 (full scale) exceeds this (no highlight near saturation)."""


def flat_cube(rendered) -> np.ndarray:
    """Demosaicked, ideally flat-fielded cube (H, W, 3, 4) of one rendered frame."""
    cube = demosaic_array(rendered.raw, None, rendered.layout, 12)
    return (cube - np.float32(rendered.dark_level)) / rendered.vignetting[..., None, None]


def calibration_metrics(rig, params, n_points: int = 4000, seed: int = 1) -> dict:
    """Errors of the estimated calibration against the true rig (see module doc)."""
    lc, rc = rig.cameras[rig.left], rig.cameras[rig.right]
    out = {"rms_px": params.rms}
    for tag, k_est, cam in (("left", params.K1, lc), ("right", params.K2, rc)):
        out[f"focal_err_pct_{tag}"] = float(
            100 * np.abs(np.diag(k_est)[:2] / np.diag(cam.K)[:2] - 1).max()
        )
        out[f"pp_err_px_{tag}"] = float(np.abs(k_est[:2, 2] - cam.K[:2, 2]).max())
    out["baseline_err_pct"] = float(100 * abs(np.linalg.norm(params.T) / np.linalg.norm(rig.T) - 1))
    rot_err = cv2.Rodrigues(params.R @ rig.R.T)[0]
    out["rotation_err_deg"] = float(np.rad2deg(np.linalg.norm(rot_err)))
    w, h = params.image_size
    rng = np.random.default_rng(seed)
    uv = rng.uniform([0, 0], [w - 1, h - 1], (n_points, 2))
    rays = cv2.undistortPoints(uv.reshape(-1, 1, 2), lc.K, lc.D, criteria=UNDISTORT_CRITERIA)
    z = rng.uniform(400, 900, n_points)
    pts = np.column_stack([rays.reshape(-1, 2) * z[:, None], z])
    uv_r, _ = cv2.projectPoints(pts, cv2.Rodrigues(rig.R)[0], rig.T, rc.K, rc.D)
    uv_r = uv_r.reshape(-1, 2)
    seen = ((uv_r >= 0) & (uv_r <= [w - 1, h - 1])).all(1)
    dy = np.abs(
        rectify_points(uv[seen], params, "left")[:, 1]
        - rectify_points(uv_r[seen], params, "right")[:, 1]
    )
    out["row_err_mean_px"] = float(dy.mean())
    out["row_err_p95_px"] = float(np.percentile(dy, 95))
    radius = np.hypot(uv[seen, 0] - w / 2, uv[seen, 1] - h / 2) / np.hypot(w / 2, h / 2)
    out["row_err_p95_px_inner"] = float(np.percentile(dy[radius < 0.5], 95))
    return out


def true_disparity(rig, params, depth_left, depth_right) -> tuple[np.ndarray, np.ndarray]:
    """True disparity (H, W) on the estimated rectified-left grid and the occlusion mask."""
    lc, rc = rig.cameras[rig.left], rig.cameras[rig.right]
    h, w = depth_left.shape
    mx, my = rectify_maps(params, "left")
    z = cv2.remap(depth_left, mx, my, cv2.INTER_NEAREST, borderValue=np.nan)
    raw = np.stack([mx, my], -1).reshape(-1, 1, 2).astype(np.float64)
    rays = cv2.undistortPoints(raw, lc.K, lc.D, criteria=UNDISTORT_CRITERIA).reshape(-1, 2)
    pts = np.column_stack([rays * z.reshape(-1, 1), z.reshape(-1)])
    ok = np.isfinite(pts).all(1)
    uv_r = np.full((len(pts), 2), np.nan)
    proj, _ = cv2.projectPoints(pts[ok], cv2.Rodrigues(rig.R)[0], rig.T, rc.K, rc.D)
    uv_r[ok] = proj.reshape(-1, 2)
    z_r = np.full(len(pts), np.nan)
    z_r[ok] = (pts[ok] @ rig.R.T + rig.T.reshape(1, 3))[:, 2]
    x_rect = np.full(len(pts), np.nan)
    x_rect[ok] = rectify_points(uv_r[ok], params, "right")[:, 0]
    d = np.arange(w)[None, :] - x_rect.reshape(h, w)
    ui, vi = np.rint(uv_r[:, 0]), np.rint(uv_r[:, 1])
    inside = ok & (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
    # visible when z_r lies within the right depths of the 3x3 pixels around the projection
    kernel = np.ones((3, 3), np.uint8)
    z_lo = cv2.erode(np.nan_to_num(depth_right, nan=np.inf), kernel)
    z_hi = cv2.dilate(np.nan_to_num(depth_right, nan=-np.inf), kernel)
    yi, xi = vi[inside].astype(int), ui[inside].astype(int)
    tol = 0.005 * z_r[inside]
    visible = np.zeros(len(pts), bool)
    visible[inside] = (z_r[inside] >= z_lo[yi, xi] - tol) & (z_r[inside] <= z_hi[yi, xi] + tol)
    return d.astype(np.float32), ~visible.reshape(h, w) | ~np.isfinite(d)


def disparity_metrics(ds, d_true: np.ndarray, domain: np.ndarray) -> dict:
    """Bad-pixel rates, density and dense score of a fused dataset over ``domain`` pixels,
    the share of its non-``outside`` pixels with a disparity, and bad-2px of ``matched`` ones."""
    r0, c0 = ds.attrs["crop_origin"]
    est = np.full(d_true.shape, np.nan, np.float32)
    label = np.full(d_true.shape, 3, np.uint8)
    hh, ww = ds["disparity"].shape
    est[r0 : r0 + hh, c0 : c0 + ww] = ds["disparity"].values
    label[r0 : r0 + hh, c0 : c0 + ww] = ds["fusion"].values
    have = domain & np.isfinite(est)
    err = np.abs(est - d_true)
    n = int(domain.sum())
    inside = ds["fusion"].values != 3
    matched = have & (label == 0)
    return {
        "bad1_pct": float(100 * (err[have] > 1).mean()) if have.any() else float("nan"),
        "bad2_pct": float(100 * (err[have] > 2).mean()) if have.any() else float("nan"),
        "density_pct": float(100 * have.sum() / n),
        "dense_score_pct": float(100 * (have & (err <= 2)).sum() / n),
        "with_value_pct": float(
            100 * np.isfinite(ds["disparity"].values)[inside].mean() if inside.any() else 0.0
        ),
        "outside_pct": float(100 * (~inside).mean()),
        "matched_pct": float(100 * matched.sum() / n),
        "matched_bad2_pct": float(100 * (err[matched] > 2).mean()) if matched.any() else 0.0,
    }


def product_matrix() -> np.ndarray:
    """M (36, 6): ridge fit of the spectral model's exact ColorChecker responses."""
    refl, _ = reflectances("colorchecker")
    return fit_ridge(responses(refl), refl).matrix


def diffuse_mask(rendered_left, params) -> np.ndarray:
    """(H, W) bool on the estimated rectified-left grid: diffuse pixels (module doc)."""
    mx, my = rectify_maps(params, "left")
    planes = rendered_left.stokes.reshape(*rendered_left.stokes.shape[:2], -1)  # (H, W, 3 x 3)
    st = cv2.remap(planes, mx, my, cv2.INTER_NEAREST, borderValue=np.nan)
    st = st.reshape(*st.shape[:2], 3, 3)  # (H, W, colour, S0 S1 S2)
    s0, s1, s2 = st[..., 0].sum(-1), st[..., 1].sum(-1), st[..., 2].sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (np.hypot(s1, s2) / s0 < DIFFUSE_DOLP) & (st[..., 0].max(-1) <= DIFFUSE_S0)


def true_reflectance(rendered_left, capture, params, pixels: np.ndarray) -> np.ndarray:
    """(n, 36) float32 true reflectance at ``pixels`` (H, W) bool of the estimated
    rectified-left grid (nearest left raw pixel's material mix; NaN where no surface)."""
    mx, my = rectify_maps(params, "left")
    h, w = mx.shape
    mx, my = mx[pixels], my[pixels]
    u = np.clip(np.rint(mx), 0, w - 1).astype(np.intp)
    v = np.clip(np.rint(my), 0, h - 1).astype(np.intp)
    hits = rendered_left.extra["hits"]
    a, b = hits["mat_a"][v, u], hits["mat_b"][v, u]
    mix = hits["mix"][v, u][:, None].astype(np.float32)
    table = material_reflectance(capture).astype(np.float32)
    out = (1 - mix) * table[np.maximum(a, 0)] + mix * table[np.maximum(b, 0)]
    out[(a < 0) | (mx < -0.5) | (mx > w - 0.5) | (my < -0.5) | (my > h - 0.5)] = np.nan
    return out


def _s0(cube, pixels: np.ndarray) -> np.ndarray:
    """S0 (half_sum, 6 channels) (6, n) of a fused cube at ``pixels`` (H, W) bool of the full
    rectified-left grid (NaN where the cube does not reach)."""
    r0, c0 = cube.attrs["crop_origin"]
    h, w = cube.sizes["y"], cube.sizes["x"]
    rows, cols = np.nonzero(pixels)
    out = np.full((cube.sizes["channel"], len(rows)), np.nan, np.float32)
    inside = (rows >= r0) & (rows < r0 + h) & (cols >= c0) & (cols < c0 + w)
    vals = cube["intensity"].values[:, :, rows[inside] - r0, cols[inside] - c0]
    out[:, inside] = vals.sum(axis=1) / 2
    return out


def oracle_matrix(truth, refl: np.ndarray, scored: np.ndarray) -> np.ndarray:
    """M (36, 6): least squares of ``refl`` (n, 36, at the ``scored`` pixels) on the
    true-disparity cube's S0 over ``scored`` (H, W) pixels (module doc)."""
    x = _s0(truth, scored).astype(np.float64)
    y = refl.T.astype(np.float64)
    ok = np.isfinite(x).all(0) & np.isfinite(y).all(0)
    return y[:, ok] @ np.linalg.pinv(x[:, ok])


def product_metrics(
    ds, truth, scored: np.ndarray, matrix: np.ndarray, refl=None, oracle=None
) -> dict:
    """Completeness and reflectance error of fused dataset ``ds`` (module doc) against
    ``truth`` (the same cube fused with the true disparity), on ``scored`` (H, W) pixels of the
    full rectified-left grid; with ``refl`` (n, 36) true reflectance at the ``scored`` pixels
    and ``oracle`` M, the RMSE of each cube against ``refl`` and their ratio."""
    labels = cube_labels(ds)
    inside = labels.defined
    intensity = ds["intensity"].values
    finite = np.isfinite(intensity).all(axis=(0, 1))
    out = {"complete_pct": float(100 * (finite & inside).sum() / max(inside.sum(), 1))}
    (r0, c0), (t0, u0) = ds.attrs["crop_origin"], truth.attrs["crop_origin"]
    h, w = inside.shape
    th, tw = truth.sizes["y"], truth.sizes["x"]
    y0, y1, x0, x1 = max(r0, t0), min(r0 + h, t0 + th), max(c0, u0), min(c0 + w, u0 + tw)
    est = intensity[:, :, y0 - r0 : y1 - r0, x0 - c0 : x1 - c0].sum(axis=1) / 2  # S0 half_sum
    ref = truth["intensity"].values[:, :, y0 - t0 : y1 - t0, x0 - u0 : x1 - u0].sum(axis=1) / 2
    use = scored[y0:y1, x0:x1] & inside[y0 - r0 : y1 - r0, x0 - c0 : x1 - c0]
    use &= np.isfinite(est).all(0) & np.isfinite(ref).all(0)
    diff = (est - ref)[:, use].astype(np.float64)  # (6, n)
    gram = matrix.T @ matrix  # |M d|^2 = d' (M'M) d: no 36-band cube in memory
    r_ref = matrix @ ref[:, use].astype(np.float64)
    n = max(diff.shape[1], 1)
    rmse = float(np.sqrt(np.einsum("in,ij,jn->", diff, gram, diff) / (n * matrix.shape[0])))
    out["refl_rmse"] = rmse
    out["refl_rmse_rel_pct"] = float(100 * rmse / np.sqrt(np.mean(r_ref**2))) if use.any() else 0
    out["refl_pixels"] = int(use.sum())
    if refl is not None:
        full = np.zeros(scored.shape, bool)
        full[y0:y1, x0:x1] = use
        y_true = refl[full[scored]].T.astype(np.float64)
        errs = [oracle @ _s0(c, full).astype(np.float64) - y_true for c in (ds, truth)]
        ok = np.isfinite(errs[0]).all(0) & np.isfinite(errs[1]).all(0)
        est_rmse, true_rmse = (float(np.sqrt(np.mean(e[:, ok] ** 2))) for e in errs)
        out |= {
            "refl_rmse_vs_truth": est_rmse,
            "refl_rmse_true_disparity": true_rmse,
            "refl_rmse_ratio": est_rmse / true_rmse if true_rmse > 0 else float("nan"),
        }
    return out


def run(size: str, n_views: int, n_scenes: int, seed: int = 2026, methods: tuple = METHODS) -> dict:
    cfg = {"size": size, "seed": seed, "n_checkerboard": n_views, "n_scenes": n_scenes}
    rig = make_rig(cfg)
    plan = session_plan(cfg)
    board = board_from_rig({"checkerboard": {"columns": 9, "rows": 6, "square_mm": 25.0}})
    images: dict[str, dict[str, np.ndarray]] = {rig.left: {}, rig.right: {}}
    t0 = time.perf_counter()
    for view in plan["checkerboard"]:
        cap = make_capture("checkerboard", view, rig, seed)
        for cam in images:
            cube = flat_cube(render_capture(rig, cap, cam, noise=True))
            images[cam][view] = cube[:, :, 1].mean(-1)
    t_render = time.perf_counter() - t0
    t0 = time.perf_counter()
    params = calibrate(
        images[rig.left], images[rig.right], board, left=rig.left, right=rig.right, min_views=8
    )
    result = {
        "size": size,
        "calibration": calibration_metrics(rig, params),
        "calibration_seconds": time.perf_counter() - t0,
        "render_seconds": t_render,
        "views_skipped": params.extra.get("views_skipped"),
        "scenes": {},
        "methods": list(methods),
    }
    warm = np.random.default_rng(0).random((64, 96, 3, 4), dtype=np.float32)
    dense_disparity(warm, warm, search=(1.0, 9.0), scale=1)  # numba compilation, not timed
    for name in scene_names(cfg)[:n_scenes]:
        cap = make_capture("scenes", name, rig, seed)
        rend = {cam: render_capture(rig, cap, cam, noise=True) for cam in (rig.left, rig.right)}
        cubes = {cam: flat_cube(r) for cam, r in rend.items()}
        d_true, occ = true_disparity(rig, params, rend[rig.left].depth_mm, rend[rig.right].depth_mm)
        near, far = DEPTH_RANGE_MM
        in_range = (d_true >= params.disparity_px(far)) & (d_true <= params.disparity_px(near))
        domain = ~occ & in_range
        truth_cube = fuse(cubes, params, depth_range_mm=DEPTH_RANGE_MM, disparity_map=d_true)
        diffuse = domain & diffuse_mask(rend[rig.left], params)
        matrix = product_matrix()
        refl = true_reflectance(rend[rig.left], cap, params, diffuse)
        oracle = oracle_matrix(truth_cube, refl, diffuse)
        scene = {
            "occluded_pct": float(100 * occ.mean()),
            "out_of_depth_range_pct": float(100 * (~occ & ~in_range).mean()),
        }
        for method in methods:
            t0 = time.perf_counter()
            ds = fuse(
                cubes,
                params,
                method=method,
                depth_range_mm=DEPTH_RANGE_MM,
                complete=method != BASELINE,
            )
            seconds = time.perf_counter() - t0
            scene[method] = dict(disparity_metrics(ds, d_true, domain), seconds=seconds)
            scene[method] |= product_metrics(ds, truth_cube, diffuse, matrix, refl, oracle)
        result["scenes"][name] = scene
        print(
            f"  {name}: "
            + ", ".join(f"{m} dense {scene[m]['dense_score_pct']:.2f} %" for m in methods),
            flush=True,
        )
    return result


def table(result: dict) -> str:
    cal = result["calibration"]
    lines = [
        f"stereo benchmark, size {result['size']}, load {os.getloadavg()[0]:.2f}",
        "calibration: " + ", ".join(f"{k} {v:.4g}" for k, v in cal.items()),
        f"{'scene':<14}{'method':<8}{'bad1 %':>8}{'bad2 %':>8}{'dens %':>8}"
        f"{'dense %':>9}{'value %':>9}{'match %':>9}{'m.bad2':>8}{'s/pair':>8}",
    ]
    for name, scene in result["scenes"].items():
        for m in result["methods"]:
            r = scene[m]
            lines.append(
                f"{name:<14}{m:<8}{r['bad1_pct']:>8.2f}{r['bad2_pct']:>8.2f}"
                f"{r['density_pct']:>8.1f}{r['dense_score_pct']:>9.2f}"
                f"{r['with_value_pct']:>9.2f}{r['matched_pct']:>9.1f}"
                f"{r['matched_bad2_pct']:>8.2f}{r['seconds']:>8.2f}"
            )
    return "\n".join(lines)


def product_table(result: dict) -> str:
    """Per scene and method: completeness and reflectance error (``product_metrics``)."""
    lines = [
        f"{'scene':<14}{'method':<8}{'complete %':>11}{'refl RMSE':>11}{'rel %':>8}{'pixels':>9}"
        f"{'vs truth':>10}{'true d':>9}{'ratio':>7}"
    ]
    for name, scene in result["scenes"].items():
        for m in result["methods"]:
            r = scene[m]
            lines.append(
                f"{name:<14}{m:<8}{r['complete_pct']:>11.2f}{r['refl_rmse']:>11.5f}"
                f"{r['refl_rmse_rel_pct']:>8.2f}{r['refl_pixels']:>9d}"
                f"{r['refl_rmse_vs_truth']:>10.5f}{r['refl_rmse_true_disparity']:>9.5f}"
                f"{r['refl_rmse_ratio']:>7.3f}"
            )
    return "\n".join(lines)


def goals(result: dict) -> dict:
    """The issue's goals (issue 12) for the default method, evaluated on this run."""
    cal, scenes = result["calibration"], result["scenes"]
    m = DEFAULT_METHOD
    texture = [s for n, s in scenes.items() if n.startswith("texture")]
    return {
        "rms<=0.1px": cal["rms_px"] <= 0.1,
        "baseline<=0.1%": cal["baseline_err_pct"] <= 0.1,
        "row_p95<=0.3px": cal["row_err_p95_px"] <= 0.3,
        "dense>=90_every_scene": all(s[m]["dense_score_pct"] >= 90 for s in scenes.values()),
        "dense>=97_texture": all(s[m]["dense_score_pct"] >= 97 for s in texture),
        "matched_bad2<=3": all(s[m]["matched_bad2_pct"] <= 3 for s in scenes.values()),
        "with_value>=99.5": all(s[m]["with_value_pct"] >= 99.5 for s in scenes.values()),
        "seconds<=6": max(s[m]["seconds"] for s in scenes.values()) <= 6.0,
        "refl_ratio<=1.15": all(s[m]["refl_rmse_ratio"] <= 1.15 for s in scenes.values()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", choices=("small", "full"), default="full")
    ap.add_argument("--views", type=int, default=14)
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--methods", nargs="+", default=list(METHODS), help="sgbm first")
    args = ap.parse_args()
    result = run(args.size, args.views, args.scenes, methods=tuple(args.methods))
    result["goals"] = goals(result)
    result["load_avg_1min"] = os.getloadavg()[0]
    print(table(result))
    print(product_table(result))
    print("goals:", json.dumps(result["goals"]))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
