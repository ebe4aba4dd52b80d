"""The HTML report's parts (issue 17 item 7): JPEG thumbnails instead of full-size figures, the
metrics page per stage, and captions that promise only what is drawn."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from spectropol.core.errors import InputError
from spectropol.tools.report import THUMBNAIL_PX, metrics_html, metrics_tables, write_thumbnail

from .product_helpers import make_products

REPO = Path(__file__).resolve().parents[1]


def test_thumbnail_is_a_smaller_jpeg_of_the_same_picture(tmp_path):
    rng = np.random.default_rng(0)
    big = np.zeros((1200, 1600, 3), np.uint8)
    big[:, :800] = (30, 200, 90)  # left half one colour, right half noise
    big[:, 800:] = rng.integers(0, 255, (1200, 800, 3), dtype=np.uint8)
    src = tmp_path / "big.png"
    cv2.imwrite(str(src), big)
    h, w = write_thumbnail(src, tmp_path / "thumbs" / "big.jpg")
    thumb = cv2.imread(str(tmp_path / "thumbs" / "big.jpg"))
    assert (h, w) == thumb.shape[:2] == (480, THUMBNAIL_PX)  # aspect 3:4 kept
    assert np.abs(thumb[:, : w // 2 - 4].astype(int) - (30, 200, 90)).max() <= 6
    assert (tmp_path / "thumbs" / "big.jpg").stat().st_size < src.stat().st_size / 4
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), big[:100, :200])
    assert write_thumbnail(small, tmp_path / "small.jpg") == (100, 200)  # never enlarged
    with pytest.raises(InputError, match="image is missing or unreadable"):
        write_thumbnail(tmp_path / "nothing.png", tmp_path / "x.jpg")


def _results(tmp_path: Path, rms: float) -> Path:
    results = tmp_path / "results"
    make_products(results, "tiny")
    (results / "calibration" / "spectral").mkdir(parents=True)
    stereo = {"rms": rms, "max_rms_px": 0.5, "baseline_mm": 80.0, "views_used": ["v0"] * 12}
    (results / "calibration" / "stereo.json").write_text(json.dumps(stereo))
    rows = [
        ("test", "wiener", 6, "patch", "A1", 0.5, 0.9, 0.9, 9.0),
        ("test", "wiener", 6, "aggregate", "mean", 0.0312, 0.99, 0.98, 0.61),
    ]
    cols = ["evaluation", "method", "channels", "kind", "patch", "rmse", "gfc", "gfc_cosine",
            "de2000"]  # fmt: skip
    pd.DataFrame(rows, columns=cols).to_csv(results / "calibration/spectral/metrics.csv")
    return results


def test_metrics_page_has_one_table_per_stage_with_the_build_numbers(tmp_path):
    results = _results(tmp_path, rms=0.7)
    tables = metrics_tables(results, ["tiny"])
    assert set(tables) == {"stereo", "spectral", "scenes"}
    cells = re.findall(r"<td>(.*?)</td>", tables["stereo"])
    assert cells == ["0.7", "0.5", "above", "80", "12", "0"]
    spectral = re.findall(r"<td>(.*?)</td>", tables["spectral"])
    assert "0.0312" in spectral and "9" not in spectral  # aggregates only, not every patch
    scene = re.findall(r"<td>(.*?)</td>", tables["scenes"])
    assert scene[:3] == ["tiny", "40 x 56", "100"]
    page = metrics_html(results, ["tiny"])
    assert page.count("<table>") == 3 and "Stereo calibration" in page
    published = tmp_path / "published"
    make_products(published, "tiny")
    assert set(metrics_tables(published, ["tiny", "absent"])) == {"scenes"}


def _rule_outputs(rule: str) -> str:
    text = (REPO / "workflow" / "rules" / "spectral.smk").read_text()
    return text.split(f"rule {rule}:", 1)[1].split("\nrule ", 1)[0]


def test_spectral_caption_names_only_figures_that_are_drawn_and_shown():
    caption = (REPO / "workflow" / "report" / "spectral.rst").read_text()
    report_rules = (REPO / "workflow" / "rules" / "report.smk").read_text()
    shown = re.search(r"SPECTRAL_FIGURES = \((.*?)\)", report_rules, re.S).group(1)
    shown_names = re.findall(r'"(\w+)"', shown)
    drawn = _rule_outputs("spectral_evaluation")
    named = set(re.findall(r"``(\w+)``", caption)) - {"reflectance_std"}
    assert named == set(shown_names), named
    for name in shown_names:
        assert f"{{SPECTRAL}}/{name}.png" in drawn, name
