"""Colour recipes against colour-science and hand-computed values."""

import colour
import numpy as np
import pytest

from spectropol import colour as sc
from spectropol.core.constants import WAVELENGTHS_NM

from .conftest import PUBLISHED

CMF_CSV = PUBLISHED / "Misc" / "ciexyz31.csv"
needs_shared = pytest.mark.skipif(not CMF_CSV.is_file(), reason=f"{CMF_CSV} is absent")


def test_standard_perfect_white_and_grey():
    recipe = sc.standard_recipe("D65")
    r = np.ones((36, 2, 2))
    xyz = np.tensordot(recipe.weights.T, r, axes=1)
    assert xyz[1, 0, 0] == pytest.approx(1.0)  # exposure by the reference white: Y = 1
    np.testing.assert_array_equal(recipe.to_srgb8(xyz), 255)
    # 18 % grey: linear 0.18 -> sRGB 1.055 * 0.18^(1/2.4) - 0.055 = 0.4614 -> 118
    np.testing.assert_array_equal(recipe.to_srgb8(0.18 * xyz), 118)


def test_standard_weights_match_colour_science_integration():
    rng = np.random.default_rng(0)
    r = rng.random(36)
    sd = colour.SpectralDistribution(dict(zip(WAVELENGTHS_NM.tolist(), r, strict=True)))
    cmfs = colour.MSDS_CMFS[sc.OBSERVER].copy().align(colour.SpectralShape(380, 730, 10))
    ill = colour.SDS_ILLUMINANTS["A"].copy().align(colour.SpectralShape(380, 730, 10))
    expected = colour.sd_to_XYZ(sd, cmfs, ill, method="Integration") / 100
    recipe = sc.standard_recipe("A")
    np.testing.assert_allclose(recipe.weights.T @ r, expected, rtol=1e-10)


@pytest.mark.parametrize("illuminant", ["D65", "A", "E"])
def test_standard_matrix_is_xyz_to_srgb_with_bradford(illuminant):
    recipe = sc.standard_recipe(illuminant)
    white = recipe.weights.sum(axis=0)
    xyz = np.array([[0.2, 0.3, 0.4], [0.5, 0.45, 0.1]])
    expected = colour.XYZ_to_sRGB(
        xyz,
        illuminant=colour.XYZ_to_xy(white),
        chromatic_adaptation_transform="Bradford",
        apply_cctf_encoding=False,
    )
    np.testing.assert_allclose(xyz @ recipe.to_rgb.T, expected, rtol=1e-9)


def test_unknown_illuminant():
    with pytest.raises(ValueError, match="illuminant"):
        sc.standard_recipe("D66")


def test_encode_srgb8_within_one_step_and_nan_black():
    x = np.linspace(-0.1, 1.2, 20001, dtype=np.float32)
    exact = np.round(255 * colour.models.eotf_inverse_sRGB(np.clip(x, 0, 1).astype(np.float64)))
    got = sc.encode_srgb8(x).astype(int)
    assert np.abs(got - exact).max() <= 1
    assert np.mean(got == exact) > 0.999
    assert sc.encode_srgb8(np.array([np.nan, 0.0, 1.0, 5.0])).tolist() == [0, 0, 255, 255]


def test_published_recipe_structure():
    table = np.column_stack([np.arange(360, 831, 5), np.tile([[0.1, 0.2, 0.3]], (95, 1))])
    recipe = sc.published_recipe(table)
    # C * 100 / sum(C_y): 36 rows of 0.2 -> Y weight 100/36 each
    np.testing.assert_allclose(recipe.weights[:, 1], 100 / 36)
    assert recipe.gain == 2.0 and recipe.normalise_by_max
    # E white (1, 1, 1) goes to sRGB (1, 1, 1) after Bradford E -> D65 (4-decimal IEC matrix)
    np.testing.assert_allclose(recipe.to_rgb @ np.ones(3), 1.0, atol=2e-4)
    xyz = np.full((3, 1, 1), 4.0)
    # scale = image max 4 -> XYZ (1,1,1) -> linear 1 * gain 2 -> clipped -> 255
    assert recipe.scale(xyz) == 4.0
    np.testing.assert_array_equal(recipe.to_srgb8(xyz), 255)
    with pytest.raises(ValueError, match="lacks wavelengths"):
        sc.published_cmfs(table[::3])
    with pytest.raises(ValueError, match="no positive colour"):
        recipe.scale(np.zeros((3, 2, 2)))


@needs_shared
def test_published_cmfs_are_every_other_row_from_380():
    table = np.loadtxt(CMF_CSV, delimiter=",")
    c = sc.published_cmfs(table)
    start = int(np.flatnonzero(table[:, 0] == 380)[0])
    np.testing.assert_array_equal(c, table[start : start + 71 : 2, 1:])
    # the database's table is the CIE 1931 2-degree observer that colour-science ships
    np.testing.assert_allclose(c, sc.cmfs(), atol=1e-9)


def test_to_srgb8_over_many_blocks_and_image_maximum():
    """Blocked encoding = the per-pixel recipe (float64, exact OETF) within one 8-bit step,
    across block edges; the published scale is the finite maximum (NaN / inf ignored)."""
    rng = np.random.default_rng(5)
    h, w = 37, sc.ENCODE_PIXELS // 16 + 3  # several blocks and a short last one
    xyz = rng.uniform(-0.05, 1.1, (3, h, w)).astype(np.float32)
    xyz[:, 3, 7] = np.nan
    recipe = sc.standard_recipe("D65")
    got = recipe.to_srgb8(xyz)
    lin = np.einsum("ij,jyx->yxi", recipe.to_rgb, xyz.astype(np.float64))
    exact = np.round(255 * colour.models.eotf_inverse_sRGB(np.clip(np.nan_to_num(lin), 0, 1)))
    assert got.shape == (h, w, 3) and got.dtype == np.uint8
    assert np.abs(got.astype(int) - exact).max() <= 1
    assert (got[3, 7] == 0).all()
    published = sc.published_recipe(np.column_stack([WAVELENGTHS_NM, sc.cmfs()]))
    xyz[0, 0, 0] = np.inf
    assert published.scale(xyz) == float(np.nanmax(np.where(np.isinf(xyz), np.nan, xyz)))
