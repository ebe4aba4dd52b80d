"""Vectorised ray casting of a capture through one camera, to Stokes maps and raw frames.

Per band of rows (bounded memory): cast the camera's pixel rays (s x s samples per pixel for
the ``small`` size) against every primitive, keep the nearest hit, texture it (two-material
blend), light it (lamps with shadow rays for scenes, plus ambient) and shade it into Stokes
per colour for each requested *view* camera.  Rendering for another view from the same hits
is how the truth gives the right camera's channels in the left camera's pixel grid.

Linearity keeps this cheap: each material's 3 colour responses per camera are precomputed
(``reflectance @ response``), so no pixel carries a spectrum.  After the bands, the Stokes maps
pass the lens PSF (Gaussian, ``rig.psf_sigma_um``) and are box-averaged to pixels; vignetting,
the polarizers and the sensor follow in ``sensor``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from ..core.layouts import get_layout
from .captures import Capture
from .geometry import Primitive, dot, matvec
from .optics import camera_rays, project, vignetting
from .rig import Camera, Rig, stable_seed
from .sensor import expose, intensity_cube, intensity_mosaic
from .shading import Lighting, Surface, shade, unit

BAND_ROWS = 128
"""Output rows rendered at once."""


@dataclass(frozen=True, eq=False)
class Rendered:
    """One rendered frame of one camera.

    ``raw``: (H, W) uint16 mosaic.  ``stokes``: (H, W, 3 colours, 3) float32 incident S0, S1, S2
    (full-scale units, after the lens PSF, before vignetting and polarizers).  ``depth_mm``:
    (H, W) float32 z of the surface hit by each pixel centre (camera frame), NaN for none.
    ``clean`` (lazy): (H, W, 3, 4) float32 noiseless expected value of every (colour, angle)
    including vignetting and black level, so ``mosaic(clean)`` quantised is the noiseless raw.

    Parameters
    ----------
    raw : numpy.ndarray
        (H, W) uint16 mosaic, DN.
    stokes : numpy.ndarray
        (H, W, 3, 3) float32 incident Stokes, full scale.
    depth_mm : numpy.ndarray
        (H, W) float32 depth, mm.
    vignetting : numpy.ndarray
        (H, W) relative vignetting gain.
    dark_level : float
        Black level, full scale.
    eta : float
        Polarizer diattenuation.
    layout : str
        Mosaic layout name.
    camera : str
        Camera name.
    extra : dict
        Further truth: ``hits`` (the surfaces hit) and ``mosaic`` (the noiseless mosaic before
        exposure).
    """

    raw: np.ndarray
    stokes: np.ndarray
    depth_mm: np.ndarray
    vignetting: np.ndarray
    dark_level: float
    eta: float
    layout: str
    camera: str
    extra: dict = field(default_factory=dict)

    @cached_property
    def clean(self) -> np.ndarray:
        """Noiseless expected sensor value per (colour, angle), (H, W, 3, 4) float32."""
        planes = np.moveaxis(self.stokes, (2, 3), (0, 1))
        return intensity_cube(planes, self.vignetting, self.dark_level, self.eta)


def cast(
    prims: tuple[Primitive, ...],
    o: np.ndarray,
    d: np.ndarray,
    candidates: list[np.ndarray | None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit distance (n,) (inf = miss) and primitive index (n,) int16 (-1 = miss).

    ``o`` is one origin (3,) or one per ray (3, n).  Each primitive is tested only on its
    ``candidates`` (ray indices, e.g. its screen-space box) if given, else on the rays that
    pass its bounding-sphere test.
    """
    t = np.full(d.shape[1], np.inf, np.float32)
    idx = np.full(d.shape[1], -1, np.int16)
    for k, prim in enumerate(prims):
        cand = prim.candidates(o, d) if candidates is None else candidates[k]
        if cand is None:
            tk = prim.intersect(o, d)
            better = tk < t
            t = np.where(better, tk, t)
            idx[better] = k
        elif len(cand):
            tk = prim.intersect(o if o.ndim == 1 else o[:, cand], d[:, cand])
            better = tk < t[cand]
            t[cand[better]] = tk[better]
            idx[cand[better]] = k
    return t, idx


