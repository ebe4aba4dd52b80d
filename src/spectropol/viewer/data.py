"""What a scene's viewer page embeds: image layers and per-pixel data on a sampled grid.

Two grids, both in the full-resolution product pixels of ``results/products/<scene>/``:

* the *display* grid: every layer image (sRGB, sRGB of U, DoLP, AoLP, S0 per channel, fusion
  confidence and label when the products carry them) resized (area average; nearest for AoLP
  and the label) so that its longer side is at most ``max_display_px``, halved while the PNGs
  exceed ``MAX_LAYER_BYTES``;
* the *data* grid: every ``step``-th pixel (rows and columns, starting at ``step // 2``), chosen
  as the smallest step that keeps the per-pixel arrays within ``max_data_bytes`` and the page
  near ``TARGET_PAGE_BYTES``. Its values are
  the product values of those exact pixels (no averaging), stored as float16 (3 significant
  digits, enough to read a spectrum; the zarr stores keep float32): reflectance of every source
  (r, r', r_d when the separation's source ``D`` exists), the reflectance uncertainty when the
  store has one, S0/S1/S2 per channel, and fusion label/confidence when present.

Everything optional is detected from the stores, so the page of a product without fusion labels
or uncertainty simply has no such layer or band.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..core.constants import CHANNELS
from ..core.errors import InputError
from ..io.reflectance import open_reflectance
from ..io.zarrio import read_zarr
from ..products.images import colour_map
from ..products.polarimetry import AOLP_RANGE_DEG, dolp_aolp

MAX_DISPLAY_PX: int = 1024
"""Longest side (px) of the embedded layer images."""

MAX_DATA_BYTES: int = 9 * 2**20
"""Budget of the per-pixel arrays before base64 (4/3 larger in the page)."""

MAX_LAYER_BYTES: int = 10 * 2**20
"""Most bytes of the layer images in the page (base64); above it the display size is halved."""

TARGET_PAGE_BYTES: int = 22 * 2**20
"""Page size aimed at (bytes): the data budget shrinks when the layers leave less room, so
pages stay below the 25 MB limit whatever the images compress to."""

SOURCE_NAMES: dict[str, str] = {"I": "r", "U": "r'", "D": "r_d"}
"""Reflectance sources of ``reflectance.zarr`` and the curve each is shown as."""

UNCERTAINTY_HINTS: tuple[str, ...] = ("unc", "sigma", "std", "err")
"""A reflectance.zarr variable whose name holds one of these is the per-pixel uncertainty."""


@dataclass
class ViewerData:
    """Everything a viewer page embeds (see the module doc).

    ``layers``: name -> (label, PNG bytes) on the display grid; ``arrays``: name -> array on the
    data grid (float16 or uint8), C order; ``meta``: JSON-ready facts (grids, labels, units).

    Parameters
    ----------
    layers : dict of str to (str, bytes)
        Layer images by name: label and PNG bytes.
    arrays : dict of str to numpy.ndarray
        Sampled per-pixel arrays by name.
    meta : dict
        JSON-ready facts of the scene (``viewer_data`` fills ``scene``, ``shape``,
        ``display_shape``, ``step``, ...).

    Examples
    --------
    >>> data = ViewerData(arrays={"s0": np.ones((2, 3), np.float16)}, meta={"scene": "s"})
    >>> payload = data.payload()
    >>> payload["arrays"]["s0"]["dtype"], payload["arrays"]["s0"]["shape"], payload["layers"]
    ('float16', [2, 3], [])
    """

    layers: dict[str, tuple[str, bytes]] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def payload(self) -> dict[str, Any]:
        """JSON-ready dict: meta, layer PNGs as data URIs, arrays as base64 of their bytes."""
        layers = [
            {"name": k, "label": label, "src": "data:image/png;base64," + _b64(png)}
            for k, (label, png) in self.layers.items()
        ]
        arrays = {
            k: {
                "dtype": str(a.dtype),
                "shape": list(a.shape),
                "b64": _b64(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()),
            }
            for k, a in self.arrays.items()
        }
        return {"meta": self.meta, "layers": layers, "arrays": arrays}


def _b64(raw: bytes) -> str:
    return base64.b64encode(raw).decode("ascii")


def _png(image: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", image[..., ::-1] if image.ndim == 3 else image)
    if not ok:  # pragma: no cover - cv2 encodes any uint8 image
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def _read_rgb(path: Path) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError("image is missing or unreadable", path=path, fix="rerun scene_products")
    return image[..., ::-1]


def _grey(values: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 of ``values`` 0..99.5th percentile, NaN black."""
    finite = values[np.isfinite(values)]
    hi = float(np.percentile(finite, 99.5)) if finite.size else 1.0
    return colour_map(values, 0.0, hi if hi > 0 else 1.0, "gray")


