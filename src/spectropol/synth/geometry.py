"""Analytic primitives for vectorised ray casting (world frame = left camera frame, mm).

Vectors are stored component-major, shape (3, n) (each component contiguous: the fast layout
for numpy).  Each primitive answers two batched questions for ``n`` rays ``o + t d`` (``d``
unit, float32; ``o`` (3,) or (3, n)):

* ``intersect(o, d)`` -> ``t`` (n,), ``inf`` where the ray misses;
* ``surface(p)`` at hit points -> outward unit normals (3, n), surface coordinates ``uv``
  (2, n) in mm for texturing, and a face index (boxes: one texture per face).

Optical properties ride on the primitive: refractive index ``ior`` (dielectric, ~1.5),
Beckmann roughness ``roughness`` of the specular lobe, ``specular`` weight (1 = bare dielectric
interface, 0 = none) and ``texture`` (one, or six for a box: -x, +x, -y, +y, -z, +z).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

EPS_T = 1e-3
"""Minimum hit distance (mm): avoids self-intersection of shadow rays."""

Texture = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products of (3, n) (or (3,)) vectors."""
    if a.ndim == 2 and b.ndim == 2:
        return np.einsum("ij,ij->j", a, b)
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``m @ v`` for a 3x3 matrix and (3, n) vectors, in float32."""
    m = np.asarray(m, np.float32)
    if v.ndim == 1:
        return m @ v.astype(np.float32)
    return np.stack([m[i, 0] * v[0] + m[i, 1] * v[1] + m[i, 2] * v[2] for i in range(3)])


def _col(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, np.float32).reshape(3, 1)


def rotation(rx_deg: float = 0.0, ry_deg: float = 0.0, rz_deg: float = 0.0) -> np.ndarray:
    """Rotation matrix R = Rz @ Ry @ Rx (degrees); columns are the local axes in world."""
    ax, ay, az = np.deg2rad([rx_deg, ry_deg, rz_deg])
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True, eq=False)
class Primitive:
    """Common optical properties; subclasses add the shape."""

    texture: Texture | Sequence[Texture]
    ior: float = 1.5
    roughness: float = 0.3
    specular: float = 1.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))

    def _local(self, p: np.ndarray) -> np.ndarray:
        """World points (3, n) or (3,) -> local coordinates."""
        c = np.asarray(self.centre, np.float32)
        q = p - (c if p.ndim == 1 else c[:, None])
        return matvec(self.axes.T, q)

    def _to_world(self, v: np.ndarray) -> np.ndarray:
        """Local directions (3, n) -> world directions."""
        return matvec(self.axes, v)

    @property
    def bound_radius(self) -> float:
        """Radius (mm) of a sphere about ``centre`` enclosing the shape (inf if unbounded)."""
        return np.inf

    def candidates(self, o: np.ndarray, d: np.ndarray) -> np.ndarray | None:
        """Indices of rays that may hit (bounding-sphere test), or None for all."""
        r = self.bound_radius
        if not np.isfinite(r):
            return None
        c = self.centre.astype(np.float32)
        if o.ndim == 1:  # common origin: a cone test
            oc = c - o
            dist = float(np.linalg.norm(oc))
            if dist <= r:
                return None
            cos_max = np.float32(np.sqrt(1.0 - (r / dist) ** 2))
            return np.flatnonzero(dot(d, oc / np.float32(dist)) >= cos_max)
        oc = c[:, None] - o
        b = dot(oc, d)
        dist2 = dot(oc, oc) - b * b
        return np.flatnonzero((dist2 <= np.float32(r * r)) & (b > -np.float32(r)))

    def textures(self) -> list[Texture]:
        """Textures per face index."""
        tex = self.texture
        return list(tex) if isinstance(tex, (list, tuple)) else [tex]


@dataclass(frozen=True, eq=False)
class Rect(Primitive):
    """A rectangle in the local x-y plane (normal = local -z, facing a camera looking +z).

    ``half`` = half sizes (mm) along local x and y; ``inf`` makes an unbounded plane.
    """

    half: tuple[float, float] = (np.inf, np.inf)

    @property
    def bound_radius(self) -> float:
        return float(np.hypot(*self.half))

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        n = self.axes[:, 2].astype(np.float32)
        c = self.centre.astype(np.float32)
        denom = dot(d, n)
        oc = c - o if o.ndim == 1 else c[:, None] - o
        with np.errstate(divide="ignore", invalid="ignore"):
            t = dot(oc, n) / denom
        ok = t > EPS_T
        if np.isfinite(self.half[0]) or np.isfinite(self.half[1]):
            p = self._local((o if o.ndim == 2 else o[:, None]) + t * d)
            ok &= (np.abs(p[0]) <= self.half[0]) & (np.abs(p[1]) <= self.half[1])
        return np.where(ok, t, np.inf).astype(np.float32)

    def surface(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        local = self._local(p)
        normal = np.broadcast_to(-self.axes[:, 2].astype(np.float32)[:, None], p.shape)
        return normal, local[:2], np.zeros(p.shape[1], np.int8)


@dataclass(frozen=True, eq=False)
class Sphere(Primitive):
    """A sphere of ``radius`` mm; uv = (longitude, latitude) arc lengths in mm."""

    radius: float = 50.0

    @property
    def bound_radius(self) -> float:
        return float(self.radius)

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        cen = self.centre.astype(np.float32)
        oc = o - (cen if o.ndim == 1 else cen[:, None])
        b = dot(oc, d)
        c = dot(oc, oc) - np.float32(self.radius**2)
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0.0))
        t = -b - root
        t = np.where(t > EPS_T, t, -b + root)
        return np.where((disc >= 0) & (t > EPS_T), t, np.inf).astype(np.float32)

    def surface(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        local = self._local(p) / np.float32(self.radius)
        normal = self._to_world(local)
        lon = np.arctan2(local[0], local[2])
        lat = np.arcsin(np.clip(local[1], -1, 1))
        uv = np.stack([lon, lat]) * np.float32(self.radius)
        return normal, uv.astype(np.float32), np.zeros(p.shape[1], np.int8)


@dataclass(frozen=True, eq=False)
class Box(Primitive):
    """An oriented box of half sizes ``half`` (mm) along its local axes."""

    half: tuple[float, float, float] = (50.0, 50.0, 50.0)

    @property
    def bound_radius(self) -> float:
        return float(np.linalg.norm(self.half))

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        ol = self._local(o)
        dl = matvec(self.axes.T, d)
        tmin = np.full(d.shape[1], -np.inf, np.float32)
        tmax = np.full(d.shape[1], np.inf, np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            for i, h in enumerate(self.half):
                t1 = (-np.float32(h) - ol[i]) / dl[i]
                t2 = (np.float32(h) - ol[i]) / dl[i]
                tmin = np.fmax(tmin, np.minimum(t1, t2))
                tmax = np.fmin(tmax, np.maximum(t1, t2))
        t = np.where(tmin > EPS_T, tmin, tmax)
        ok = (tmax >= tmin) & (t > EPS_T)
        return np.where(ok, t, np.inf).astype(np.float32)

    def surface(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        local = self._local(p)
        h = np.asarray(self.half, np.float32)[:, None]
        axis = np.argmax(np.abs(local) / h, axis=0)
        cols = np.arange(p.shape[1])
        sign = np.sign(local[axis, cols])
        normal_l = np.zeros_like(local)
        normal_l[axis, cols] = sign
        # uv: the two other local coordinates
        others = np.array([[1, 2], [0, 2], [0, 1]])[axis].T
        uv = np.take_along_axis(local, others, axis=0)
        face = (2 * axis + (sign > 0)).astype(np.int8)
        return self._to_world(normal_l), uv, face


@dataclass(frozen=True, eq=False)
class Cylinder(Primitive):
    """A capped cylinder along its local y axis: ``radius``, ``half_height`` (mm).

    Face 0 = side (uv = arc length, height), 1 = caps (uv = local x, z).
    """

    radius: float = 30.0
    half_height: float = 50.0

    @property
    def bound_radius(self) -> float:
        return float(np.hypot(self.radius, self.half_height))

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        ol = self._local(o)
        if ol.ndim == 1:
            ol = np.broadcast_to(ol[:, None], d.shape)
        dl = matvec(self.axes.T, d)
        r2 = np.float32(self.radius**2)
        a = dl[0] ** 2 + dl[2] ** 2
        b = ol[0] * dl[0] + ol[2] * dl[2]
        c = ol[0] ** 2 + ol[2] ** 2 - r2
        disc = b * b - a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        best = np.full(d.shape[1], np.inf, np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in ((-b - root) / a, (-b + root) / a):
                y = ol[1] + t * dl[1]
                ok = (disc >= 0) & (t > EPS_T) & (np.abs(y) <= self.half_height)
                best = np.where(ok & (t < best), t, best)
            for cap in (-self.half_height, self.half_height):
                t = (np.float32(cap) - ol[1]) / dl[1]
                x = ol[0] + t * dl[0]
                z = ol[2] + t * dl[2]
                ok = (t > EPS_T) & (x * x + z * z <= r2)
                best = np.where(ok & (t < best), t, best)
        return best.astype(np.float32)

    def surface(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        local = self._local(p)
        on_cap = np.abs(local[1]) >= self.half_height - 1e-2
        side = np.stack([local[0], np.zeros(p.shape[1], np.float32), local[2]])
        side /= np.maximum(np.sqrt(dot(side, side)), 1e-6)
        cap = np.zeros_like(local)
        cap[1] = np.sign(local[1])
        normal_l = np.where(on_cap, cap, side)
        arc = np.arctan2(local[0], local[2]) * np.float32(self.radius)
        uv = np.where(on_cap, np.stack([local[0], local[2]]), np.stack([arc, local[1]]))
        face = on_cap.astype(np.int8)
        return self._to_world(normal_l), uv.astype(np.float32), face
