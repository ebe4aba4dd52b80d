"""Published database: discovery, readers, and conformance of published mode with the REAL Misc
files against an independent float64 translation of the published recipe."""

from pathlib import Path

import numpy as np
import pytest
import scipy.io
import tifffile
import xarray as xr

from spectropol import products
from spectropol.core.errors import InputError
from spectropol.io import published as pub
from spectropol.products import open_reflectance

from .conftest import PUBLISHED

needs_shared = pytest.mark.skipif(
    not (PUBLISHED / "Misc" / "M_s.mat").is_file(), reason=f"{PUBLISHED}/Misc is absent"
)


def _touch(data: Path, *names: str) -> None:
    data.mkdir(parents=True, exist_ok=True)
    for name in names:
        (data / name).write_bytes(b"")


# ----------------------------------------------------------------------------- discovery
def test_discover_any_subset_in_published_order_then_other_names(tmp_path):
    data = tmp_path / "Data"
    names = ["wood_3", "candies", "zz_new", "mini_balls", "a_custom"]
    _touch(data, *[f"{c}_{n}.tif" for n in names for c in ("bg", "y")])
    _touch(data, "README.txt", ".DS_Store", "bg_notes.txt")  # ignored
    assert pub.discover_scenes(tmp_path) == [
        "mini_balls",
        "candies",
        "wood_3",
        "a_custom",
        "zz_new",
    ]


def test_discover_rejects_file_without_partner(tmp_path):
    _touch(tmp_path / "Data", "bg_toy_1.tif", "y_toy_1.tif", "y_tape.tif")
    with pytest.raises(InputError, match="no bg_tape.tif partner") as err:
        pub.discover_scenes(tmp_path)
    assert err.value.path.endswith("y_tape.tif")


def test_discover_rejects_missing_empty_and_bad_names(tmp_path):
    with pytest.raises(InputError, match="no Data/ folder"):
        pub.discover_scenes(tmp_path)
    _touch(tmp_path / "Data", "notes.txt")
    with pytest.raises(InputError, match="no bg_<scene>.tif"):
        pub.discover_scenes(tmp_path)
    _touch(tmp_path / "Data", "bg_bad-name.tif", "y_bad-name.tif")
    with pytest.raises(InputError, match="characters"):
        pub.discover_scenes(tmp_path)


def test_resolve_plan_published_uses_discovery(tmp_path):
    from spectropol.pipeline.plan import resolve_plan

    _touch(tmp_path / "Data", "bg_pens.tif", "y_pens.tif")
    plan = resolve_plan({"source": "published", "published_dir": str(tmp_path)})
    assert plan.scenes == ["pens"] and plan.source == "published"


# ----------------------------------------------------------------------------- readers
def _pages(rng: np.random.Generator, dtype, h: int = 37, w: int = 29) -> np.ndarray:
    """4 RGB pages with smooth colour structure, polarization and some dark pixels."""
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    base = 0.15 + 0.6 * np.stack([xx, yy, 1 - xx * yy], axis=-1)
    base = base * (0.6 + 0.4 * rng.random((h, w, 1)))
    angle = np.pi * xx[..., None]
    pages = np.stack(
        [base / 2 * (1 + 0.5 * np.cos(2 * (np.radians(a) - angle))) for a in (0, 45, 90, 135)]
    )
    pages[:, :2, :2] = 0.0  # S0 = 0 pixels
    if np.issubdtype(dtype, np.integer):
        return np.round(pages * np.iinfo(dtype).max).astype(dtype)
    pages = pages.astype(dtype)
    pages[0, 5, 5, 0] = np.inf  # +inf -> 1 in the published transform
    pages[2, 6, 7, 2] = np.inf
    return pages


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_read_published_tiff_and_to_unit(tmp_path, dtype):
    pages = _pages(np.random.default_rng(1), dtype)
    path = tmp_path / "bg_x.tif"
    tifffile.imwrite(path, pages, photometric="rgb")
    got = pub.read_published_tiff(path)
    assert got.dtype == dtype and got.shape == (4, 37, 29, 3)
    unit = pub.to_unit(got)
    if dtype == np.float32:
        assert unit[0, 5, 5, 0] == 1.0 and np.isfinite(unit).all()
    else:
        np.testing.assert_allclose(unit, pages / np.iinfo(dtype).max, rtol=1e-6)


