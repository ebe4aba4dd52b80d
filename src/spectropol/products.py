"""Per-scene products: Stokes, reflectance, colour, and their files, computed in row tiles.

A *tile source* yields the normalised intensities of ``tile_rows`` image rows at a time as
(channel, angle, y, x) float32 plus a validity mask: ``FusedCube`` (a fused 24-channel cube
zarr) or ``spectropol.io.published.PublishedScene`` (the published Data TIFFs). Per tile:

1. Stokes S0 S1 S2, DoLP, AoLP, U per channel (``spectropol.polarimetry``); pixels outside
   ``valid`` are NaN in every float product.
2. Reflectance r = M S0 and r' = M U: one float32 (36 x 6) matrix product over the tile's pixels
   (single-threaded BLAS), into one of two reused tile buffers.
3. XYZ of r and r' through the recipe's (3 x 6) matrix ``weights.T @ M`` (``spectropol.colour``).

Stokes and reflectance tiles go into their zarr stores' row ranges (one chunk row per tile),
written by a background thread while the next tile is computed, so at most two tiles of the
36-band cube exist at a time. Only the small whole-image
arrays are kept: XYZ of r and r' (2 x 3 bands) and the broadband (channel-summed) Stokes used
for the DoLP/AoLP images. Colour is finished after the last tile, which gives the published
recipe its image-wide XYZ maximum without a second pass.

Image files (8-bit PNG): ``srgb.png`` / ``srgb_unpolarized.png`` (colour of r / r'; with the
published recipe each is divided by its own XYZ maximum, as the recipe is applied to r');
``dolp.png``: broadband DoLP (from the channel-summed Stokes) mapped linearly 0..1 onto viridis
(values above 1 saturate); ``aolp.png``: broadband AoLP, -90..90 deg mapped onto the cyclic
twilight map; both with a labelled colour bar below the image and undefined pixels black;
``preview.png``: a one-page montage of these plus S0 and mean spectra.
"""

from __future__ import annotations

import contextlib
import logging
import time
import warnings
from collections.abc import Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import xarray as xr

from .colour import ColourRecipe, cmfs, published_recipe, standard_recipe
from .constants import ANGLES_DEG, CAMERAS, CHANNELS, WAVELENGTHS_NM
from .errors import InputError
from .io import atomic_path, read_zarr, write_png
from .io.zarrio import COMPLETE_ATTR
from .polarimetry import AOLP_RANGE_DEG, INTENSITY_MODES, Stokes, dolp_aolp, stokes

log = logging.getLogger(__name__)

PRODUCT_FILES: dict[str, str] = {
    "stokes": "stokes.zarr",
    "reflectance": "reflectance.zarr",
    "srgb": "srgb.png",
    "srgb_unpolarized": "srgb_unpolarized.png",
    "dolp": "dolp.png",
    "aolp": "aolp.png",
    "preview": "preview.png",
}
"""The files of ``results/products/<scene>/``, keyed by product."""

STOKES_VARS: tuple[str, ...] = ("S0", "S1", "S2", "DoLP", "AoLP", "U")
SOURCES: tuple[str, ...] = ("I", "U")
"""Reflectance sources: ``I`` = r from S0, ``U`` = r' from the unpolarized part."""


@dataclass(frozen=True)
class ProductSettings:
    """Config ``products:``; ``intensity`` and ``recipe`` as in polarimetry / colour."""

    intensity: str = "half_sum"
    recipe: str = "standard"
    illuminant: str = "D65"
    tile_rows: int = 256


