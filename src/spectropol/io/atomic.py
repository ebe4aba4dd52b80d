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

    Stale temporaries of earlier killed writes to the same target are removed first.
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
    """Write a text file atomically."""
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
    """Write JSON atomically (numpy arrays become nested lists)."""
    write_text(path, json.dumps(data, indent=2, default=_jsonable) + "\n")


def write_csv(path: str | Path, frame: Any, **kwargs: Any) -> None:
    """Write a pandas DataFrame as CSV atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, **kwargs)


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an 8- or 16-bit image atomically; ``image`` is RGB (H, W, 3) or grey (H, W)."""
    import cv2

    arr = np.ascontiguousarray(image)
    if arr.ndim == 3 and arr.shape[2] == 3:
        arr = arr[..., ::-1]  # OpenCV writes BGR
    with atomic_path(path) as tmp:
        ok, buf = cv2.imencode(".png", arr)
        if not ok:
            raise RuntimeError(f"PNG encoding failed for {path}")
        tmp.write_bytes(buf.tobytes())
