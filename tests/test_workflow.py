"""End-to-end workflow on the small synthetic session: build, incremental rebuilds, publish
round trip, and an interrupted build that resumes to identical outputs.

One full small build is shared by the tests of this module and the SLURM test (the
session-scoped fixture ``small_build`` of conftest).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import tifffile
import yaml

from spectropol.io import read_zarr
from spectropol.io.paths import PRODUCT_FILES
from spectropol.io.zarrio import REFLECTANCE
from spectropol.products import open_reflectance
from spectropol.products.settings import load_matrix
from spectropol.products.stores import STORE_PRECISION

from .workflow_helpers import SMALL, planned_jobs, snakemake, snakemake_cmd

pytestmark = [pytest.mark.workflow, pytest.mark.xdist_group("builds")]
CONFIG = f"--configfile={SMALL}"
SCENE_CHAIN = {
    "preprocess_capture",
    "fuse_capture",
    "scene_products",
    "scene_viewer",
    "scene_depth",
}
AGGREGATES = {"all", "products", "publish", "publish_release"}
SIMULATE_RULES = {"simulate_rig", "simulate_dark", "simulate_white", "simulate_checkerboard",
                  "simulate_checkerboard_truth", "simulate_chart", "simulate_scene"}  # fmt: skip


@pytest.fixture(scope="module")
def built(small_build) -> Path:
    """The session's complete small build (targets all and publish; conftest ``small_build``)."""
    return small_build


def test_build_has_every_product_and_nothing_left_to_do(built):
    assert planned_jobs(built, "publish", CONFIG) == {}
    release = built / "results" / "release"
    for name in ("catalog.csv", "README.md", "published_layout/Misc/M_s.mat"):
        assert (release / name).exists(), name
    scenes = sorted(p.name for p in (built / "results" / "products").iterdir())
    assert len(scenes) == 4
    for scene in scenes:
        for name in PRODUCT_FILES.values():  # every product file, srgb_diffuse/specular too
            assert (built / "results" / "products" / scene / name).stat().st_size > 0
        stokes = read_zarr(built / "results" / "products" / scene / "stokes.zarr")
        assert {"S0", "S1", "S2", "DoLP", "AoLP", "U", "diffuse", "specular"} <= set(
            stokes.data_vars
        )
        for name in ("viewer.html", "points.ply"):  # also in the release
            assert (release / "products" / scene / name).stat().st_size > 0
        assert "Z" in read_zarr(release / "products" / scene / "depth.zarr")
    # ENVI is off by default (products.envi_release; `spectropol export` writes it: test_cli)
    assert not (release / "envi").exists()
    # per-camera cubes are temporary by default (storage.keep_camera_cubes)
    assert not list((built / "results" / "cubes").glob("*/*/*.zarr"))


def test_report_command_of_the_readme(built, tmp_path):
    """The README's report commands on the build: `snakemake report` (nothing left to do after
    `all`), then `snakemake --report report.html` and `--report report.zip`.  The report embeds
    JPEG thumbnails (no full-size PNG), the metrics page, and every category."""
    import zipfile

    assert planned_jobs(built, "report", CONFIG) == {}
    report = tmp_path / "report.html"
    snakemake(built, CONFIG, "--report", str(report))
    text = report.read_text(encoding="utf-8", errors="replace")
    for category in (
        "Flat-field masters",
        "Stereo calibration",
        "Disparity maps",
        "Spectral calibration",
        "Scenes",
        "Metrics",
    ):
        assert category in text, category
    mimes = re.findall(r'"mime_type": "([a-z/+]+)"', text)
    assert sorted(set(mimes)) == ["image/jpeg", "text/html"], set(mimes)  # no full-size PNG
    assert mimes.count("image/jpeg") == 4 * 5 + 10 and mimes.count("text/html") == 1
    size_mb = report.stat().st_size / 2**20
    assert size_mb < 10, size_mb  # 4 small scenes; 15.4 MB with the full-size figures
    zipped = tmp_path / "report.zip"
    snakemake(built, CONFIG, "--report", str(zipped))
    with zipfile.ZipFile(zipped) as archive:
        names = archive.namelist()
    assert any(n.endswith("metrics.html") for n in names), names[:20]
    assert sum(n.endswith(".jpg") for n in names) == 4 * 5 + 10  # scenes x 5, calibration 10
    assert not any(n.endswith(".png") and "/results/" in n for n in names)


