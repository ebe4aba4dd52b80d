"""Provenance attributes of product stores: one function builds them, the writers call it.

Every product store carries the package version, the git revision of the checkout the package
runs from ("unknown" outside git), the sha256 of the calibration files it was made from, its
crop origin and the ``Conventions`` it follows; boolean masks carry CF ``flag_values`` /
``flag_meanings`` (:func:`flag_attrs`).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

CONVENTIONS = "CF-1.10"
_PACKAGE_DIR = Path(__file__).resolve().parents[1]


def git_revision(repo: str | Path = _PACKAGE_DIR) -> str | None:
    """The checked-out git commit of ``repo`` (default: the package's checkout), or None."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def config_hash(config: Mapping[str, Any]) -> str:
    """sha256 of the config as canonical JSON (sorted keys)."""
    text = json.dumps(config, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path: str | Path) -> str:
    """sha256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def flag_attrs(meaning_true: str, meaning_false: str) -> dict[str, Any]:
    """CF flag attributes of a boolean mask: ``flag_values`` [0, 1] and their meanings."""
    return {"flag_values": [0, 1], "flag_meanings": f"{meaning_false} {meaning_true}"}


def provenance_attrs(
    files: Mapping[str, str | Path | None] | None = None,
    config: Mapping[str, Any] | None = None,
    crop_origin: Sequence[int] | None = None,
) -> dict[str, Any]:
    """The provenance attributes of a product store.

    Parameters
    ----------
    files
        Input files to checksum, by their name (e.g. ``{"M.csv": path, "stereo.json": path}``);
        attrs ``sha256_<name>`` (None values are skipped).
    config
        The run's config; attr ``config_sha256`` (omitted when None).
    crop_origin
        [row, col] of the store's pixel (0, 0) in rectified-left pixels; attr ``crop_origin``.

    Returns
    -------
    dict
        ``Conventions``, ``spectropol_version``, ``git_revision`` ("unknown" outside git), and
        the attributes above.
    """
    from .. import __version__

    attrs: dict[str, Any] = {
        "Conventions": CONVENTIONS,
        "spectropol_version": __version__,
        "git_revision": git_revision() or "unknown",
    }
    if config is not None:
        attrs["config_sha256"] = config_hash(config)
    for name, path in (files or {}).items():
        if path is not None:
            attrs[f"sha256_{name}"] = file_sha256(path)
    if crop_origin is not None:
        attrs["crop_origin"] = [int(v) for v in crop_origin]
    return attrs
