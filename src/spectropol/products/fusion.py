"""The fusion label and confidence of a fused cube, as every product carries them.

A fused cube (``spectropol.stereo.fuse.fuse``) labels each pixel with ``fusion`` (uint8 flag
values, index into ``FUSION_FLAGS``: matched, interpolated, occluded, outside) and a
``confidence`` in [0, 1]. Products are defined on every pixel that is not ``outside``.

Cubes written before the label existed hold only ``valid`` (flat-fields good *and* disparity
known) and ``disparity``: there the label is ``matched`` where ``valid`` and the disparity is
finite, else ``outside``, and the confidence 1 where matched, else 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..stereo.fuse import FUSION_FLAGS

MATCHED = np.uint8(FUSION_FLAGS.index("matched"))
OUTSIDE = np.uint8(FUSION_FLAGS.index("outside"))

FUSION_ATTRS: dict[str, Any] = {
    "long_name": "fusion label",
    "flag_values": list(range(len(FUSION_FLAGS))),
    "flag_meanings": " ".join(FUSION_FLAGS),
}
"""Attributes of ``fusion`` (CF flags) where the cube gives none."""

CONFIDENCE_ATTRS: dict[str, Any] = {
    "units": "1",
    "long_name": "confidence of the fused right-camera values (0..1)",
}
"""Attributes of ``confidence`` where the cube gives none."""


@dataclass
class FusionTile:
    """Fusion arrays of a range of image rows, (h, W) each.

    ``fusion``: uint8 flag values; ``confidence``: float32 in [0, 1]; ``valid``: both cameras'
    flat-field masks good (the fused cube's ``valid``).
    """

    fusion: np.ndarray
    confidence: np.ndarray
    valid: np.ndarray

    @property
    def defined(self) -> np.ndarray:
        """Pixels the products are computed on: every pixel that is not ``outside``."""
        return self.fusion != OUTSIDE


def labels_from_mask(defined: np.ndarray, valid: np.ndarray | None = None) -> FusionTile:
    """Labels of a source without a fusion label: matched where ``defined``, else outside.

    Confidence 1 where matched, else 0; ``valid`` defaults to ``defined``.
    """
    defined = np.asarray(defined, dtype=bool)
    fusion = np.where(defined, MATCHED, OUTSIDE).astype(np.uint8)
    valid = defined if valid is None else np.asarray(valid, dtype=bool)
    return FusionTile(fusion, defined.astype(np.float32), valid)


def cube_labels(variables: Mapping[str, Any], rows: slice = slice(None)) -> FusionTile:
    """Fusion arrays of image ``rows`` of a fused cube's ``variables`` (xarray Variables or
    DataArrays with dims (y, x): ``valid``, and ``fusion`` + ``confidence`` or ``disparity``).

    Without ``fusion``, the label follows the module doc's rule for older cubes.
    """
    valid = np.asarray(variables["valid"][rows].values, dtype=bool)
    if "fusion" in variables:
        fusion = np.asarray(variables["fusion"][rows].values, dtype=np.uint8)
        if "confidence" in variables:
            confidence = np.asarray(variables["confidence"][rows].values, dtype=np.float32)
        else:
            confidence = (fusion != OUTSIDE).astype(np.float32)
        return FusionTile(fusion, confidence, valid)
    defined = valid
    if "disparity" in variables:
        defined = valid & np.isfinite(np.asarray(variables["disparity"][rows].values))
    return labels_from_mask(defined, valid)


def label_attrs(variables: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Attributes of ``fusion`` and ``confidence``: the cube's own where it has them."""
    out = {"fusion": dict(FUSION_ATTRS), "confidence": dict(CONFIDENCE_ATTRS)}
    for name in out:
        if name in variables:
            out[name].update(
                {k: _plain(v) for k, v in variables[name].attrs.items() if not k.startswith("_")}
            )
    return out


def _plain(value: Any) -> Any:
    """JSON-ready attribute value (numpy arrays and scalars as lists / Python numbers)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