FUSION_COLOURS: np.ndarray = np.array(
    [[40, 160, 60], [240, 200, 40], [220, 50, 40], [0, 0, 0]], np.uint8
)
"""Colours of the fusion flags 0..3 (matched green, interpolated yellow, occluded red, outside
black)."""


def data_step(shape: tuple[int, int], bytes_per_pixel: int, budget: int = MAX_DATA_BYTES) -> int:
    """Smallest sampling step whose grid of ``shape`` (rows, cols) fits ``budget`` bytes.

    Parameters
    ----------
    shape : tuple of int
        Image size (rows, columns), px.
    bytes_per_pixel : int
        Bytes of all arrays per sampled pixel.
    budget : int
        Most bytes of the sampled arrays.

    Returns
    -------
    int
        Step (>= 1): every ``step``-th row and column, ceil(rows / step) x ceil(cols / step)
        samples.

    Examples
    --------
    >>> data_step((100, 100), 4, budget=10_000), data_step((100, 100), 4, budget=40_000)
    (2, 1)
    """
    h, w = shape
    step = max(1, math.ceil(math.sqrt(h * w * bytes_per_pixel / budget)))
    while math.ceil(h / step) * math.ceil(w / step) * bytes_per_pixel > budget:
        step += 1
    return step


def uncertainty_variable(ds: xr.Dataset) -> str | None:
    """Name of the reflectance uncertainty variable of a reflectance store, or None.

    A variable other than ``reflectance`` over (y, x) and optionally ``source`` and
    ``wavelength`` whose name holds one of ``UNCERTAINTY_HINTS``: per band, or (without a
    wavelength dim, e.g. ``reflectance_std`` (y, x)) one value for every band of the pixel.
    """
    for name, var in ds.data_vars.items():
        dims = set(var.dims)
        if name == "reflectance" or not {"y", "x"} <= dims <= {"source", "wavelength", "y", "x"}:
            continue
        if any(h in name.lower() for h in UNCERTAINTY_HINTS):
            return str(name)
    return None


def _sample(
    var: xr.DataArray, rows: slice, cols: slice, order: tuple[str, ...], block_rows: int = 256
) -> np.ndarray:
    """Values of ``var`` at rows ``rows`` and columns ``cols`` (strided slices), dims ``order``.

    Read in blocks of ``block_rows`` stored rows (bounded memory), strided in numpy: lazy
    strided indexing of zarr-backed arrays is an order of magnitude slower.
    """
    h = var.sizes["y"]
    wanted = np.arange(h)[rows]
    axis_y, axis_x = var.dims.index("y"), var.dims.index("x")
    parts = []
    for b0 in range(0, h, block_rows):
        inside = wanted[(wanted >= b0) & (wanted < b0 + block_rows)]
        if not inside.size:
            continue
        block = np.asarray(var.isel(y=slice(int(inside[0]), int(inside[-1]) + 1)).values)
        block = np.take(block, inside - inside[0], axis=axis_y)
        parts.append(block[(slice(None),) * axis_x + (cols,)])
    out = np.concatenate(parts, axis=axis_y)
    return np.ascontiguousarray(np.transpose(out, [var.dims.index(d) for d in order]))


