"""What the HTML report (``snakemake --report``) shows: thumbnails and a metrics table per stage.

The report embeds every file marked ``report()``; full-size figures of a 28-scene database made it
about 400 MB, so the report rules embed JPEG thumbnails instead (:func:`write_thumbnail`, at most
``THUMBNAIL_PX`` px wide) while the full-size PNGs stay in ``results/``.  The metrics page
(:func:`metrics_html`) gathers the numbers of each stage: the stereo reprojection RMS against
``stereo.max_rms_px``, the spectral metrics of ``metrics.csv``, and per scene the coverage and
the fusion label shares (:func:`spectropol.tools.inventory.scene_coverage`).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from ..core.errors import InputError
from ..io.atomic import atomic_path, write_text
from .inventory import calibration_summary, scene_coverage

THUMBNAIL_PX: int = 640
"""Largest thumbnail width (px): the report's panel width; scene images of small and full-size
sessions alike are shrunk to it, so the report grows by the same amount per scene."""
JPEG_QUALITY: int = 85
"""JPEG quality of the thumbnails (0..100)."""


def write_thumbnail(
    png: str | Path, out: str | Path, max_px: int = THUMBNAIL_PX, quality: int = JPEG_QUALITY
) -> tuple[int, int]:
    """Write a JPEG thumbnail of an image, at most ``max_px`` wide (never enlarged).

    Parameters
    ----------
    png
        The full-size image (any format OpenCV reads; alpha is dropped).
    out
        The thumbnail (``.jpg``), written atomically.
    max_px
        Largest width (px); the aspect ratio is kept (area interpolation).
    quality
        JPEG quality 0..100.

    Returns
    -------
    tuple of int
        The thumbnail's (height, width) in px.
    """
    import cv2

    image = cv2.imread(str(png), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError("image is missing or unreadable", path=png, fix="rerun its rule")
    h, w = image.shape[:2]
    if w > max_px:
        h, w = max(1, round(h * max_px / w)), max_px
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV encodes any 8-bit BGR image
        raise RuntimeError(f"JPEG encoding of {png} failed")
    with atomic_path(out) as tmp:
        Path(tmp).write_bytes(data.tobytes())
    return h, w


def _table(header: list[str], rows: list[list[Any]]) -> str:
    def cell(value: Any) -> str:
        if isinstance(value, float):
            return f"{value:.4g}"
        return html.escape(str(value))

    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def metrics_tables(results: str | Path, scenes: list[str]) -> dict[str, str]:
    """HTML tables of a build's numbers, by stage (``stereo``, ``spectral``, ``scenes``).

    Parameters
    ----------
    results
        The results folder.
    scenes
        The scenes whose products enter the coverage table.

    Returns
    -------
    dict
        Stage -> HTML table; a stage whose files are absent (published mode: no calibration)
        is left out.
    """
    root = Path(results)
    calib = calibration_summary(root)
    out: dict[str, str] = {}
    if "stereo" in calib:
        st = calib["stereo"]
        keys = ("rms_px", "max_rms_px", "status", "baseline_mm", "views_used", "views_skipped")
        header = ["RMS (px)", "threshold stereo.max_rms_px (px)", "status", "baseline (mm)"]
        out["stereo"] = _table([*header, "views used", "views skipped"], [[st[k] for k in keys]])
    if "spectral_metrics" in calib:
        records = calib["spectral_metrics"]
        header = list(records[0]) if records else []
        out["spectral"] = _table(header, [[r[k] for k in header] for r in records])
    rows = []
    for scene in scenes:
        stokes = root / "products" / scene / "stokes.zarr"
        if not stokes.is_dir():
            continue
        cov = scene_coverage(stokes)
        shares = cov["fusion_fraction"]
        rows.append(
            [scene, f"{cov['shape'][0]} x {cov['shape'][1]}", 100 * cov["coverage"]]
            + [100 * shares.get(label, 0.0) for label in cov["labels"]]
        )
        labels = cov["labels"]
    if rows:
        out["scenes"] = _table(
            ["scene", "pixels (rows x columns)", "coverage (%)", *[f"{x} (%)" for x in labels]],
            rows,
        )
    return out


STAGE_TITLES = {
    "stereo": "Stereo calibration: reprojection RMS",
    "spectral": "Spectral calibration: metrics per chart and method (metrics.csv)",
    "scenes": "Scenes: coverage and fusion labels",
}
STAGE_NOTES = {
    "stereo": "status 'above' means the RMS exceeds stereo.max_rms_px (config; default 0.5 px).",
    "spectral": "RMSE of reflectance (0..1) and CIEDE2000 under D65, per chart and estimator.",
    "scenes": "coverage: share of the pixels not labelled 'outside' (seen by both cameras) "
    "where the products have values (Stokes S0 finite in every channel); the "
    "label shares are of all pixels.",
}


def metrics_html(results: str | Path, scenes: list[str]) -> str:
    """The report's metrics page: one titled table per stage (:func:`metrics_tables`)."""
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>spectropol metrics</title>",
        "<style>body{font-family:sans-serif}table{border-collapse:collapse;margin-bottom:1em}"
        "td,th{border:1px solid #999;padding:2px 8px;text-align:right}</style></head><body>",
    ]
    for stage, table in metrics_tables(results, scenes).items():
        parts += [f"<h3>{html.escape(STAGE_TITLES[stage])}</h3>", table]
        parts.append(f"<p>{html.escape(STAGE_NOTES[stage])}</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_metrics_html(results: str | Path, scenes: list[str], out: str | Path) -> None:
    """Write :func:`metrics_html` atomically to ``out``."""
    write_text(out, metrics_html(results, scenes))
