"""Capture recipes: the 3-D content of every frame set of a synthetic session.

* ``dark``: lens capped (no light).  ``white``: a matte white diffuser plane filling the view
  600 mm away, under the session lamps (what a flat-field capture sees).
* ``checkerboard``: a 9 x 6 inner-corner, 25 mm board with a white border.  View ``vNN`` takes
  pose ``NN`` of ``BOARD_VIEWS`` (0.5-1.25 m, tilted up to ~35 deg, lightly seeded jitter),
  pushed towards an image side or corner until it touches the margin of either frame: over
  the 14 views the corners cover both images out to their borders (the periphery is where lens
  distortion must be measured, not extrapolated), the whole board always inside both frames.
* ``charts``: ``train`` (ColorChecker) or ``test`` (TCS + CQS) matte patch grid on a black
  frame, placed like a careful user does: in the white target's plane (600 mm, fronto-parallel
  to the left camera), between the two optical axes, so the flat field corrects their lighting.
* ``scenes``: a textured backdrop and table with objects (spheres, cylinders, boxes, cards) at
  0.4-0.8 m.  Recipes by name prefix ``specular`` / ``depths`` / ``flip`` / ``texture``; any
  other name (e.g. the 28 published scene names) gets a recipe chosen by a stable hash.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.errors import InputError
from . import textures as tx
from .geometry import Box, Cylinder, Primitive, Rect, Sphere, rotation
from .materials import BLUES, WARMS, charts, library
from .optics import project
from .plan import BOARD, SCENE_KINDS
from .rig import WHITE_TARGET_MM, Rig, stable_seed

KINDS: tuple[str, ...] = ("checkerboard", "charts", "scenes", "dark", "white")
CHART_SHEEN = (0.01, 1.0)
"""Charts' (specular weight, roughness): matte.  The reference spectra are 45/0 radiance
factors, the lamps' geometry here, so they already hold the surface scatter."""
TABLE_Y_MM = 125.0
"""Height of the table plane below the left camera's axis (y points down)."""


@dataclass(frozen=True, eq=False)
class Capture:
    """What one capture shows: primitives, the material table they index, and metadata.

    Made by ``make_capture``.

    Parameters
    ----------
    kind : str
        One of ``KINDS``.
    name : str
        Capture name.
    primitives : tuple of Primitive
        The surfaces (world frame, mm).
    materials : tuple of str
        Material names (``materials.library``) the primitives index.
    lit : bool
        Whether the lamps light it (False for dark frames).
    shadows : bool
        Whether shadows are cast.
    info : dict
        Kind-specific truth (e.g. a chart's ``patch_names``, ``patch_materials``,
        ``patch_centres_world_mm``).
    """

    kind: str
    name: str
    primitives: tuple[Primitive, ...]
    materials: tuple[str, ...]
    lit: bool = True
    shadows: bool = False
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def reflectance(self) -> np.ndarray:
        """Material reflectances (n_materials, len(FINE_NM)) float64."""
        lib = library()
        if not self.materials:
            return np.zeros((0, len(next(iter(lib.values())))))
        return np.stack([lib[m] for m in self.materials])


class _Table:
    """Collects material names and hands out their indices."""

    def __init__(self) -> None:
        self.names: list[str] = []

    def __call__(self, name: str) -> int:
        if name not in library():
            raise KeyError(f"unknown material {name!r}")
        if name not in self.names:
            self.names.append(name)
        return self.names.index(name)


def _mid_x(rig: Rig, z: float) -> float:
    """World x halfway between the two optical axes at depth z."""
    right = rig.cameras[rig.right]
    axis = right.R_world[2]  # right optical axis in world
    c = right.centre
    x_right = c[0] + axis[0] * (z - c[2]) / axis[2]
    return 0.5 * x_right


