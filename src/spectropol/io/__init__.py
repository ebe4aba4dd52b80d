"""Readers of raw sessions and published databases, and atomic writers."""

from .atomic import atomic_path, write_csv, write_json, write_png, write_text
from .raw import read_raw_frame, read_raw_stack
from .session import Session, load_rig, scan_session
from .zarrio import read_zarr, validate_zarr, write_zarr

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
