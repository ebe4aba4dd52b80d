"""The self-contained viewer page of one scene: HTML + inline script + embedded data.

The page (``viewer.html`` and ``viewer.js`` beside this module) needs no server and no network:
layer images are PNG data URIs and the per-pixel data is base64 inside a JSON script element.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from ..io.atomic import write_text
from .data import MAX_DATA_BYTES, MAX_DISPLAY_PX, ViewerData, viewer_data

MAX_PAGE_BYTES: int = 25 * 2**20
"""Upper bound of a page's size (bytes): the data budget keeps pages well below it."""


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _note(data: ViewerData) -> str:
    meta = data.meta
    h, w = meta["shape"]
    dh, dw = meta["display_shape"]
    rows, cols = meta["data_rows"][2], meta["data_cols"][2]
    step = meta["step"]
    every = "every pixel" if step == 1 else f"1 pixel in {step} along rows and columns"
    parts = [
        f"products {w} x {h} px; layers shown at {dw} x {dh} px",
        f"spectra and Stokes values of {every} ({cols} x {rows} samples, float16;"
        " the zarr stores hold every pixel at float32)",
        "hover: live spectrum; click: pixel A; shift-click: pixel B",
    ]
    if meta.get("uncertainty") is None:
        parts.append("no reflectance uncertainty in this build")
    return "; ".join(parts)


def render_page(data: ViewerData) -> str:
    """HTML text of the page of ``data`` (``viewer_data``).

    The page template with the scene name, a note on the grids, the viewer script and the
    JSON payload (``ViewerData.payload``) inlined; ``</`` in the payload is escaped so the
    script element cannot close early.

    Parameters
    ----------
    data : ViewerData
        What the page embeds; ``meta`` needs ``scene``, ``shape``, ``display_shape``,
        ``data_rows``, ``data_cols`` and ``step``.

    Returns
    -------
    str
        A self-contained HTML document.

    Raises
    ------
    ValueError
        If the payload holds NaN or infinity (not JSON).
    """
    payload = json.dumps(data.payload(), separators=(",", ":"), allow_nan=False)
    payload = payload.replace("</", "<\\/")  # never close the script element early
    html = _asset("viewer.html")
    for key, value in (
        ("@@SCENE@@", _escape(data.meta["scene"])),
        ("@@NOTE@@", _escape(_note(data))),
        ("@@SCRIPT@@", _asset("viewer.js")),
        ("@@DATA@@", payload),
    ):
        html = html.replace(key, value)
    return html


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def build_viewer(
    products_dir: str | Path,
    out_path: str | Path,
    scene: str | None = None,
    max_display_px: int = MAX_DISPLAY_PX,
    max_data_bytes: int = MAX_DATA_BYTES,
) -> dict[str, int]:
    """Write the viewer page of the products in ``products_dir`` to ``out_path`` (atomically).

    Parameters
    ----------
    products_dir
        ``results/products/<scene>``.
    out_path
        The page, e.g. ``results/products/<scene>/viewer.html``.
    scene
        Name shown in the page (default: the folder name).
    max_display_px, max_data_bytes
        Layer image size (px, longest side) and per-pixel data budget (bytes); see
        ``spectropol.viewer.data``.

    Returns
    -------
    dict
        ``bytes`` (page size), ``step`` (data grid step, px), ``display_px`` (longest side).
    """
    folder = Path(products_dir)
    data = viewer_data(folder, scene or folder.name, max_display_px, max_data_bytes)
    html = render_page(data)
    size = len(html.encode("utf-8"))
    if size > MAX_PAGE_BYTES:
        raise ValueError(f"viewer page would be {size} bytes > {MAX_PAGE_BYTES}; lower the budget")
    write_text(out_path, html)
    return {"bytes": size, "step": data.meta["step"], "display_px": max(data.meta["display_shape"])}
