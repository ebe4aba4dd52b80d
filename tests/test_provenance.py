"""Product stores carry their provenance (issue 17): opened with xr.open_zarr they show the
package version, git revision, checksums of M.csv and stereo.json, crop origin, Conventions,
CF flags on masks and units on coordinates."""

from __future__ import annotations

import hashlib
import re

import numpy as np
import xarray as xr
import zarr

import spectropol
from spectropol import products
from spectropol.io.provenance import provenance_attrs
from tests.test_products import _write_cube, _write_matrix


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_provenance_attrs_checksum_the_files(tmp_path):
    f = tmp_path / "stereo.json"
    f.write_text('{"rms": 0.1}\n')
    attrs = provenance_attrs({"stereo.json": f, "absent": None}, {"a": 1}, crop_origin=(3, 4))
    assert attrs["sha256_stereo.json"] == _sha(f) and "sha256_absent" not in attrs
    assert attrs["crop_origin"] == [3, 4] and attrs["Conventions"] == "CF-1.10"
    assert attrs["spectropol_version"] == spectropol.__version__
    assert re.fullmatch(r"[0-9a-f]{40}|unknown", attrs["git_revision"])
    assert len(attrs["config_sha256"]) == 64


def test_scene_stores_show_their_provenance(tmp_path):
    rng = np.random.default_rng(3)
    h, w = 20, 64
    intensity = (0.1 + 0.5 * rng.random((6, 4, h, w))).astype(np.float32)
    cube = tmp_path / "scene.zarr"
    _write_cube(cube, intensity, np.ones((h, w), bool))
    stereo_sha = "ab" * 32
    attrs = {"crop_origin": [7, 9], "sha256_stereo.json": stereo_sha}  # as fuse_capture writes
    zarr.open_group(cube, mode="r+").attrs.update(attrs)
    _write_matrix(tmp_path / "M.csv", 0.1 + 0.3 * rng.random((36, 6)))
    out = products.product_paths("scene", tmp_path / "products")
    inputs = {"cube": str(cube), "matrix": str(tmp_path / "M.csv")}
    products.build_scene_products(inputs, out, {}, "synthetic", "scene")
    for key in ("stokes", "reflectance"):
        with xr.open_zarr(out[key]) as ds:
            assert ds.attrs["Conventions"] == "CF-1.10"
            assert ds.attrs["spectropol_version"] == spectropol.__version__
            assert re.fullmatch(r"[0-9a-f]{40}|unknown", ds.attrs["git_revision"])
            assert ds.attrs["sha256_M.csv"] == _sha(tmp_path / "M.csv")
            assert ds.attrs["sha256_stereo.json"] == stereo_sha
            assert list(ds.attrs["crop_origin"]) == [7, 9]
            for name in ("y", "x"):
                assert ds[name].attrs["units"] == "px"
    with xr.open_zarr(out["stokes"]) as ds:
        for mask in ("valid", "defined"):
            assert list(ds[mask].attrs["flag_values"]) == [0, 1]
            assert ds[mask].attrs["flag_meanings"].split()[1] == mask
    with xr.open_zarr(out["reflectance"]) as ds:
        assert ds["wavelength"].attrs["units"] == "nm"
