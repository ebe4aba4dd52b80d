"""Storage at the data's precision: stated error bounds hold, flags and published values exact."""

import numpy as np
import pytest
import xarray as xr

from spectropol.io.zarrio import (
    ANGLE_DEG,
    FRACTION,
    INTENSITY,
    REFLECTANCE,
    Precision,
    read_zarr,
    write_zarr,
)
from spectropol.products.stores import TiledZarr, store_precision


def _values(rng: np.random.Generator, shape=(3, 40, 50), scale=1.0) -> np.ndarray:
    v = (rng.normal(0.4, 0.3, shape) * scale).astype(np.float32)
    v[0, :3, :4] = np.nan
    return v


@pytest.mark.parametrize(
    ("kept", "step"),
    [(INTENSITY, 2.0**-13), (REFLECTANCE, 2.0**-9), (FRACTION, 2.0**-12), (ANGLE_DEG, 2.0**-7)],
)
def test_quantized_variable_is_within_half_a_step_and_on_the_grid(tmp_path, kept, step):
    rng = np.random.default_rng(1)
    values = _values(rng, scale=1.0 if kept is not ANGLE_DEG else 90.0)
    ds = xr.Dataset({"v": (("c", "y", "x"), values, {"units": "1"})})
    write_zarr(ds, tmp_path / "s.zarr", precision={"v": kept})
    got = read_zarr(tmp_path / "s.zarr")["v"]
    assert kept.step == step
    assert got.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(got.values), np.isnan(values))
    err = np.abs(got.values - values)
    assert np.nanmax(err) <= step / 2
    assert np.nanmax(err) > step / 4  # it is rounded, not stored as computed
    on_grid = got.values[np.isfinite(got.values)] / step
    np.testing.assert_array_equal(on_grid, np.round(on_grid))
    assert f"<= {step / 2:.3g}" in got.attrs["stored_precision"]


def test_half_precision_and_lossless_default(tmp_path):
    rng = np.random.default_rng(2)
    conf = rng.random((40, 50)).astype(np.float32)
    exact = _values(rng)
    flags = rng.integers(0, 4, (40, 50)).astype(np.uint8)
    ds = xr.Dataset(
        {
            "confidence": (("y", "x"), conf),
            "exact": (("c", "y", "x"), exact),
            "fusion": (("y", "x"), flags),
        }
    )
    write_zarr(
        ds,
        tmp_path / "s.zarr",
        precision={"confidence": Precision(dtype="float16"), "fusion": INTENSITY},
    )
    got = read_zarr(tmp_path / "s.zarr")
    assert got["confidence"].dtype == np.float16
    assert np.abs(got["confidence"].values.astype(np.float32) - conf).max() <= 2.0**-12
    np.testing.assert_array_equal(got["exact"].values, exact)  # no precision given: exact
    assert "stored_precision" not in got["exact"].attrs
    assert got["fusion"].dtype == np.uint8  # integers are never rounded
    np.testing.assert_array_equal(got["fusion"].values, flags)


def test_tiled_store_rounds_every_tile(tmp_path):
    rng = np.random.default_rng(3)
    values = _values(rng, (2, 48, 30))
    path = tmp_path / "t.zarr"
    store = TiledZarr(path, {"c": 2, "y": 16, "x": 30}, 48, {"v": REFLECTANCE})
    for y0 in range(0, 48, 16):
        rows = slice(y0, y0 + 16)
        store.write(
            xr.Dataset(
                {"v": (("c", "y", "x"), values[:, rows])},
                coords={"y": np.arange(y0, y0 + 16)},
            )
        )
    store.finish()
    got = xr.open_zarr(path)["v"].values
    err = np.abs(got - values)
    for rows in (slice(0, 16), slice(32, 48)):  # the first tile (xarray) and a later one
        assert np.nanmax(err[:, rows]) <= REFLECTANCE.step / 2
        assert np.nanmax(err[:, rows]) > REFLECTANCE.step / 4


