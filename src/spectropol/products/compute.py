"""Per-tile products, computed block by block: Stokes, reflectance r and r', XYZ, broadband S.

A tile (``tile_rows`` image rows, one zarr chunk row) is computed in blocks of whole rows of
about ``BLOCK_PIXELS`` pixels. Each block, while its intensities are in the core's cache, gets:

1. Stokes S0 S1 S2, DoLP, AoLP, U per channel (``products.polarimetry``, in place) with the
   noise floor ``min_s0``; pixels the source does not define (fusion label ``outside``) are
   NaN in every float product.
2. Reflectance r = M S0 and r' = M U: float32 (36 x 6) matrix products of ``GEMM_PIXELS``
   pixels (single-threaded BLAS) into the tile's reflectance buffer.
3. XYZ of r and r' through the recipe's (3 x 6) matrix ``weights.T @ M``, and the broadband
   (channel-summed) S0, S1, S2, straight into the whole-image ``SceneArrays``; the block's sums
   of S0 and U (for the mean spectra) are added to it in block order.

Blocks of a tile run on ``threads`` threads (numpy and BLAS release the GIL). Tile outputs
live in ``n_buffers`` reused buffers, so fresh memory is not paged in per tile; only XYZ
(2 x 3 bands), the broadband Stokes and the fusion label / confidence (for the previews) are
whole-image arrays.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any

import numpy as np

from ..core.constants import CHANNELS, WAVELENGTHS_NM
from ..core.errors import InputError
from .colour import ColourRecipe
from .fusion import FusionTile, labels_from_mask
from .polarimetry import Stokes, stokes_from_angles
from .settings import ProductSettings
from .sources import TileSource, row_slices

BLOCK_PIXELS = 16384
"""Pixels per compute block: its intensities and products (~3 MB) stay in a core's L2 cache."""

GEMM_PIXELS = 4096
"""Pixels per (36 x 6) product: OpenBLAS writes a 36 x 4096 block at memory speed, while whole
tiles ran 1.8x slower (measured on the 2-core benchmark machine)."""

_STOKES_FIELDS = tuple(f.name for f in fields(Stokes))
_NAN = np.float32(np.nan)


@dataclass
class Tile:
    """Products of one row tile: Stokes (6, h, W), reflectance (2, 36, h, W), XYZ (2, 3, h, W).

    ``stokes`` and ``reflectance`` are views of reused buffers; ``xyz`` is a view of the
    scene's ``SceneArrays.xyz``. ``valid`` (h, W): pixels the products were computed on (not
    ``outside``); ``labels``: the source's fusion label, confidence and flat-field validity.

    Parameters
    ----------
    rows : slice
        The tile's image rows.
    stokes : Stokes
        S0, S1, S2, U (intensity units), DoLP (1), AoLP (deg) and ``defined``, each (6, h, W)
        over the channels R_bg .. B_y.
    valid : numpy.ndarray
        (h, W) bool.
    reflectance : numpy.ndarray
        (2, 36, h, W) float32 r = M S0 and r' = M U, reflectance 0..1 scale.
    xyz : numpy.ndarray
        (2, 3, h, W) float32 XYZ of r and r'.
    labels : FusionTile
        Fusion label, confidence and flat-field validity of the rows.
    reflectance_std : numpy.ndarray, optional
        (h, W) float32 per-pixel std of r (``ReflectanceUncertainty``), reflectance units.
    """

    rows: slice
    stokes: Stokes
    valid: np.ndarray
    reflectance: np.ndarray
    xyz: np.ndarray
    labels: FusionTile
    reflectance_std: np.ndarray | None = None  # (h, W) std of r (``ReflectanceUncertainty``)


@dataclass(frozen=True)
class ReflectanceUncertainty:
    """Per-pixel std of r = M S0: ``sigma^2 = bias ||S0||^2 + floor + slope @ S0``.

    ``bias``: the estimator's model error per unit intensity energy
    (``spectral.calibrate_uncertainty``); ``floor`` (scalar) and ``slope`` (6,) the sensor
    noise propagated through M (``spectral.posterior_std``; 0 without a noise model).
    """

    bias: float
    floor: float = 0.0
    slope: np.ndarray = field(default_factory=lambda: np.zeros(len(CHANNELS)))

    @classmethod
    def from_attrs(cls, attrs: Any, matrix: np.ndarray) -> ReflectanceUncertainty | None:
        """From M.zarr attrs (``uncertainty_bias_per_energy``, optional ``noise_read`` /
        ``noise_shot``); None when M carries no uncertainty model."""
        if "uncertainty_bias_per_energy" not in attrs:
            return None
        w = np.mean(np.asarray(matrix, np.float64) ** 2, axis=0)
        read = np.asarray(attrs.get("noise_read", np.zeros(len(CHANNELS))), np.float64)
        shot = np.asarray(attrs.get("noise_shot", np.zeros(len(CHANNELS))), np.float64)
        return cls(float(attrs["uncertainty_bias_per_energy"]), float(w @ read), w * shot)