def resolve_settings(
    cfg: Mapping[str, Any] | None, source: str, spectral_intensity: str | None = None
) -> ProductSettings:
    """Settings from config ``products:``; missing / ``auto`` values follow the source.

    In published mode ``auto`` means the published scripts (i0_i90, published recipe);
    otherwise the intensity M was fitted with (``spectral_intensity``, default half_sum, the
    method's text) and the standard recipe. An explicit intensity other than M's is logged.
    """
    cfg = dict(cfg or {})
    published = source == "published"
    fitted = spectral_intensity or "half_sum"
    auto = {
        "intensity": "i0_i90" if published else fitted,
        "recipe": "published" if published else "standard",
    }
    for key, value in auto.items():
        if cfg.get(key) in (None, "auto"):
            cfg[key] = value
    settings = ProductSettings(
        intensity=str(cfg["intensity"]),
        recipe=str(cfg["recipe"]),
        illuminant=str(cfg.get("illuminant") or "D65"),
        tile_rows=int(cfg.get("tile_rows") or 256),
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


def product_paths(scene: str, root: str | Path = "results/products") -> dict[str, str]:
    """Output paths of one scene's products, keyed as in ``PRODUCT_FILES``."""
    return {key: str(Path(root) / scene / name) for key, name in PRODUCT_FILES.items()}


def scene_inputs(plan: Any, scene: str) -> dict[str, str]:
    """Inputs of rule ``scene_products`` for ``scene`` of a ``spectropol.workflow.Plan``:
    the published pair + Misc files in published mode, else the fused cube and M.csv."""
    plan.check_name("scenes", scene)
    if plan.source == "published":
        from .io.published import data_path, misc_paths

        inputs = {cam: str(data_path(plan.raw_dir, cam, scene)) for cam in CAMERAS}
        return inputs | {k: str(v) for k, v in misc_paths(plan.raw_dir).items()}
    return {
        "cube": f"results/cubes/scenes/{scene}.zarr",
        "matrix": "results/calibration/spectral/M.csv",
    }


def make_recipe(settings: ProductSettings, cmf_table: np.ndarray | None = None) -> ColourRecipe:
    """The colour recipe of ``settings``; ``cmf_table`` (n, 4) for the published one, by default
    colour-science's CIE 1931 2-degree table (the database's ``ciexyz31.csv`` holds the same)."""
    if settings.recipe == "standard":
        try:
            return standard_recipe(settings.illuminant)
        except ValueError as exc:
            raise InputError(str(exc), fix="set products.illuminant, e.g. D65, A, E") from None
    if cmf_table is None:  # outside published mode: colour-science's copy of the same table
        cmf_table = np.column_stack([WAVELENGTHS_NM, cmfs()])
    return published_recipe(cmf_table)


def load_matrix(path: str | Path) -> np.ndarray:
    """M (36, 6) float64 from a labelled CSV (wavelength_nm rows 380..730, channel columns)."""
    from .spectral import read_matrix

    return read_matrix(path).to_numpy()


class TileSource(Protocol):
    """Row tiles of normalised intensities (channel, angle, y, x) in CHANNELS/ANGLES order."""

    shape: tuple[int, int]

    def tile(self, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """(intensity (6, 4, h, W) float32, valid (h, W) bool) of image ``rows``."""
        ...


class FusedCube:
    """A fused cube store ``results/cubes/scenes/<scene>.zarr`` read row tile by row tile."""

    def __init__(self, path: str | Path):
        ds = read_zarr(path, ("intensity", "valid"), load=False)
        da = ds["intensity"]
        if da.dims != ("channel", "angle", "y", "x"):
            raise InputError(
                f"intensity has dims {da.dims}, expected (channel, angle, y, x)",
                path=path,
                fix="rerun fuse_capture",
            )
        have_c = [str(c) for c in da["channel"].values]
        have_a = [int(a) for a in da["angle"].values]
        if sorted(have_c) != sorted(CHANNELS) or sorted(have_a) != sorted(ANGLES_DEG):
            raise InputError(
                f"cube labels {have_c} x {have_a} are not {CHANNELS} x {ANGLES_DEG}",
                path=path,
                fix="rerun fuse_capture",
            )
        self._ci = [have_c.index(c) for c in CHANNELS]
        self._ai = [have_a.index(a) for a in ANGLES_DEG]
        self._intensity = da.variable
        self._valid = ds["valid"].variable
        self.shape: tuple[int, int] = (da.sizes["y"], da.sizes["x"])

    def tile(self, rows: slice) -> tuple[np.ndarray, np.ndarray]:
        """(intensity (6, 4, h, W) float32, valid (h, W) bool) of image ``rows``."""
        cube = np.asarray(self._intensity[:, :, rows].values, dtype=np.float32)
        if self._ci != list(range(6)) or self._ai != list(range(4)):
            cube = cube[self._ci][:, self._ai]
        return cube, np.asarray(self._valid[rows].values, dtype=bool)


@dataclass
class Tile:
    """Products of one row tile: Stokes (6, h, W), reflectance (2, 36, h, W), XYZ (2, 3, h, W)."""

    rows: slice
    stokes: Stokes
    valid: np.ndarray
    reflectance: np.ndarray
    xyz: np.ndarray


def row_slices(height: int, tile_rows: int) -> list[slice]:
    """Consecutive row slices of ``tile_rows`` (the last one shorter)."""
    return [slice(r, min(r + tile_rows, height)) for r in range(0, height, tile_rows)]


def compute_tile(
    cube: np.ndarray,
    valid: np.ndarray,
    matrix: np.ndarray,
    xyz_matrix: np.ndarray,
    mode: str,
    rows: slice | None = None,
    out: np.ndarray | None = None,
) -> Tile:
    """Stokes (6, h, W), reflectance (2, 36, h, W) and XYZ (2, 3, h, W) of one intensity tile.

    ``cube`` is (6, 4, h, W) float32, ``matrix`` (36, 6), ``xyz_matrix`` (3, 6). ``out`` is an
    optional flat float32 buffer of at least 2 * 36 * h * W values for the reflectance, reused
    across tiles (fresh memory of that size would cost page faults on every tile).
    """
    h, w = valid.shape
    n = h * w
    if not valid.all():
        cube = np.where(valid, cube, np.float32(np.nan))
    st = stokes(cube, mode)
    both = np.stack([st.s0, st.u]).reshape(2, 6, n)  # (source, channel, pixel)
    size = 2 * matrix.shape[0] * n
    refl = (np.empty(size, np.float32) if out is None else out[:size]).reshape(2, -1, n)
    with _single_thread_blas():
        np.matmul(np.asarray(matrix, dtype=np.float32), both, out=refl)
        xyz = np.matmul(xyz_matrix, both)
    return Tile(rows or slice(0, h), st, valid, refl.reshape(2, -1, h, w), xyz.reshape(2, 3, h, w))


def iter_tiles(
    source: TileSource,
    matrix: np.ndarray,
    recipe: ColourRecipe,
    settings: ProductSettings,
    n_buffers: int = 2,
) -> Iterator[Tile]:
    """Products of each row tile of ``source``, top to bottom.

    The reflectance of a yielded tile lives in one of ``n_buffers`` reused buffers: finish with
    a tile (e.g. its write) before asking for the tile ``n_buffers`` later.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (len(WAVELENGTHS_NM), len(CHANNELS)):
        raise InputError(f"reconstruction matrix has shape {matrix.shape}, expected (36, 6)")
    xyz_matrix = recipe.xyz_from_intensity(matrix)
    slices = row_slices(source.shape[0], settings.tile_rows)
    size = 2 * len(WAVELENGTHS_NM) * (slices[0].stop - slices[0].start) * source.shape[1]
    buffers = [np.empty(size, np.float32) for _ in range(min(n_buffers, len(slices)))]
    for i, rows in enumerate(slices):
        cube, valid = source.tile(rows)
        buf = buffers[i % len(buffers)]
        yield compute_tile(cube, valid, matrix, xyz_matrix, settings.intensity, rows, buf)


@lru_cache(maxsize=1)
def _blas_controller() -> Any:
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # optional: without it BLAS keeps its default threads
        return None
    return ThreadpoolController()


def _single_thread_blas() -> contextlib.AbstractContextManager:
    """One BLAS thread: the (36 x 6) products are too small to gain from threads, and on a
    busy machine BLAS threads waiting for each other cost several times the work."""
    controller = _blas_controller()
    if controller is None:
        return contextlib.nullcontext()
    return controller.limit(limits=1, user_api="blas")


# --------------------------------------------------------------------------- zarr writing
def _compressor() -> tuple:
    from zarr.codecs import BloscCodec

    return (BloscCodec(cname="lz4", clevel=5, shuffle="shuffle"),)


class TiledZarr:
    """A zarr store of ``height`` rows written tile by tile (one chunk row per tile).

    xarray writes the first tile (labels, attrs, encodings) and the arrays are then resized to
    the full height; later tiles go straight into the zarr arrays' row ranges.
    """

    def __init__(self, path: Path, chunks: dict[str, int], height: int):
        self.path = path
        self.chunks = chunks
        self.height = height
        self._group: Any = None

    def write(self, ds: xr.Dataset) -> None:
        """Write one row tile (``ds`` with a ``y`` coordinate of consecutive rows)."""
        if self._group is None:
            self._create(ds)
        y0 = int(ds["y"].values[0])
        rows = slice(y0, y0 + ds.sizes["y"])
        for name, var in ds.data_vars.items():
            index = tuple(rows if d == "y" else slice(None) for d in var.dims)
            self._group[name][index] = var.values

    def _create(self, ds: xr.Dataset) -> None:
        import zarr

        enc = {
            v: {
                "compressors": _compressor(),
                "chunks": tuple(self.chunks.get(d, ds[v].sizes[d]) for d in ds[v].dims),
            }
            for v in ds.data_vars
        }
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            ds.to_zarr(self.path, mode="w", encoding=enc, consolidated=False, zarr_format=3)
        self._group = zarr.open_group(self.path, mode="r+")
        for name in [*ds.data_vars, "y"]:
            dims = ds[name].dims
            shape = tuple(self.height if d == "y" else ds.sizes[d] for d in dims)
            self._group[name].resize(shape)
        self._group["y"][:] = np.arange(self.height)

    def finish(self) -> None:
        """Mark the store complete and consolidate its metadata."""
        import zarr

        self._group.attrs[COMPLETE_ATTR] = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self.path)


def _stokes_dataset(tile: Tile, width: int, attrs: dict[str, Any]) -> xr.Dataset:
    dims = ("channel", "y", "x")
    st = tile.stokes
    intensity = {"units": "1", "description": "normalised intensity (flat-field white ~ 1)"}
    var_attrs = {
        "S0": dict(intensity, long_name="total intensity S0"),
        "S1": dict(intensity, long_name="S1 = I0 - I90"),
        "S2": dict(intensity, long_name="S2 = I45 - I135"),
        "U": dict(intensity, long_name="unpolarized part U = S0 - sqrt(S1^2 + S2^2)"),
        "DoLP": {"units": "1", "long_name": "degree of linear polarization"},
        "AoLP": {
            "units": "deg",
            "long_name": "angle of linear polarization",
            "valid_range": list(AOLP_RANGE_DEG),
            "interval": "[-90, 90)",
        },
    }
    values = dict(zip(STOKES_VARS, (st.s0, st.s1, st.s2, st.dolp, st.aolp, st.u), strict=True))
    data = {k: xr.Variable(dims, v, var_attrs[k]) for k, v in values.items()}
    data["defined"] = xr.Variable(
        dims, st.defined, {"long_name": "DoLP/AoLP defined (S0 > 0 and finite)"}
    )
    data["valid"] = xr.Variable(("y", "x"), tile.valid, {"long_name": "pixel valid in input"})
    return xr.Dataset(data, coords=_coords(tile, width), attrs=attrs)


def _reflectance_dataset(tile: Tile, width: int, attrs: dict[str, Any]) -> xr.Dataset:
    coords = _coords(tile, width)
    del coords["channel"]
    coords["source"] = (
        "source",
        np.array(SOURCES, dtype=object),
        {"description": "I: r = M S0; U: r' = M U (polarization-filtered)"},
    )
    coords["wavelength"] = ("wavelength", WAVELENGTHS_NM, {"units": "nm"})
    var = xr.Variable(
        ("source", "wavelength", "y", "x"),
        tile.reflectance,
        {"units": "1", "long_name": "spectral reflectance factor"},
    )
    return xr.Dataset({"reflectance": var}, coords=coords, attrs=attrs)


def _coords(tile: Tile, width: int) -> dict[str, Any]:
    return {
        "channel": ("channel", np.array(CHANNELS, dtype=object)),
        "y": ("y", np.arange(tile.rows.start, tile.rows.stop), {"units": "px"}),
        "x": ("x", np.arange(width), {"units": "px"}),
    }


# --------------------------------------------------------------------------- images
def _lut(name: str) -> np.ndarray:
    import matplotlib

    return (
        (matplotlib.colormaps[name](np.linspace(0, 1, 256))[:, :3] * 255).round().astype(np.uint8)
    )


def colour_map(values: np.ndarray, lo: float, hi: float, cmap: str) -> np.ndarray:
    """(H, W, 3) uint8: ``values`` mapped linearly lo..hi onto ``cmap`` (clipped), NaN black."""
    scaled = np.clip((np.asarray(values, dtype=np.float32) - lo) * (255.0 / (hi - lo)), 0, 255)
    nan = np.isnan(scaled)
    scaled[nan] = 0
    out = _lut(cmap)[(scaled + 0.5).astype(np.uint8)]
    out[nan] = 0
    return out


def with_colour_bar(image: np.ndarray, cmap: str, labels: list[str], title: str) -> np.ndarray:
    """``image`` with a labelled colour bar strip below it (labels spread evenly)."""
    import cv2

    w = image.shape[1]
    scale = max(w / 1000.0, 0.4)
    pad, bar_h, strip_h = int(20 * scale), int(18 * scale), int(90 * scale)
    strip = np.full((strip_h, w, 3), 255, np.uint8)
    bar = _lut(cmap)[np.linspace(0, 255, w - 2 * pad).astype(np.uint8)]
    strip[pad // 2 : pad // 2 + bar_h, pad : w - pad] = bar[None]
    ty = pad // 2 + bar_h + int(25 * scale)
    font, thick = cv2.FONT_HERSHEY_SIMPLEX, max(1, int(round(1.5 * scale)))
    for i, text in enumerate(labels):
        x = pad + int(i * (w - 2 * pad) / max(len(labels) - 1, 1))
        (tw, _), _ = cv2.getTextSize(text, font, 0.6 * scale, thick)
        x = int(np.clip(x - tw / 2, 0, w - tw))
        cv2.putText(strip, text, (x, ty), font, 0.6 * scale, (0, 0, 0), thick, cv2.LINE_AA)
    (tw, _), _ = cv2.getTextSize(title, font, 0.6 * scale, thick)
    cv2.putText(
        strip,
        title,
        ((w - tw) // 2, strip_h - int(8 * scale)),
        font,
        0.6 * scale,
        (0, 0, 0),
        thick,
        cv2.LINE_AA,
    )
    return np.concatenate([image, strip], axis=0)


def dolp_image(dolp: np.ndarray) -> np.ndarray:
    """DoLP 0..1 on viridis with a colour bar (NaN black)."""
    img = colour_map(dolp, 0.0, 1.0, "viridis")
    return with_colour_bar(img, "viridis", ["0", "0.25", "0.5", "0.75", "1"], "DoLP")


def aolp_image(aolp: np.ndarray) -> np.ndarray:
    """AoLP -90..90 deg on the cyclic twilight map with a colour bar (NaN black)."""
    img = colour_map(aolp, *AOLP_RANGE_DEG, "twilight")
    labels = ["-90", "-45", "0", "45", "90"]
    return with_colour_bar(img, "twilight", labels, "AoLP (deg)")


def preview_image(
    images: Mapping[str, np.ndarray], s0: np.ndarray, spectra: np.ndarray, title: str
) -> np.ndarray:
    """One-page montage (RGB uint8): colour, unpolarized colour, DoLP, AoLP, S0, mean spectra."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    step = max(1, int(np.ceil(max(s0.shape) / 600)))
    fig = Figure(figsize=(15, 9), dpi=100)
    axes = fig.subplots(2, 3)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.92, bottom=0.07, wspace=0.08, hspace=0.15)
    for ax, (name, img) in zip(axes.flat, images.items(), strict=False):
        ax.imshow(img[::step, ::step])
        ax.set_title(name)
        ax.axis("off")
    ax = axes.flat[4]
    shown = s0[::step, ::step]
    hi = np.nanpercentile(shown, 99.5) if np.isfinite(shown).any() else 1.0
    im = ax.imshow(shown, cmap="gray", vmin=0, vmax=hi)
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title("S0, sum of channels")
    ax.axis("off")
    ax = axes.flat[5]
    for label, spectrum in zip(("r (S0)", "r' (U)"), spectra, strict=True):
        ax.plot(WAVELENGTHS_NM, spectrum, label=label)
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("mean reflectance")
    ax.legend()
    fig.suptitle(title)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


# --------------------------------------------------------------------------- scene
@dataclass
class SceneArrays:
    """The whole-image results kept in memory: XYZ of r and r', broadband Stokes, mean S0/U.

    Mean spectra use the pixels where S0 and U are finite in every channel.
    """

    xyz: np.ndarray  # (2, 3, H, W)
    s012: np.ndarray  # (3, H, W): channel sums of S0, S1, S2
    intensity_sum: np.ndarray  # (2, 6): sums of S0 and U over pixels finite in all channels
    n_pixels: int = 0

    def add(self, tile: Tile) -> None:
        """Keep the small whole-image parts of ``tile``."""
        self.xyz[:, :, tile.rows] = tile.xyz
        for i, s in enumerate((tile.stokes.s0, tile.stokes.s1, tile.stokes.s2)):
            s.sum(axis=0, out=self.s012[i, tile.rows])
        u_sum = tile.stokes.u.sum(axis=0)
        finite = np.isfinite(self.s012[0, tile.rows] + u_sum)  # S0 and U finite in all channels
        all_finite = bool(finite.all())
        for k, s in enumerate((tile.stokes.s0, tile.stokes.u)):
            part = s if all_finite else np.where(finite, s, np.float32(0))
            self.intensity_sum[k] += part.sum(axis=(1, 2), dtype=np.float64)
        self.n_pixels += int(finite.sum())

    def mean_spectra(self, matrix: np.ndarray) -> np.ndarray:
        """(2, 36) mean r and r' over finite pixels (= M times the mean S0 / U, by linearity)."""
        return self.intensity_sum @ np.asarray(matrix).T / max(self.n_pixels, 1)


def scene_products(
    source: TileSource,
    matrix: np.ndarray,
    settings: ProductSettings,
    outputs: Mapping[str, str | Path],
    recipe: ColourRecipe,
    attrs: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Compute and write every product of one scene to ``outputs`` (keys of PRODUCT_FILES).

    Tiles are written by one background thread while the next tile is computed (two tile
    buffers). Returns a summary (shape, seconds, fraction of pixels with broadband DoLP).
    """
    t0 = time.perf_counter()
    h, w = source.shape
    attrs = dict(
        attrs or {},
        intensity=settings.intensity,
        recipe=recipe.name,
        aolp_interval="[-90, 90) deg",
        nan_policy="DoLP/AoLP NaN where S0 <= 0",
    )
    keep = SceneArrays(
        np.empty((2, 3, h, w), np.float32), np.empty((3, h, w), np.float32), np.zeros((2, 6))
    )
    tr = settings.tile_rows
    with contextlib.ExitStack() as stack:
        st_path = stack.enter_context(atomic_path(outputs["stokes"]))
        rf_path = stack.enter_context(atomic_path(outputs["reflectance"]))
        st_store = TiledZarr(st_path, {"channel": 6, "y": tr, "x": 512}, h)
        rf_store = TiledZarr(rf_path, {"source": 1, "wavelength": 36, "y": tr, "x": 256}, h)

        def write(tile: Tile) -> None:
            st_store.write(_stokes_dataset(tile, w, attrs))
            rf_store.write(_reflectance_dataset(tile, w, attrs))

        pool = stack.enter_context(ThreadPoolExecutor(max_workers=1))
        pending: Future | None = None
        for tile in iter_tiles(source, matrix, recipe, settings, n_buffers=2):
            keep.add(tile)
            if pending is not None:
                pending.result()  # frees the buffers the next tile is computed into
            pending = pool.submit(write, tile)
        if pending is not None:
            pending.result()
        st_store.finish()
        rf_store.finish()
    spectra = keep.mean_spectra(matrix)
    defined = _write_images(keep, spectra, recipe, outputs, str(attrs.get("scene", "")))
    seconds = time.perf_counter() - t0
    log.info("products of %s (%d x %d) in %.1f s", attrs.get("scene", "scene"), h, w, seconds)
    return {"shape": [h, w], "seconds": seconds, "broadband_dolp_defined": defined}


def _write_images(
    keep: SceneArrays,
    spectra: np.ndarray,
    recipe: ColourRecipe,
    outputs: Mapping[str, str | Path],
    title: str,
) -> float:
    srgb = np.stack([recipe.to_srgb8(keep.xyz[k]) for k in range(2)])
    dolp, aolp, defined = dolp_aolp(*keep.s012)
    images = {
        "sRGB": srgb[0],
        "sRGB, unpolarized part": srgb[1],
        "DoLP (0..1)": dolp_image(dolp),
        "AoLP (-90..90 deg)": aolp_image(aolp),
    }
    write_png(outputs["srgb"], srgb[0])
    write_png(outputs["srgb_unpolarized"], srgb[1])
    write_png(outputs["dolp"], images["DoLP (0..1)"])
    write_png(outputs["aolp"], images["AoLP (-90..90 deg)"])
    write_png(outputs["preview"], preview_image(images, keep.s012[0], spectra, title))
    return float(defined.mean())


def build_scene_products(
    inputs: Mapping[str, str],
    outputs: Mapping[str, str],
    products_cfg: Mapping[str, Any] | None,
    source: str,
    scene: str,
    spectral_intensity: str | None = None,
) -> dict[str, Any]:
    """The ``scene_products`` rule: open the inputs of ``source`` mode and write the products.

    Published mode inputs: ``bg``, ``y``, ``M_s``, ``norm_factors``, ``cmfs`` (database files);
    otherwise ``cube`` (fused cube zarr) and ``matrix`` (M.csv, fitted with
    ``spectral_intensity``).
    """
    from .io import published

    settings = resolve_settings(products_cfg, source, spectral_intensity)
    if source == "published":
        misc = published.read_misc(inputs["M_s"], inputs["norm_factors"], inputs["cmfs"])
        scene_src: TileSource = published.PublishedScene(
            inputs["bg"], inputs["y"], misc.norm_factors
        )
        matrix, recipe = misc.M_s, make_recipe(settings, misc.cmf_table)
    else:
        scene_src = FusedCube(inputs["cube"])
        matrix, recipe = load_matrix(inputs["matrix"]), make_recipe(settings)
    attrs = {"scene": scene, "source": source}
    return scene_products(scene_src, matrix, settings, outputs, recipe, attrs)