def test_published_mode_keeps_the_compared_values_lossless():
    for kind, names in (
        ("stokes", ("S0", "S1", "S2", "U", "DoLP", "AoLP")),
        ("reflectance", ("reflectance",)),
    ):
        assert store_precision(kind, "published") == {}
        raw = store_precision(kind, "raw")
        for name in names:
            assert not raw[name].lossless, name
    assert Precision().describe() == "lossless (as computed)"


def test_noise_matched_grid_follows_the_noise_and_bounds_the_error(tmp_path):
    """S0_GRID: rounding std <= 1/4 of the noise at every level, <= 9.8e-4 where |v| <= 1,
    steps are powers of two (plain float32 with few significant bits), NaN kept."""
    from spectropol.io.zarrio import S0_GRID, S0_NOISE

    v = np.concatenate([np.linspace(-0.05, 1, 200_001), np.geomspace(1, 6, 5001)])
    v = v.astype(np.float32)
    got = S0_GRID.round(v)
    step = S0_NOISE.steps(v)
    np.testing.assert_array_equal(np.log2(step), np.round(np.log2(step)))  # powers of two
    assert (np.abs(got - v) <= step / 2).all()
    assert np.abs(got - v)[np.abs(v) <= 1].max() <= 2.0**-10  # 9.8e-4: the goal's 1e-3
    assert (step / np.sqrt(12) <= 0.25 * S0_NOISE.sigma(v) * (1 + 1e-6)).all()
    # the grid widens with the shot noise: bright values keep fewer bits than dark ones
    assert step[np.argmin(np.abs(v - 0.9))] >= 8 * step[np.argmin(np.abs(v))]
    on_grid = got / step
    np.testing.assert_array_equal(on_grid, np.round(on_grid))
    # the rounding is unbiased noise: std as a uniform error of the local step
    rng = np.random.default_rng(4)
    x = rng.uniform(0.4, 0.45, 200_000).astype(np.float32)  # one step size here
    err = S0_GRID.round(x) - x
    s = S0_NOISE.steps(x)[0]
    assert abs(err.mean()) < 0.01 * s and abs(err.std() - s / np.sqrt(12)) < 0.02 * s
    nan = S0_GRID.round(np.array([np.nan, 0.5], np.float32))
    assert np.isnan(nan[0]) and np.isfinite(nan[1])
    ds = xr.Dataset({"S0": (("c", "x"), v.reshape(1, -1), {"units": "1"})})
    write_zarr(ds, tmp_path / "s.zarr", precision={"S0": S0_GRID})
    back = read_zarr(tmp_path / "s.zarr")["S0"]
    np.testing.assert_array_equal(back.values[0], got)
    assert "noise-matched" in back.attrs["stored_precision"]


def test_s1_is_rounded_by_the_noise_of_its_pixels_s0(tmp_path):
    """S12_GRID: the step follows S0 at the pixel (the noise of I0 - I90), not |S1|; without
    S0 it refuses; TiledZarr and write_zarr give the same values."""
    from spectropol.io.zarrio import S12_GRID, S12_NOISE

    rng = np.random.default_rng(5)
    s0 = rng.uniform(0, 1.5, (2, 16, 20)).astype(np.float32)
    s1 = (s0 * rng.uniform(-0.3, 0.3, s0.shape)).astype(np.float32)
    want = S12_GRID.round(s1, s0)
    step = S12_NOISE.steps(s1, s0)
    assert (np.abs(want - s1) <= step / 2).all()
    bright = s0 > 1.0
    assert (step[bright] > S12_NOISE.steps(s1, np.zeros_like(s0))[bright]).all()
    with pytest.raises(ValueError, match="S0"):
        S12_GRID.round(s1)
    ds = xr.Dataset({"S0": (("c", "y", "x"), s0), "S1": (("c", "y", "x"), s1)})
    write_zarr(ds, tmp_path / "w.zarr", precision={"S1": S12_GRID})
    np.testing.assert_array_equal(read_zarr(tmp_path / "w.zarr")["S1"].values, want)
    store = TiledZarr(tmp_path / "t.zarr", {"c": 2, "y": 8, "x": 20}, 16, {"S1": S12_GRID})
    for y0 in (0, 8):
        store.write(ds.isel(y=slice(y0, y0 + 8)).assign_coords(y=np.arange(y0, y0 + 8)))
    store.finish()
    np.testing.assert_array_equal(xr.open_zarr(tmp_path / "t.zarr")["S1"].values, want)


