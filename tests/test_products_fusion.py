"""Products of fused cubes with a fusion label: defined exactly on the non-``outside`` pixels,
carrying the label, confidence and crop origin; previews mark outside / low-confidence pixels
(grey with a hatch; the preview montage also dims low-confidence pixels) and are never black
for want of data."""

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from spectropol import products
from spectropol.core.constants import ANGLES_DEG, CHANNELS
from spectropol.io import read_zarr, write_zarr
from spectropol.products.fusion import FUSION_FLAGS, OUTSIDE
from spectropol.products.images import HATCH_GREY, NO_VALUE_GREY, FusionMarks

from .test_products import _png, _write_matrix

H, W = 40, 48
CROP_ORIGIN = [7, 11]
GREYS = {(NO_VALUE_GREY,) * 3, (HATCH_GREY,) * 3}


def _labelled_scene():
    """A uniform scene (S0 = 0.5 per channel, unpolarized) with a known label map:
    columns 0-7 outside, a matched body, an interpolated block (confidence 0.4) and an occluded
    block (confidence 0.2); intensity garbage (0) outside; two flat-field-invalid pixels that
    the fused cube filled from neighbours (finite intensity)."""
    fusion = np.zeros((H, W), np.uint8)
    fusion[:, :8] = FUSION_FLAGS.index("outside")
    fusion[5:15, 20:30] = FUSION_FLAGS.index("interpolated")
    fusion[25:35, 30:44] = FUSION_FLAGS.index("occluded")
    confidence = np.full((H, W), 0.9, np.float32)
    confidence[fusion == 1] = 0.4
    confidence[fusion == 2] = 0.2
    confidence[fusion == OUTSIDE] = 0.0
    intensity = np.full((6, 4, H, W), 0.25, np.float32)
    intensity[:, :, :, :8] = 0.0  # a fused cube holds anything outside
    valid = fusion != OUTSIDE
    valid[20, 15] = valid[3, 40] = False  # flat-fields bad here; the cube has a stand-in value
    return intensity, valid, fusion, confidence


def _write_labelled(path: Path, intensity, valid, fusion=None, confidence=None, disparity=None):
    data = {
        "intensity": (("channel", "angle", "y", "x"), intensity),
        "valid": (("y", "x"), valid),
        "disparity": (("y", "x"), np.full(valid.shape, 30.0, np.float32)
                      if disparity is None else disparity),
    }  # fmt: skip
    if fusion is not None:
        data["fusion"] = (
            ("y", "x"),
            fusion,
            {
                "flag_values": list(range(len(FUSION_FLAGS))),
                "flag_meanings": " ".join(FUSION_FLAGS),
                "long_name": "fusion label",
            },
        )
        data["confidence"] = (("y", "x"), confidence, {"units": "1", "long_name": "confidence"})
    ds = xr.Dataset(
        data,
        coords={"channel": list(CHANNELS), "angle": list(ANGLES_DEG)},
        attrs={"crop_origin": CROP_ORIGIN, "method": "test"},
    )
    write_zarr(ds, path, chunks={"y": 16})


def _build(tmp_path, name="scene", **cube):
    _write_labelled(tmp_path / f"{name}.zarr", **cube)
    _write_matrix(tmp_path / "M.csv", np.full((36, 6), 1 / 6))
    out = products.product_paths(name, tmp_path / "products")
    inputs = {"cube": str(tmp_path / f"{name}.zarr"), "matrix": str(tmp_path / "M.csv")}
    summary = products.build_scene_products(inputs, out, {"tile_rows": 16}, "synthetic", name)
    return out, summary


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("labelled")
    intensity, valid, fusion, confidence = _labelled_scene()
    out, summary = _build(
        tmp, intensity=intensity, valid=valid, fusion=fusion, confidence=confidence
    )
    return out, summary, fusion, confidence, valid


def test_products_are_finite_exactly_on_the_non_outside_pixels(labelled):
    out, summary, fusion, _, _ = labelled
    inside = fusion != OUTSIDE
    st = read_zarr(out["stokes"])
    for var in ("S0", "S1", "S2", "U", "DoLP", "AoLP"):
        finite = np.isfinite(st[var].values)
        assert finite[:, inside].all() and not finite[:, ~inside].any(), var
    np.testing.assert_allclose(st["S0"].values[:, inside], 0.5, rtol=1e-6)  # half_sum of 4 x 0.25
    refl = read_zarr(out["reflectance"])["reflectance"].values
    finite = np.isfinite(refl)
    assert finite[:, :, inside].all() and not finite[:, :, ~inside].any()
    np.testing.assert_allclose(refl[:, :, inside], 0.5, rtol=1e-5)  # M = 1/6: r = mean S0 = 0.5
    assert summary["complete_share"] == 1.0


def test_products_carry_fusion_label_confidence_and_crop_origin(labelled):
    out, _, fusion, confidence, valid = labelled
    for key in ("stokes", "reflectance"):
        ds = read_zarr(out[key])
        np.testing.assert_array_equal(ds["fusion"].values, fusion, err_msg=key)
        assert ds["fusion"].dtype == np.uint8
        assert list(ds["fusion"].attrs["flag_values"]) == [0, 1, 2, 3]
        assert ds["fusion"].attrs["flag_meanings"] == "matched interpolated occluded outside"
        np.testing.assert_array_equal(ds["confidence"].values, confidence, err_msg=key)
        assert ds["confidence"].attrs["units"] == "1"
        assert list(ds.attrs["crop_origin"]) == CROP_ORIGIN, key
    st = read_zarr(out["stokes"])
    np.testing.assert_array_equal(st["valid"].values, valid)  # the flat-field meaning only
    assert np.isfinite(st["S0"].values[:, 20, 15]).all()  # flat-field-invalid, yet defined


