"""Config ``products:`` resolved per source, the colour recipe and M."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.constants import WAVELENGTHS_NM
from ..core.errors import InputError
from .colour import ColourRecipe, cmfs, published_recipe, standard_recipe
from .polarimetry import INTENSITY_MODES

log = logging.getLogger(__name__)

READ_NOISE_FULL_SCALE: float = 1.05 / 4095
"""Read noise of one raw sample, full-scale units: 1.05 DN of a 12-bit IMX250MYR (temporal std
of the shared sample session's dark frames; 2.4 e- at 2.6 e-/DN plus quantisation give 0.97 DN).
Flat-fielding keeps full-scale units (a corrected white reads its mean level, S0 ~ 1)."""

NOISE_FLOOR_SIGMAS: float = 4.0
"""The default floor in sigmas of S1 (= S2 = sqrt(2) x read noise; demosaicking only lowers
it): an unpolarized pixel at the floor reads DoLP > 1 with probability exp(-4^2/2) = 3e-4."""

DEFAULT_TILE_ROWS = 64
"""Rows per tile: two tiles' buffers (~110 MB at 1920 columns) stay in a server's last-level
cache; 256-row tiles ran 1.2x slower (products benchmark, 1330 x 1920, 2 cores)."""

DEFAULT_MIN_S0: float = round(NOISE_FLOOR_SIGMAS * math.sqrt(2) * READ_NOISE_FULL_SCALE, 4)
"""The fused cube's default ``products.min_s0``: 4 x sqrt(2) x 1.05 / 4095 = 0.0015 (~6 DN)."""


@dataclass(frozen=True)
class ProductSettings:
    """Config ``products:``; ``intensity`` and ``recipe`` as in polarimetry / colour.

    ``min_s0``: the noise floor (intensity units of the source) at or under which DoLP/AoLP
    are NaN and ``defined`` False; ``tile_rows``: rows per tile (and per zarr chunk row).

    Parameters
    ----------
    intensity : str
        Total-intensity mode (``polarimetry.INTENSITY_MODES``).
    recipe : str
        Colour recipe, ``standard`` or ``published``.
    illuminant : str
        Illuminant of the standard recipe (e.g. D65).
    tile_rows : int
        Rows per tile.
    min_s0 : float
        Noise floor of S0, intensity units of the source.

    Examples
    --------
    >>> ProductSettings().tile_rows == DEFAULT_TILE_ROWS, ProductSettings().min_s0
    (True, 0.0015)
    """

    intensity: str = "half_sum"
    recipe: str = "standard"
    illuminant: str = "D65"
    tile_rows: int = DEFAULT_TILE_ROWS
    min_s0: float = DEFAULT_MIN_S0


def resolve_settings(
    cfg: Mapping[str, Any] | None, source: str, spectral_intensity: str | None = None
) -> ProductSettings:
    """Settings from config ``products:``; missing / ``auto`` values follow the source.

    In published mode ``auto`` means the published scripts (i0_i90, published recipe, DoLP
    wherever S0 > 0); otherwise the intensity M was fitted with (``spectral_intensity``,
    default half_sum, the method's text), the standard recipe and the read-noise floor
    ``DEFAULT_MIN_S0``. An explicit intensity other than M's is logged.

    Parameters
    ----------
    cfg : mapping or None
        Config ``products:``.
    source : str
        The run's source (``published``, ``raw`` or ``synthetic``).
    spectral_intensity : str, optional
        Config ``spectral.intensity``, the intensity M was fitted with.

    Returns
    -------
    ProductSettings
        The resolved settings.

    Raises
    ------
    InputError
        ``min_s0`` not a number >= 0, unknown intensity or recipe, or ``tile_rows < 1``.

    Examples
    --------
    >>> published = resolve_settings({}, "published")
    >>> published.intensity, published.recipe, published.min_s0
    ('i0_i90', 'published', 0.0)
    >>> resolve_settings({"min_s0": "auto"}, "synthetic").min_s0 == DEFAULT_MIN_S0
    True
    """
    cfg = dict(cfg or {})
    published = source == "published"
    fitted = spectral_intensity or "half_sum"
    auto = {
        "intensity": "i0_i90" if published else fitted,
        "recipe": "published" if published else "standard",
        "min_s0": 0.0 if published else DEFAULT_MIN_S0,
    }
    for key, value in auto.items():
        if cfg.get(key) in (None, "auto"):
            cfg[key] = value
    try:
        min_s0 = float(cfg["min_s0"])
    except (TypeError, ValueError):
        min_s0 = math.nan
    if not (math.isfinite(min_s0) and min_s0 >= 0):
        raise InputError(
            f"config products.min_s0 is {cfg['min_s0']!r}",
            fix=f"use auto or a number >= 0 (intensity units; the read-noise floor is "
            f"{DEFAULT_MIN_S0})",
        )
    settings = ProductSettings(
        intensity=str(cfg["intensity"]),
        recipe=str(cfg["recipe"]),
        illuminant=str(cfg.get("illuminant") or "D65"),
        tile_rows=int(cfg.get("tile_rows") or DEFAULT_TILE_ROWS),
        min_s0=min_s0,
    )
    if settings.intensity not in INTENSITY_MODES:
        raise InputError(
            f"config products.intensity is {settings.intensity!r}",
            fix=f"use one of {INTENSITY_MODES}",
        )
    if settings.recipe not in ("standard", "published"):
        raise InputError(
            f"config products.recipe is {settings.recipe!r}", fix="use standard or published"
        )
    if settings.tile_rows < 1:
        raise InputError("config products.tile_rows must be positive")
    if not published and settings.intensity != fitted:
        log.warning(
            "products.intensity %s differs from spectral.intensity %s that M was fitted with: "
            "reflectance scales differ",
            settings.intensity,
            fitted,
        )
    return settings


def make_recipe(settings: ProductSettings, cmf_table: np.ndarray | None = None) -> ColourRecipe:
    """The colour recipe of ``settings``; ``cmf_table`` (n, 4) for the published one, by default
    colour-science's CIE 1931 2-degree table (the database's ``ciexyz31.csv`` holds the same).

    Parameters
    ----------
    settings : ProductSettings
        ``recipe`` and ``illuminant``.
    cmf_table : numpy.ndarray, optional
        (n, 4) wavelength nm, x-bar, y-bar, z-bar (published recipe only).

    Returns
    -------
    ColourRecipe
        ``colour.standard_recipe(illuminant)`` or ``colour.published_recipe(cmf_table)``.

    Raises
    ------
    InputError
        An unknown illuminant for the standard recipe.

    Examples
    --------
    >>> make_recipe(ProductSettings()).name
    'standard:D65'
    >>> make_recipe(ProductSettings(recipe="published")).name.startswith("published")
    True
    """
    if settings.recipe == "standard":
        try:
            return standard_recipe(settings.illuminant)
        except ValueError as exc:
            raise InputError(str(exc), fix="set products.illuminant, e.g. D65, A, E") from None
    if cmf_table is None:  # outside published mode: colour-science's copy of the same table
        cmf_table = np.column_stack([WAVELENGTHS_NM, cmfs()])
    return published_recipe(cmf_table)


def load_matrix(path: str | Path) -> np.ndarray:
    """M (36, 6) float64 from a labelled CSV (wavelength_nm rows 380..730, channel columns).

    Parameters
    ----------
    path : str or pathlib.Path
        ``M.csv`` (or ``M.zarr``), read by ``spectropol.spectral.read_matrix``.

    Returns
    -------
    numpy.ndarray
        (36, 6) float64, channels in ``CHANNELS`` order.

    Raises
    ------
    InputError
        As ``read_matrix``.

    Examples
    --------
    >>> import tempfile
    >>> import xarray as xr
    >>> from spectropol.core.constants import CHANNELS
    >>> from spectropol.spectral import write_matrix
    >>> M = xr.DataArray(np.full((36, 6), 0.5), dims=("wavelength", "channel"),
    ...                  coords={"wavelength": WAVELENGTHS_NM, "channel": list(CHANNELS)})
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_matrix(M, f"{folder}/M.csv", f"{folder}/M.zarr")
    ...     matrix = load_matrix(f"{folder}/M.csv")
    >>> matrix.shape, matrix.dtype, float(matrix.max())
    ((36, 6), dtype('float64'), 0.5)
    """
    from ..spectral import read_matrix

    return read_matrix(path).to_numpy()
