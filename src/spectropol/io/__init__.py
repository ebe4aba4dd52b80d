"""Readers of raw sessions and published databases, and atomic writers.

The names load on first use (module ``__getattr__``): a rule script's job set-up imports
``spectropol.io.provenance`` and the workflow's parse ``spectropol.io.paths``, neither of which
needs xarray, zarr, pandas or tifffile (about 1 s of every job's start-up otherwise).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .atomic import atomic_path, write_csv, write_json, write_png, write_text
    from .raw import read_raw_frame, read_raw_stack
    from .session import Session, load_rig, scan_session
    from .zarrio import read_zarr, validate_zarr, write_zarr

_MODULE_OF: dict[str, str] = {
    "Session": "session",
    "atomic_path": "atomic",
    "load_rig": "session",
    "read_raw_frame": "raw",
    "read_raw_stack": "raw",
    "read_zarr": "zarrio",
    "scan_session": "session",
    "validate_zarr": "zarrio",
    "write_csv": "atomic",
    "write_json": "atomic",
    "write_png": "atomic",
    "write_text": "atomic",
    "write_zarr": "zarrio",
}
"""Submodule of each public name."""

__all__ = [
    "Session",
    "atomic_path",
    "load_rig",
    "read_raw_frame",
    "read_raw_stack",
    "read_zarr",
    "scan_session",
    "validate_zarr",
    "write_csv",
    "write_json",
    "write_png",
    "write_text",
    "write_zarr",
]


def __getattr__(name: str) -> Any:
    """The public ``name`` from its submodule, imported on first use."""
    if name in _MODULE_OF:
        return getattr(importlib.import_module(f".{_MODULE_OF[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