def surface_at(
    prims: tuple[Primitive, ...], p: np.ndarray, d: np.ndarray, idx: np.ndarray, fw: np.ndarray
) -> Surface:
    """Geometry, optics and texture of hit points ``p`` (3, n) (all rays hit: idx >= 0).

    ``fw`` (n,) = pixel footprint (mm) across the ray; textures filter over it / cos(incidence).
    """
    n = p.shape[1]
    s = Surface(
        p=p,
        normal=np.empty((3, n), np.float32),
        ior=np.empty(n, np.float32),
        roughness=np.empty(n, np.float32),
        specular=np.empty(n, np.float32),
        mat_a=np.empty(n, np.int16),
        mat_b=np.empty(n, np.int16),
        mix=np.empty(n, np.float32),
    )
    for k, prim in enumerate(prims):
        sel = np.flatnonzero(idx == k)
        if not len(sel):
            continue
        normal, uv, face = prim.surface(p[:, sel])
        s.normal[:, sel] = normal
        s.ior[sel], s.roughness[sel], s.specular[sel] = prim.ior, prim.roughness, prim.specular
        cos = np.abs(dot(normal, d[:, sel]))
        width = fw[sel] / np.maximum(cos, 0.15)
        texs = prim.textures()
        groups = [(0, np.arange(len(sel)))]
        if len(texs) > 1:
            groups = [(int(f), np.flatnonzero(face == f)) for f in np.unique(face)]
        for f, fsel in groups:
            a, b, w = texs[f % len(texs)](uv[:, fsel], width[fsel])
            s.mat_a[sel[fsel]], s.mat_b[sel[fsel]], s.mix[sel[fsel]] = a, b, w
    return s


def lighting(rig: Rig, capture: Capture, s: Surface) -> Lighting:
    """Lamp directions, powers, shadow masks and total diffuse irradiance at the hit points."""
    to_light, power, lit = [], [], []
    irr = np.full(s.p.shape[1], rig.ambient, np.float32)
    # the lamps are above the table and in front of the backdrop: only bounded shapes occlude
    occluders = tuple(p for p in capture.primitives if np.isfinite(p.bound_radius))
    for light in rig.lights:
        ldir, dist = unit(np.asarray(light.position, np.float32)[:, None] - s.p)
        cos = dot(s.normal, ldir)
        ok = cos > 0
        if capture.shadows and occluders:
            # shadow rays from the lamp (a common origin) to the lit-facing points
            sel = np.flatnonzero(ok)
            lamp = np.asarray(light.position, np.float32)
            t, _ = cast(occluders, lamp, -ldir[:, sel])
            ok[sel] = t >= dist[sel] * np.float32(1 - 1e-5) - np.float32(0.05)
        p = (np.float32(light.power) / (dist * dist)).astype(np.float32)
        to_light.append(ldir)
        power.append(p)
        lit.append(ok)
        irr += np.where(ok, p * cos, np.float32(0))
    return Lighting(to_light, power, lit, irr, rig.ambient)


@functools.lru_cache(maxsize=16)
def _material_responses(capture: Capture, cam: Camera) -> np.ndarray:
    """Colour responses (3, n_materials) float32 of the capture's materials in one camera."""
    if not capture.materials:
        return np.zeros((3, 1), np.float32)
    return (cam.response_fine @ capture.reflectance.T).astype(np.float32)