def test_read_published_tiff_rejects_bad_files(tmp_path):
    three = tmp_path / "three.tif"
    tifffile.imwrite(three, np.zeros((3, 8, 8, 3), np.uint8), photometric="rgb")
    with pytest.raises(InputError, match="3 pages"):
        pub.read_published_tiff(three)
    grey = tmp_path / "grey.tif"
    with tifffile.TiffWriter(grey) as tif:
        for _ in range(4):
            tif.write(np.zeros((8, 8), np.uint8))
    with pytest.raises(InputError, match="RGB"):
        pub.read_published_tiff(grey)
    broken = tmp_path / "broken.tif"
    broken.write_bytes(b"not a TIFF at all")
    with pytest.raises(InputError, match="cannot read TIFF"):
        pub.read_published_tiff(broken)
    with pytest.raises(InputError, match="missing"):
        pub.read_published_tiff(tmp_path / "absent.tif")


def test_read_misc_rejects_wrong_variable(tmp_path):
    scipy.io.savemat(tmp_path / "M_s.mat", {"M": np.zeros((36, 6))})
    scipy.io.savemat(tmp_path / "n.mat", {"norm_factors": np.ones((1, 6))})
    table = np.column_stack([np.arange(360, 831, 5), np.ones((95, 3))])
    np.savetxt(tmp_path / "c.csv", table, delimiter=",")
    with pytest.raises(InputError, match="'M_s' is absent"):
        pub.read_misc(tmp_path / "M_s.mat", tmp_path / "n.mat", tmp_path / "c.csv")
    scipy.io.savemat(tmp_path / "M_s.mat", {"M_s": np.zeros((6, 36, 1))})
    with pytest.raises(InputError, match="expected"):
        pub.read_misc(tmp_path / "M_s.mat", tmp_path / "n.mat", tmp_path / "c.csv")


@needs_shared
def test_read_real_misc():
    misc = pub.read_misc(*pub.misc_paths(PUBLISHED).values())
    assert misc.M_s.shape == (36, 6) and misc.norm_factors.shape == (6,)
    assert misc.cmf_table.shape == (95, 4) and misc.cmf_table[0, 0] == 360


# ----------------------------------------------------------------------------- conformance
_BRADFORD = np.array(
    [[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]]
)
_SRGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])


def _reference(bg: np.ndarray, y: np.ndarray, misc: pub.PublishedMisc) -> dict[str, np.ndarray]:
    """The published recipe, straightforwardly in float64 (independent of the package)."""

    def unit(p):
        if np.issubdtype(p.dtype, np.integer):
            return p / np.iinfo(p.dtype).max
        p = p.astype(np.float64)
        p[p == np.inf] = 1.0
        return p

    i = np.concatenate([unit(bg), unit(y)], axis=-1) / misc.norm_factors  # (4, H, W, 6)
    p0, p45, p90, p135 = i
    s0, s1, s2 = p0 + p90, p0 - p90, p45 - p135
    u = s0 - np.sqrt(s1**2 + s2**2)
    r, rp = s0 @ misc.M_s.T, u @ misc.M_s.T  # (H, W, 36)
    t = misc.cmf_table
    c = t[np.flatnonzero(t[:, 0] == 380)[0] :: 2][:36, 1:]
    d65 = np.array([0.3127 / 0.3290, 1.0, (1 - 0.3127 - 0.3290) / 0.3290])
    cone_ratio = (_BRADFORD @ d65) / (_BRADFORD @ np.ones(3))
    to_rgb = _SRGB @ np.linalg.inv(_BRADFORD) @ np.diag(cone_ratio) @ _BRADFORD
    out = {"S0": s0, "S1": s1, "S2": s2, "U": u, "r": r, "rp": rp}
    for key, refl in (("srgb", r), ("srgb_unpolarized", rp)):
        xyz = refl @ c * 100 / c[:, 1].sum()
        xyz = xyz / xyz.max()
        lin = np.clip(2 * xyz @ to_rgb.T, 0, 1)
        v = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
        out[key] = np.round(v * 255).astype(np.uint8)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["DoLP"] = np.where(s0 > 0, np.sqrt(s1**2 + s2**2) / s0, np.nan)
    out["AoLP"] = np.degrees(0.5 * np.arctan2(s2, s1))
    return out


