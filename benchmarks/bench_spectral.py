"""Benchmark of the spectral estimators on the synthetic rig, with realistic noise as captured.

For each camera the synthetic rig (``spectropol.synth``) renders dark and white frames and the
``train`` (ColorChecker) and ``test`` (TCS + CQS) charts with sensor noise; the frames go
through the project's demosaicking (EARI) and flat-field, exactly as the workflow does; patch
windows (``--window`` px, default 10) sit at the true patch centres projected into each camera
(the truth stands in for the patch positions only, never for the intensities).  Every
estimator is then fitted on the training chart and evaluated on the test chart and by
leave-one-out, with 6 and with 3 (R_bg G_bg B_bg) channels, in this one run.

    python benchmarks/bench_spectral.py [--size small|full] [--seeds 3]

Prints the mean metrics and writes benchmarks/out/spectral.json.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from spectropol.core.constants import CAMERAS, CHANNELS, WAVELENGTHS_NM
from spectropol.preprocess.demosaic import demosaic
from spectropol.preprocess.flatfield import correct, master_dark, master_white
from spectropol.spectral import DEFAULT_METHOD, METHODS, evaluate, measure_patches, summary
from spectropol.spectral.metrics import de2000, rmse
from spectropol.spectral.reference import resample_reflectance
from spectropol.synth import make_capture, make_rig, render_capture
from spectropol.synth.optics import project
from spectropol.synth.spectra import FINE_NM

OUT = Path(__file__).resolve().parent / "out" / "spectral.json"


def _masters(rig, camera: str, n: int = 4):
    darks = [render_capture(rig, make_capture("dark", f"d{i:02d}", rig, 0), camera, True, i).raw
             for i in range(n)]  # fmt: skip
    whites = [render_capture(rig, make_capture("white", f"w{i:02d}", rig, 0), camera, True, i).raw
              for i in range(n)]  # fmt: skip
    dark = master_dark(np.stack(darks), "eari", rig.layout, rig.bit_depth)
    return master_white(np.stack(whites), dark)


def measure(rig, chart: str, seed: int, masters, window: int, noise: bool = True):
    """Patch table (names, intensities (6, N)) and reference (36, N) of one chart capture."""
    capture = make_capture("charts", chart, rig, seed)
    names = list(capture.info["patch_names"])
    centres_world = np.asarray(capture.info["patch_centres_world_mm"])
    rows = []
    for camera in CAMERAS:
        raw = render_capture(rig, capture, camera, noise, seed).raw
        cube = correct(demosaic(raw, "eari", rig.layout, rig.bit_depth), masters[camera])
        per_angle = cube["intensity"].transpose("colour", "angle", "y", "x").values  # (3, 4, H, W)
        uv = project(rig.camera(camera), centres_world)
        means, counts = measure_patches(per_angle, uv[:, ::-1], window,
                                        valid=cube["valid"].values)  # fmt: skip
        rows.append(means)
    intens = np.vstack(rows)
    table = pd.DataFrame(intens.T, columns=list(CHANNELS))
    table.insert(0, "name", names)
    lib_refl = capture.reflectance  # (n_materials, fine)
    mats = list(capture.materials)
    fine = np.stack([lib_refl[mats.index(m)] for m in capture.info["patch_materials"]], axis=1)
    return table, resample_reflectance(FINE_NM, fine), names


def _reference(refl: np.ndarray, names: list[str]):
    return xr.DataArray(refl, dims=("wavelength", "patch"),
                        coords={"wavelength": WAVELENGTHS_NM,
                                "patch": np.array(names, dtype=object)})  # fmt: skip


def gain_matched(preds) -> pd.DataFrame:
    """Diagnostic: mean RMSE / CIEDE2000 after the one least-squares gain per chart that best
    matches estimate to reference (removes a chart-wide illumination offset, not M's error)."""
    rows = {}
    for key, p in preds.items():
        k = float(np.sum(p.estimate * p.reference) / np.sum(p.estimate**2))
        rows[key] = {
            "gain": k,
            "rmse_gain_matched": rmse(p.reference, k * p.estimate).mean(),
            "de2000_gain_matched": de2000(p.reference, k * p.estimate).mean(),
        }
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index = out.index.set_names(["evaluation", "method", "channels"])
    return out.reorder_levels(["evaluation", "channels", "method"])


def _rmse(reference: np.ndarray, estimate: np.ndarray) -> float:
    return float(np.sqrt(((reference - estimate) ** 2).mean(axis=0)).mean())


def _root_poly(i_arr: np.ndarray) -> np.ndarray:
    """Degree-2 root-polynomial features: I_k and sqrt(I_j I_k), j < k (6 + 15 rows)."""
    i_arr = np.clip(i_arr, 1e-6, None)
    k = i_arr.shape[0]
    pairs = [np.sqrt(i_arr[a] * i_arr[b]) for a in range(k) for b in range(a + 1, k)]
    return np.vstack([i_arr, np.array(pairs)])


def _ridge_loo(feats: np.ndarray, refl: np.ndarray) -> np.ndarray:
    """Ridge map on ``feats`` with lambda by closed-form leave-one-out (as spectral's ridge)."""
    scale = np.trace(feats @ feats.T) / feats.shape[0]
    best = (np.inf, None)
    for lam in np.logspace(-8, 1, 46):
        inv = np.linalg.inv(feats @ feats.T + lam * scale * np.eye(feats.shape[0]))
        m = refl @ feats.T @ inv
        hat = np.einsum("in,ij,jn->n", feats, inv, feats)
        err = _rmse(refl, refl - (refl - m @ feats) / (1 - hat))
        best = min(best, (err, m), key=lambda t: t[0])
    return best[1]


def bounds(rig, seed: int, masters, window: int, train, test, r_train, r_test) -> dict:
    """Test-chart mean RMSE of references that bound what an estimator of M can reach:
    pinv on noiseless captures (what noise costs pinv), the best linear M (least squares on the
    test chart itself, an oracle no estimator trained elsewhere can beat) and a degree-2
    root-polynomial ridge regression (a non-linear estimator)."""
    i_train, i_test = (t[list(CHANNELS)].to_numpy().T for t in (train, test))
    clean_train = measure(rig, "train", seed, masters, window, noise=False)[0]
    clean_test = measure(rig, "test", seed, masters, window, noise=False)[0]
    c_train, c_test = (t[list(CHANNELS)].to_numpy().T for t in (clean_train, clean_test))
    rp = _ridge_loo(_root_poly(i_train), r_train)
    return {
        "pinv": _rmse(r_test, r_train @ np.linalg.pinv(i_train) @ i_test),
        "pinv_noiseless": _rmse(r_test, r_train @ np.linalg.pinv(c_train) @ c_test),
        "oracle_linear": _rmse(r_test, r_test @ np.linalg.pinv(i_test) @ i_test),
        "root_poly2_ridge": _rmse(r_test, rp @ _root_poly(i_test)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=("small", "full"), default="small")
    parser.add_argument("--seeds", type=int, default=3, help="independent capture sessions")
    parser.add_argument("--window", type=int, default=10)
    args = parser.parse_args()
    load = os.getloadavg()
    t0 = time.perf_counter()
    per_seed, per_seed_bounds = [], []
    for seed in range(args.seeds):
        rig = make_rig({"size": args.size, "seed": 2026 + seed})
        masters = {cam: _masters(rig, cam) for cam in CAMERAS}
        train, r_train, n_train = measure(rig, "train", seed, masters, args.window)
        test, r_test, n_test = measure(rig, "test", seed, masters, args.window)
        metrics, preds = evaluate(train, test, _reference(r_train, n_train),
                                  _reference(r_test, n_test), METHODS)  # fmt: skip
        per_seed.append(summary(metrics))
        per_seed[-1] = per_seed[-1].join(gain_matched(preds))
        per_seed[-1]["seed"] = seed
        per_seed_bounds.append(bounds(rig, seed, masters, args.window, train, test,
                                      r_train, r_test))  # fmt: skip
        p95 = summary(metrics, "p95")
        per_seed[-1]["rmse_p95"] = p95["rmse"]
        per_seed[-1]["de2000_p95"] = p95["de2000"]
    elapsed = time.perf_counter() - t0
    allseeds = pd.concat(per_seed)
    table = allseeds.groupby(level=[0, 1, 2]).mean().drop(columns="seed")
    print(f"spectral benchmark: size={args.size}, seeds={args.seeds}, window={args.window} px, "
          f"elapsed {elapsed:.1f} s, load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")  # fmt: skip
    print("mean over patches (then over seeds); p95 = 95th percentile over patches")
    print(table.to_string(float_format=lambda v: f"{v:.4f}"))
    base = table.loc[("test", 6, "pinv"), "rmse"]
    gains = {m: 1 - table.loc[("test", 6, m), "rmse"] / base for m in METHODS}
    de = table.loc[("test", 6, DEFAULT_METHOD), "de2000"]
    print("test-chart mean RMSE reduction vs pinv (6 channels): "
          + ", ".join(f"{m} {g:+.1%}" for m, g in gains.items()) + " (goal >= 30%)")  # fmt: skip
    bound = pd.DataFrame(per_seed_bounds).mean()
    print("bounds, test chart mean RMSE (6 channels; reduction vs pinv): " + ", ".join(
        f"{k} {v:.4f} ({1 - v / bound['pinv']:+.1%})" for k, v in bound.items()))  # fmt: skip
    print(f"default {DEFAULT_METHOD}: mean CIEDE2000 on the test chart {de:.3f} (goal < 1.2)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    out = {
        "size": args.size, "seeds": args.seeds, "window_px": args.window,
        "elapsed_s": elapsed, "loadavg": load, "default_method": DEFAULT_METHOD,
        "test_rmse_reduction_vs_pinv": gains, "test_de2000_default": de,
        "goals": {"rmse_reduction": 0.30, "de2000": 1.2},
        "bounds_test_rmse": bound.to_dict(),
        "rows": [{"evaluation": k[0], "channels": int(k[1]), "method": k[2], **row.to_dict()}
                 for k, row in table.iterrows()],
        "per_seed": [{"evaluation": k[0], "channels": int(k[1]), "method": k[2], **row.to_dict()}
                     for k, row in allseeds.iterrows()],
    }  # fmt: skip
    OUT.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