def _blur_downsample(planes: np.ndarray, sigma_px: float, s: int) -> np.ndarray:
    """Lens PSF (Gaussian, render pixels) then s x s box average; planes (c, H*s, W*s).

    With ``s == 1`` the planes are blurred in place (no second full-size copy).
    """
    c, h, w = planes.shape
    out = planes if s == 1 else np.empty((c, h // s, w // s), np.float32)
    for i in range(c):
        img = planes[i]
        if sigma_px >= 0.3:
            cv2.GaussianBlur(img, (0, 0), sigma_px, dst=img, borderType=cv2.BORDER_REFLECT)
        if s > 1:
            out[i] = cv2.resize(img, (w // s, h // s), interpolation=cv2.INTER_AREA)
    return out


def screen_boxes(
    cam: Camera, prims: tuple[Primitive, ...], supersample: int
) -> list[tuple[int, int, int, int] | None]:
    """Per primitive, a conservative box (row0, row1, col0, col1) of render samples it may
    cover (projected bounding cube + margin), or None when unbounded / not in front."""
    w, h = cam.image_size
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    out: list[tuple[int, int, int, int] | None] = []
    for prim in prims:
        r = prim.bound_radius
        corners = prim.centre + r * cube
        if not np.isfinite(r) or np.any((corners - cam.centre) @ cam.R_world[2] < 1.0):
            out.append(None)
            continue
        uv = project(cam, corners)
        pad = 0.03 * (uv.max(0) - uv.min(0)) + 3.0
        lo = np.floor((uv.min(0) - pad + 0.5) * supersample).astype(int)
        hi = np.ceil((uv.max(0) + pad + 0.5) * supersample).astype(int)
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, [w * supersample, h * supersample])
        out.append((lo[1], hi[1], lo[0], hi[0]))
    return out


def _band_candidates(
    boxes: list[tuple[int, int, int, int] | None], r0: int, r1: int, width: int
) -> list[np.ndarray | None]:
    """Flat ray indices of rows r0..r1 (render samples) inside each primitive's box."""
    out: list[np.ndarray | None] = []
    for box in boxes:
        if box is None:
            out.append(None)
            continue
        b0, b1 = max(box[0], r0), min(box[1], r1)
        if b1 <= b0 or box[3] <= box[2]:
            out.append(np.empty(0, np.int64))
            continue
        rows = np.arange(b0 - r0, b1 - r0)[:, None] * width
        out.append((rows + np.arange(box[2], box[3])[None, :]).ravel())
    return out


def _empty_hits(h: int, w: int) -> dict[str, np.ndarray]:
    return {
        "p": np.full((3, h, w), np.nan, np.float32),
        "mat_a": np.full((h, w), -1, np.int16),
        "mat_b": np.full((h, w), -1, np.int16),
        "mix": np.zeros((h, w), np.float32),
    }


def render_stokes(
    rig: Rig,
    capture: Capture,
    cam: Camera,
    views: tuple[Camera, ...] | None = None,
    diffuse: bool = False,
) -> tuple[list[np.ndarray], np.ndarray, dict[str, np.ndarray]]:
    """Stokes planes of ``capture`` through ``cam``'s pixels, shaded toward each view camera.

    Returns one (3 colours, 3 Stokes, H, W) float32 array per view (default: ``cam`` itself),
    the depth map (H, W) float32 (camera z, NaN = no surface) and the pixel-centre hits
    (``p`` (3, H, W) world mm, ``mat_a``, ``mat_b``, ``mix`` (H, W)) for the truth.  With
    ``diffuse`` the hits also hold ``diffuse``: per view, the diffuse part of S0 (3 colours,
    H, W) float32 (same units, lens PSF and pixel averaging as the Stokes planes).
    """
    views = views or (cam,)
    h, w = cam.shape
    ss = rig.supersample
    rays = camera_rays(cam, ss)
    centre_rays = camera_rays(cam, 1)
    origin = cam.centre.astype(np.float32)
    rot_t = cam.R_world.T
    fw_per_mm = np.float32(1.0 / (cam.K[0, 0] * ss))
    n_planes = 12 if diffuse else 9  # 9 Stokes planes (+ 3 diffuse S0 planes)
    planes = [np.zeros((n_planes, h * ss, w * ss), np.float32) for _ in views]
    responses = [_material_responses(capture, v) for v in views]
    whites = [v.response_fine.sum(axis=1) for v in views]
    depth = np.full((h, w), np.nan, np.float32)
    hits = _empty_hits(h, w)
    prims = capture.primitives
    boxes = screen_boxes(cam, prims, ss)
    boxes1 = screen_boxes(cam, prims, 1) if ss > 1 else boxes
    for r0 in range(0, h, BAND_ROWS):
        r1 = min(h, r0 + BAND_ROWS)
        d = matvec(rot_t, rays[:, r0 * ss : r1 * ss].reshape(3, -1))
        t, idx = cast(prims, origin, d, _band_candidates(boxes, r0 * ss, r1 * ss, w * ss))
        hit = np.flatnonzero(np.isfinite(t))
        s = None
        if len(hit) and capture.lit:
            dh = d[:, hit]
            p = origin[:, None] + t[hit] * dh
            s = surface_at(prims, p, dh, idx[hit], t[hit] * fw_per_mm)
            light = lighting(rig, capture, s)
            for out, view, resp, white in zip(planes, views, responses, whites, strict=True):
                albedo = (1 - s.mix) * resp[:, s.mat_a] + s.mix * resp[:, s.mat_b]
                block = out[:, r0 * ss : r1 * ss].reshape(n_planes, -1)
                shaded = shade(s, light, view.centre, view.R_world, albedo, white)
                block[:9, hit] = shaded.reshape(9, -1)
                if diffuse:  # the diffuse term of ``shade``: irradiance x albedo
                    block[9:, hit] = light.irradiance * albedo
        # pixel-centre geometry (depth, truth)
        dcam = centre_rays[:, r0:r1].reshape(3, -1)
        if ss > 1:
            d = matvec(rot_t, dcam)
            t, idx = cast(prims, origin, d, _band_candidates(boxes1, r0, r1, w))
            hit = np.flatnonzero(np.isfinite(t))
            s = None
        if len(hit):
            dh = d[:, hit]
            p = origin[:, None] + t[hit] * dh
            depth[r0:r1].reshape(-1)[hit] = t[hit] * dcam[2, hit]
            hits["p"][:, r0:r1].reshape(3, -1)[:, hit] = p
            if s is None:
                s = surface_at(prims, p, dh, idx[hit], t[hit] * (fw_per_mm * ss))
            for key in ("mat_a", "mat_b", "mix"):
                hits[key][r0:r1].reshape(-1)[hit] = getattr(s, key)
    sigma = rig.psf_sigma_px * ss
    maps = [_blur_downsample(pl, sigma, ss) for pl in planes]
    if diffuse:
        hits["diffuse"] = [m[9:] for m in maps]
    return [m[:9].reshape(3, 3, h, w) for m in maps], depth, hits


@functools.lru_cache(maxsize=4)
def camera_vignetting(cam: Camera) -> np.ndarray:
    """The camera's vignetting map (H, W) float32 (cached, read-only)."""
    out = vignetting(cam)
    out.flags.writeable = False
    return out


def noise_rng(rig: Rig, capture: Capture, camera: str, seed: int) -> np.random.Generator:
    """The noise stream of one frame (stable across processes)."""
    ss = np.random.SeedSequence(
        [rig.seed, stable_seed(capture.kind, capture.name, camera), int(seed) & 0xFFFFFFFF]
    )
    return np.random.default_rng(ss)


def frame_from_planes(
    rig: Rig, capture: Capture, cam: Camera, planes: np.ndarray, noise: bool, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Raw frame (H, W) uint16 and expected mosaic (H, W) float32 from Stokes planes."""
    vig = camera_vignetting(cam)
    mos = intensity_mosaic(planes, vig, cam.sensor.dark_level, rig.eta, get_layout(rig.layout))
    rng = noise_rng(rig, capture, cam.name, seed) if noise else None
    return expose(mos, cam, rng), mos


def render_capture(
    rig: Rig, capture: Capture, camera: str, noise: bool = True, seed: int = 0
) -> Rendered:
    """Render ``capture`` through camera ``camera`` (bg | y) into a raw frame and its truth.

    ``seed`` selects the noise realisation (the fixed patterns belong to the rig).

    Parameters
    ----------
    rig : Rig
        The rig.
    capture : Capture
        What to render (no primitives: a dark frame).
    camera : str
        ``bg`` or ``y``.
    noise : bool
        Add sensor noise (False: the noiseless expected value, quantised).
    seed : int
        Noise realisation.

    Returns
    -------
    Rendered
        The raw frame and its truth.

    Raises
    ------
    InputError
        Unknown camera.
    """
    cam = rig.camera(camera)
    h, w = cam.shape
    if capture.primitives:
        (planes,), depth, hits = render_stokes(rig, capture, cam)
    else:
        planes = np.zeros((3, 3, h, w), np.float32)
        depth = np.full((h, w), np.nan, np.float32)
        hits = _empty_hits(h, w)
    raw, mos = frame_from_planes(rig, capture, cam, planes, noise, seed)
    return Rendered(
        raw=raw,
        stokes=np.moveaxis(planes, (0, 1), (2, 3)),
        depth_mm=depth,
        vignetting=camera_vignetting(cam),
        dark_level=cam.sensor.dark_level,
        eta=rig.eta,
        layout=rig.layout,
        camera=camera,
        extra={"hits": hits, "mosaic": mos},
    )
