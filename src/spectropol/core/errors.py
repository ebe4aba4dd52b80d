"""The one documented error type for bad input."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


class InputError(ValueError):
    """Bad input: names the file (or config key), what is wrong and what to do.

    Every reader and validator of spectropol raises this (and only this) for bad input.
    The message is ``"<path>: <what> -> <fix>"`` (the path and fix parts only when given).

    Parameters
    ----------
    what : str
        What is wrong.
    path : str or pathlib.Path, optional
        The file, folder or config key at fault; kept as ``str`` in ``.path``.
    fix : str, optional
        What the user should do.

    Attributes
    ----------
    path : str or None
        As given (as ``str``).
    what : str
        As given.
    fix : str or None
        As given.

    Examples
    --------
    >>> err = InputError("not a TIFF", path="raw/bg/dark_00.tif", fix="re-export the frame")
    >>> str(err)
    'raw/bg/dark_00.tif: not a TIFF -> re-export the frame'
    >>> isinstance(err, ValueError)
    True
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

    Parameters
    ----------
    problems : sequence of InputError
        The problems found; empty for none.
    path : str or pathlib.Path, optional
        Path named by the combined error (e.g. the session folder).
    title : str
        What the problems are, in the combined message (``"<n> <title>:"``).

    Returns
    -------
    None
        Only when ``problems`` is empty.

    Raises
    ------
    InputError
        ``problems[0]`` if there is one problem, else one combined error.

    Examples
    --------
    >>> raise_problems([])
    >>> try:
    ...     raise_problems([InputError("x", path="a"), InputError("y", path="b")], path="raw")
    ... except InputError as err:
    ...     print(err)
    ...     print(len(err.problems))
    raw: 2 problems in the raw session:
      - a: x
      - b: y
     -> fix each listed file or folder, then rerun
    2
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
