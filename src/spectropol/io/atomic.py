"""Atomic writers: every output is written under a temporary name and renamed on success.

A process killed mid-write leaves only a ``.tmp-*`` sibling, which no reader accepts and
the next successful write removes.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling path; on success rename it onto ``target`` (file or directory).

    Stale temporaries of earlier killed writes to the same target are removed first.  The
    temporary is ``.tmp-<name>-<random><suffix>`` next to ``target`` (parents are created);
    the caller writes a file or a directory there.  On normal exit it replaces ``target`` (an
    existing directory is moved aside, then removed); on an exception it is removed and
    ``target`` is left as it was.

    Parameters
    ----------
    target : str or pathlib.Path
        Final path of the file or directory.

    Yields
    ------
    pathlib.Path
        The temporary path to write.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     target = Path(folder) / "out.txt"
    ...     with atomic_path(target) as tmp:
    ...         _ = tmp.write_text("done")
    ...         print(target.exists())
    ...     print(target.read_text(), sorted(p.name for p in Path(folder).iterdir()))
    False
    done ['out.txt']
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    for stale in target.parent.glob(f".tmp-{target.name}-*"):
        _remove(stale)
    tmp = target.parent / f".tmp-{target.name}-{uuid.uuid4().hex[:8]}{target.suffix}"
    try:
        yield tmp
        if target.exists() and target.is_dir():
            # directories cannot be replaced atomically; move the old one aside first
            old = target.parent / f".tmp-{target.name}-old-{uuid.uuid4().hex[:8]}"
            os.replace(target, old)
            os.replace(tmp, target)
            _remove(old)
        else:
            os.replace(tmp, target)
    except BaseException:
        if tmp.exists():
            _remove(tmp)
        raise


def write_text(path: str | Path, text: str) -> None:
    """Write a text file atomically (UTF-8), through ``atomic_path``.

    Parameters
    ----------
    path : str or pathlib.Path
        Target file; parent folders are created.
    text : str
        The content.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_text(Path(folder) / "sub" / "note.txt", "ok")
    ...     (Path(folder) / "sub" / "note.txt").read_text()
    'ok'
    """
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json(path: str | Path, data: Any) -> None:
    """Write JSON atomically (numpy arrays become nested lists).

    Indented by 2, newline-terminated.  numpy scalars become Python numbers and paths strings;
    any other object that ``json`` cannot encode raises TypeError.

    Parameters
    ----------
    path : str or pathlib.Path
        Target file.
    data : object
        JSON-serialisable data, possibly holding numpy arrays, numpy scalars and paths.

    Examples
    --------
    >>> import json, tempfile
    >>> import numpy as np
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_json(Path(folder) / "a.json", {"K": np.eye(2), "n": np.int64(3)})
    ...     json.loads((Path(folder) / "a.json").read_text())
    {'K': [[1.0, 0.0], [0.0, 1.0]], 'n': 3}
    """
    write_text(path, json.dumps(data, indent=2, default=_jsonable) + "\n")


def write_csv(path: str | Path, frame: Any, **kwargs: Any) -> None:
    """Write a pandas DataFrame as CSV atomically.

    Parameters
    ----------
    path : str or pathlib.Path
        Target file.
    frame : pandas.DataFrame
        The table (anything with a ``to_csv(path, **kwargs)`` method).
    **kwargs
        Passed to ``frame.to_csv`` (e.g. ``index=False``, ``float_format``).

    Examples
    --------
    >>> import tempfile
    >>> import pandas as pd
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_csv(Path(folder) / "t.csv", pd.DataFrame({"a": [1, 2]}), index=False)
    ...     (Path(folder) / "t.csv").read_text().split()
    ['a', '1', '2']
    """
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, **kwargs)


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an 8- or 16-bit image atomically; ``image`` is RGB (H, W, 3) or grey (H, W).

    Encoded by OpenCV (RGB is swapped to its BGR order first), so the PNG's bit depth is the
    array's dtype (uint8 or uint16).

    Parameters
    ----------
    path : str or pathlib.Path
        Target ``.png`` file.
    image : numpy.ndarray
        (H, W, 3) RGB or (H, W) grey, uint8 or uint16.

    Raises
    ------
    RuntimeError
        If OpenCV cannot encode the array.

    Examples
    --------
    >>> import tempfile
    >>> import cv2
    >>> from pathlib import Path
    >>> red = np.zeros((2, 3, 3), np.uint8)
    >>> red[..., 0] = 255
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     write_png(Path(folder) / "red.png", red)
    ...     back = cv2.imread(str(Path(folder) / "red.png"))  # OpenCV reads BGR
    >>> back.shape, back[0, 0].tolist()
    ((2, 3, 3), [0, 0, 255])
    """
    import cv2

    arr = np.ascontiguousarray(image)
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = arr[..., ::-1]  # OpenCV writes BGR
    with atomic_path(path) as tmp:
        ok, buf = cv2.imencode(".png", arr)
        if not ok:
            raise RuntimeError(f"PNG encoding failed for {path}")
        tmp.write_bytes(buf.tobytes())
