"""Scene products from generated fused cubes: values, NaN/valid policy, tiling, images, memory."""

import tracemalloc
from pathlib import Path

import colour
import cv2
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from spectropol import products
from spectropol.core.constants import ANGLES_DEG, CHANNELS, WAVELENGTHS_NM
from spectropol.core.errors import InputError
from spectropol.io import read_zarr, write_zarr
from spectropol.products.colour import OBSERVER
from spectropol.products.stores import STORE_PRECISION as STORED


def _write_cube(path: Path, intensity: np.ndarray, valid: np.ndarray, order=None) -> None:
    """A fused cube store as fuse_capture writes it; ``order`` permutes the channel labels."""
    order = list(range(6)) if order is None else order
    ds = xr.Dataset(
        {
            "intensity": (("channel", "angle", "y", "x"), intensity[order]),
            "valid": (("y", "x"), valid),
            "disparity": (("y", "x"), np.zeros(valid.shape, np.float32)),
        },
        coords={"channel": [CHANNELS[i] for i in order], "angle": list(ANGLES_DEG)},
    )
    write_zarr(ds, path, chunks={"y": 16})


def _write_matrix(path: Path, m: np.ndarray) -> None:
    index = pd.Index(WAVELENGTHS_NM, name="wavelength_nm")
    pd.DataFrame(m, index=index, columns=list(CHANNELS)).to_csv(path)


def _run(tmp_path, intensity, valid, m, cfg, order=None, name="scene"):
    _write_cube(tmp_path / f"{name}.zarr", intensity, valid, order)
    _write_matrix(tmp_path / "M.csv", m)
    out = products.product_paths(name, tmp_path / "products")
    inputs = {"cube": str(tmp_path / f"{name}.zarr"), "matrix": str(tmp_path / "M.csv")}
    summary = products.build_scene_products(inputs, out, cfg, "synthetic", name)
    return out, summary


def _png(path) -> np.ndarray:
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1]


@pytest.fixture
def random_scene():
    rng = np.random.default_rng(7)
    h, w = 45, 31
    intensity = (0.05 + 0.5 * rng.random((6, 4, h, w))).astype(np.float32)
    valid = np.ones((h, w), bool)
    valid[3:9, 20:25] = False
    intensity[:, :, 3:9, 20:25] = 0.0  # fused cubes hold anything outside valid
    m = 0.1 + 0.3 * rng.random((36, 6))
    return intensity, valid, m