def _visible(rig: Rig, corners: np.ndarray, normal: np.ndarray, margin: float) -> bool:
    """All ``corners`` inside both frames with a relative ``margin``, surface facing both."""
    for cam in rig.cameras.values():
        w, h = cam.image_size
        uv = project(cam, corners)
        if not (
            np.all(uv[:, 0] > margin * w)
            and np.all(uv[:, 0] < (1 - margin) * w)
            and np.all(uv[:, 1] > margin * h)
            and np.all(uv[:, 1] < (1 - margin) * h)
        ):
            return False
        view = cam.centre - corners.mean(axis=0)
        if np.dot(normal, view / np.linalg.norm(view)) < 0.45:
            return False
    return True


def _rect_corners(centre: np.ndarray, axes: np.ndarray, hu: float, hv: float) -> np.ndarray:
    signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)
    return centre + signs[:, :1] * hu * axes[:, 0] + signs[:, 1:] * hv * axes[:, 1]


def _view_index(name: str) -> int:
    m = re.search(r"(\d+)$", name)
    return int(m.group(1)) if m else stable_seed(name) % 97


# Checkerboard views: (push x, push y) towards an image side (-1 left/top, +1 right/bottom,
# 0 centred), depth z (mm) and tilts about the board's x, y, z axes (deg).  The board is pushed
# until it touches the frame margin of the limiting camera, so over the views its corners reach
# every border and corner of both images; far views (small disparity) reach the left camera's
# left side and the right camera's right side, which a near board cannot cover in both frames.
BOARD_VIEWS: tuple[tuple[int, int, float, float, float, float], ...] = (
    (0, 0, 560.0, 8.0, -10.0, 3.0),
    (-1, -1, 1250.0, 12.0, 18.0, -3.0),
    (1, -1, 1250.0, 12.0, -18.0, 3.0),
    (-1, 1, 1250.0, -12.0, 18.0, 3.0),
    (1, 1, 1250.0, -12.0, -18.0, -3.0),
    (-1, 0, 700.0, 5.0, 35.0, 0.0),
    (1, 0, 700.0, -5.0, -35.0, 0.0),
    (0, -1, 620.0, 32.0, 5.0, -4.0),
    (0, 1, 620.0, -32.0, -5.0, 4.0),
    (-1, -1, 680.0, -20.0, -25.0, 10.0),
    (1, 1, 680.0, 20.0, 25.0, -10.0),
    (1, -1, 780.0, -25.0, 20.0, -12.0),
    (-1, 1, 780.0, 25.0, -20.0, 12.0),
    (0, 0, 500.0, -15.0, 30.0, 0.0),
)
BOARD_MARGIN = 0.012
"""Gap (fraction of the frame) between the board's outer edge and the frame border."""