@dataclass
class SceneArrays:
    """The whole-image results kept in memory: XYZ of r and r', broadband Stokes, mean S0/U.

    Mean spectra use the pixels where S0 and U are finite in every channel.

    Parameters
    ----------
    xyz : numpy.ndarray
        (2, 3, H, W) float32 XYZ of r and r'.
    s012 : numpy.ndarray
        (3, H, W) float32 channel sums of S0, S1, S2 (broadband Stokes), intensity units.
    intensity_sum : numpy.ndarray
        (2, 6) float64 sums of S0 and U over the pixels finite in all channels.
    fusion : numpy.ndarray
        (H, W) uint8 fusion label of the source.
    confidence : numpy.ndarray
        (H, W) float32 fusion confidence, 0..1.
    n_pixels : int
        Pixels counted in ``intensity_sum``.
    """

    xyz: np.ndarray  # (2, 3, H, W)
    s012: np.ndarray  # (3, H, W): channel sums of S0, S1, S2
    intensity_sum: np.ndarray  # (2, 6): sums of S0 and U over pixels finite in all channels
    fusion: np.ndarray  # (H, W) uint8: the source's fusion label
    confidence: np.ndarray  # (H, W) float32: the source's fusion confidence
    n_pixels: int = 0

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> SceneArrays:
        """Arrays for an image of ``shape`` (H, W), filled by ``iter_tiles``."""
        h, w = shape
        return cls(
            np.empty((2, 3, h, w), np.float32),
            np.empty((3, h, w), np.float32),
            np.zeros((2, 6)),
            np.empty((h, w), np.uint8),
            np.empty((h, w), np.float32),
        )

    def mean_spectra(self, matrix: np.ndarray) -> np.ndarray:
        """(2, 36) mean r and r' over finite pixels (= M times the mean S0 / U, by linearity)."""
        return self.intensity_sum @ np.asarray(matrix).T / max(self.n_pixels, 1)


class _TileBuffers:
    """Reused outputs of one tile of up to ``n`` pixels (pixel axis flat: rows x width)."""

    def __init__(self, n: int):
        self.stokes = Stokes.empty((len(CHANNELS), n))
        self.reflectance = np.empty((2, len(WAVELENGTHS_NM), n), np.float32)
        self.valid = np.empty(n, bool)
        self.std = np.empty(n, np.float32)


@dataclass(frozen=True)
class _Kernel:
    """The per-block computation with its float32 matrices and settings."""

    matrix: np.ndarray  # (36, 6)
    xyz_matrix: np.ndarray  # (3, 6)
    mode: str
    min_s0: float
    uncertainty: ReflectanceUncertainty | None = None

    def block(
        self,
        cube: np.ndarray,
        ok: np.ndarray,
        buf: _TileBuffers,
        px: slice,
        xyz: np.ndarray,
        s012: np.ndarray,
    ) -> tuple[np.ndarray, int]:
        """Products of one block, intensities ``cube`` (6, 4, m) and ``ok`` (m,), into pixels
        ``px`` of ``buf`` and of the tile's flat ``xyz`` (2, 3, n) and ``s012`` (3, n) views.
        Returns the block's sums of S0 and U (2, 6) over pixels finite in all channels, and
        their count."""
        m = px.stop - px.start
        buf.valid[px] = ok
        if not ok.all():
            cube = np.where(ok, cube, _NAN)
        st = Stokes(*(getattr(buf.stokes, f)[:, px] for f in _STOKES_FIELDS))
        stokes_from_angles(*cube.transpose(1, 0, 2), self.mode, self.min_s0, out=st)
        for k, src in enumerate((st.s0, st.u)):
            for a in range(0, m, GEMM_PIXELS):
                b = min(a + GEMM_PIXELS, m)
                out = buf.reflectance[k, :, px.start + a : px.start + b]
                np.matmul(self.matrix, src[:, a:b], out=out)
            np.matmul(self.xyz_matrix, src, out=xyz[k, :, px])
        if self.uncertainty is not None:
            u = self.uncertainty
            var = np.float32(u.bias) * np.einsum("km,km->m", st.s0, st.s0)
            var += np.float32(u.floor) + u.slope.astype(np.float32) @ np.maximum(st.s0, 0)
            np.sqrt(var, out=buf.std[px])
        for i, s in enumerate((st.s0, st.s1, st.s2)):
            np.sum(s, axis=0, out=s012[i, px])
        finite = np.isfinite(s012[0, px] + st.u.sum(axis=0))  # S0 and U finite in all channels
        sums = np.empty((2, len(CHANNELS)))
        for k, s in enumerate((st.s0, st.u)):
            part = s if finite.all() else np.where(finite, s, np.float32(0))
            sums[k] = part.sum(axis=1)  # float32 pairwise over a block, float64 across blocks
        return sums, int(np.count_nonzero(finite))


