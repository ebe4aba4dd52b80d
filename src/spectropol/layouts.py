"""Colour-polarization mosaic layouts as data.

A layout is a 4x4 super-pixel: 2x2 *cells* arranged as a colour Bayer pattern, each cell a 2x2
block of polarizer angles.  Pixel ``(y, x)`` has colour ``colours[(y // 2) % 2][(x // 2) % 2]``
and angle ``angles[y % 2][x % 2]`` (deg).

Built in:

* ``IMX250MYR`` - Sony IMX250MYR: cell ``(0,0)=90, (0,1)=45, (1,0)=135, (1,1)=0``; RGGB, R top-left.
* ``IMX250MYR_SWAP090`` - the same with 0 and 90 swapped, as used by some public datasets.

Declare another with a mapping ``{"name": ..., "angles": [[a, b], [c, d]],
"colours": [["R", "G"], ["G", "B"]]}`` passed wherever a layout name is accepted.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .constants import ANGLES_DEG, COLOURS
from .errors import InputError


@dataclass(frozen=True)
class Layout:
    """A CPFA mosaic: angle pattern of a 2x2 cell and colour pattern of 2x2 cells."""

    name: str
    angles: tuple[tuple[int, int], tuple[int, int]]
    colours: tuple[tuple[str, str], tuple[str, str]]

    def __post_init__(self) -> None:
        flat_angles = sorted(a for row in self.angles for a in row)
        if flat_angles != sorted(ANGLES_DEG):
            raise InputError(
                f"layout {self.name!r}: angles {self.angles} must hold each of {ANGLES_DEG} once",
                fix="declare a 2x2 angle cell with 0, 45, 90 and 135",
            )
        flat_colours = [c for row in self.colours for c in row]
        if sorted(set(flat_colours)) != sorted(COLOURS):
            raise InputError(
                f"layout {self.name!r}: colours {self.colours} must use each of {COLOURS}",
                fix="declare a 2x2 Bayer cell pattern such as [[R, G], [G, B]]",
            )

    def angle_at(self, y: int, x: int) -> int:
        """Polarizer angle (deg) of pixel (y, x)."""
        return self.angles[y % 2][x % 2]

    def colour_at(self, y: int, x: int) -> str:
        """Colour filter of pixel (y, x)."""
        return self.colours[(y // 2) % 2][(x // 2) % 2]

    def offsets(self, colour: str, angle: int) -> list[tuple[int, int]]:
        """Positions ``(dy, dx)`` inside the 4x4 super-pixel that sample (colour, angle)."""
        return [
            (dy, dx)
            for dy in range(4)
            for dx in range(4)
            if self.colour_at(dy, dx) == colour and self.angle_at(dy, dx) == angle
        ]

    def index_maps(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel colour index (into COLOURS) and angle index (into ANGLES_DEG), int8."""
        h, w = shape
        cell_c = np.array(
            [[COLOURS.index(c) for c in row] for row in self.colours], dtype=np.int8
        )
        cell_a = np.array(
            [[ANGLES_DEG.index(a) for a in row] for row in self.angles], dtype=np.int8
        )
        yy = np.arange(h)[:, None]
        xx = np.arange(w)[None, :]
        colour_idx = cell_c[(yy // 2) % 2, (xx // 2) % 2]
        angle_idx = cell_a[yy % 2, xx % 2]
        return colour_idx, angle_idx

    def masks(self, shape: tuple[int, int]) -> np.ndarray:
        """Boolean sampling masks, shape (H, W, 3, 4): True where a pixel sees (colour, angle)."""
        colour_idx, angle_idx = self.index_maps(shape)
        out = np.zeros((*shape, len(COLOURS), len(ANGLES_DEG)), dtype=bool)
        for ci in range(len(COLOURS)):
            for ai in range(len(ANGLES_DEG)):
                out[..., ci, ai] = (colour_idx == ci) & (angle_idx == ai)
        return out


LAYOUTS: dict[str, Layout] = {
    "IMX250MYR": Layout("IMX250MYR", ((90, 45), (135, 0)), (("R", "G"), ("G", "B"))),
    "IMX250MYR_SWAP090": Layout(
        "IMX250MYR_SWAP090", ((0, 45), (135, 90)), (("R", "G"), ("G", "B"))
    ),
}


def get_layout(spec: str | Mapping | Layout) -> Layout:
    """Resolve a layout name, a mapping declaring one, or a Layout."""
    if isinstance(spec, Layout):
        return spec
    if isinstance(spec, str):
        try:
            return LAYOUTS[spec]
        except KeyError:
            raise InputError(
                f"unknown mosaic layout {spec!r}",
                fix=f"use one of {sorted(LAYOUTS)} or declare one as a mapping (see layouts.py)",
            ) from None
    if isinstance(spec, Mapping):
        try:
            angles = tuple(tuple(int(a) for a in row) for row in spec["angles"])
            colours = tuple(tuple(str(c) for c in row) for row in spec["colours"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"layout mapping {dict(spec)!r} is malformed ({exc})",
                fix="give 'angles' as [[a, b], [c, d]] and 'colours' as [[R, G], [G, B]]",
            ) from None
        if len(angles) != 2 or any(len(r) != 2 for r in angles) or len(colours) != 2:
            raise InputError(f"layout mapping {dict(spec)!r} must be 2x2", fix="use 2x2 lists")
        return Layout(str(spec.get("name", "custom")), angles, colours)  # type: ignore[arg-type]
    raise InputError(f"layout must be a name or a mapping, got {type(spec).__name__}")


def mosaic(cube: np.ndarray, layout: str | Mapping | Layout = "IMX250MYR") -> np.ndarray:
    """Sample a full cube (H, W, 3 colours, 4 angles) into a 2-D mosaic (H, W)."""
    lay = get_layout(layout)
    if cube.ndim != 4 or cube.shape[2:] != (len(COLOURS), len(ANGLES_DEG)):
        raise ValueError(f"cube must be (H, W, 3, 4), got {cube.shape}")
    colour_idx, angle_idx = lay.index_maps(cube.shape[:2])
    yy, xx = np.indices(cube.shape[:2])
    return cube[yy, xx, colour_idx, angle_idx]
