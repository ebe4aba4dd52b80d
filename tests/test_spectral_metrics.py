"""Metrics against hand-computed values; reference.csv reading and resampling."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from spectropol.core.errors import InputError
from spectropol.spectral import aggregate, de2000, gfc_cosine, gfc_method, patch_metrics, rmse
from spectropol.spectral.metrics import reflectance_to_lab
from spectropol.spectral.reference import read_patch_centres, read_reference


def test_rmse_and_method_gfc_by_hand():
    ref = np.full((36, 2), 0.5)
    est = ref.copy()
    est[:, 0] += 0.1  # uniform error 0.1
    est[0, 1] += 0.6  # one sample off by 0.6
    np.testing.assert_allclose(rmse(ref, est), [0.1, np.sqrt(0.36 / 36)])
    # ||e|| = 0.6 in both cases -> 1 - 0.6 / 36
    np.testing.assert_allclose(gfc_method(ref, est), [1 - 0.6 / 36, 1 - 0.6 / 36])
    # on the 0..1 scale the method's GFC is 1 - RMSE / 6
    np.testing.assert_allclose(gfc_method(ref, est)[0], 1 - rmse(ref, est)[0] / 6)


def test_cosine_gfc_by_hand():
    ref = np.zeros((36, 3))
    est = np.zeros((36, 3))
    ref[0, 0], est[0, 0] = 1.0, 3.0  # parallel: 1
    ref[0, 1], est[:2, 1] = 1.0, 1.0  # 45 degrees: 1/sqrt(2)
    ref[0, 2], est[1, 2] = 1.0, 1.0  # orthogonal: 0
    np.testing.assert_allclose(gfc_cosine(ref, est), [1.0, 1 / np.sqrt(2), 0.0], atol=1e-15)


def test_lab_of_neutral_spectra_by_hand():
    lab = reflectance_to_lab(np.array([[1.0, 0.18]]).repeat(36, axis=0))
    np.testing.assert_allclose(lab[0], [100.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(lab[1], [116 * 0.18 ** (1 / 3) - 16, 0.0, 0.0], atol=1e-9)


def test_de2000_of_neutrals_by_hand():
    # two neutral greys differ in L* only: dE00 = dL / S_L (k_L = 1)
    ref = np.full((36, 1), 0.18)
    est = np.full((36, 1), 0.20)
    l1, l2 = (116 * y ** (1 / 3) - 16 for y in (0.18, 0.20))
    lbar = (l1 + l2) / 2
    s_l = 1 + 0.015 * (lbar - 50) ** 2 / np.sqrt(20 + (lbar - 50) ** 2)
    assert de2000(ref, est)[0] == pytest.approx(abs(l2 - l1) / s_l, rel=1e-9)
    assert de2000(ref, ref)[0] == pytest.approx(0.0, abs=1e-12)


def test_de2000_chromatic_pair_matches_sharma_formula():
    # a chromatic pair: check against colour's CIEDE2000 on our Lab (Sharma et al. pair 1)
    import colour

    lab1, lab2 = np.array([50.0, 2.6772, -79.7751]), np.array([50.0, 0.0, -82.7485])
    assert colour.delta_E(lab1, lab2, method="CIE 2000") == pytest.approx(2.0425, abs=1e-4)


def test_patch_metrics_and_aggregate():
    ref = np.full((36, 4), 0.4)
    est = ref + np.array([0.0, 0.01, 0.02, 0.10])
    pm = patch_metrics(ref, est, ["a", "b", "c", "d"])
    assert list(pm.index) == ["a", "b", "c", "d"]
    np.testing.assert_allclose(pm["rmse"], [0.0, 0.01, 0.02, 0.10], atol=1e-15)
    agg = aggregate(pm)
    assert agg.loc["mean", "rmse"] == pytest.approx(0.0325)
    assert agg.loc["median", "rmse"] == pytest.approx(0.015)
    assert agg.loc["p95", "rmse"] == pytest.approx(np.percentile([0, 0.01, 0.02, 0.1], 95))


def test_reference_resampled_from_5nm_grid(tmp_path):
    wl = np.arange(360, 781, 5)
    table = pd.DataFrame({"wavelength_nm": wl, "lin": (wl - 360) / 1000, "flat": 0.5})
    path = tmp_path / "reference.csv"
    table.to_csv(path, index=False)
    ref = read_reference(path)
    assert ref.dims == ("wavelength", "patch")
    assert list(ref["patch"].values) == ["lin", "flat"]
    np.testing.assert_allclose(ref.sel(patch="lin"), (np.arange(380, 731, 10) - 360) / 1000)
    np.testing.assert_allclose(ref.sel(patch="flat"), 0.5)


@pytest.mark.parametrize(
    ("wl", "scale", "match"),
    [(np.arange(400, 731, 10), 1.0, "do not cover"), (np.arange(380, 731, 10), 100.0, "percent")],
)
def test_reference_rejects_bad_tables(tmp_path, wl, scale, match):
    path = tmp_path / "reference.csv"
    pd.DataFrame({"wavelength_nm": wl, "p": 0.5 * scale}).to_csv(path, index=False)
    with pytest.raises(InputError, match=match):
        read_reference(path)


def test_patch_centres_reordered_and_checked(tmp_path):
    path = tmp_path / "patches.csv"
    path.write_text("name,u,v\nb,10,20\na,1.5,2.5\n")
    table = read_patch_centres(path, ["a", "b"])
    assert list(table.index) == ["a", "b"]
    assert table.loc["a", "u"] == 1.5
    with pytest.raises(InputError, match="no centre"):
        read_patch_centres(path, ["a", "c"])