def test_fused_cube_products_match_formulas(tmp_path, random_scene):
    intensity, valid, m = random_scene
    order = [3, 0, 5, 1, 4, 2]  # stored channel order differs from CHANNELS
    out, summary = _run(tmp_path, intensity, valid, m, {"tile_rows": 16}, order)
    assert summary["shape"] == [45, 31]
    st = read_zarr(out["stokes"])
    assert list(st["channel"].values) == list(CHANNELS)
    i = intensity.astype(np.float64)
    s0 = i.sum(axis=1) / 2  # half_sum
    s1, s2 = i[:, 0] - i[:, 2], i[:, 1] - i[:, 3]
    pol = np.hypot(s1, s2)
    ok = valid[None]
    with np.errstate(invalid="ignore"):
        dolp = pol / s0
    for var, want in (("S0", s0), ("S1", s1), ("S2", s2), ("U", s0 - pol), ("DoLP", dolp)):
        got = st[var].values
        assert np.isnan(got[:, ~valid]).all(), var  # outside valid: NaN in every float product
        kept = STORED["stokes"][var]  # stored rounded: within half a step (+ float32)
        g, x = got[:, valid], want[:, valid]
        refs = [s0[:, valid], dolp[:, valid]][: len(kept.reference)]
        bound = np.maximum(kept.error_bound(x, *refs), kept.error_bound(g, *refs))
        assert (np.abs(g - x) <= 1e-6 + 2e-6 * np.abs(x) + bound).all(), var
    aolp = np.degrees(0.5 * np.arctan2(s2, s1))
    bound = STORED["stokes"]["AoLP"].error_bound(aolp, s0, dolp)  # noise-matched to DoLP S0
    err = np.abs(st["AoLP"].values - aolp)[:, valid]
    err = np.minimum(err, 180 - err)  # the angle wraps at +-90 deg
    assert (err <= 1e-4 + 2 * bound[:, valid]).all()
    np.testing.assert_array_equal(st["valid"].values, valid)
    np.testing.assert_array_equal(st["defined"].values, np.broadcast_to(ok, s0.shape))
    assert st["AoLP"].attrs["units"] == "deg" and st["DoLP"].attrs["units"] == "1"

    store = read_zarr(out["reflectance"])
    assert list(store["source"].values) == ["I"]  # storage.reflectance_sources default: r only
    np.testing.assert_array_equal(store["M"].values, m.astype(np.float32))  # M as used
    refl = products.open_reflectance(Path(out["reflectance"]).parent)
    assert list(refl["source"].values) == ["I", "U", "D"]  # D: r_d = M D (products.separation)
    assert refl["stored"].values.tolist() == [True, False, False]
    np.testing.assert_array_equal(refl["wavelength"].values, WAVELENGTHS_NM)
    assert refl["wavelength"].attrs["units"] == "nm"
    r = np.einsum("lc,cyx->lyx", m, s0)
    rp = np.einsum("lc,cyx->lyx", m, s0 - pol)
    half = STORED["reflectance"]["reflectance"].step / 2  # stored within 4.9e-4 (REFLECTANCE)
    got = refl.sel(source="I").values[:, valid]
    np.testing.assert_allclose(got, r[:, valid], rtol=1e-5, atol=half)
    assert np.abs(got - r[:, valid]).max() > half / 4  # stored rounded, as documented
    # r' = M U from stokes.zarr's U: within |M| x U's rounding bound of the formula
    u_bound = STORED["stokes"]["U"].error_bound(st["U"].values)
    err = np.abs(refl.sel(source="U").values - rp)[:, valid]
    assert (err <= 1e-5 + 1e-5 * np.abs(rp[:, valid]) + (np.abs(m) @ u_bound[:, valid])).all()
    np.testing.assert_allclose(  # and exactly M times the stored U
        refl.sel(source="U").values, np.einsum("lc,cyx->lyx", m, st["U"].values), rtol=1e-5,
        atol=1e-6,
    )  # fmt: skip
    diffuse = st["diffuse"].values  # separated here from the cube's halves (no diffuse in it)
    tol = 1e-7 + 2 * STORED["stokes"]["diffuse"].error_bound(diffuse)  # both stored rounded
    assert (diffuse[:, valid] <= s0[:, valid] * (1 + 1e-6) + tol[:, valid]).all()
    r_d = np.einsum("lc,cyx->lyx", m, diffuse)
    np.testing.assert_allclose(
        refl.sel(source="D").values[:, valid], r_d[:, valid], rtol=1e-5, atol=1e-6
    )

    # standard recipe, independently: colour-science weights under D65, XYZ_to_sRGB (Bradford)
    cmfs = colour.MSDS_CMFS[OBSERVER].copy().align(colour.SpectralShape(380, 730, 10))
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(colour.SpectralShape(380, 730, 10))
    wgt = cmfs.values * d65.values[:, None]
    wgt /= wgt[:, 1].sum()
    for key, spectra in (("srgb", r), ("srgb_unpolarized", rp)):
        xyz = np.einsum("lk,lyx->yxk", wgt, spectra)
        white = colour.XYZ_to_xy(wgt.sum(axis=0))
        want = colour.XYZ_to_sRGB(xyz, white, chromatic_adaptation_transform="Bradford")
        want = np.round(np.clip(want, 0, 1) * 255)
        got = _png(out[key]).astype(int)
        assert np.abs(got[valid] - want[valid]).max() <= 1
        # outside pixels (no fusion label: not valid -> outside) are grey with a light hatch
        assert set(map(tuple, got[~valid])) == {(128, 128, 128), (176, 176, 176)}