def _push(ok: Callable[[np.ndarray], bool], centre: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``centre`` moved along ``step`` as far as ``ok`` holds (bisection, 0.5 % of ``step``)."""
    lo, hi = 0.0, 1.0
    while ok(centre + hi * step) and hi < 8.0:
        lo, hi = hi, 2 * hi
    for _ in range(8):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(centre + mid * step) else (lo, mid)
    return centre + lo * step


def _board_pose(rig: Rig, idx: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Centre (mm) and axes of view ``idx``: the table pose, seeded jitter, pushed to its side."""
    hu = (BOARD["columns"] + 1) * BOARD["square_mm"] / 2 + BOARD["border_mm"]
    hv = (BOARD["rows"] + 1) * BOARD["square_mm"] / 2 + BOARD["border_mm"]
    px, py, z, rx, ry, rz = BOARD_VIEWS[idx % len(BOARD_VIEWS)]
    jitter = 1.0 if idx < len(BOARD_VIEWS) else 3.0  # views beyond the table: more variety
    axes = rotation(*(a + rng.uniform(-2, 2) * jitter for a in (rx, ry, rz)))
    z += rng.uniform(-15, 15) * jitter

    def ok(c: np.ndarray) -> bool:
        return _visible(rig, _rect_corners(c, axes, hu, hv), -axes[:, 2], BOARD_MARGIN)

    centre = np.array([_mid_x(rig, z), 0.0, z])
    while not ok(centre):  # too close for this tilt: back off until both cameras see it
        centre[2] += 20.0
        centre[0] = _mid_x(rig, centre[2])
        if centre[2] > 2000.0:  # pragma: no cover - the table poses always fit
            raise RuntimeError(f"no visible checkerboard pose for view {idx}")
    for axis, push in ((0, px), (1, py), (0, px)):  # x, then y, then x again (corners)
        if push:
            step = np.zeros(3)
            step[axis] = push * 0.1 * centre[2]
            centre = _push(ok, centre, step)
    return centre, axes


def _checkerboard(name: str, rig: Rig, seed: int) -> Capture:
    mats = _Table()
    cols, rows, sq, border = (BOARD[k] for k in ("columns", "rows", "square_mm", "border_mm"))
    tex = tx.Checker(mats("lab/carbon black"), mats("lab/paper white"), sq, cols + 1, rows + 1)
    hu = (cols + 1) * sq / 2 + border
    hv = (rows + 1) * sq / 2 + border
    rng = np.random.default_rng(stable_seed("checkerboard", seed, name))
    centre, axes = _board_pose(rig, _view_index(name), rng)
    board = Rect(tex, roughness=0.45, specular=0.25, centre=centre, axes=axes, half=(hu, hv))
    # inner corners, row-major, OpenCV object-point order (x along columns)
    jj, ii = np.mgrid[0:rows, 0:cols]
    local = np.stack([(ii - (cols - 1) / 2) * sq, (jj - (rows - 1) / 2) * sq], -1).reshape(-1, 2)
    corners = centre + local[:, :1] * axes[:, 0] + local[:, 1:] * axes[:, 1]
    info = {"board_R": axes, "board_centre_mm": centre, "corners_world_mm": corners}
    return Capture("checkerboard", name, (board,), tuple(mats.names), info=info)


def _chart(name: str, rig: Rig, seed: int) -> Capture:
    table = charts()
    if name not in table:
        raise InputError(f"unknown chart {name!r}", fix=f"use one of {sorted(table)}")
    chart = table[name]
    mats = _Table()
    grid = tx.PatchGrid(
        mats(chart.frame_material),
        tuple(mats(m) for m in chart.materials),
        chart.columns,
        chart.rows,
        chart.patch_mm,
        chart.gap_mm,
    )
    pitch = chart.patch_mm + chart.gap_mm
    hu = chart.columns * pitch / 2 + chart.border_mm
    hv = chart.rows * pitch / 2 + chart.border_mm
    # both charts lie in the white target's plane (same lamp distances and viewing geometry),
    # fronto-parallel, so the white-field correction removes the lighting non-uniformity for
    # them exactly; only a seeded in-plane shift (mm) and roll (deg) differ between sessions
    rng = np.random.default_rng(stable_seed("chart", seed, name))
    z = WHITE_TARGET_MM
    centre = np.array([_mid_x(rig, z) + rng.normal(0, 4), rng.normal(0, 4), z])
    axes = rotation(0.0, 0.0, rng.uniform(-3, 3))
    if not _visible(rig, _rect_corners(centre, axes, hu, hv), -axes[:, 2], 0.02):
        raise RuntimeError(f"chart {name!r} does not fit both frames")
    spec, rough = CHART_SHEEN
    board = Rect(grid, roughness=rough, specular=spec, centre=centre, axes=axes, half=(hu, hv))
    local = grid.centres()
    centres = centre + local[:, :1] * axes[:, 0] + local[:, 1:] * axes[:, 1]
    info = {
        "patch_names": list(chart.patches),
        "patch_materials": list(chart.materials),
        "patch_centres_world_mm": centres,
        "patch_mm": chart.patch_mm,
    }
    return Capture("charts", name, (board,), tuple(mats.names), info=info)


def _white(name: str) -> Capture:
    mats = _Table()
    plane = Rect(
        tx.Uniform(mats("lab/white diffuser")),
        roughness=1.0,
        specular=0.0,
        centre=np.array([0.0, 0.0, WHITE_TARGET_MM]),
    )
    return Capture("white", name, (plane,), tuple(mats.names))


# ---------------------------------------------------------------- scenes
_POOL = tuple(n for n in sorted(library()) if n.split("/")[0] in ("BabelColor", "PMC", "VS", "TCS"))
_NEUTRAL = ("BabelColor/neutral 8 (.23 D)", "BabelColor/neutral 6.5 (.44 D)", "PMC/Gray-70")


def flip_pairs(rig: Rig, margin: float = 1.15) -> list[tuple[str, str]]:
    """(blue, warm) material pairs whose contrast flips between the cameras of ``rig``.

    Brightness = the sum of a camera's three colour responses; the blue must be brighter than
    the warm by ``margin`` behind BG39 and darker by ``margin`` behind GG475.
    """
    lib = library()
    lum = {name: cam.response_fine.sum(axis=0) for name, cam in rig.cameras.items()}
    pairs = []
    for b in BLUES:
        for w in WARMS:
            bg = (lum["bg"] @ lib[b]) / (lum["bg"] @ lib[w])
            y = (lum["y"] @ lib[b]) / (lum["y"] @ lib[w])
            if bg > margin and y < 1 / margin:
                pairs.append((b, w))
    return pairs


class _SceneBuilder:
    """Backdrop, table and object placement shared by the recipes."""

    def __init__(self, rng: np.random.Generator, rig: Rig) -> None:
        self.rng = rng
        self.rig = rig
        self.mats = _Table()
        self.prims: list[Primitive] = []
        self.footprints: list[tuple[float, float, float]] = []

    def pick(self, pool: tuple[str, ...] = _POOL) -> int:
        return self.mats(pool[int(self.rng.integers(len(pool)))])

    def room(self, backdrop: tx.Blend | Any, table: Any, z_back: float) -> None:
        self.prims.append(
            Rect(backdrop, roughness=0.6, specular=0.3, centre=np.array([0.0, 0.0, z_back]))
        )
        self.prims.append(
            Rect(
                table,
                roughness=0.22,
                specular=0.8,
                centre=np.array([0.0, TABLE_Y_MM, 600.0]),
                axes=rotation(-90.0),
            )
        )

    def place(self, radius: float, z_range: tuple[float, float]) -> tuple[float, float] | None:
        """Free (x, z) on the table for an object of footprint ``radius`` in view of both."""
        for _ in range(60):
            z = self.rng.uniform(*z_range)
            x = self.rng.uniform(-0.2, 0.33) * z
            if all(np.hypot(x - fx, z - fz) > radius + fr + 8.0 for fx, fz, fr in self.footprints):
                self.footprints.append((x, z, radius))
                return x, z
        return None

    def sphere(self, tex: Any, radius: float, z_range: tuple[float, float], **kw: Any) -> None:
        spot = self.place(radius, z_range)
        if spot:
            c = np.array([spot[0], TABLE_Y_MM - radius, spot[1]])
            self.prims.append(Sphere(tex, centre=c, radius=radius, axes=rotation(0, 40, 0), **kw))

    def cylinder(
        self, tex: Any, radius: float, height: float, z_range: tuple[float, float], **kw: Any
    ) -> None:
        spot = self.place(radius, z_range)
        if spot:
            c = np.array([spot[0], TABLE_Y_MM - height / 2, spot[1]])
            self.prims.append(Cylinder(tex, centre=c, radius=radius, half_height=height / 2, **kw))

    def box(
        self, texs: Any, half: tuple[float, float, float], z_range: tuple[float, float], **kw: Any
    ) -> None:
        spot = self.place(float(np.hypot(half[0], half[2])), z_range)
        if spot:
            c = np.array([spot[0], TABLE_Y_MM - half[1], spot[1]])
            axes = rotation(0, self.rng.uniform(-40, 40), 0)
            self.prims.append(Box(texs, centre=c, half=half, axes=axes, **kw))

    def card(self, tex: Any, half: tuple[float, float], z: float, x: float, **kw: Any) -> None:
        c = np.array([x, TABLE_Y_MM - half[1], z])
        axes = rotation(0, self.rng.uniform(-35, 35), 0)
        self.prims.append(Rect(tex, centre=c, axes=axes, half=half, **kw))

    def capture(self, name: str, recipe: str) -> Capture:
        return Capture(
            "scenes",
            name,
            tuple(self.prims),
            tuple(self.mats.names),
            shadows=True,
            info={"recipe": recipe},
        )


def _noise(b: _SceneBuilder, scale: float, pool: tuple[str, ...] = _POOL) -> tx.Noise:
    return tx.Noise(b.pick(pool), b.pick(pool), scale, int(b.rng.integers(1 << 30)))


def _wood(b: _SceneBuilder) -> tx.Wood:
    return tx.Wood(
        b.mats("PMC/Pork") if "PMC/Pork" in library() else b.pick(),
        b.mats("BabelColor/dark skin"),
        float(b.rng.uniform(14, 24)),
        int(b.rng.integers(1 << 30)),
    )


def _scene_specular(b: _SceneBuilder) -> None:
    b.room(_noise(b, 120.0, _NEUTRAL + ("BabelColor/blue sky",)), _wood(b), 830.0)
    for r in (58.0, 48.0, 42.0, 36.0, 30.0):
        b.sphere(tx.Uniform(b.pick()), r, (440, 760), roughness=b.rng.uniform(0.03, 0.07))
    b.cylinder(tx.Uniform(b.pick()), 28.0, 120.0, (500, 760), roughness=0.05)
    b.box(tx.Uniform(b.pick()), (35.0, 35.0, 35.0), (480, 760), roughness=0.08)


def _scene_depths(b: _SceneBuilder) -> None:
    bars = tx.Bars(tuple(b.pick() for _ in range(5)), float(b.rng.uniform(35, 60)), 0.0)
    b.room(bars, _noise(b, 60.0, _NEUTRAL), 800.0)
    for z0, size in ((420, 38.0), (520, 45.0), (620, 55.0), (720, 65.0)):
        faces = tuple(tx.Uniform(b.pick()) for _ in range(6))
        b.box(faces, (size, size * 1.2, size * 0.8), (z0, z0 + 50), roughness=0.3, specular=0.5)
    b.sphere(tx.Uniform(b.pick()), 32.0, (430, 700), roughness=0.2)
    b.card(_noise(b, 25.0), (45.0, 60.0), 480.0, float(b.rng.uniform(-70, 40)), roughness=0.5)


def _scene_flip(b: _SceneBuilder) -> None:
    pairs = flip_pairs(b.rig)
    order = b.rng.permutation(len(pairs))[:4]
    blues = tuple(b.mats(pairs[i][0]) for i in order)
    warms = tuple(b.mats(pairs[i][1]) for i in order)
    mixed = tuple(m for pair in zip(blues, warms, strict=True) for m in pair)
    b.room(
        tx.Bars(mixed, float(b.rng.uniform(30, 45)), 8.0), tx.Bars(mixed[::-1], 40.0, 90.0), 790.0
    )
    for i, z0 in enumerate((430, 520, 610, 700)):
        pool = (blues, warms)[i % 2]
        other = (blues, warms)[(i + 1) % 2]
        faces = tuple(tx.Uniform(int(b.rng.choice((pool, other)[f % 2]))) for f in range(6))
        b.box(faces, (40.0, 50.0, 30.0), (z0, z0 + 40), roughness=0.35, specular=0.5)
    b.cylinder(tx.Bars((blues[0], warms[0]), 12.0, 90.0), 30.0, 110.0, (450, 720), roughness=0.2)
    b.sphere(tx.Uniform(warms[2]), 35.0, (440, 700), roughness=0.1)
    b.sphere(tx.Uniform(blues[2]), 35.0, (440, 700), roughness=0.1)


def _scene_texture(b: _SceneBuilder) -> None:
    b.room(_wood(b), _noise(b, 40.0), 820.0)
    small = tx.Checker(b.pick(), b.pick(), 6.0, 12, 16)
    b.card(small, (40.0, 50.0), 470.0, float(b.rng.uniform(-60, 20)), roughness=0.6, specular=0.3)
    b.card(_noise(b, 12.0), (55.0, 70.0), 650.0, float(b.rng.uniform(40, 140)), roughness=0.5)
    b.cylinder(_wood(b), 35.0, 130.0, (480, 740), roughness=0.15)
    b.sphere(_noise(b, 20.0), 45.0, (450, 740), roughness=0.06)
    b.sphere(tx.Uniform(b.pick()), 30.0, (450, 740), roughness=0.5, specular=0.5)
    b.box(tx.Bars(tuple(b.pick() for _ in range(3)), 9.0, 30.0), (30.0, 40.0, 30.0), (460, 740))


RECIPES: dict[str, Callable[[_SceneBuilder], None]] = {
    "specular": _scene_specular,
    "depths": _scene_depths,
    "flip": _scene_flip,
    "texture": _scene_texture,
}


def scene_recipe(name: str) -> str:
    """Recipe of a scene name: its prefix if it is a recipe, else one chosen by a stable hash.

    Parameters
    ----------
    name : str
        Scene name (e.g. ``flip_02``).

    Returns
    -------
    str
        One of ``SCENE_KINDS``.

    Examples
    --------
    >>> scene_recipe("flip_02"), scene_recipe("specular")
    ('flip', 'specular')
    >>> scene_recipe("kitchen") in SCENE_KINDS
    True
    """
    prefix = name.split("_")[0]
    if prefix in RECIPES:
        return prefix
    return SCENE_KINDS[stable_seed("recipe", name) % len(SCENE_KINDS)]


def _scene(name: str, rig: Rig, seed: int) -> Capture:
    recipe = scene_recipe(name)
    b = _SceneBuilder(np.random.default_rng(stable_seed("scene", seed, name)), rig)
    RECIPES[recipe](b)
    return b.capture(name, recipe)


def make_capture(kind: str, name: str, rig: Rig, seed: int) -> Capture:
    """The capture ``kind/name`` of a session with ``seed`` (kind in ``KINDS``).

    Parameters
    ----------
    kind : str
        ``checkerboard``, ``charts``, ``scenes``, ``dark`` or ``white``.
    name : str
        Capture name (view ``vNN``, chart ``train``/``test``, scene name).
    rig : Rig
        The rig (poses are chosen to be visible in both cameras).
    seed : int
        Session seed; with ``name`` it fixes the capture.

    Returns
    -------
    Capture
        What the capture shows.

    Raises
    ------
    InputError
        Unknown ``kind``.

    Examples
    --------
    >>> from spectropol.synth import make_rig
    >>> rig = make_rig({"size": "small"})
    >>> chart = make_capture("charts", "train", rig, rig.seed)
    >>> chart.kind, len(chart.materials), chart.reflectance.shape
    ('charts', 25, (25, 71))
    """
    if kind == "checkerboard":
        return _checkerboard(name, rig, seed)
    if kind == "charts":
        return _chart(name, rig, seed)
    if kind == "scenes":
        return _scene(name, rig, seed)
    if kind == "white":
        return _white(name)
    if kind == "dark":
        return Capture("dark", name, (), (), lit=False)
    raise InputError(f"unknown capture kind {kind!r}", fix=f"use one of {KINDS}")