def default_threads() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def iter_tiles(
    source: TileSource,
    matrix: np.ndarray,
    recipe: ColourRecipe,
    settings: ProductSettings,
    keep: SceneArrays | None = None,
    n_buffers: int = 2,
    threads: int | None = None,
    uncertainty: ReflectanceUncertainty | None = None,
) -> Iterator[Tile]:
    """Products of each row tile of ``source``, top to bottom.

    XYZ, broadband Stokes and spectral sums go into ``keep`` (a ``SceneArrays`` of the
    source's shape; a new one when None), complete after the last tile. Stokes and reflectance
    of a yielded tile live in one of ``n_buffers`` reused buffers: finish with a tile (e.g. its
    write) before asking for the tile ``n_buffers`` later. ``threads``: compute threads
    (default: the process's cores). ``uncertainty``: adds the per-pixel std of r to the tiles.

    Parameters
    ----------
    source : TileSource
        Normalised intensities (6, 4, h, W) per tile.
    matrix : array_like
        M (36, 6), reflectance per unit intensity.
    recipe : ColourRecipe
        The colour recipe (XYZ weights).
    settings : ProductSettings
        ``intensity``, ``min_s0`` and ``tile_rows``.
    keep : SceneArrays, optional
        Whole-image arrays to fill (``SceneArrays.empty(source.shape)``).
    n_buffers : int
        Reused tile buffers.
    threads : int, optional
        Compute threads.
    uncertainty : ReflectanceUncertainty, optional
        Model of the per-pixel std of r.

    Yields
    ------
    Tile
        The products of each row tile, top to bottom.

    Raises
    ------
    InputError
        M not (36, 6) or not finite.
    ValueError
        ``keep`` not of the source's shape or not C-contiguous.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (len(WAVELENGTHS_NM), len(CHANNELS)):
        raise InputError(f"reconstruction matrix has shape {matrix.shape}, expected (36, 6)")
    if not np.isfinite(matrix).all():
        raise InputError("reconstruction matrix holds NaN/inf", fix="rerun spectral_calibration")
    h, w = source.shape
    keep = SceneArrays.empty((h, w)) if keep is None else keep
    if keep.xyz.shape != (2, 3, h, w) or not (
        keep.xyz.flags.c_contiguous and keep.s012.flags.c_contiguous
    ):
        raise ValueError(f"keep must be SceneArrays.empty({(h, w)}), the source's shape")
    kernel = _Kernel(
        np.ascontiguousarray(matrix, dtype=np.float32),
        recipe.xyz_from_intensity(matrix),
        settings.intensity,
        settings.min_s0,
        uncertainty,
    )
    slices = row_slices(h, settings.tile_rows)
    n_max = (slices[0].stop - slices[0].start) * w
    buffers = [_TileBuffers(n_max) for _ in range(min(n_buffers, len(slices)))]
    threads = max(1, threads or default_threads())
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(ThreadPoolExecutor(threads)) if threads > 1 else None
        for i, rows in enumerate(slices):
            with _single_thread_blas():
                tile = _compute_tile(source, rows, kernel, buffers[i % len(buffers)], keep, pool)
            yield tile


def _compute_tile(
    source: TileSource,
    rows: slice,
    kernel: _Kernel,
    buf: _TileBuffers,
    keep: SceneArrays,
    pool: ThreadPoolExecutor | None,
) -> Tile:
    h, w = rows.stop - rows.start, source.shape[1]
    n = h * w
    start = rows.start * w
    xyz = keep.xyz.reshape(2, 3, -1)[:, :, start : start + n]  # flat views of the tile rows
    s012 = keep.s012.reshape(3, -1)[:, start : start + n]
    read: Callable[[slice], tuple[np.ndarray, np.ndarray]]
    if getattr(source, "block_reads", False):
        read = source.tile
    else:
        cube, valid = source.tile(rows)

        def read(block: slice) -> tuple[np.ndarray, np.ndarray]:
            local = slice(block.start - rows.start, block.stop - rows.start)
            return cube[:, :, local], valid[local]

    def run(r0: int) -> tuple[np.ndarray, int]:
        block = slice(r0, min(r0 + block_rows, rows.stop))
        c, ok = read(block)
        px = slice((block.start - rows.start) * w, (block.stop - rows.start) * w)
        m = px.stop - px.start
        return kernel.block(c.reshape(6, 4, m), ok.reshape(m), buf, px, xyz, s012)

    block_rows = max(1, BLOCK_PIXELS // w)
    starts = range(rows.start, rows.stop, block_rows)
    for sums, count in pool.map(run, starts) if pool is not None else map(run, starts):
        keep.intensity_sum += sums  # in block order: the same sums for any thread count
        keep.n_pixels += count
    stokes = Stokes(*(getattr(buf.stokes, f)[:, :n].reshape(6, h, w) for f in _STOKES_FIELDS))
    valid = buf.valid[:n].reshape(h, w)
    labels = source.labels(rows) if hasattr(source, "labels") else labels_from_mask(valid)
    keep.fusion[rows] = labels.fusion
    keep.confidence[rows] = labels.confidence
    return Tile(
        rows,
        stokes,
        valid,
        buf.reflectance[:, :, :n].reshape(2, -1, h, w),
        keep.xyz[:, :, rows],
        labels,
        buf.std[:n].reshape(h, w) if kernel.uncertainty is not None else None,
    )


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
