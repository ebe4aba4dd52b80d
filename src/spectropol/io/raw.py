"""Reader of raw CPFA frames: single-page 2-D uint16 mosaics, validated."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import tifffile

from ..core.errors import InputError, raise_problems
from .validate import CORRUPT_FIX, frame_header


def read_raw_frame(
    path: str | Path, bit_depth: int = 12, shape: tuple[int, int] | None = None
) -> np.ndarray:
    """Read one raw mosaic (H, W) uint16 and check it against the raw contract.

    Raises InputError naming the file when it is missing, unreadable or truncated, multi-page,
    not 2-D, not uint16, has values >= 2**bit_depth, a size not a multiple of 4, or differs
    from ``shape``.  The header checks are ``spectropol.io.validate.frame_header``'s.

    Parameters
    ----------
    path : str or pathlib.Path
        A single-page TIFF.
    bit_depth : int
        ADC bit depth; values must be below ``2**bit_depth``.
    shape : tuple of int, optional
        Expected (H, W) in pixels (the session's frame size).

    Returns
    -------
    numpy.ndarray
        The mosaic (H, W) uint16 in DN, as stored.

    Raises
    ------
    InputError
        For any of the problems above.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np, tifffile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "bg.tif"
    ...     tifffile.imwrite(path, np.full((4, 8), 4000, np.uint16))
    ...     frame = read_raw_frame(path, bit_depth=12)
    ...     print(frame.shape, frame.dtype)
    ...     try:
    ...         read_raw_frame(path, bit_depth=10)
    ...     except InputError as err:
    ...         print(err.what)
    (4, 8) uint16
    raw frame has value 4000 above 2^10-1 = 1023
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("raw frame is missing", path=path, fix="check the session folder layout")
    _, problems = frame_header(path)  # pages, 2-D, uint16, 4x4 multiple, not truncated
    raise_problems(problems, path, title="problems in this raw frame")
    try:
        data = tifffile.imread(path, key=0)
    except Exception as exc:  # tifffile raises many types on corrupt files
        raise InputError(
            f"cannot read TIFF ({type(exc).__name__}: {exc})", path=path, fix=CORRUPT_FIX
        ) from None
    if data.ndim != 2 or data.dtype != np.uint16:  # header and data disagree: corrupt
        raise InputError(
            f"TIFF data is {data.dtype} {data.shape}, its header promised a 2-D uint16 frame",
            path=path,
            fix=CORRUPT_FIX,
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
    """Read several frames of one set into (N, H, W) uint16; sizes must agree.

    Each frame is read by ``read_raw_frame``; without ``shape`` the first frame's size is
    the one the others must have.

    Parameters
    ----------
    paths : sequence of str or pathlib.Path
        The frames, in stacking order; at least one.
    bit_depth : int
        ADC bit depth.
    shape : tuple of int, optional
        Expected (H, W) in pixels.

    Returns
    -------
    numpy.ndarray
        (N, H, W) uint16 in DN.

    Raises
    ------
    InputError
        If ``paths`` is empty or any frame fails ``read_raw_frame``'s checks.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np, tifffile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     a, b = Path(folder) / "a.tif", Path(folder) / "b.tif"
    ...     tifffile.imwrite(a, np.zeros((8, 8), np.uint16))
    ...     tifffile.imwrite(b, np.zeros((8, 12), np.uint16))
    ...     print(read_raw_stack([a, a]).shape)
    ...     try:
    ...         read_raw_stack([a, b])
    ...     except InputError as err:
    ...         print(err.what)
    (2, 8, 8)
    raw frame size (8, 12) differs from the session's (8, 8)
    """
    if not paths:
        raise InputError("no frames given", fix="the frame folder is empty")
    frames = []
    for p in paths:
        frame = read_raw_frame(p, bit_depth, shape)
        shape = frame.shape if shape is None else shape
        frames.append(frame)
    return np.stack(frames)
