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
