"""Every callable listed in docs/API.md has numpydoc Parameters / Returns sections.

Strict for the modules whose docstrings are finished; unfinished ones are listed in TODO_MODULES
(issue 15 item 6) and not enforced (every API.md section is finished now, so it is empty; list
a new section there until its docstrings are written).  A finished module that loses a section
fails.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

API_MD = Path(__file__).resolve().parents[1] / "docs" / "API.md"

TODO_MODULES: frozenset[str] = frozenset()
"""API.md sections whose docstrings are not finished yet: not enforced."""

_HEADING = re.compile(r"^## `([\w.]+)`")
_ENTRY = re.compile(r"^- `(\w+)`")
_SECTION = re.compile(r"^\s*([A-Z][a-z]+)\s*\n\s*-{3,}\s*$", re.MULTILINE)


def api_entries() -> list[tuple[str, str]]:
    """(module, name) of every entry of docs/API.md, in file order."""
    module = None
    entries = []
    for line in API_MD.read_text().splitlines():
        if heading := _HEADING.match(line):
            module = heading.group(1)
        elif (entry := _ENTRY.match(line)) and module:
            entries.append((module, entry.group(1)))
    return entries


def sections(obj) -> set[str]:
    """Names of the non-empty numpydoc sections of ``obj``'s docstring."""
    doc = inspect.getdoc(obj) or ""
    try:
        from numpydoc.docscrape import NumpyDocString
    except ImportError:
        return set(_SECTION.findall(doc))
    parsed = NumpyDocString(doc)  # the text only: no members filled in by introspection
    return {
        name
        for name in ("Parameters", "Attributes", "Other Parameters", "Returns", "Yields")
        if parsed[name]
    }


def _takes_arguments(obj) -> bool:
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):
        return False
    return any(name not in ("self", "cls") for name in signature.parameters)


def _returns_value(obj) -> bool:
    if inspect.isclass(obj):
        return False
    annotation = inspect.signature(obj).return_annotation
    return annotation not in (None, "None", inspect.Signature.empty)


def missing_sections(obj) -> list[str]:
    """The sections ``obj``'s docstring lacks: Parameters if it takes arguments (a class's
    may be Attributes), Returns (or Yields) if it is annotated to return something."""
    have = sections(obj)
    missing = []
    if _takes_arguments(obj) and not have & {"Parameters", "Attributes", "Other Parameters"}:
        missing.append("Parameters")
    if _returns_value(obj) and not have & {"Returns", "Yields"}:
        missing.append("Returns")
    return missing


def _callables():
    for module_name, name in api_entries():
        obj = getattr(importlib.import_module(module_name), name)
        if callable(obj):
            yield module_name, name, obj


def test_api_md_lists_importable_names():
    entries = api_entries()
    assert len(entries) > 100
    for module_name, name in entries:
        assert hasattr(importlib.import_module(module_name), name), f"{module_name}.{name}"


def test_todo_modules_are_api_sections():
    assert TODO_MODULES <= {module for module, _ in api_entries()}


def test_missing_sections_detects_a_bare_docstring():
    def bare(x: int) -> int:
        """One line only."""
        return x

    def documented(x: int) -> int:
        """One line.

        Parameters
        ----------
        x : int
            A number.

        Returns
        -------
        int
            ``x``.
        """
        return x

    assert missing_sections(bare) == ["Parameters", "Returns"]
    assert missing_sections(documented) == []


@pytest.mark.parametrize(
    ("module_name", "name", "obj"),
    [entry for entry in _callables() if entry[0] not in TODO_MODULES],
    ids=lambda value: value if isinstance(value, str) else "",
)
def test_finished_entries_have_sections(module_name, name, obj):
    assert missing_sections(obj) == [], f"{module_name}.{name} lacks numpydoc sections"


def test_todo_modules_are_not_finished():
    """A module whose entries are all documented leaves TODO_MODULES (becomes strict)."""
    unfinished = {module for module, _, obj in _callables() if missing_sections(obj)}
    finished = sorted(TODO_MODULES - unfinished)
    assert not finished, f"move {finished} out of TODO_MODULES: their entries are documented"
