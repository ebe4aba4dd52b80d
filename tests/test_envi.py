"""ENVI export of reflectance cubes, read back with Spectral Python."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import spectral

from spectropol.core.constants import WAVELENGTHS_NM
from spectropol.core.errors import InputError
from spectropol.io.envi import export_reflectance
from spectropol.products import open_reflectance

from .product_helpers import add_optional_variables, make_products


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_products(tmp_path_factory.mktemp("envi"), "tiny", shape=(37, 29))


def _spy(hdr):
    img = spectral.open_image(str(hdr))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SPy warns that the NaN (invalid) pixels exist
        return img, np.asarray(img.load())


def test_spy_reads_values_and_wavelengths(scene, tmp_path):
    hdrs = export_reflectance(scene / "reflectance.zarr", tmp_path, "tiny", tile_rows=8)
    # products carry the three sources (r, r' and the separation's r_d): one file pair each
    assert [h.name for h in hdrs] == ["tiny_r.hdr", "tiny_r_prime.hdr", "tiny_r_d.hdr"]
    store = open_reflectance(scene)  # I stored, U and D = M x stokes.zarr
    for hdr, src in zip(hdrs, ("I", "U", "D"), strict=True):
        img, cube = _spy(hdr)
        assert img.shape == (37, 29, 36)
        assert img.bands.centers == [float(w) for w in WAVELENGTHS_NM]
        assert img.bands.band_unit == "Nanometers"
        assert img.metadata["interleave"] == "bsq" and img.metadata["byte order"] == "0"
        assert cube.dtype == np.float32
        want = store.sel(source=src).transpose("y", "x", "wavelength").values
        np.testing.assert_array_equal(cube, want.astype(np.float32))  # NaN where invalid
        assert np.isnan(cube[2:5, 3:7]).all() and np.isfinite(cube[10:]).all()
        assert hdr.with_suffix(".img").stat().st_size == 37 * 29 * 36 * 4


def test_separation_source_is_exported_too(scene, tmp_path):
    add_optional_variables(scene)
    hdrs = export_reflectance(scene / "reflectance.zarr", tmp_path, "tiny", sources=["D"])
    _, cube = _spy(hdrs[0])
    want = open_reflectance(scene).sel(source="D")
    np.testing.assert_array_equal(cube, want.transpose("y", "x", "wavelength").values)
    with pytest.raises(InputError, match="sources \\['Q'\\] are neither stored nor derivable"):
        export_reflectance(scene / "reflectance.zarr", tmp_path, "tiny", sources=["Q"])