def test_reflectance_std_from_the_matrix_uncertainty_model(tmp_path, random_scene):
    """M.zarr's uncertainty model gives reflectance_std = spectral.posterior_std per pixel."""
    from spectropol.spectral import NoiseModel, posterior_std

    intensity, valid, m = random_scene
    _write_cube(tmp_path / "scene.zarr", intensity, valid)
    _write_matrix(tmp_path / "M.csv", m)
    noise = NoiseModel(read=np.full(6, 1e-6), shot=np.linspace(1e-5, 6e-5, 6))
    attrs = {"uncertainty_bias_per_energy": 0.004, **noise.to_attrs()}
    coords = {"wavelength": WAVELENGTHS_NM, "channel": list(CHANNELS)}
    labels = xr.DataArray(m, dims=("wavelength", "channel"), coords=coords, name="M", attrs=attrs)
    write_zarr(labels, tmp_path / "M.zarr")
    out = products.product_paths("scene", tmp_path / "products")
    inputs = {"cube": str(tmp_path / "scene.zarr"), "matrix": str(tmp_path / "M.csv"),
              "matrix_zarr": str(tmp_path / "M.zarr")}  # fmt: skip
    products.build_scene_products(inputs, out, {"tile_rows": 16}, "synthetic", "scene")
    std = read_zarr(out["reflectance"])["reflectance_std"]
    assert std.dims == ("y", "x") and std.dtype == np.float32
    s0 = intensity.astype(np.float64).sum(axis=1) / 2
    want = posterior_std(m, s0[:, valid], 0.004, noise)
    atol = STORED["reflectance"]["reflectance_std"].step / 2  # stored rounded
    np.testing.assert_allclose(std.values[valid], want, rtol=1e-4, atol=atol)
    assert np.isnan(std.values[~valid]).all()
    # without an uncertainty model (M.csv only) there is no such variable
    (tmp_path / "plain").mkdir()
    plain, _ = _run(tmp_path / "plain", intensity, valid, m, {})
    assert "reflectance_std" not in read_zarr(plain["reflectance"])


def test_tiling_does_not_change_results(tmp_path, random_scene):
    intensity, valid, m = random_scene
    a, _ = _run(tmp_path, intensity, valid, m, {"tile_rows": 7}, name="a")
    b, _ = _run(tmp_path, intensity, valid, m, {"tile_rows": 1000}, name="b")
    for key, var in (("stokes", "DoLP"), ("stokes", "U"), ("reflectance", "reflectance")):
        xa, xb = read_zarr(a[key])[var].values, read_zarr(b[key])[var].values
        np.testing.assert_allclose(xa, xb, rtol=1e-6, atol=1e-7)
    for key in ("srgb", "srgb_unpolarized", "dolp", "aolp"):
        np.testing.assert_array_equal(_png(a[key]), _png(b[key]))


