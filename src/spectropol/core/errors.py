"""The one documented error type for bad input."""

from __future__ import annotations

from collections.abc import Sequence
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


def raise_problems(
    problems: Sequence[InputError],
    path: str | Path | None = None,
    title: str = "problems in the raw session",
) -> None:
    """Raise nothing for no problem, the problem itself for one, else one InputError for all.

    The combined error lists each problem on its own line (``path: what -> fix``) and keeps
    the list as its ``problems`` attribute.
    """
    if not problems:
        return
    if len(problems) == 1:
        raise problems[0]
    lines = "\n".join(f"  - {p}" for p in problems)
    err = InputError(
        f"{len(problems)} {title}:\n{lines}\n",
        path=path,
        fix="fix each listed file or folder, then rerun",
    )
    err.problems = list(problems)  # type: ignore[attr-defined]
    raise err