def test_touching_one_scene_reruns_only_its_chain(built):
    """A re-captured frame (new content) reruns that scene's chain and nothing else.

    Snakemake keeps checksums of small outputs, so a bare ``touch`` with identical content
    rightly reruns nothing; the test changes one pixel.
    """
    scene = sorted((built / "results" / "synthetic" / "raw" / "scenes").iterdir())[0]
    frame = scene / "bg.tif"
    original, before = frame.read_bytes(), frame.stat()
    pixels = tifffile.imread(frame)
    pixels[0, 0] ^= 1
    tifffile.imwrite(frame, pixels)
    try:
        jobs = planned_jobs(built, "publish", CONFIG)
    finally:  # leave the shared build as it was
        frame.write_bytes(original)
        os.utime(frame, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert set(jobs) - AGGREGATES == SCENE_CHAIN, jobs
    # the other camera's cube is temporary (storage.keep_camera_cubes): rebuilt for the fusion
    assert jobs["preprocess_capture"] == 2, jobs
    assert all(jobs[r] == 1 for r in SCENE_CHAIN - {"preprocess_capture"}), jobs


def test_spectral_setting_reruns_matrix_and_products_only(built, tmp_path):
    changed = tmp_path / "window.yaml"
    changed.write_text("spectral:\n  window_px: 8\n")
    jobs = planned_jobs(built, "publish", "--configfile", str(SMALL), str(changed))
    assert {"spectral_calibration", "spectral_evaluation", "scene_products"} <= set(jobs)
    assert not {
        "preprocess_capture",
        "fuse_capture",
        "stereo_calibration",
        "master_white",
        *SIMULATE_RULES,
    } & set(jobs), jobs


def test_adding_a_scene_builds_only_it(built, tmp_path):
    # a raw session copied from the synthetic one, built once, then given one more scene
    raw = tmp_path / "session"
    shutil.copytree(built / "results" / "synthetic" / "raw", raw)
    workdir = tmp_path / "wd"
    shutil.copytree(built / "results", workdir / "results", symlinks=True)
    shutil.rmtree(workdir / "results" / "release")
    cfg = ["--config", "source=raw", f"raw_dir={raw}"]
    snakemake(workdir, "products", CONFIG, *cfg, "--cores", "2", "--touch")
    first = sorted((raw / "scenes").iterdir())[0]
    shutil.copytree(first, raw / "scenes" / "added_scene")
    jobs = planned_jobs(workdir, "products", CONFIG, *cfg)
    assert jobs.get("scene_products") == 1 and jobs.get("fuse_capture") == 1, jobs
    assert jobs.get("preprocess_capture") == 2, jobs
    assert set(jobs) - AGGREGATES == SCENE_CHAIN, jobs


def test_adding_a_synthetic_scene_simulates_and_builds_only_it(built, tmp_path):
    """One more synthetic scene (synthetic.n_scenes + 1) plans the simulation and chain of that
    scene alone: no other capture is simulated again, nothing calibrated again."""
    n_scenes = len(list((built / "results" / "synthetic" / "truth" / "scenes").glob("*.zarr")))
    more = yaml.safe_load(SMALL.read_text())
    more["synthetic"]["n_scenes"] = n_scenes + 1
    path = tmp_path / "one_more_scene.yaml"
    path.write_text(yaml.safe_dump(more))
    jobs = planned_jobs(built, "all", f"--configfile={path}")  # replaces small.yaml: has its keys
    report = {"report_thumbnails_scene", "report_metrics"}  # target all: its report figures
    assert set(jobs) - AGGREGATES == SCENE_CHAIN | {"simulate_scene"} | report, jobs
    assert jobs["report_thumbnails_scene"] == 1, jobs
    assert jobs["simulate_scene"] == 1 and jobs["preprocess_capture"] == 2, jobs
    assert jobs["fuse_capture"] == 1 and jobs["scene_products"] == 1, jobs
    assert planned_jobs(built, "simulate", f"--configfile={path}") == {
        "simulate_scene": 1,
        "simulate": 1,
    }


def test_published_round_trip(built, tmp_path):
    """Export in the published layout, run source=published on it: same Stokes/reflectance.

    The published layout holds the fused intensities only, so r and r' (sources I, U: computed
    from them) must come back unchanged.  r_d (source D) cannot: the chain separates each
    camera's cube before fusion (its own grid, its white master's illuminant), published mode
    the exported fused cube (white-balanced illuminant).  Both runs must still carry a physical
    separation: diffuse <= S0 (no negative specular) and r_d = M D on every defined pixel.
    """
    export = built / "results" / "release" / "published_layout"
    workdir = tmp_path / "pub"
    snakemake(
        workdir,
        "products",
        CONFIG,
        "--config",
        "source=published",
        f"published_dir={export}",
        "products={intensity: half_sum, recipe: standard}",
        "--cores",
        "2",
    )
    m = load_matrix(built / "results" / "calibration" / "spectral" / "M.csv")  # = Misc/M_s.mat
    for scene in sorted(p.name for p in (built / "results" / "products").iterdir()):
        direct = read_zarr(built / "results" / "products" / scene / "stokes.zarr")
        again = read_zarr(workdir / "results" / "products" / scene / "stokes.zarr")
        valid = np.isfinite(direct["S0"].values)
        s0_direct = direct["S0"].values[valid]
        for var in ("S0", "S1", "S2", "U"):  # direct: stored noise-matched (STORE_PRECISION)
            kept = STORE_PRECISION["stokes"][var]
            a, b = direct[var].values[valid], again[var].values[valid]
            bound = 2 * kept.error_bound(a, *([s0_direct] if kept.reference else []))
            assert (np.abs(b - a) <= 1e-6 + 1e-5 * np.abs(a) + bound).all(), f"{scene} {var}"
        r_direct = open_reflectance(built / "results" / "products" / scene)
        r_again = open_reflectance(workdir / "results" / "products" / scene)
        for refl in (r_direct, r_again):
            assert [str(v) for v in refl["source"].values] == ["I", "U", "D"]
        a = r_direct.sel(source="I").values
        b = r_again.sel(source="I").values
        both = np.isfinite(a)
        atol = 1e-5 + REFLECTANCE.step / 2  # the direct build's stored precision
        np.testing.assert_allclose(b[both], a[both], rtol=1e-4, atol=atol, err_msg=scene)
        u_bound = 2 * STORE_PRECISION["stokes"]["U"].error_bound(direct["U"].values)
        a, b = r_direct.sel(source="U").values, r_again.sel(source="U").values
        both = np.isfinite(a)
        tol = 1e-5 + 1e-4 * np.abs(a) + np.einsum("lc,cyx->lyx", np.abs(m), u_bound)
        assert (np.abs(b - a)[both] <= tol[both]).all(), scene  # M x U, U stored rounded
        px = valid.all(axis=0)
        for st, refl in ((direct, r_direct), (again, r_again)):
            s0, dif = st["S0"].values[:, px], st["diffuse"].values[:, px]
            assert np.isfinite(dif).all(), scene
            # specular >= 0 (survives the fusion's linear warp); both stored rounded
            kept = STORE_PRECISION["stokes"]["diffuse"]
            tol = 1e-6 + 1e-5 * np.abs(s0) + 2 * kept.error_bound(np.maximum(s0, dif))
            assert (dif <= s0 + tol).all(), scene
            r_d = refl.sel(source="D").values[:, px]  # M x the stored diffuse part
            np.testing.assert_allclose(r_d, m @ dif, rtol=1e-4, atol=1e-5, err_msg=scene)


def test_killed_build_resumes_to_identical_outputs(built, tmp_path):
    """SIGKILL a build mid-way; the rerun completes to the same products as the reference.

    The killed build is the small session with its first scene only (CI budget): every
    product it makes must equal the reference build's (four scenes; a synthetic piece depends
    only on the rig config and its name), as the SLURM test compares."""
    from .test_slurm import assert_same_products

    workdir = tmp_path / "killed"
    one_scene = tmp_path / "one_scene.yaml"
    one_scene.write_text("synthetic:\n  n_scenes: 1\n")
    config = ("--configfile", str(SMALL), str(one_scene))
    cmd = snakemake_cmd(workdir, *config, "--cores", "2", "--", "all")
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    cubes = workdir / "results" / "cubes" / "scenes"
    deadline = time.time() + 600
    while time.time() < deadline and not (cubes.exists() and any(cubes.glob("*/*.zarr"))):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (workdir / "results" / "products").exists() or not any(
        (workdir / "results" / "products").glob("*/preview.png")
    )
    snakemake(workdir, "--unlock", *config)
    snakemake(workdir, *config, "--cores", "2", "--rerun-incomplete", "--", "all")
    assert (workdir / "results" / "products").exists()
    n = assert_same_products(workdir / "results", built / "results", subset=True)
    assert n > 20


def test_each_scene_viewer_shows_a_clicked_pixel(built):
    """Every scene's built viewer page renders in headless Chromium without a console message,
    and a click on a sampled pixel of valid products shows that pixel's spectra and Stokes."""
    from spectropol.viewer.headless import chromium_path, run_page

    from .test_viewer import check_pixel, selection

    if chromium_path() is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI (.ci/run installs Debian's chromium)")
        pytest.skip("no chromium here")
    products = built / "results" / "products"
    for folder in sorted(p for p in products.iterdir() if p.is_dir()):
        page = folder / "viewer.html"
        meta = re.search(r'"data_rows":\[(\d+),(\d+),(\d+)\],"data_cols":\[(\d+),(\d+),(\d+)\]',
                         page.read_text(encoding="utf-8"))  # fmt: skip
        row0, step, n_rows, col0, _, n_cols = map(int, meta.groups())
        valid = read_zarr(folder / "stokes.zarr")["valid"].values
        rows, cols = row0 + step * np.arange(n_rows), col0 + step * np.arange(n_cols)
        ok = np.argwhere(valid[np.ix_(rows, cols)])
        i, j = ok[len(ok) // 2]  # a valid sample near the middle of the list
        row, col = int(rows[i]), int(cols[j])
        run = run_page(page.as_uri() + f"?click={row},{col}")
        assert run.console == [], (folder.name, run.console)
        check_pixel(selection(run.stdout)["A"], folder, row, col, ["I", "U", "D"])  # r, r', r_d


def test_every_store_shows_its_provenance(built):
    """xr.open_zarr on every calibration, cube and product store of the build (and the
    release's copies): version, git revision, the run's config hash (the release's
    provenance.json), Conventions, checksums of the M.csv / stereo.json actually used, CF
    flags on masks, units or a long_name on every coordinate."""
    import hashlib
    import json

    import xarray as xr

    results = built / "results"
    release = json.loads((results / "release" / "provenance.json").read_text())
    assert {"numpy", "xarray", "zarr", "snakemake"} <= set(release["dependencies"])

    def sha(path: Path) -> str:
        return hashlib.sha256(path.read_bytes()).hexdigest()

    expected = {
        "sha256_M.csv": sha(results / "calibration" / "spectral" / "M.csv"),
        "sha256_stereo.json": sha(results / "calibration" / "stereo.json"),
    }
    stores = [
        p
        for p in sorted(results.rglob("*.zarr"))
        if "synthetic" not in p.parts and ".zarr" not in p.parent.as_posix()
    ]
    kinds = {p.relative_to(results).parts[0] for p in stores}
    assert kinds == {"calibration", "cubes", "products", "release"}, kinds
    assert len(stores) >= 2 + 2 + 1 + 2 * 6 + 6 + 3 * 4, len(stores)  # masters, M, cubes, ...
    for path in stores:
        with xr.open_zarr(path) as ds:
            attrs, name = ds.attrs, path.relative_to(results).as_posix()
            assert attrs["Conventions"] == "CF-1.10", name
            assert attrs["spectropol_version"] == spectropol_version(), name
            assert re.fullmatch(r"[0-9a-f]{40}|unknown", attrs["git_revision"]), name
            assert attrs["config_sha256"] == release["config_sha256"], name
            for key, value in expected.items():
                if key in attrs:
                    assert attrs[key] == value, (name, key)
            for coord_name, coord in ds.coords.items():
                assert "units" in coord.attrs or "long_name" in coord.attrs, (name, coord_name)
            for var_name, var in ds.data_vars.items():
                if var.dtype == bool:
                    assert list(var.attrs["flag_values"]) == [0, 1], (name, var_name)
                    assert var.attrs["flag_meanings"].split()[1] == var_name, (name, var_name)
        parts = path.relative_to(results).parts
        if (
            parts[0] == "products"
            or path.name == "M.zarr"
            or (parts[0] == "cubes" and len(parts) == 3)
        ):
            assert attrs["sha256_stereo.json"] == expected["sha256_stereo.json"], name
        if parts[0] == "products" and path.name != "depth.zarr":
            assert attrs["sha256_M.csv"] == expected["sha256_M.csv"], name
    stereo = json.loads((results / "calibration" / "stereo.json").read_text())
    assert stereo["provenance"]["config_sha256"] == release["config_sha256"]


def spectropol_version() -> str:
    import spectropol

    return spectropol.__version__
