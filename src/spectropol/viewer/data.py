"""What a scene's viewer page embeds: image layers and per-pixel data on a sampled grid.

Two grids, both in the full-resolution product pixels of ``results/products/<scene>/``:

* the *display* grid: every layer image (sRGB, sRGB of U, DoLP, AoLP, S0 per channel, fusion
  confidence and label when the products carry them) resized (area average) so that its longer
  side is at most ``max_display_px``, embedded as PNG;
* the *data* grid: every ``step``-th pixel (rows and columns, starting at ``step // 2``), chosen
  as the smallest step that keeps the per-pixel arrays within ``max_data_bytes``. Its values are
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

from ..constants import CHANNELS
from ..errors import InputError
from ..io.zarrio import read_zarr
from ..polarimetry import AOLP_RANGE_DEG, dolp_aolp
from ..products.images import colour_map

MAX_DISPLAY_PX: int = 1024
"""Longest side (px) of the embedded layer images."""

MAX_DATA_BYTES: int = 9 * 2**20
"""Budget of the per-pixel arrays before base64 (4/3 larger in the page): with the layer PNGs a
full-size page stays well below 25 MB."""

SOURCE_NAMES: dict[str, str] = {"I": "r", "U": "r'", "D": "r_d"}
"""Reflectance sources of ``reflectance.zarr`` and the curve each is shown as."""

UNCERTAINTY_HINTS: tuple[str, ...] = ("uncert", "sigma", "std")
"""A reflectance.zarr variable whose name holds one of these is the per-pixel uncertainty."""


@dataclass
class ViewerData:
    """Everything a viewer page embeds (see the module doc).

    ``layers``: name -> (label, PNG bytes) on the display grid; ``arrays``: name -> array on the
    data grid (float16 or uint8), C order; ``meta``: JSON-ready facts (grids, labels, units).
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