def test_dolp_and_aolp_grids_follow_the_noise_of_the_polarized_part():
    """DoLP within 9.8e-4 everywhere; AoLP's step follows (90/pi) s(S0) / (DoLP S0): fine
    where the light is strongly polarized, coarse (<= 16 deg) where the angle is noise."""
    from spectropol.io.zarrio import AOLP_GRID, DOLP_GRID

    rng = np.random.default_rng(6)
    s0 = rng.uniform(0.002, 1.2, 100_000).astype(np.float32)
    dolp = rng.uniform(0, 1, s0.size).astype(np.float32)
    aolp = rng.uniform(-90, 90, s0.size).astype(np.float32)
    d = DOLP_GRID.round(dolp, s0)
    assert np.abs(d - dolp).max() <= 2.0**-10
    a = AOLP_GRID.round(aolp, s0, dolp)
    noise = AOLP_GRID.noise
    step = noise.steps(aolp, s0, dolp)
    err = np.abs(a - aolp)
    err = np.minimum(err, 180 - err)  # an angle: the error is mod 180 deg
    assert (err <= step / 2).all() and step.max() <= 16
    assert ((a >= -90) & (a < 90)).all()  # still in the AoLP interval [-90, 90)
    sigma = noise.sigma(aolp, s0, dolp)
    assert (step / np.sqrt(12) <= 0.25 * sigma * (1 + 1e-6)).all()
    strong = (dolp > 0.5) & (s0 > 1)
    weak = dolp * s0 < 1e-3
    assert err[strong].max() < 0.05  # degrees: a polarized surface keeps its angle
    assert np.median(step[weak]) >= 2  # the angle of nearly unpolarized light is noise
    with pytest.raises(ValueError, match="DoLP"):
        AOLP_GRID.round(aolp, s0)


def test_in_place_write_stores_the_same_values_without_a_second_cube(tmp_path):
    """write_zarr(in_place=True): the same stored values as a copying write, rounded in the
    caller's own buffers (no second cube), except a reference variable, kept as computed."""
    from spectropol.io.zarrio import S0_GRID, S12_GRID

    rng = np.random.default_rng(7)
    s0 = rng.uniform(0, 1.5, (2, 16, 20)).astype(np.float32)
    s1 = (s0 * rng.uniform(-0.3, 0.3, s0.shape)).astype(np.float32)
    r = rng.uniform(0, 1, (2, 16, 20)).astype(np.float32)
    precision = {"S0": S0_GRID, "S1": S12_GRID, "r": REFLECTANCE}

    def dataset() -> xr.Dataset:
        dims = ("c", "y", "x")
        return xr.Dataset({"S0": (dims, s0.copy()), "S1": (dims, s1.copy()), "r": (dims, r.copy())})

    write_zarr(dataset(), tmp_path / "copy.zarr", precision=precision)
    ds = dataset()
    buffers = {v: ds[v].values for v in ds.data_vars}
    write_zarr(ds, tmp_path / "own.zarr", precision=precision, in_place=True)
    copied, owned = read_zarr(tmp_path / "copy.zarr"), read_zarr(tmp_path / "own.zarr")
    for var in ("S0", "S1", "r"):
        np.testing.assert_array_equal(owned[var].values, copied[var].values)
    # S1 and r were rounded in the caller's arrays; S0 (S1's reference) kept as computed
    np.testing.assert_array_equal(buffers["S1"], copied["S1"].values)
    np.testing.assert_array_equal(buffers["r"], copied["r"].values)
    assert not np.array_equal(buffers["r"], r)
    np.testing.assert_array_equal(buffers["S0"], s0)
    # the copying write leaves the caller's values as computed
    ds2 = dataset()
    write_zarr(ds2, tmp_path / "again.zarr", precision=precision)
    np.testing.assert_array_equal(ds2["r"].values, r)
