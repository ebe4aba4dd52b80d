"""The synthetic two-camera rig: geometry, spectral responses, lighting and sensor constants.

World frame = the left camera's frame (OpenCV: x right, y down, z forward; mm).  The right
camera sits ``baseline_mm`` along +x, toed in by ``vergence_deg`` (plus a small seeded
misalignment), so OpenCV's stereo extrinsics are ``x_right = R x_left + T``.

Each camera is a pinhole with a 12 mm lens and 3.45 um pixels at 2448 x 2048 (``full``);
``small`` keeps the field of view at 612 x 512 (pixels 4x larger).  Distortion is mild radial
(OpenCV order k1, k2, p1, p2, k3).  The same lamps light every capture: a halogen key lamp
above-left, a weaker fill lamp right, and ambient light; irradiance is normalised to 1 at the
centre of the white target (a plane 600 mm in front of the left camera).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.constants import CAMERA_FILTERS, CAMERAS, COLOURS, WAVELENGTHS_NM
from ..core.errors import InputError
from ..core.illuminants import illuminant_spd
from .geometry import rotation
from .plan import BIT_DEPTH, LAYOUT, SIZES, WHITE_REFLECTANCE, resolve_config
from .spectra import (
    FINE_NM,
    ILLUMINANT_UNIT_NM,
    camera_response,
    fine_to_coarse_matrix,
    sensor_qe,
)

FOCAL_MM = 12.0
PIXEL_UM_FULL = 3.45
WHITE_TARGET_MM = 600.0
"""Distance of the white (flat-field) target from the left camera."""
WHITE_TARGET_LEVEL = 0.62
"""Per-angle level (full scale) of the white target's brightest channel at its centre."""


@dataclass(frozen=True)
class Sensor:
    """Radiometric constants of one camera (12-bit ADC)."""

    bit_depth: int = BIT_DEPTH
    full_well_e: float = 10500.0
    gain_e_per_dn: float = 10500.0 / (4095 - 60)
    read_noise_e: float = 2.4
    dark_offset_dn: float = 60.0
    dsnu_dn: float = 1.2
    column_fpn_dn: float = 0.7
    prnu: float = 0.008
    hot_pixel_fraction: float = 1.2e-5
    min_hot_pixels: int = 8
    hot_dn: tuple[float, float] = (250.0, 3500.0)

    @property
    def full_scale_dn(self) -> float:
        """Digital full scale 2^bit_depth - 1."""
        return float((1 << self.bit_depth) - 1)

    @property
    def dark_level(self) -> float:
        """Dark offset in units of full scale."""
        return self.dark_offset_dn / self.full_scale_dn


@dataclass(frozen=True, eq=False)
class Camera:
    """One CPFA camera: intrinsics, pose in the world (left camera) frame, response, sensor.

    Made by ``make_rig``.

    Parameters
    ----------
    name : str
        Camera name (``bg`` or ``y``).
    filter : str
        Its filter (``CAMERA_FILTERS``).
    K : numpy.ndarray
        Camera matrix (3, 3), px.
    D : numpy.ndarray
        Distortion (k1, k2, p1, p2, k3), dimensionless.
    R_world, t_world : numpy.ndarray
        Pose: a world point X (mm) is at ``R_world @ X + t_world`` in the camera frame.
    image_size : tuple of int
        (width, height) px.
    response : numpy.ndarray
        (3 colours, 36) response on ``WAVELENGTHS_NM``, exposure included.
    response_fine : numpy.ndarray
        (3 colours, len(FINE_NM)) the same on the fine grid.
    exposure : float
        Scale making the white target's brightest channel read ``WHITE_TARGET_LEVEL``.
    vignetting_strength : float
        Coefficient of the radial term ``1 - strength * r^2`` of the vignetting (times cos^4).
    vignetting_centre : tuple of float
        Offset of the vignetting centre from the principal point, fractions of width, height.
    sensor : Sensor
        Radiometric constants (12-bit ADC, noise, fixed patterns).
    seed : int
        Seed of the camera's fixed patterns.
    """

    name: str
    filter: str
    K: np.ndarray
    D: np.ndarray
    R_world: np.ndarray
    t_world: np.ndarray
    image_size: tuple[int, int]
    response: np.ndarray
    response_fine: np.ndarray
    exposure: float
    vignetting_strength: float
    vignetting_centre: tuple[float, float]
    sensor: Sensor = field(default_factory=Sensor)
    seed: int = 0

    @property
    def centre(self) -> np.ndarray:
        """Projection centre in world coordinates (mm)."""
        return -self.R_world.T @ self.t_world

    @property
    def shape(self) -> tuple[int, int]:
        """Frame shape (rows, columns)."""
        return self.image_size[1], self.image_size[0]


@dataclass(frozen=True)
class Light:
    """An isotropic point lamp: position (mm, world) and relative power."""

    position: tuple[float, float, float]
    power: float


