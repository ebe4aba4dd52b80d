"""Reader of raw CPFA frames: single-page 2-D uint16 mosaics, validated."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import tifffile

from ..errors import InputError


def read_raw_frame(
    path: str | Path, bit_depth: int = 12, shape: tuple[int, int] | None = None
) -> np.ndarray:
    """Read one raw mosaic (H, W) uint16 and check it against the raw contract.

    Raises InputError naming the file when it is missing, unreadable, multi-page, not 2-D,
    not uint16, has values >= 2**bit_depth, has odd size, or differs from ``shape``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("raw frame is missing", path=path, fix="check the session folder layout")
    try:
        with tifffile.TiffFile(path) as tif:
            n_pages = len(tif.pages)
            if n_pages == 0:
                raise InputError(
                    "cannot read TIFF: it holds no image page",
                    path=path,
                    fix="the file is truncated or corrupt; copy it again from the camera",
                )
            if n_pages != 1:
                raise InputError(
                    f"raw frame has {n_pages} pages, expected exactly one",
                    path=path,
                    fix="store one 2-D mosaic per file",
                )
            data = tif.pages[0].asarray()
    except InputError:
        raise
    except Exception as exc:  # tifffile raises many types on corrupt files
        raise InputError(
            f"cannot read TIFF ({type(exc).__name__}: {exc})",
            path=path,
            fix="the file is truncated or corrupt; copy it again from the camera",
        ) from None
    if data.ndim != 2:
        raise InputError(
            f"raw frame has shape {data.shape}, expected a 2-D mosaic",
            path=path,
            fix="store the undemosaicked sensor image, one channel",
        )
    if data.dtype != np.uint16:
        raise InputError(
            f"raw frame has dtype {data.dtype}, expected uint16",
            path=path,
            fix="save the sensor values as 16-bit unsigned integers",
        )
    if data.shape[0] % 4 or data.shape[1] % 4:
        raise InputError(
            f"raw frame size {data.shape} is not a multiple of the 4x4 super-pixel",
            path=path,
            fix="do not crop raw frames, or crop to multiples of 4",
        )
    limit = (1 << int(bit_depth)) - 1
    peak = int(data.max()) if data.size else 0
    if peak > limit:
        raise InputError(
            f"raw frame has value {peak} above 2^{bit_depth}-1 = {limit}",
            path=path,
            fix="set rig bit_depth correctly (config rig.bit_depth or rig.yaml)",
        )
    if shape is not None and tuple(data.shape) != tuple(shape):
        raise InputError(
            f"raw frame size {data.shape} differs from the session's {tuple(shape)}",
            path=path,
            fix="all frames of both cameras must have the same size",
        )
    return data


def read_raw_stack(
    paths: Sequence[str | Path], bit_depth: int = 12, shape: tuple[int, int] | None = None
) -> np.ndarray:
    """Read several frames of one set into (N, H, W) uint16; sizes must agree."""
    if not paths:
        raise InputError("no frames given", fix="the frame folder is empty")
    frames = []
    for p in paths:
        frame = read_raw_frame(p, bit_depth, shape)
        shape = frame.shape if shape is None else shape
        frames.append(frame)
    return np.stack(frames)