def viewer_data(
    products_dir: str | Path,
    scene: str,
    max_display_px: int = MAX_DISPLAY_PX,
    max_data_bytes: int = MAX_DATA_BYTES,
) -> ViewerData:
    """Gather the layers and the sampled per-pixel data of one scene's products.

    Parameters
    ----------
    products_dir
        ``results/products/<scene>`` (stokes.zarr, reflectance.zarr, srgb.png,
        srgb_unpolarized.png).
    scene
        Scene name (shown in the page).
    max_display_px
        Longest side of the layer images (px).
    max_data_bytes
        Budget of the per-pixel arrays (bytes, before base64).

    Returns
    -------
    ViewerData
    """
    folder = Path(products_dir)
    stokes = read_zarr(folder / "stokes.zarr", ("S0", "S1", "S2"), load=False)
    refl = read_zarr(folder / "reflectance.zarr", load=False)
    cube = open_reflectance(folder)  # every source, stored or M x Stokes
    h, w = stokes.sizes["y"], stokes.sizes["x"]
    sources = [str(s) for s in cube["source"].values]
    unc_name = uncertainty_variable(refl)
    unc = refl[unc_name] if unc_name else None
    unc_sources = (
        [str(s) for s in unc["source"].values] if unc is not None and "source" in unc.dims else []
    )
    labels = [v for v in ("fusion", "confidence") if v in stokes or v in refl]
    n_bands = cube.sizes["wavelength"]
    n_unc = 0 if unc is None else max(1, len(unc_sources))
    unc_bands = n_bands if unc is not None and "wavelength" in unc.dims else 1
    bpp = 2 * (n_bands * len(sources) + unc_bands * n_unc + 3 * len(CHANNELS)) + 3 * len(labels)
    out = ViewerData()
    channels = [str(c) for c in stokes["channel"].values]
    store_of = {v: (stokes if v in stokes else refl) for v in labels}
    images = _layer_images(folder, stokes, store_of, channels)
    size = _encode_layers(out, images, (h, w), max_display_px)
    layer_bytes = 4 * sum(len(png) for _, png in out.layers.values()) // 3
    budget = min(max_data_bytes, max(2**20, 3 * (TARGET_PAGE_BYTES - layer_bytes) // 4))
    step = data_step((h, w), bpp, budget)
    rows, cols = slice(step // 2, None, step), slice(step // 2, None, step)
    data_rows = np.arange(h)[rows]
    data_cols = np.arange(w)[cols]
    wavelengths = [float(v) for v in cube["wavelength"].values]
    yxw = ("y", "x", "wavelength")
    for k, src in enumerate(sources):
        values = _sample(cube.isel(source=k), rows, cols, yxw)
        out.arrays[f"refl_{src}"] = values.astype(np.float16)
    unc_curves: dict[str, str] = {}
    if unc is not None:
        for k, src in enumerate(unc_sources or ["I"]):
            sel = unc.isel(source=k) if unc_sources else unc
            order = yxw if unc_bands > 1 else ("y", "x")
            out.arrays[f"unc_{src}"] = _sample(sel, rows, cols, order).astype(np.float16)
            unc_curves[src] = f"unc_{src}"
    for k in ("S0", "S1", "S2"):
        out.arrays[k] = _sample(stokes[k], rows, cols, ("y", "x", "channel")).astype(np.float16)
    if "fusion" in labels:
        fusion = _sample(store_of["fusion"]["fusion"], rows, cols, ("y", "x"))
        out.arrays["fusion"] = fusion.astype(np.uint8)
    if "confidence" in labels:
        conf = _sample(store_of["confidence"]["confidence"], rows, cols, ("y", "x"))
        out.arrays["confidence"] = conf.astype(np.float16)

    min_s0 = float(stokes.attrs.get("min_s0", 0.0) or 0.0)
    fusion_flags = None
    if "fusion" in labels:
        meanings = store_of["fusion"]["fusion"].attrs.get("flag_meanings")
        fusion_flags = str(meanings).split() if meanings else None
    out.meta = {
        "scene": scene,
        "shape": [int(h), int(w)],
        "display_shape": list(size),
        "step": int(step),
        "data_rows": [int(data_rows[0]), int(step), len(data_rows)],
        "data_cols": [int(data_cols[0]), int(step), len(data_cols)],
        "wavelengths_nm": wavelengths,
        "channels": channels,
        "sources": [{"key": s, "label": SOURCE_NAMES.get(s, s)} for s in sources],
        "uncertainty": (
            {"variable": unc_name, "curves": unc_curves, "per_band": unc_bands > 1}
            if unc_name
            else None
        ),
        "min_s0": min_s0,
        "aolp_range_deg": list(AOLP_RANGE_DEG),
        "fusion_flags": fusion_flags,
        "crop_origin": stokes.attrs.get("crop_origin"),
    }
    return out


def _layer_images(
    folder: Path, stokes: xr.Dataset, store_of: dict[str, xr.Dataset], channels: list[str]
) -> dict[str, tuple[str, np.ndarray, int]]:
    """Full-resolution RGB uint8 layers: name -> (label, image, cv2 resize interpolation)."""
    import cv2

    area, nearest = cv2.INTER_AREA, cv2.INTER_NEAREST
    images = {"srgb": ("sRGB (r)", _read_rgb(folder / "srgb.png"), area)}
    unpol = folder / "srgb_unpolarized.png"
    if unpol.is_file():
        images["srgb_u"] = ("sRGB of U (r')", _read_rgb(unpol), area)
    diffuse = folder / "srgb_diffuse.png"
    if diffuse.is_file():
        images["srgb_d"] = ("sRGB of the diffuse part (r_d)", _read_rgb(diffuse), area)
    s0 = stokes["S0"].transpose("channel", "y", "x").values
    sums = [
        np.nansum(stokes[k].transpose("channel", "y", "x").values, axis=0) for k in ("S1", "S2")
    ]
    min_s0 = float(stokes.attrs.get("min_s0", 0.0) or 0.0)
    dolp, aolp, _ = dolp_aolp(
        np.nansum(s0, axis=0), *sums, min_s0=math.sqrt(len(channels)) * min_s0
    )
    images["dolp"] = (
        "DoLP, broadband (0..1, viridis)",
        colour_map(dolp, 0.0, 1.0, "viridis"),
        area,
    )
    images["aolp"] = (
        "AoLP, broadband (-90..90 deg, twilight)",
        colour_map(aolp, *AOLP_RANGE_DEG, "twilight"),
        nearest,  # a cyclic map: averaging colours across the wrap would invent angles
    )
    for i, ch in enumerate(channels):
        images[f"s0_{ch}"] = (f"S0 {ch}", _grey(s0[i]), area)
    if "confidence" in store_of:
        conf = store_of["confidence"]["confidence"].values
        images["confidence"] = (
            "fusion confidence (0..1, viridis)",
            colour_map(conf, 0.0, 1.0, "viridis"),
            area,
        )
    if "fusion" in store_of:
        flags = np.clip(store_of["fusion"]["fusion"].values, 0, len(FUSION_COLOURS) - 1)
        images["fusion"] = (
            "fusion label (green matched, yellow interpolated, red occluded, black outside)",
            FUSION_COLOURS[flags.astype(np.intp)],
            nearest,
        )
    return images


def _encode_layers(
    out: ViewerData,
    images: dict[str, tuple[str, np.ndarray, int]],
    shape: tuple[int, int],
    max_display_px: int,
) -> tuple[int, int]:
    """Fill ``out.layers`` with PNGs at the largest display size (longest side at most
    ``max_display_px``, halved while the layers exceed ``MAX_LAYER_BYTES``); returns the size."""
    import cv2

    h, w = shape
    longest = min(max_display_px, max(h, w))
    while True:
        scale = longest / max(h, w)
        size = (max(1, round(h * scale)), max(1, round(w * scale)))
        out.layers = {}
        for name, (label, image, interp) in images.items():
            small = (
                image
                if image.shape[:2] == size
                else cv2.resize(image, (size[1], size[0]), interpolation=interp)
            )
            out.layers[name] = (label, _png(small))
        total = 4 * sum(len(png) for _, png in out.layers.values()) // 3
        if total <= MAX_LAYER_BYTES or longest <= 128:
            return size
        longest //= 2