@dataclass(frozen=True, eq=False)
class Rig:
    """The synthetic rig.  ``left``/``right`` are camera names; cameras by ``rig.cameras[name]``.

    Made by ``make_rig`` from config ``synthetic:``; world frame = the left camera's (mm).

    Parameters
    ----------
    size : str
        ``full`` (2448 x 2048) or ``small`` (612 x 512).
    seed : int
        The session seed.
    left, right : str
        Camera names.
    cameras : dict of str to Camera
        Both cameras.
    R, T : numpy.ndarray
        Stereo extrinsics (3, 3) and (3,) mm, ``x_right = R x_left + T``.
    illuminant : str
        ``A`` or ``D65``.
    illuminant_spd : numpy.ndarray
        Its spectral power on ``fine_nm``.
    qe : numpy.ndarray
        (3 colours, len(fine_nm)) sensor quantum efficiency.
    extinction_ratio : float
        Polarizer extinction ratio (> 1).
    lights : tuple of Light
        The point lamps.
    ambient : float
        Ambient irradiance, relative.
    psf_sigma_um : float
        Lens PSF Gaussian sigma, um.
    supersample : int
        Rays per pixel side.
    pixel_um : float
        Pixel pitch, um.
    pixel_aperture_sigma_px : float
        Pixel aperture blur, px.
    bit_depth : int
        ADC bit depth.
    layout : str
        Mosaic layout name.
    wavelengths_nm, fine_nm : numpy.ndarray
        The 36-band grid and the fine rendering grid, nm.

    Examples
    --------
    >>> rig = make_rig({"size": "small"})
    >>> rig.left, rig.right, rig.image_size, round(rig.baseline_mm, 3)
    ('bg', 'y', (612, 512), 80.0)
    >>> rig.cameras["bg"].shape, rig.cameras["bg"].response.shape
    ((512, 612), (3, 36))
    """

    size: str
    seed: int
    left: str
    right: str
    cameras: dict[str, Camera]
    R: np.ndarray
    T: np.ndarray
    illuminant: str
    illuminant_spd: np.ndarray
    qe: np.ndarray
    extinction_ratio: float
    lights: tuple[Light, ...]
    ambient: float
    psf_sigma_um: float
    supersample: int
    pixel_um: float
    pixel_aperture_sigma_px: float = 0.4
    bit_depth: int = BIT_DEPTH
    layout: str = LAYOUT
    wavelengths_nm: np.ndarray = field(default_factory=lambda: WAVELENGTHS_NM.copy())
    fine_nm: np.ndarray = field(default_factory=lambda: FINE_NM.copy())

    @property
    def eta(self) -> float:
        """Polarizer diattenuation (ER - 1) / (ER + 1)."""
        er = self.extinction_ratio
        return (er - 1.0) / (er + 1.0)

    @property
    def psf_sigma_px(self) -> float:
        """Gaussian blur (px) standing for the lens PSF and the pixel aperture together."""
        return float(np.hypot(self.psf_sigma_um / self.pixel_um, self.pixel_aperture_sigma_px))

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) of both cameras."""
        return self.cameras[self.left].image_size

    @property
    def baseline_mm(self) -> float:
        """Distance between the projection centres."""
        return float(np.linalg.norm(self.T))

    def camera(self, name: str) -> Camera:
        """Camera by name, InputError if unknown."""
        if name not in self.cameras:
            raise InputError(f"unknown camera {name!r}", fix=f"use one of {CAMERAS}")
        return self.cameras[name]


def stable_seed(*parts: Any) -> int:
    """A 32-bit seed from strings/ints, stable across processes (unlike ``hash``)."""
    return zlib.crc32("|".join(str(p) for p in parts).encode()) & 0xFFFFFFFF


def irradiance(
    lights: tuple[Light, ...], ambient: float, p: np.ndarray, n: np.ndarray
) -> np.ndarray:
    """Unshadowed irradiance (relative) at points ``p`` with unit normals ``n`` (both (k, 3))."""
    total = np.full(len(p), ambient, dtype=np.float64)
    for light in lights:
        v = np.asarray(light.position) - p
        d2 = np.sum(v * v, axis=1)
        cos = np.sum(v * n, axis=1) / np.sqrt(d2)
        total += light.power * np.maximum(cos, 0.0) / d2
    return total


def _lights() -> tuple[tuple[Light, ...], float]:
    key = Light((-330.0, -420.0, 80.0), 1.0)
    fill = Light((420.0, -260.0, 40.0), 0.3)
    lights = (key, fill)
    ambient_frac = 0.12
    centre = np.array([[0.0, 0.0, WHITE_TARGET_MM]])
    normal = np.array([[0.0, 0.0, -1.0]])
    direct = irradiance(lights, 0.0, centre, normal)[0]
    scale = (1.0 - ambient_frac) / direct
    scaled = tuple(Light(li.position, li.power * scale) for li in lights)
    return scaled, ambient_frac


def _intrinsics(rng: np.random.Generator, size: str) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = SIZES[size]
    scale = SIZES["full"][1] / cols
    f = FOCAL_MM / (pixel_pitch_um(size) * 1e-3)
    fx = f * (1.0 + rng.normal(0, 0.003))
    fy = fx * (1.0 + rng.normal(0, 0.0005))
    cx = (cols - 1) / 2 + rng.normal(0, 8.0) / scale
    cy = (rows - 1) / 2 + rng.normal(0, 8.0) / scale
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    d = np.array([-0.09 + rng.normal(0, 0.01), 0.06 + rng.normal(0, 0.01), 0.0, 0.0, 0.0])
    return k, d


def make_rig(cfg: Mapping[str, Any] | None = None) -> Rig:
    """Build the rig from config ``synthetic:`` (missing keys take ``DEFAULTS``).

    Deterministic in the config: intrinsics, the right camera's misalignment, vignetting and
    fixed-pattern seeds are drawn from ``stable_seed`` streams of ``seed`` and camera name.

    Parameters
    ----------
    cfg : mapping, optional
        Config ``synthetic:`` (``size``, ``seed``, ``illuminant``, ``extinction_ratio``,
        ``baseline_mm``, ``vergence_deg``, ``left``); None values take the defaults.

    Returns
    -------
    Rig
        The rig.

    Raises
    ------
    InputError
        A value out of range (``resolve_config``).

    Examples
    --------
    >>> rig = make_rig({"size": "small", "left": "y"})
    >>> rig.left, rig.cameras["y"].shape, rig.illuminant
    ('y', (512, 612), 'A')
    """
    c = resolve_config(cfg)
    seed = int(c["seed"])
    size = str(c["size"])
    left = str(c["left"])
    right = next(cam for cam in CAMERAS if cam != left)
    illuminant = str(c["illuminant"]).upper()
    lights, ambient = _lights()
    verg = float(c["vergence_deg"])
    baseline = float(c["baseline_mm"])
    to_coarse = fine_to_coarse_matrix()
    cameras: dict[str, Camera] = {}
    for name in CAMERAS:
        rng = np.random.default_rng(stable_seed("camera", seed, name))
        k, d = _intrinsics(rng, size)
        if name == left:
            r_world, t_world = np.eye(3), np.zeros(3)
        else:
            # toe-in about y, plus a small pitch/roll misalignment
            r_cam = rotation(rng.normal(0, 0.25), -verg, rng.normal(0, 0.25))
            r_world = r_cam.T
            t_world = -r_world @ np.array([baseline, rng.normal(0, 0.5), rng.normal(0, 0.5)])
        raw = camera_response(CAMERA_FILTERS[name], illuminant)
        # exposure: the white target at irradiance 1 -> WHITE_TARGET_LEVEL
        white_s0 = (raw * WHITE_REFLECTANCE).sum(axis=1).max()
        exposure = 2.0 * WHITE_TARGET_LEVEL / white_s0
        fine = raw * exposure
        cameras[name] = Camera(
            name=name,
            filter=CAMERA_FILTERS[name],
            K=k,
            D=d,
            R_world=r_world,
            t_world=t_world,
            image_size=(SIZES[size][1], SIZES[size][0]),
            response=fine @ to_coarse,
            response_fine=fine,
            exposure=float(exposure),
            vignetting_strength=float(0.12 + rng.normal(0, 0.02)),
            vignetting_centre=(float(rng.normal(0, 0.03)), float(rng.normal(0, 0.03))),
            seed=stable_seed("sensor", seed, name),
        )
    lcam, rcam = cameras[left], cameras[right]
    r_stereo = rcam.R_world @ lcam.R_world.T
    t_stereo = rcam.t_world - r_stereo @ lcam.t_world
    return Rig(
        size=size,
        seed=seed,
        left=left,
        right=right,
        cameras=cameras,
        R=r_stereo,
        T=t_stereo,
        illuminant=illuminant,
        illuminant_spd=illuminant_spd(illuminant, FINE_NM, normalise_nm=ILLUMINANT_UNIT_NM),
        qe=sensor_qe(),
        extinction_ratio=float(c["extinction_ratio"]),
        lights=lights,
        ambient=ambient,
        psf_sigma_um=2.0,
        supersample=1,
        pixel_um=pixel_pitch_um(size),
    )


def pixel_pitch_um(size: str) -> float:
    """Pixel pitch (um) at ``size``."""
    return PIXEL_UM_FULL * SIZES["full"][1] / SIZES[size][1]


__all__ = ["COLOURS", "Camera", "Light", "Rig", "Sensor", "make_rig", "stable_seed"]
