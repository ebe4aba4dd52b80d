"""Colour-polarization mosaic layouts as data.

A layout is a 4x4 super-pixel: 2x2 *cells* arranged as a colour Bayer pattern, each cell a 2x2
block of polarizer angles.  Pixel ``(y, x)`` has colour ``colours[(y // 2) % 2][(x // 2) % 2]``
and angle ``angles[y % 2][x % 2]`` (deg).

Built in:

* ``IMX250MYR`` - Sony IMX250MYR: cell ``(0,0)=90, (0,1)=45, (1,0)=135, (1,1)=0``; RGGB, R top-left.
* ``IMX250MYR_SWAP090`` - the same with 0 and 90 swapped, as used by some public datasets.

Declare another with a mapping ``{"name": ..., "angles": [[a, b], [c, d]],
"colours": [["R", "G"], ["G", "B"]]}`` passed wherever a layout name is accepted.

``check_layout`` tests a declared layout on a frame of a uniform target from the 16 mean
values of the 4x4 super-pixel (one per position, so local texture does not matter):

* polarizer pairing: within each colour cell the two declared orthogonal pairs must agree,
  I0 + I90 = I45 + I135 (Malus), on any target;
* angle order: on a target of known AoLP (a linear polarizer sheet) the AoLP measured with the
  declared layout must match, which separates e.g. IMX250MYR from its 0/90-swapped variant;
* colour cells: on a white (or any grey, unpolarized) target the two declared G cells must
  read alike and differ less than any other pairing of cells; optionally the brighter of R
  and B is known (behind the BG39 it is B, behind the GG475 it is R).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from itertools import permutations
from pathlib import Path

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
        cell_c = np.array([[COLOURS.index(c) for c in row] for row in self.colours], dtype=np.int8)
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


DEFAULT_LAYOUT: str = "IMX250MYR"
"""The Sony IMX250MYR's layout: the default of every function and of ``rig.yaml``'s ``layout``."""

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


def mosaic(cube: np.ndarray, layout: str | Mapping | Layout = DEFAULT_LAYOUT) -> np.ndarray:
    """Sample a full cube (H, W, 3 colours, 4 angles) into a 2-D mosaic (H, W).

    Parameters
    ----------
    cube
        Every colour and angle at every pixel, (H, W, 3, 4) with H, W multiples of 4.
    layout
        Mosaic layout (name, mapping or ``Layout``; ``get_layout``).

    Returns
    -------
    numpy.ndarray
        The mosaic (H, W), each pixel the cube's value of its filter's colour and angle.

    Examples
    --------
    >>> cube = np.zeros((4, 4, 3, 4))
    >>> cube[..., 1, :] = 1.0  # green everywhere
    >>> int(mosaic(cube).sum())  # half of the pixels of a Bayer-type layout are green
    8
    """
    lay = get_layout(layout)
    if cube.ndim != 4 or cube.shape[2:] != (len(COLOURS), len(ANGLES_DEG)):
        raise ValueError(f"cube must be (H, W, 3, 4), got {cube.shape}")
    colour_idx, angle_idx = lay.index_maps(cube.shape[:2])
    yy, xx = np.indices(cube.shape[:2])
    return cube[yy, xx, colour_idx, angle_idx]


def _cell_means(raw: np.ndarray) -> np.ndarray:
    """Mean raw value (4, 4) of each position of the 4x4 super-pixel."""
    h, w = raw.shape
    return raw.reshape(h // 4, 4, w // 4, 4).astype(np.float64).mean(axis=(0, 2))


def _angle_values(means: np.ndarray, lay: Layout) -> dict[str, dict[int, float]]:
    """Super-pixel means grouped by declared colour and angle (G cells averaged)."""
    out: dict[str, dict[int, float]] = {}
    for colour in COLOURS:
        out[colour] = {
            a: float(np.mean([means[o] for o in lay.offsets(colour, a)])) for a in ANGLES_DEG
        }
    return out


def _aolp_deg(vals: dict[str, dict[int, float]]) -> tuple[float, float]:
    """AoLP (deg, 0..180) and DoLP of the colour-summed super-pixel means."""
    i = {a: sum(vals[c][a] for c in COLOURS) for a in ANGLES_DEG}
    s0 = 0.5 * sum(i.values())
    s1, s2 = i[0] - i[90], i[45] - i[135]
    return float(np.degrees(0.5 * np.arctan2(s2, s1)) % 180.0), float(np.hypot(s1, s2) / s0)


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + 90.0) % 180.0 - 90.0)


def check_layout(
    raw: np.ndarray,
    layout: str | Mapping | Layout = DEFAULT_LAYOUT,
    *,
    aolp_deg: float | None = None,
    expect_brighter: str | None = None,
    tol_deg: float = 10.0,
    path: str | Path | None = None,
) -> dict:
    """Check a declared layout on a raw frame (H, W) of a uniform target.

    ``aolp_deg``: known AoLP of a polarized target (deg, image x axis, counter-clockwise as the
    cube's angles); ``expect_brighter``: "R" or "B" if known on a white target.  Returns the
    measured facts; raises InputError naming the frame and a better layout when wrong.
    """
    lay = get_layout(layout)
    raw = np.asarray(raw)
    if raw.ndim != 2 or raw.shape[0] % 4 or raw.shape[1] % 4:
        raise InputError(
            f"layout check needs a 2-D mosaic of 4x4 cells, got {raw.shape}", path=path
        )
    means = _cell_means(raw)
    vals = _angle_values(means, lay)
    problems: list[str] = []
    # 1. Malus pairing inside each colour cell
    sums = [vals[c][0] + vals[c][90] - vals[c][45] - vals[c][135] for c in COLOURS]
    level = [sum(vals[c].values()) / 2 for c in COLOURS]
    pairing = max(abs(s) / max(lv, 1e-12) for s, lv in zip(sums, level, strict=True))
    aolp, dolp = _aolp_deg(vals)
    report = {"layout": lay.name, "pairing_error": pairing, "aolp_deg": aolp, "dolp": dolp}
    if pairing > 0.1 and dolp > 0.05:
        problems.append(
            f"I0 + I90 differs from I45 + I135 by {100 * pairing:.0f}% of S0: the declared "
            "orthogonal polarizer pairs are not orthogonal"
        )
    # 2. angle order against a known AoLP
    if aolp_deg is not None:
        if dolp < 0.05:
            raise InputError(
                f"target DoLP is {dolp:.3f}; too weak to check the angle order",
                path=path,
                fix="image a linear polarizer sheet (DoLP near 1) or omit aolp_deg",
            )
        if _angle_diff(aolp_deg, 90.0 - aolp_deg) < 2 * tol_deg:
            raise InputError(
                f"target AoLP {aolp_deg:.1f} deg is near 45 or 135 deg, where a 0/90 swap does "
                "not change the AoLP",
                path=path,
                fix="turn the polarizer sheet to near 0 or 90 deg and retake the frame",
            )
        err = _angle_diff(aolp, aolp_deg)
        report["aolp_error_deg"] = err
        if err > tol_deg:
            better = _best_angles(means, lay, aolp_deg)
            problems.append(
                f"measured AoLP {aolp:.1f} deg differs from the target's {aolp_deg:.1f} deg by "
                f"{err:.1f} deg; the data fit angle cell {better}"
            )
    # 3. colour cells on a white target
    cells = np.array(
        [
            [means[2 * cy : 2 * cy + 2, 2 * cx : 2 * cx + 2].sum() for cx in range(2)]
            for cy in range(2)
        ]
    )
    g_pos = [(cy, cx) for cy in range(2) for cx in range(2) if lay.colours[cy][cx] == "G"]
    if len(g_pos) == 2:
        pairs = [
            ((0, 0), (1, 1)),
            ((0, 1), (1, 0)),
            ((0, 0), (0, 1)),
            ((1, 0), (1, 1)),
            ((0, 0), (1, 0)),
            ((0, 1), (1, 1)),
        ]
        spread = {p: abs(cells[p[0]] - cells[p[1]]) / cells.mean() for p in pairs}
        declared = tuple(sorted(g_pos))
        best = min(spread, key=spread.get)
        report["g_spread"] = spread[declared]
        if tuple(sorted(best)) != declared and spread[declared] > 2 * spread[best] + 0.01:
            problems.append(
                f"the declared G cells {declared} read {100 * spread[declared]:.0f}% apart while "
                f"cells {best} agree within {100 * spread[best]:.0f}%: the colour pattern is "
                "shifted"
            )
    if expect_brighter is not None:
        if expect_brighter not in ("R", "B"):
            raise InputError(f"expect_brighter is {expect_brighter!r}", fix="use 'R' or 'B'")
        r, b = sum(vals["R"].values()), sum(vals["B"].values())
        report["r_over_b"] = r / max(b, 1e-12)
        if (r > b) != (expect_brighter == "R"):
            problems.append(
                f"R reads {r / max(b, 1e-12):.2f}x B but {expect_brighter} should be brighter: "
                "R and B cells are exchanged"
            )
    if problems:
        raise InputError(
            f"mosaic layout {lay.name!r} does not fit this frame: " + "; ".join(problems),
            path=path,
            fix="set rig.layout (rig.yaml or config) to the sensor's true layout",
        )
    return report


def _best_angles(means: np.ndarray, lay: Layout, aolp_deg: float) -> str:
    """The 2x2 angle cell whose AoLP best fits ``aolp_deg`` (Malus-consistent ones first)."""
    best, best_err = None, np.inf
    for perm in permutations(ANGLES_DEG):
        cand = Layout("candidate", ((perm[0], perm[1]), (perm[2], perm[3])), lay.colours)
        vals = _angle_values(means, cand)
        aolp, _ = _aolp_deg(vals)
        pair = max(
            abs(vals[c][0] + vals[c][90] - vals[c][45] - vals[c][135])
            / max(sum(vals[c].values()) / 2, 1e-12)
            for c in COLOURS
        )
        err = _angle_diff(aolp, aolp_deg) + 100.0 * pair
        if err < best_err:
            best, best_err = cand, err
    assert best is not None
    named = [n for n, v in LAYOUTS.items() if v.angles == best.angles]
    cell = str([list(r) for r in best.angles])
    return f"{cell} (layout {named[0]})" if named else cell
