"""Surface textures: map surface coordinates ``uv`` (2, n) mm to a two-material blend.

A pixel's reflectance is ``(1 - w) * R[a] + w * R[b]`` (``R`` = the capture's material table),
which is exact for every texture below because the channel values are linear in reflectance.
Hard edges (checker squares, chart patches, bars) are box-filtered analytically over the pixel
footprint ``fw`` (mm on the surface), so the render needs no supersampling to avoid aliasing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Blend = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(a int16, b int16, w float32) per point."""


def _coverage(x: np.ndarray, half: float, fw: np.ndarray) -> np.ndarray:
    """Fraction of a pixel footprint ``fw`` centred at ``x`` inside ``[-half, half]``."""
    return np.clip((half - np.abs(x)) / fw + 0.5, 0.0, 1.0)


def _triangle(x: np.ndarray) -> np.ndarray:
    """Integral of the period-2 square wave (+1 on [0,1), -1 on [1,2))."""
    m = np.mod(x, 2.0)
    return np.where(m < 1.0, m, 2.0 - m)


def _square(x: np.ndarray, fw: np.ndarray) -> np.ndarray:
    """Square wave (+1 on [0,1) mod 2, else -1) box-filtered over width ``fw`` (same units)."""
    fw = np.maximum(fw, 1e-4)
    return (_triangle(x + fw / 2) - _triangle(x - fw / 2)) / fw


def _full(n: int, value: int) -> np.ndarray:
    return np.full(n, value, dtype=np.int16)


@dataclass(frozen=True)
class Uniform:
    """One material."""

    material: int

    def __call__(self, uv: np.ndarray, fw: np.ndarray) -> Blend:
        n = uv.shape[1]
        return _full(n, self.material), _full(n, self.material), np.zeros(n, np.float32)


@dataclass(frozen=True)
class Checker:
    """A ``columns`` x ``rows`` checkerboard of ``square`` mm squares centred at uv = 0.

    Outside the squares the board is ``white``; ``w`` is the white fraction.
    """

    black: int
    white: int
    square: float
    columns: int
    rows: int

    def __call__(self, uv: np.ndarray, fw: np.ndarray) -> Blend:
        s = self.square
        fws = fw / s
        q = uv[0] / s + self.columns / 2
        r = uv[1] / s + self.rows / 2
        checker = _square(q, fws) * _square(r, fws)
        inside = _coverage(uv[0], self.columns * s / 2, fw) * _coverage(
            uv[1], self.rows * s / 2, fw
        )
        w = inside * (0.5 + 0.5 * checker) + (1.0 - inside)
        n = uv.shape[1]
        return _full(n, self.black), _full(n, self.white), w.astype(np.float32)


@dataclass(frozen=True)
class PatchGrid:
    """Square patches on a frame: ``materials`` row-major on a ``columns`` x ``rows`` grid."""

    frame: int
    materials: tuple[int, ...]
    columns: int
    rows: int
    patch: float
    gap: float

    def centres(self) -> np.ndarray:
        """Patch centres (n, 2) in mm, row-major."""
        pitch = self.patch + self.gap
        cu = (np.arange(self.columns) - (self.columns - 1) / 2) * pitch
        cv = (np.arange(self.rows) - (self.rows - 1) / 2) * pitch
        vv, uu = np.meshgrid(cv, cu, indexing="ij")
        return np.stack([uu.ravel(), vv.ravel()], axis=1)

    def __call__(self, uv: np.ndarray, fw: np.ndarray) -> Blend:
        pitch = self.patch + self.gap
        fu = uv[0] / pitch + self.columns / 2
        fv = uv[1] / pitch + self.rows / 2
        iu = np.clip(np.floor(fu), 0, self.columns - 1).astype(np.int64)
        iv = np.clip(np.floor(fv), 0, self.rows - 1).astype(np.int64)
        du = (fu - iu - 0.5) * pitch
        dv = (fv - iv - 0.5) * pitch
        w = _coverage(du, self.patch / 2, fw) * _coverage(dv, self.patch / 2, fw)
        table = np.asarray(self.materials, dtype=np.int16)
        return _full(uv.shape[1], self.frame), table[iv * self.columns + iu], w.astype(np.float32)


@dataclass(frozen=True)
class Bars:
    """Parallel bars of ``width`` mm cycling through ``materials`` along direction ``angle``."""

    materials: tuple[int, ...]
    width: float
    angle_deg: float = 0.0

    def __call__(self, uv: np.ndarray, fw: np.ndarray) -> Blend:
        a = np.deg2rad(self.angle_deg)
        x = (uv[0] * np.cos(a) + uv[1] * np.sin(a)) / self.width
        i = np.floor(x).astype(np.int64)
        frac = x - i
        table = np.asarray(self.materials, dtype=np.int16)
        k = len(table)
        # blend toward the neighbour bar on the nearer side
        left = frac < 0.5
        neighbour = np.where(left, i - 1, i + 1)
        dist = np.where(left, frac, 1.0 - frac) * self.width
        w = np.clip(0.5 - dist / np.maximum(fw, 1e-4), 0.0, 0.5)
        return table[np.mod(i, k)], table[np.mod(neighbour, k)], w.astype(np.float32)


@dataclass(frozen=True)
class Noise:
    """Smooth two-material blend driven by a sum of random plane waves (marble / paint).

    ``scale`` (mm) is the feature size; ``sharpness`` > 1 steepens the transitions.
    """

    a: int
    b: int
    scale: float
    seed: int
    sharpness: float = 3.0
    waves: int = 7

    def __call__(self, uv: np.ndarray, fw: np.ndarray) -> Blend:
        rng = np.random.default_rng(self.seed)
        ang = rng.uniform(0, np.pi, self.waves)
        freq = rng.uniform(0.5, 2.0, self.waves) * (2 * np.pi / self.scale)
        phase = rng.uniform(0, 2 * np.pi, self.waves)
        k = np.stack([np.cos(ang) * freq, np.sin(ang) * freq], axis=1).astype(np.float32)
        field = np.zeros(uv.shape[1], np.float32)
        for (ku, kv), ph in zip(k, phase.astype(np.float32), strict=True):
            field += np.sin(ku * uv[0] + kv * uv[1] + ph)
        field /= np.float32(np.sqrt(self.waves / 2))
        w = 1.0 / (1.0 + np.exp(-self.sharpness * field))
        n = uv.shape[1]
        return _full(n, self.a), _full(n, self.b), w.astype(np.float32)


@dataclass(frozen=True)
class Wood:
    """Warped stripes (wood grain) blending ``a`` (early wood) and ``b`` (late wood)."""

    a: int
    b: int
    period: float
    seed: int

    def __call__(self, uv: np.ndarray, fw: np.ndarray) -> Blend:
        rng = np.random.default_rng(self.seed)
        p1, p2 = rng.uniform(0, 2 * np.pi, 2)
        u, v = uv[0], uv[1]
        warp = 0.35 * self.period * np.sin(v / (4.0 * self.period) + p1) + 0.15 * self.period * (
            np.sin(v / (1.3 * self.period) + u / (9.0 * self.period) + p2)
        )
        x = (u + warp) / self.period
        w = 0.5 + 0.5 * np.sin(2 * np.pi * x) ** 3
        n = uv.shape[1]
        return _full(n, self.a), _full(n, self.b), w.astype(np.float32)