def test_images_mark_outside_grey_hatched_and_keep_low_confidence_colours(labelled):
    """The stand-alone images (what users publish) mark only ``outside``; low-confidence
    pixels keep their colour (the preview montage and the viewer show the confidence)."""
    out, _, fusion, confidence, _ = labelled
    outside = fusion == OUTSIDE
    low = ~outside & (confidence < 0.5)
    assert low.any()
    for key in ("srgb", "srgb_unpolarized", "dolp", "aolp"):
        img = _png(out[key])[:H].astype(int)  # dolp / aolp: the image above the colour bar
        assert set(map(tuple, img[outside])) == GREYS, key  # grey and its hatch, both present
        if key != "aolp":  # aolp.png: black is DoLP 0 by its convention (hue x brightness key)
            assert not (img.sum(-1) == 0).any(), key  # nowhere black
        inside = img[~outside]
        assert (inside == inside[0]).all(), key  # a uniform scene: one colour, low or not


def test_cube_without_fusion_label_falls_back_to_valid_and_disparity(tmp_path):
    """An older cube (no fusion / confidence): matched where valid and the disparity is finite,
    else outside; confidence 1 / 0; products NaN exactly on the outside pixels."""
    intensity, _, _, _ = _labelled_scene()
    valid = np.ones((H, W), bool)
    valid[:, :8] = False
    disparity = np.full((H, W), 30.0, np.float32)
    disparity[30:, 40:] = np.nan
    out, summary = _build(tmp_path, intensity=intensity, valid=valid, disparity=disparity)
    inside = valid & np.isfinite(disparity)
    st = read_zarr(out["stokes"])
    np.testing.assert_array_equal(st["fusion"].values, np.where(inside, 0, 3))
    np.testing.assert_array_equal(st["confidence"].values, inside.astype(np.float32))
    finite = np.isfinite(st["S0"].values).all(axis=0)
    np.testing.assert_array_equal(finite, inside)
    assert list(st.attrs["crop_origin"]) == CROP_ORIGIN
    assert summary["complete_share"] == 1.0
    assert set(map(tuple, _png(out["srgb"])[~inside])) == GREYS


def test_marks_never_leave_outside_black_and_keep_other_pixels():
    black = np.zeros((16, 16, 3), np.uint8)
    fusion = np.zeros((16, 16), np.uint8)
    fusion[:, :4] = OUTSIDE
    confidence = np.ones((16, 16), np.float32)
    confidence[10:, 8:] = np.nan  # no confidence counts as low
    marks = FusionMarks.of(fusion, confidence)
    got = marks.apply(black)
    assert set(map(tuple, got[:, :4].reshape(-1, 3))) == GREYS
    assert marks.low[10:, 8:].all() and marks.low.sum() == 6 * 8
    np.testing.assert_array_equal(got[:10, 4:], 0)  # matched, confident: unchanged
    assert (got[10:, 8:] == 127).any() and (got[10:, 8:] == 0).any()  # light hatch, dimmed 0
    assert black.max() == 0  # the input is not modified
    grey = np.full((16, 16, 3), 100, np.uint8)
    dimmed = marks.apply(grey)[10:, 8:].reshape(-1, 3)
    assert {tuple(v) for v in dimmed} == {(60, 60, 60), (177, 177, 177)}  # x 0.6; (100+255)//2
    plain = marks.outside_only().apply(grey)
    np.testing.assert_array_equal(plain[:, 4:], 100)  # low confidence kept as it is
    assert set(map(tuple, plain[:, :4].reshape(-1, 3))) == GREYS


def test_disparity_figure_shows_every_label_in_its_colour(tmp_path):
    import cv2
    from matplotlib.colors import to_rgb

    from spectropol.stereo.figures import FUSION_COLOURS, disparity_figure

    _, _, fusion, confidence = _labelled_scene()
    disparity = np.where(fusion == OUTSIDE, np.nan, 30.0).astype(np.float32)
    path = tmp_path / "disparity.png"
    disparity_figure(disparity, fusion, confidence, path, FUSION_FLAGS, "scenes/x")
    img = cv2.imread(str(path))[..., ::-1].reshape(-1, 3)
    colours = {tuple(v) for v in np.unique(img, axis=0)}
    for name in FUSION_FLAGS:
        want = tuple(int(round(255 * c)) for c in to_rgb(FUSION_COLOURS[name]))
        assert want in colours, name  # each label's colour is drawn (map and legend)


def test_matrix_with_nan_is_a_clear_input_error():
    from spectropol.core.errors import InputError

    m = np.full((36, 6), 1 / 6)
    m[3, 2] = np.nan
    settings = products.ProductSettings(tile_rows=16)
    with pytest.raises(InputError, match="NaN/inf"):  # checked before the source is read
        next(products.iter_tiles(None, m, products.make_recipe(settings), settings))
