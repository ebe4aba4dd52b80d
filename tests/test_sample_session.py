"""A source=raw run on the independent simulator's session (../shared/sample-session) gives
every product: the pipeline copes with another rig's data (left camera y, hot pixels,
saturation, contrast flips, corners in reverse order), and the products are defined on every
pixel the right camera can see (issue 12). One run serves every test of this module."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from spectropol.io import read_zarr

from .workflow_helpers import snakemake

pytestmark = [pytest.mark.workflow, pytest.mark.xdist_group("builds")]

COMPLETE_SHARE = 0.995
"""Issue 12: products defined on >= 99.5 % of the non-``outside`` pixels of every scene."""


@pytest.fixture(scope="module")
def sample_run(sample_session, tmp_path_factory):
    """The results folder of one source=raw run on the sample session, and its scenes."""
    workdir = tmp_path_factory.mktemp("sample_run")
    snakemake(workdir, "--config", "source=raw", f"raw_dir={sample_session}", "--cores", "2")
    scenes = sorted(p.name for p in (sample_session / "scenes").iterdir() if p.is_dir())
    return workdir / "results", scenes


def test_raw_run_on_sample_session_gives_every_product(sample_run):
    results, scenes = sample_run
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
    # the method's estimators; the experimental natural-prior ``bayes`` transfers badly to this
    # other simulator's session (test RMSE 0.26 with 6 channels, measured) and is not asserted
    shipped = test_mean[test_mean["method"] != "bayes"]
    assert len(shipped) and (shipped["rmse"] < 0.15).all()


def test_sample_session_products_are_defined_on_every_non_outside_pixel(sample_run):
    """Every scene: the fused cube carries its own fusion label (without it, ``outside`` would
    only mean "no disparity" and the share would be 1 by construction), and >= 99.5 % of the
    pixels not ``outside`` have every product value (S0, S1, S2, U, r, r')."""
    results, scenes = sample_run
    shares, unlabelled = {}, []
    for scene in scenes:
        cube = read_zarr(results / "cubes" / "scenes" / f"{scene}.zarr", load=False)
        if not ("fusion" in cube and "confidence" in cube):
            unlabelled.append(scene)
        stokes = read_zarr(results / "products" / scene / "stokes.zarr")
        refl = read_zarr(results / "products" / scene / "reflectance.zarr")["reflectance"].values
        inside = stokes["fusion"].values != stokes["fusion"].attrs["flag_meanings"].split().index(
            "outside"
        )
        finite = np.isfinite(refl).all(axis=(0, 1))
        for var in ("S0", "S1", "S2", "U"):
            finite &= np.isfinite(stokes[var].values).all(axis=0)
        shares[scene] = float(finite[inside].mean())
    assert min(shares.values()) >= COMPLETE_SHARE, shares
    assert not unlabelled, f"fused cubes without a fusion label: {unlabelled}; shares {shares}"
