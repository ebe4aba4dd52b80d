"""Release folder pieces: published-layout export, catalog and provenance."""

from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.io
import tifffile
import xarray as xr

from spectropol.core.constants import ANGLES_DEG, CHANNELS, WAVELENGTHS_NM
from spectropol.io import write_png, write_zarr
from spectropol.publish import (
    cmf_table,
    config_hash,
    export_published_layout,
    provenance,
    sha256_array,
    sha256_lazy,
    write_catalog,
)


def _fused(path, rng, shape=(6, 8)):
    intensity = rng.random((6, 4, *shape), dtype=np.float32)
    valid = np.ones(shape, bool)
    valid[0, 0] = False  # a pixel the flat-fields mask: it keeps its fused value
    intensity[:, :, 0, 1] = np.nan  # a pixel outside the right camera's view: no value
    ds = xr.Dataset(
        {"intensity": (("channel", "angle", "y", "x"), intensity), "valid": (("y", "x"), valid)},
        coords={"channel": list(CHANNELS), "angle": list(ANGLES_DEG)},
    )
    write_zarr(ds, path)
    return intensity, valid


def test_export_published_layout(tmp_path):
    rng = np.random.default_rng(1)
    intensity, valid = _fused(tmp_path / "s1.zarr", rng)
    m = xr.DataArray(
        rng.random((36, 6)),
        dims=("wavelength", "channel"),
        coords={"wavelength": WAVELENGTHS_NM, "channel": list(CHANNELS)},
    )
    export_published_layout({"s1": tmp_path / "s1.zarr"}, m, "y", tmp_path / "pub")
    pages = tifffile.imread(tmp_path / "pub" / "Data" / "y_s1.tif")
    assert pages.shape == (4, 6, 8, 3) and pages.dtype == np.float32
    # page k holds angle k; channel c holds the y camera's colour c; pixels without a value are 0
    np.testing.assert_array_equal(pages[2, 1:, :, 0], intensity[3, 2, 1:, :])
    np.testing.assert_array_equal(pages[1, 3, 4], intensity[3:, 1, 3, 4])
    assert (pages[:, 0, 1] == 0).all()
    np.testing.assert_array_equal(pages[:, 0, 0], intensity[3:, :, 0, 0].T)
    bg = tifffile.imread(tmp_path / "pub" / "Data" / "bg_s1.tif")
    np.testing.assert_array_equal(bg[0, 2, 2], intensity[:3, 0, 2, 2])
    mat = scipy.io.loadmat(tmp_path / "pub" / "Misc" / "M_s.mat")["M_s"]
    np.testing.assert_allclose(mat, m.values)
    norm = scipy.io.loadmat(tmp_path / "pub" / "Misc" / "norm_factors.mat")["norm_factors"]
    assert norm.shape == (1, 6) and (norm == 1).all()
    cmf = np.loadtxt(tmp_path / "pub" / "Misc" / "ciexyz31.csv", delimiter=",")
    assert cmf.shape == (95, 4) and cmf[0, 0] == 360 and cmf[-1, 0] == 830
    np.testing.assert_allclose(cmf[np.where(cmf[:, 0] == 555)[0][0], 2], 1.0, atol=1e-4)


def test_cmf_table_matches_published(published_misc):
    ours = cmf_table()
    theirs = np.loadtxt(published_misc / "ciexyz31.csv", delimiter=",")
    np.testing.assert_array_equal(ours[:, 0], theirs[:, 0])
    np.testing.assert_allclose(ours[:, 1:], theirs[:, 1:], atol=2e-4)


def test_catalog_hashes_values(tmp_path):
    """The sha256 of the decoded values, also for a 4-D variable hashed plane by plane."""
    rng = np.random.default_rng(2)
    scene = tmp_path / "products" / "s1"
    da = xr.DataArray(rng.random((2, 3), dtype=np.float32), dims=("y", "x"), name="S0")
    write_zarr(da, scene / "stokes.zarr")
    cube = xr.DataArray(
        rng.random((2, 3, 5, 4), dtype=np.float32), dims=("source", "wavelength", "y", "x")
    )
    cube.values[1, 2, 3, 1] = np.nan
    write_zarr(cube.to_dataset(name="reflectance"), scene / "reflectance.zarr")
    write_png(scene / "srgb.png", np.zeros((3, 4, 3), np.uint8))
    table = write_catalog(tmp_path, ["s1"])
    again = pd.read_csv(tmp_path / "catalog.csv")
    assert list(again["product"]) == ["reflectance/reflectance", "srgb", "stokes/S0"]
    row = again.set_index("product").loc["stokes/S0"]
    assert row["shape"] == "2x3" and row["dtype"] == "float32"
    assert row["sha256"] == sha256_array(da.values)
    row = again.set_index("product").loc["reflectance/reflectance"]
    assert row["shape"] == "2x3x5x4" and row["sha256"] == sha256_array(cube.values)
    for budget in (4, 80, 500, 10**6):  # planes, blocks of planes, slabs, the whole array
        assert sha256_lazy(cube, budget) == sha256_array(cube.values)
    assert table.loc[table["product"] == "srgb", "shape"].item() == "3x4x3"


def test_provenance(repo):
    prov = provenance({"b": 1, "a": 2}, repo)
    assert prov["config_sha256"] == config_hash({"a": 2, "b": 1})
    assert prov["version"] and prov["date_utc"].endswith("Z")
    import numpy
    import xarray

    deps = prov["dependencies"]  # every runtime dependency, at its installed version
    assert deps["numpy"] == numpy.__version__ and deps["xarray"] == xarray.__version__
    assert {"snakemake", "zarr", "colour-science", "pygments"} <= set(deps)


def test_catalog_lists_envi_files_and_other_files_when_present(tmp_path):
    import hashlib

    from spectropol.io.envi import export_reflectance

    from .product_helpers import make_products

    folder = make_products(tmp_path, "tiny", shape=(20, 24))
    (folder / "viewer.html").write_text("<html></html>\n")
    without = write_catalog(tmp_path, ["tiny"])
    assert not without["product"].str.startswith("envi").any()
    assert without.set_index("product").loc["viewer", "path"] == "products/tiny/viewer.html"
    export_reflectance(folder / "reflectance.zarr", tmp_path / "envi", "tiny")
    table = write_catalog(tmp_path, ["tiny"]).set_index("product")
    labels = ("r", "r_prime", "r_d")
    for label in labels:
        row = table.loc[f"envi_{label}"]
        img = tmp_path / "envi" / f"tiny_{label}.img"
        assert row["path"] == f"envi/tiny_{label}.img"
        assert row["shape"] == "36x20x24" and row["dtype"] == "float32"
        assert row["sha256"] == hashlib.sha256(img.read_bytes()).hexdigest()
        header = tmp_path / "envi" / f"tiny_{label}.hdr"
        assert (
            table.loc[f"envi_{label}_header", "sha256"]
            == hashlib.sha256(header.read_bytes()).hexdigest()
        )
    assert len(table) == len(without) + 2 * len(labels)