def test_noise_floor_masks_dolp_and_reports_the_measured_value_above_it(tmp_path):
    """Default floor (0.0015, half_sum): per-channel S0 0.001 / 0.0005 -> DoLP/AoLP NaN and not
    defined; S0 1 -> DoLP 0.6; S0 0.004 with |pol| 0.005 -> DoLP 1.25, not clipped."""
    h, w = 4, 24  # image columns 0-5, 6-11, 12-17, 18-23: the four pixels below
    pixels = np.array(  # I0, I45, I90, I135
        [
            [0.0006, 0.0005, 0.0004, 0.0005],  # S0 0.001, under the floor
            [0.0003, 0.00025, 0.0002, 0.00025],  # S0 0.0005
            [0.8, 0.5, 0.2, 0.5],  # S0 1, S1 0.6, S2 0
            [0.002, 0.0045, 0.002, -0.0005],  # S0 0.004, S1 0, S2 0.005
        ],
        np.float32,
    )
    intensity = np.broadcast_to(np.repeat(pixels.T, 6, axis=1)[None, :, None], (6, 4, h, w)).copy()
    m = np.full((36, 6), 1 / 6)
    out, summary = _run(tmp_path, intensity, np.ones((h, w), bool), m, {"tile_rows": 16})
    st = read_zarr(out["stokes"])
    assert st.attrs["min_s0"] == products.DEFAULT_MIN_S0 == 0.0015
    assert st.attrs["dolp_clipped"].startswith("no")
    dolp, aolp, defined = (st[v].values[..., ::6] for v in ("DoLP", "AoLP", "defined"))
    assert not defined[:, :, :2].any() and defined[:, :, 2:].all()
    assert np.isnan(dolp[:, :, :2]).all() and np.isnan(aolp[:, :, :2]).all()

    def half(var: str, *values: float) -> float:  # stored noise-matched: half the step here
        return float(STORED["stokes"][var].error_bound(*np.float32(values)))

    np.testing.assert_allclose(dolp[:, :, 2], 0.6, rtol=1e-6, atol=half("DoLP", 0.6, 1.0))
    np.testing.assert_allclose(aolp[:, :, 2], 0.0, atol=1e-5 + half("AoLP", 0, 1, 0.6))
    np.testing.assert_allclose(dolp[:, :, 3], 1.25, rtol=1e-5, atol=half("DoLP", 1.25, 0.004))
    np.testing.assert_allclose(aolp[:, :, 3], 45.0, atol=1e-4 + half("AoLP", 45, 0.004, 1.25))
    assert half("AoLP", 0, 1, 0.6) < half("AoLP", 45, 0.004, 1.25) <= 8  # the angle's noise
    s0 = st["S0"].values[:, :, 0]  # S0 as computed (to its stored precision)
    np.testing.assert_allclose(s0, 0.001, rtol=1e-5, atol=half("S0", 0.001))
    # broadband: six channels summed, floor sqrt(6) x 0.0015 = 0.0037: S0 0.006 is above it
    assert summary["broadband_dolp_defined"] == 0.75
    assert (_png(out["dolp"])[:h, 6:12] == 128).all()  # undefined: plain mid grey, not black
    assert (_png(out["dolp"])[:h, :6] != 0).any(axis=-1).all()
    unfloored, _ = _run(tmp_path, intensity, np.ones((h, w), bool), m, {"min_s0": 0}, name="z")
    assert read_zarr(unfloored["stokes"])["defined"].values.all()  # floor 0: S0 > 0 suffices


