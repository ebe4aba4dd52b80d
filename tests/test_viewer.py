"""The per-scene viewer page in headless Chromium: render, a click on a known pixel shows that
pixel's spectrum and Stokes values, a screenshot, no console message."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from spectropol.io import read_zarr
from spectropol.products import open_reflectance
from spectropol.products.polarimetry import dolp_aolp
from spectropol.viewer import MAX_PAGE_BYTES, build_viewer, data_step
from spectropol.viewer.headless import chromium_path, run_page

from .product_helpers import add_optional_variables, make_products

SCREENSHOTS = os.environ.get("SPECTROPOL_SCREENSHOT_DIR")


@pytest.fixture(scope="module")
def browser():
    if chromium_path() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/run installs Debian's chromium)")
        pytest.skip("no chromium here (apt-get install -y chromium)")


def selection(dom: str) -> dict:
    found = re.search(r'<pre id="selection-json">(.*?)</pre>', dom, re.S)
    assert found, dom[:2000]
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def _open(page: Path, query: str, shot: Path) -> dict:
    run = run_page(page.as_uri() + query)
    assert run.console == [], run.console  # no error, no log line at all
    assert 'data-ready="1"' in run.stdout
    shot_run = run_page(page.as_uri() + query, screenshot=shot)
    assert shot_run.console == [], shot_run.console
    image = cv2.imread(str(shot))
    assert image.shape == (900, 1400, 3) and image.std() > 10  # something was drawn
    return {"dom": run.stdout, "selection": selection(run.stdout)}


def check_pixel(pick: dict, folder: Path, row: int, col: int, sources: list[str]) -> None:
    refl = open_reflectance(folder)  # stored or M x stokes.zarr
    st = read_zarr(folder / "stokes.zarr")
    assert (pick["row"], pick["col"]) == (row, col)
    labels = {"I": "r", "U": "r'", "D": "r_d"}
    assert sorted(pick["curves"]) == sorted(labels[s] for s in sources)
    for src in sources:
        want = refl.sel(source=src, y=row, x=col).values
        got = np.array(pick["curves"][labels[src]], dtype=np.float64)
        np.testing.assert_allclose(got, want, rtol=1e-3, atol=1e-4)  # float16 in the page
    # the page shows the stored S0 S1 S2 and DoLP / AoLP computed from them (as the products
    # compute them: stokes.zarr's own DoLP / AoLP are on coarser, noise-matched grids)
    at = {k: st[k].sel(y=row, x=col).values for k in ("S0", "S1", "S2")}
    dolp, aolp, _ = dolp_aolp(at["S0"], at["S1"], at["S2"], float(st.attrs.get("min_s0", 0.0)))
    for name, want in (*at.items(), ("DoLP", dolp), ("AoLP", aolp)):
        got = np.array([np.nan if v is None else v for v in pick["stokes"][name]], np.float64)
        tol = {"AoLP": 0.2, "DoLP": 2e-3}.get(name, 1e-3)
        if name == "AoLP":  # angles compare modulo 180 deg
            got = want + (got - want + 90.0) % 180.0 - 90.0
        np.testing.assert_allclose(got, want, atol=tol, rtol=2e-3, err_msg=name)


def test_viewer_click_shows_the_pixel(tmp_path, browser):
    folder = make_products(tmp_path, "plain")
    info = build_viewer(folder, folder / "viewer.html")
    assert info["step"] == 1 and info["bytes"] < MAX_PAGE_BYTES
    shot = Path(SCREENSHOTS or tmp_path) / "viewer_plain.png"
    page = _open(folder / "viewer.html", "?click=21,31&click2=30,12&layer=dolp", shot)
    sel = page["selection"]
    check_pixel(sel["A"], folder, 21, 31, ["I", "U", "D"])
    check_pixel(sel["B"], folder, 30, 12, ["I", "U", "D"])
    assert sel["A"]["bands"] == {}  # no uncertainty variable: no band
    # products always carry the fused cube's label (here the fallback of a cube without one)
    fusion = read_zarr(folder / "reflectance.zarr")["fusion"].values
    assert sel["A"]["fusion"] == "matched interpolated occluded outside".split()[fusion[21, 31]]
    for layer in ("srgb", "srgb_u", "dolp", "aolp", "s0_R_bg", "s0_B_y"):
        assert f'id="layer-{layer}"' in page["dom"]
    assert 'id="layer-confidence"' in page["dom"]
    assert 'id="stokes-A"' in page["dom"] and 'id="stokes-B"' in page["dom"]


def test_viewer_shows_labels_uncertainty_and_separation(tmp_path, browser):
    folder = make_products(tmp_path, "full")
    add_optional_variables(folder)
    build_viewer(folder, folder / "viewer.html")
    shot = Path(SCREENSHOTS or tmp_path) / "viewer_full.png"
    page = _open(folder / "viewer.html", "?click=10,40&layer=confidence", shot)
    pick = page["selection"]["A"]
    check_pixel(pick, folder, 10, 40, ["I", "U", "D"])
    refl = read_zarr(folder / "reflectance.zarr")
    unc = refl["reflectance_uncertainty"].sel(source="I", y=10, x=40).values
    np.testing.assert_allclose(pick["bands"]["r"], unc, rtol=1e-3)
    assert set(pick["bands"]) == {"r", "r'", "r_d"}
    flags = "matched interpolated occluded outside".split()
    assert pick["fusion"] == flags[int(refl["fusion"].values[10, 40])]
    assert abs(pick["confidence"] - float(refl["confidence"].values[10, 40])) < 1e-3
    for layer in ("confidence", "fusion"):
        assert f'id="layer-{layer}"' in page["dom"]


def test_one_uncertainty_per_pixel_is_a_flat_band(tmp_path, browser):
    """``reflectance_std`` (y, x) (the spectral stage's contract): one sigma for every band."""
    folder = make_products(tmp_path, "std")
    add_optional_variables(folder, per_band=False)
    build_viewer(folder, folder / "viewer.html")
    page = _open(folder / "viewer.html", "?click=7,3", tmp_path / "std.png")
    pick = page["selection"]["A"]
    want = float(read_zarr(folder / "reflectance.zarr")["reflectance_std"].values[7, 3])
    assert set(pick["bands"]) == {"r"}  # no source dim: the uncertainty of r
    np.testing.assert_allclose(pick["bands"]["r"], np.full(36, want), rtol=1e-3)


def test_sampled_grid_picks_the_nearest_sample(tmp_path, browser):
    """A budget below the full data gives a coarser grid: the pixel shown is its sample."""
    folder = make_products(tmp_path, "coarse", shape=(60, 80))
    budget = 60 * 80 * 280 // 9  # about 1/9 of the page data (r, r', r_d, Stokes, labels)
    info = build_viewer(folder, folder / "viewer.html", max_data_bytes=budget)
    step = info["step"]
    assert step == 3
    page = _open(folder / "viewer.html", "?click=30,41", tmp_path / "coarse.png")
    # samples at step // 2 + k * step = 1, 4, ..., 31, ...; 41 -> 40
    check_pixel(page["selection"]["A"], folder, 31, 40, ["I", "U", "D"])


def test_data_step_bounds_full_size_pages():
    """A full-size scene (2048 x 2448) with 3 sources + uncertainty fits the budget."""
    from spectropol.viewer.data import MAX_DATA_BYTES

    bpp = 2 * (36 * 6 + 18) + 6
    step = data_step((2048, 2448), bpp)
    n = -(-2048 // step) * -(-2448 // step)
    assert (
        n * bpp <= MAX_DATA_BYTES
        and (-(-2048 // (step - 1)) * -(-2448 // (step - 1))) * bpp > MAX_DATA_BYTES
    )
    assert MAX_DATA_BYTES * 4 / 3 < MAX_PAGE_BYTES * 0.6  # room for the layer images
