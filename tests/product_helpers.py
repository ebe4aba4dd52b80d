"""Tiny scene products made with the real products code, for the viewer/CLI/ENVI tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from spectropol import products
from spectropol.core.constants import ANGLES_DEG, CHANNELS, WAVELENGTHS_NM
from spectropol.io import write_zarr
from spectropol.products import open_reflectance


def make_products(root: Path, scene: str = "tiny", shape=(40, 56), seed: int = 3) -> Path:
    """``root/products/<scene>/`` built by ``build_scene_products`` from a random fused cube."""
    rng = np.random.default_rng(seed)
    h, w = shape
    intensity = (0.05 + 0.5 * rng.random((6, 4, h, w))).astype(np.float32)
    intensity[:, 0] += 0.2 * (np.arange(w) / w)[None, None, :].astype(np.float32)  # polarized
    valid = np.ones((h, w), bool)
    valid[2:5, 3:7] = False
    cube = xr.Dataset(
        {
            "intensity": (("channel", "angle", "y", "x"), intensity),
            "valid": (("y", "x"), valid),
            "disparity": (("y", "x"), np.full((h, w), 20.0, np.float32)),
        },
        coords={"channel": list(CHANNELS), "angle": list(ANGLES_DEG)},
        attrs={"crop_origin": [4, 6]},
    )
    write_zarr(cube, root / f"{scene}.zarr", chunks={"y": 16})
    m = 0.1 + 0.3 * rng.random((36, 6))
    index = pd.Index(WAVELENGTHS_NM, name="wavelength_nm")
    pd.DataFrame(m, index=index, columns=list(CHANNELS)).to_csv(root / "M.csv")
    out = products.product_paths(scene, root / "products")
    inputs = {"cube": str(root / f"{scene}.zarr"), "matrix": str(root / "M.csv")}
    products.build_scene_products(inputs, out, {"tile_rows": 16}, "synthetic", scene)
    return root / "products" / scene


def add_optional_variables(folder: Path, seed: int = 5, per_band: bool = True) -> None:
    """Add what other stages write: fusion/confidence labels, source D and an uncertainty,
    per band and source (``per_band``) or as ``reflectance_std`` (y, x), one value per pixel."""
    rng = np.random.default_rng(seed)
    refl = xr.open_zarr(folder / "reflectance.zarr").load()
    h, w = refl.sizes["y"], refl.sizes["x"]
    fusion = rng.integers(0, 4, (h, w)).astype(np.uint8)
    confidence = rng.random((h, w)).astype(np.float32)
    r = open_reflectance(folder).load().drop_vars(["stored", "precision"])  # I, U (and D)
    if "D" in r["source"].values:  # products carry D (products.separation) already
        r3 = r
    else:
        r3 = xr.concat([r, (0.5 * r.sel(source="I")).expand_dims(source=["D"])], dim="source")
    std = (0.02 + 0.01 * rng.random(r3.shape if per_band else (h, w))).astype(np.float32)
    attrs = dict(refl.attrs)
    labels = {
        "fusion": (
            ("y", "x"),
            fusion,
            {"flag_values": [0, 1, 2, 3], "flag_meanings": "matched interpolated occluded outside"},
        ),
        "confidence": (("y", "x"), confidence, {"units": "1"}),
    }
    new = xr.Dataset(
        {
            "reflectance": r3,
            ("reflectance_uncertainty" if per_band else "reflectance_std"): (
                r3.dims if per_band else ("y", "x"),
                std,
                {"units": "1"},
            ),
            **labels,
            **({"M": refl["M"]} if "M" in refl else {}),  # r' = M U rebuilt on read
        },
        attrs=attrs,
    )
    new["source"] = new["source"].astype(object)
    write_zarr(new, folder / "reflectance.zarr")
    st = xr.open_zarr(folder / "stokes.zarr").load()
    st = st.assign(**labels)
    st["channel"] = st["channel"].astype(object)
    write_zarr(st, folder / "stokes.zarr")