class _InMemory:
    """A tile source over arrays held in memory (read block by block)."""

    block_reads = True

    def __init__(self, intensity: np.ndarray, valid: np.ndarray):
        self.intensity, self.valid = intensity, valid
        self.shape = valid.shape

    def tile(self, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        return self.intensity[:, :, rows].copy(), self.valid[rows].copy()


def test_blocks_threads_and_block_reads_do_not_change_results(tmp_path, random_scene, monkeypatch):
    from spectropol.products import compute

    intensity, valid, m = random_scene
    intensity[:, :, 10, 4] = np.nan  # an invalid input sample inside valid
    _write_cube(tmp_path / "c.zarr", intensity, valid)
    settings = products.ProductSettings(tile_rows=16)
    recipe = products.make_recipe(settings)
    runs = {}
    for name, block_px, threads, src in (
        ("whole tiles", 1 << 20, 1, products.FusedCube(tmp_path / "c.zarr")),
        ("3-row blocks", 93, 2, products.FusedCube(tmp_path / "c.zarr")),
        ("block reads", 62, 2, _InMemory(intensity, valid)),
    ):
        monkeypatch.setattr(compute, "BLOCK_PIXELS", block_px)
        monkeypatch.setattr(compute, "GEMM_PIXELS", 40)
        keep = products.SceneArrays.empty(src.shape)
        tiles = [
            (t.stokes.dolp.copy(), t.stokes.u.copy(), t.stokes.defined.copy(), t.reflectance.copy())
            for t in products.iter_tiles(src, m, recipe, settings, keep, threads=threads)
        ]
        arrays = [np.concatenate(parts, axis=-2) for parts in zip(*tiles, strict=True)]
        runs[name] = (*arrays, keep.xyz, keep.s012, keep.mean_spectra(m), keep.n_pixels)
    ref = runs.pop("whole tiles")
    assert not ref[2][:, 10, 4].any() and ref[-1] == valid.sum() - 1
    for name, got in runs.items():
        for a, b in zip(ref, got, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7, err_msg=name)


def test_hand_computed_white_scene_and_colour_maps(tmp_path):
    """S0 = 1 in every channel and r = M S0 = 1: sRGB white; DoLP 0 | 1 halves; AoLP 0."""
    h, w = 20, 24
    d = np.zeros((h, w), np.float32)
    d[:, w // 2 :] = 1.0
    intensity = np.empty((6, 4, h, w), np.float32)
    intensity[:, 0] = 0.5 * (1 + d)  # I0
    intensity[:, 2] = 0.5 * (1 - d)  # I90
    intensity[:, 1] = intensity[:, 3] = 0.5
    m = np.full((36, 6), 1 / 6)
    out, summary = _run(tmp_path, intensity, np.ones((h, w), bool), m, {"tile_rows": 16})
    assert summary["broadband_dolp_defined"] == 1.0
    np.testing.assert_array_equal(_png(out["srgb"]), 255)
    unpol = _png(out["srgb_unpolarized"])  # r' = 1 - DoLP
    assert (unpol[:, : w // 2] == 255).all() and (unpol[:, w // 2 :] == 0).all()
    dolp = _png(out["dolp"])
    assert dolp.shape[0] > h and dolp.shape[1] == w  # image plus colour bar below
    assert (dolp[:h, : w // 2] == (68, 1, 84)).all()  # viridis(0)
    assert (dolp[:h, w // 2 :] == (253, 231, 37)).all()  # viridis(1)
    aolp = _png(out["aolp"])  # hue = AoLP, brightness = DoLP
    assert (aolp[:h, : w // 2] == 0).all()  # DoLP 0: black, whatever the angle
    assert (aolp[:h, w // 2 :] == (0, 255, 255)).all()  # AoLP 0, half-way round the hue circle
    preview = _png(out["preview"])
    assert preview.ndim == 3 and preview.shape[2] == 3 and preview.std() > 0


def test_settings_resolution():
    published = products.ProductSettings("i0_i90", "published", "D65", 64, min_s0=0.0)
    assert products.resolve_settings({}, "published") == published  # the scripts: S0 > 0
    auto = products.resolve_settings({"intensity": "auto", "recipe": None}, "raw")
    assert (auto.intensity, auto.recipe) == ("half_sum", "standard")
    # the read-noise floor: 4 sigma of S1 = 4 sqrt(2) x 1.05 DN of 4095
    assert auto.min_s0 == products.DEFAULT_MIN_S0 == pytest.approx(4 * 2**0.5 * 1.05 / 4095, 0.04)
    assert products.resolve_settings({"min_s0": "auto"}, "raw").min_s0 == auto.min_s0
    assert products.resolve_settings({"min_s0": 0.01}, "published").min_s0 == 0.01
    for bad in (-1e-3, "low", float("nan"), [1]):
        with pytest.raises(InputError, match="products.min_s0"):
            products.resolve_settings({"min_s0": bad}, "raw")
    fitted = products.resolve_settings({"intensity": "auto"}, "synthetic", "i0_i90")
    assert fitted.intensity == "i0_i90"  # auto follows the intensity M was fitted with
    given = products.resolve_settings({"intensity": "half_sum", "tile_rows": 64}, "published")
    assert (given.intensity, given.recipe, given.tile_rows) == ("half_sum", "published", 64)
    with pytest.raises(InputError, match="products.intensity"):
        products.resolve_settings({"intensity": "mean"}, "raw")
    with pytest.raises(InputError, match="products.recipe"):
        products.resolve_settings({"recipe": "fancy"}, "raw")
    with pytest.raises(InputError, match="illuminant"):
        products.make_recipe(products.ProductSettings(illuminant="D66"))


def test_matrix_csv_round_trip_and_errors(tmp_path):
    m = np.arange(216, dtype=float).reshape(36, 6)
    _write_matrix(tmp_path / "M.csv", m)
    np.testing.assert_array_equal(products.load_matrix(tmp_path / "M.csv"), m)
    frame = pd.read_csv(tmp_path / "M.csv", index_col=0)
    frame[list(CHANNELS)[::-1]].to_csv(tmp_path / "swapped.csv")  # columns found by label
    np.testing.assert_array_equal(products.load_matrix(tmp_path / "swapped.csv"), m)
    frame.iloc[:30].to_csv(tmp_path / "short.csv")
    with pytest.raises(InputError, match="wavelength rows"):
        products.load_matrix(tmp_path / "short.csv")
    with pytest.raises(InputError, match="missing"):
        products.load_matrix(tmp_path / "absent.csv")


def test_fused_cube_is_validated(tmp_path):
    ds = xr.Dataset(
        {
            "intensity": (("angle", "channel", "y", "x"), np.zeros((4, 6, 4, 4), np.float32)),
            "valid": (("y", "x"), np.ones((4, 4), bool)),
        },
        coords={"channel": list(CHANNELS), "angle": list(ANGLES_DEG)},
    )
    write_zarr(ds, tmp_path / "bad.zarr")
    with pytest.raises(InputError, match="dims"):
        products.FusedCube(tmp_path / "bad.zarr")
    with pytest.raises(InputError, match="missing"):
        products.FusedCube(tmp_path / "absent.zarr")


def test_outputs_are_atomic_and_rerunnable(tmp_path, random_scene):
    intensity, valid, m = random_scene
    out, _ = _run(tmp_path, intensity, valid, m, {"tile_rows": 16})
    out2, _ = _run(tmp_path, intensity * 2, valid, m, {"tile_rows": 16})
    assert out == out2
    folder = Path(out["srgb"]).parent
    assert sorted(p.name for p in folder.iterdir()) == sorted(products.PRODUCT_FILES.values())
    s0 = read_zarr(out["stokes"])["S0"].values[:, valid]
    want = intensity.sum(axis=1)[:, valid]
    atol = STORED["stokes"]["S0"].error_bound(want)  # stored rounded
    assert (np.abs(s0 - want) <= 2e-6 * np.abs(want) + 1e-7 + atol).all()


def _peak_bytes(tmp_path: Path, h: int, w: int) -> int:
    rng = np.random.default_rng(3)
    name = f"s{h}"
    _write_cube(
        tmp_path / f"{name}.zarr", rng.random((6, 4, h, w), dtype=np.float32), np.ones((h, w), bool)
    )
    _write_matrix(tmp_path / "M.csv", rng.random((36, 6)))
    src = products.FusedCube(tmp_path / f"{name}.zarr")
    settings = products.ProductSettings(tile_rows=64)
    out = products.product_paths(name, tmp_path / "products")
    recipe = products.make_recipe(settings)
    matrix = products.load_matrix(tmp_path / "M.csv")
    tracemalloc.start()
    products.scene_products(src, matrix, settings, out, recipe)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def test_peak_memory_grows_far_slower_than_the_36_band_cube(tmp_path):
    """Tiles bound memory: per added pixel the peak grows by a small fraction of the
    2 x 36-band float32 reflectance (only XYZ and 2-D images are whole-image arrays)."""
    w, h1, h2 = 64, 256, 1024
    small, large = _peak_bytes(tmp_path, h1, w), _peak_bytes(tmp_path, h2, w)
    cube_growth = 2 * 36 * 4 * (h2 - h1) * w
    print(f"peak growth / cube growth = {(large - small) / cube_growth:.3f}")
    assert (large - small) < 0.25 * cube_growth, (large - small) / cube_growth


def test_scene_inputs_follow_the_source(tmp_path):
    from spectropol.pipeline import inputs as products  # scene_inputs: rule plumbing
    from spectropol.pipeline.plan import Plan

    pub = products.scene_inputs(Plan("published", tmp_path, {}, scenes=["pens"]), "pens")
    assert pub["bg"] == str(tmp_path / "Data" / "bg_pens.tif")
    assert pub["y"] == str(tmp_path / "Data" / "y_pens.tif")
    assert pub["norm_factors"] == str(tmp_path / "Misc" / "norm_factors.mat")
    assert set(pub) == {"bg", "y", "M_s", "norm_factors", "cmfs"}
    raw = products.scene_inputs(Plan("raw", tmp_path, {}, scenes=["pens"]), "pens")
    assert raw == {
        "cube": "results/cubes/scenes/pens.zarr",
        "matrix": "results/calibration/spectral/M.csv",
        "matrix_zarr": "results/calibration/spectral/M.zarr",
    }
    with pytest.raises(InputError, match="scene 'nope' is not in the raw session"):
        products.scene_inputs(Plan("raw", tmp_path, {}, scenes=["pens"]), "nope")


@pytest.mark.parametrize("stored", [[], ["D"], ["U", "D"]])
def test_reflectance_sources_not_stored_read_back_as_stored(tmp_path, random_scene, stored):
    """storage.reflectance_sources only chooses what is a cube on disk: open_reflectance gives
    the same labelled values whichever sources are stored (r' and r_d: M x stokes.zarr)."""
    intensity, valid, m = random_scene
    _write_cube(tmp_path / "scene.zarr", intensity, valid)
    _write_matrix(tmp_path / "M.csv", m)
    inputs = {"cube": str(tmp_path / "scene.zarr"), "matrix": str(tmp_path / "M.csv")}
    got = {}
    for name, sources in (("all", ["I", "U", "D"]), ("some", stored)):
        out = products.product_paths(name, tmp_path / name)
        storage = {"reflectance_sources": sources}
        products.build_scene_products(inputs, out, {"tile_rows": 16}, "raw", name, None, 1, storage)
        store = read_zarr(out["reflectance"])
        assert [str(s) for s in store["source"].values] == sources if sources else (
            "reflectance" not in store
        )  # fmt: skip
        got[name] = products.open_reflectance(Path(out["reflectance"]).parent).load()
    a, b = got["all"], got["some"]
    assert a.dims == b.dims == ("source", "wavelength", "y", "x")
    assert list(b["source"].values) == ["I", "U", "D"]
    assert b["stored"].values.tolist() == [s in stored for s in ("I", "U", "D")]
    st = read_zarr(Path(out["stokes"]))
    for k, src in enumerate(("I", "U", "D")):
        var = {"I": "S0", "U": "U", "D": "diffuse"}[src]
        bound = np.abs(m) @ STORED["stokes"][var].error_bound(st[var].values).reshape(6, -1)
        bound = bound.reshape(a.shape[1:]) + 1e-5 + STORED["reflectance"]["reflectance"].step
        diff = np.abs(a.values[k] - b.values[k])
        np.testing.assert_array_equal(np.isnan(a.values[k]), np.isnan(b.values[k]))
        assert (diff[np.isfinite(diff)] <= bound[np.isfinite(diff)]).all(), src
    assert b.attrs["units"] == "1"
    with pytest.raises(InputError, match="unknown reflectance sources"):
        products.build_scene_products(
            inputs, out, {"tile_rows": 16}, "raw", "x", None, 1, {"reflectance_sources": ["Q"]}
        )