def _read_png(path) -> np.ndarray:
    import cv2

    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1]


def _close(got, want, rel=2e-6):
    """float32 precision: relative to the quantity's scale (differences of near-equal terms)."""
    scale = np.nanmax(np.abs(want))
    np.testing.assert_allclose(got, want, rtol=rel, atol=rel * 8 * scale)


@needs_shared
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_published_mode_conforms_to_float64_recipe(tmp_path, dtype):
    rng = np.random.default_rng({np.uint8: 1, np.uint16: 2, np.float32: 3}[dtype])
    data = tmp_path / "db" / "Data"
    data.mkdir(parents=True)
    bg, y = _pages(rng, dtype), _pages(rng, dtype)[..., ::-1].copy()
    tifffile.imwrite(data / "bg_toy_1.tif", bg, photometric="rgb")
    tifffile.imwrite(data / "y_toy_1.tif", y, photometric="rgb")
    assert pub.discover_scenes(tmp_path / "db") == ["toy_1"]
    misc_files = pub.misc_paths(PUBLISHED)
    inputs = {"bg": data / "bg_toy_1.tif", "y": data / "y_toy_1.tif", **misc_files}
    outputs = products.product_paths("toy_1", tmp_path / "products")
    cfg = {"tile_rows": 16}  # 37 rows -> three tiles; auto = published recipe + i0_i90
    products.build_scene_products(inputs, outputs, cfg, "published", "toy_1")

    ref = _reference(bg, y, pub.read_misc(*misc_files.values()))
    st = xr.open_zarr(outputs["stokes"])
    assert list(st["channel"].values) == ["R_bg", "G_bg", "B_bg", "R_y", "G_y", "B_y"]
    for var in ("S0", "S1", "S2", "U"):
        _close(st[var].transpose("y", "x", "channel").values, ref[var])
    dolp = st["DoLP"].transpose("y", "x", "channel").values
    np.testing.assert_array_equal(np.isnan(dolp), np.isnan(ref["DoLP"]))
    _close(dolp, ref["DoLP"], rel=1e-5)
    assert st["AoLP"].attrs["units"] == "deg"
    refl = open_reflectance(Path(outputs["reflectance"]).parent)  # r = M_s S0, r' = M_s U
    assert refl.dims == ("source", "wavelength", "y", "x")
    # published mode stores no reflectance cube by default: every source is M_s x lossless Stokes
    assert not refl["stored"].values.any()
    assert "reflectance" not in xr.open_zarr(outputs["reflectance"]).data_vars
    _close(refl.sel(source="I").transpose("y", "x", "wavelength").values, ref["r"], rel=5e-6)
    _close(refl.sel(source="U").transpose("y", "x", "wavelength").values, ref["rp"], rel=5e-6)
    for key in ("srgb", "srgb_unpolarized"):
        got = _read_png(outputs[key]).astype(int)
        assert got.shape == ref[key].shape
        assert np.abs(got - ref[key]).max() <= 1, key
        assert np.mean(got == ref[key]) > 0.99


@needs_shared
def test_published_mode_intensity_variant_is_selectable(tmp_path):
    rng = np.random.default_rng(5)
    data = tmp_path / "Data"
    data.mkdir()
    pages = {cam: _pages(rng, np.uint16, 20, 24) for cam in ("bg", "y")}
    for cam, p in pages.items():
        tifffile.imwrite(data / f"{cam}_s.tif", p, photometric="rgb")
    inputs = {"bg": data / "bg_s.tif", "y": data / "y_s.tif", **pub.misc_paths(PUBLISHED)}
    out = products.product_paths("s", tmp_path / "half")
    products.build_scene_products(inputs, out, {"intensity": "half_sum"}, "published", "s")
    s0 = xr.open_zarr(out["stokes"])["S0"].sel(channel="R_bg").values
    unit = pages["bg"][..., 0] / 65535.0
    norm = pub.read_misc(*pub.misc_paths(PUBLISHED).values()).norm_factors[0]
    np.testing.assert_allclose(s0, unit.sum(axis=0) / 2 / norm, rtol=2e-6)