def _resize(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` resized to ``size`` = (rows, cols) by area averaging (NaN-free input)."""
    import cv2

    if image.shape[:2] == size:
        return image
    return cv2.resize(image, (size[1], size[0]), interpolation=cv2.INTER_AREA)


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
    """Smallest sampling step whose grid of ``shape`` (rows, cols) fits ``budget`` bytes."""
    h, w = shape
    step = max(1, math.ceil(math.sqrt(h * w * bytes_per_pixel / budget)))
    while math.ceil(h / step) * math.ceil(w / step) * bytes_per_pixel > budget:
        step += 1
    return step


def uncertainty_variable(ds: xr.Dataset) -> str | None:
    """Name of the reflectance uncertainty variable of a reflectance store, or None."""
    for name, var in ds.data_vars.items():
        if name == "reflectance" or not {"wavelength", "y", "x"} <= set(var.dims):
            continue
        if any(h in name.lower() for h in UNCERTAINTY_HINTS):
            return str(name)
    return None


def _sample(var: xr.DataArray, rows: slice, cols: slice) -> np.ndarray:
    return np.asarray(var.isel(y=rows, x=cols).values)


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
    refl = read_zarr(folder / "reflectance.zarr", ("reflectance",), load=False)
    h, w = stokes.sizes["y"], stokes.sizes["x"]
    sources = [str(s) for s in refl["source"].values]
    unc_name = uncertainty_variable(refl)
    unc = refl[unc_name] if unc_name else None
    unc_sources = (
        [str(s) for s in unc["source"].values] if unc is not None and "source" in unc.dims else []
    )
    labels = [v for v in ("fusion", "confidence") if v in stokes or v in refl]
    n_bands = refl.sizes["wavelength"]
    n_unc = 0 if unc is None else max(1, len(unc_sources))
    bpp = 2 * (n_bands * (len(sources) + n_unc) + 3 * len(CHANNELS)) + 3 * len(labels)
    step = data_step((h, w), bpp, max_data_bytes)
    rows, cols = slice(step // 2, None, step), slice(step // 2, None, step)
    data_rows = np.arange(h)[rows]
    data_cols = np.arange(w)[cols]

    out = ViewerData()
    channels = [str(c) for c in stokes["channel"].values]
    wavelengths = [float(v) for v in refl["wavelength"].values]
    refl_var = refl["reflectance"].transpose("source", "y", "x", "wavelength")
    for src in sources:
        values = _sample(refl_var.sel(source=src), rows, cols)
        out.arrays[f"refl_{src}"] = values.astype(np.float16)
    unc_curves: dict[str, str] = {}
    if unc is not None:
        dims = ("source", "y", "x", "wavelength") if unc_sources else ("y", "x", "wavelength")
        unc_t = unc.transpose(*dims)
        for src in unc_sources or ["I"]:
            sel = unc_t.sel(source=src) if unc_sources else unc_t
            out.arrays[f"unc_{src}"] = _sample(sel, rows, cols).astype(np.float16)
            unc_curves[src] = f"unc_{src}"
    s012 = {}
    for k in ("S0", "S1", "S2"):
        s012[k] = _sample(stokes[k].transpose("y", "x", "channel"), rows, cols)
        out.arrays[k] = s012[k].astype(np.float16)
    store_of = {v: (stokes if v in stokes else refl) for v in labels}
    if "fusion" in labels:
        out.arrays["fusion"] = _sample(store_of["fusion"]["fusion"], rows, cols).astype(np.uint8)
    if "confidence" in labels:
        conf = _sample(store_of["confidence"]["confidence"], rows, cols)
        out.arrays["confidence"] = conf.astype(np.float16)

    scale = min(1.0, max_display_px / max(h, w))
    size = (max(1, round(h * scale)), max(1, round(w * scale)))
    _layers(out, folder, stokes, store_of, channels, size)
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
        "uncertainty": {"variable": unc_name, "curves": unc_curves} if unc_name else None,
        "min_s0": min_s0,
        "aolp_range_deg": list(AOLP_RANGE_DEG),
        "fusion_flags": fusion_flags,
        "crop_origin": stokes.attrs.get("crop_origin"),
    }
    return out


def _layers(
    out: ViewerData,
    folder: Path,
    stokes: xr.Dataset,
    store_of: dict[str, xr.Dataset],
    channels: list[str],
    size: tuple[int, int],
) -> None:
    """Fill ``out.layers`` (display grid) from the product images and stores."""
    out.layers["srgb"] = ("sRGB (r)", _png(_resize(_read_rgb(folder / "srgb.png"), size)))
    unpol = folder / "srgb_unpolarized.png"
    if unpol.is_file():
        out.layers["srgb_u"] = ("sRGB of U (r')", _png(_resize(_read_rgb(unpol), size)))
    s0 = stokes["S0"].transpose("channel", "y", "x").values
    sums = [np.nansum(stokes[k].values, axis=0) for k in ("S0", "S1", "S2")]
    min_s0 = float(stokes.attrs.get("min_s0", 0.0) or 0.0)
    dolp, aolp, _ = dolp_aolp(*sums, min_s0=math.sqrt(len(channels)) * min_s0)
    out.layers["dolp"] = (
        "DoLP, broadband (0..1, viridis)",
        _png(_resize(colour_map(dolp, 0.0, 1.0, "viridis"), size)),
    )
    out.layers["aolp"] = (
        "AoLP, broadband (-90..90 deg, twilight)",
        _png(_resize(colour_map(aolp, *AOLP_RANGE_DEG, "twilight"), size)),
    )
    for i, ch in enumerate(channels):
        out.layers[f"s0_{ch}"] = (f"S0 {ch}", _png(_resize(_grey(s0[i]), size)))
    if "confidence" in store_of:
        conf = store_of["confidence"]["confidence"].values
        out.layers["confidence"] = (
            "fusion confidence (0..1, viridis)",
            _png(_resize(colour_map(conf, 0.0, 1.0, "viridis"), size)),
        )
    if "fusion" in store_of:
        import cv2

        flags = np.clip(store_of["fusion"]["fusion"].values, 0, len(FUSION_COLOURS) - 1)
        image = FUSION_COLOURS[flags.astype(np.intp)]
        image = cv2.resize(image, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)
        out.layers["fusion"] = ("fusion label (matched/interpolated/occluded/outside)", _png(image))
