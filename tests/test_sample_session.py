"""A source=raw run on the independent simulator's session (../shared/sample-session) gives
every product: the pipeline copes with another rig's data (left camera y, hot pixels,
saturation, contrast flips, corners in reverse order)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from spectropol.io import read_zarr

from .workflow_helpers import snakemake

pytestmark = pytest.mark.workflow


def test_raw_run_on_sample_session_gives_every_product(sample_session, tmp_path):
    snakemake(tmp_path, "--config", "source=raw", f"raw_dir={sample_session}", "--cores", "2")
    results = tmp_path / "results"
    scenes = sorted(p.name for p in (sample_session / "scenes").iterdir() if p.is_dir())
    for scene in scenes:
        folder = results / "products" / scene
        for name in ("srgb.png", "srgb_unpolarized.png", "dolp.png", "aolp.png", "preview.png"):
            assert (folder / name).stat().st_size > 0, f"{scene}/{name}"
        stokes = read_zarr(folder / "stokes.zarr")
        s0 = stokes["S0"].values
        assert np.isfinite(s0).mean() > 0.5, scene  # most of the fused grid is valid
        dolp = stokes["DoLP"].values
        dolp = dolp[np.isfinite(dolp)]
        # DoLP exceeds 1 only where S0 sits at the noise floor (a few % of pixels at most)
        assert dolp.min() >= 0 and (dolp > 1).mean() < 0.05, scene
    stereo = json.loads((results / "calibration" / "stereo.json").read_text())
    assert stereo["rms"] < 0.5 and stereo["cameras"] == {"left": "y", "right": "bg"}
    metrics = pd.read_csv(results / "calibration" / "spectral" / "metrics.csv")
    test_mean = metrics.query("evaluation == 'test' and kind == 'aggregate' and patch == 'mean'")
    assert (test_mean["rmse"] < 0.15).all()
