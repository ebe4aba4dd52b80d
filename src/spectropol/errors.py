"""The one documented error type for bad input."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad input: names the file (or config key), what is wrong and what to do.

    Every reader and validator of spectropol raises this (and only this) for bad input.
    """

    def __init__(self, what: str, *, path: str | Path | None = None, fix: str | None = None):
        self.path = None if path is None else str(path)
        self.what = what
        self.fix = fix
        parts = []
        if self.path is not None:
            parts.append(f"{self.path}: ")
        parts.append(what)
        if fix:
            parts.append(f" -> {fix}")
        super().__init__("".join(parts))
