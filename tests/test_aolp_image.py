"""aolp.png fades AoLP by DoLP: hue = AoLP, brightness = DoLP (issue 17)."""

from __future__ import annotations

import numpy as np

from spectropol.products.images import AOLP_DOLP_FULL, aolp_dolp_colours, aolp_image


def test_brightness_follows_dolp_and_hue_follows_aolp():
    aolp = np.array([[-90.0, 90.0, 0.0, 45.0, 30.0, np.nan]], np.float32)
    dolp = np.array([[AOLP_DOLP_FULL, AOLP_DOLP_FULL, 1.0, AOLP_DOLP_FULL / 2, 0.0, 0.5]])
    rgb = aolp_dolp_colours(aolp, dolp).astype(int)
    np.testing.assert_array_equal(rgb[0, 0], rgb[0, 1])  # -90 and 90 deg: one angle, one colour
    assert rgb[0, 0].max() == 255 and rgb[0, 2].max() == 255  # full DoLP: full brightness
    assert abs(rgb[0, 3].max() - 128) <= 1  # half the full-scale DoLP: half brightness
    assert rgb[0, 4].max() == 0 and rgb[0, 5].max() == 0  # unpolarized / undefined: black
    np.testing.assert_array_equal(rgb[0, 0], [255, 0, 0])  # -90 deg: red (hue 0)
    assert rgb[0, 2][2] == 255 and rgb[0, 2][0] == 0  # 0 deg: half-way round the hue circle


def test_image_has_a_legend_below():
    aolp = np.zeros((40, 200), np.float32)
    img = aolp_image(aolp, np.full_like(aolp, 0.2))
    assert img.shape[1] == 200 and img.shape[0] > 40 and img.dtype == np.uint8
    legend = img[40:]
    assert (legend == 255).all(axis=-1).mean() > 0.3  # white strip with a key and labels
    saturated = (legend.max(-1).astype(int) - legend.min(-1)) > 200
    assert saturated.any()  # the hue key is drawn
