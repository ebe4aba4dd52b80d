"""Provenance attributes of product stores: one function builds them, the writers call it.

Every store the workflow writes (calibration and products) carries the package version, the git
revision of the checkout the package runs from ("unknown" outside git), the sha256 of the run's
config (``config_sha256``; in a rule job the config Snakemake ran with, recorded by
``spectropol.pipeline.runtime.job_setup`` through :func:`set_run_config`), the sha256 of the
calibration files it was made from, its crop origin and the ``Conventions`` it follows; boolean
masks carry CF ``flag_values`` / ``flag_meanings`` (:func:`flag_attrs`); every coordinate carries
``units`` (numbers) or a ``long_name`` (labels) (:func:`coordinate_attrs`).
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
_RUN_CONFIG: dict[str, Any] = {}

COORDINATE_ATTRS: dict[str, dict[str, str]] = {
    "y": {"units": "px", "long_name": "row"},
    "x": {"units": "px", "long_name": "column"},
    "wavelength": {"units": "nm", "long_name": "wavelength"},
    "angle": {"units": "deg", "long_name": "polarizer angle"},
    "colour": {"long_name": "colour filter of the sensor (R, G, B)"},
    "channel": {"long_name": "spectral channel: colour filter and camera (e.g. R_bg)"},
    "camera": {"long_name": "camera (bg: BG39 filter, y: GG475 filter)"},
    "source": {"long_name": "intensity the reflectance is computed from"},
    "patch": {"long_name": "chart patch name"},
}
"""CF attributes of the coordinates spectropol's stores use; :func:`coordinate_attrs` sets them
where a coordinate has none (labels get a ``long_name``, numbers ``units``)."""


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


def set_run_config(config: Mapping[str, Any] | None) -> None:
    """Record the run's config for :func:`provenance_attrs` (a rule job: ``job_setup``)."""
    _RUN_CONFIG.clear()
    _RUN_CONFIG.update(config or {})


def coordinate_attrs(ds: Any) -> Any:
    """Give every coordinate of ``ds`` (Dataset or DataArray) its CF attributes, in place.

    Attributes a coordinate already has are kept; names outside ``COORDINATE_ATTRS`` get
    ``units: "1"`` when numeric and a ``long_name`` (their name) otherwise.  Returns ``ds``.
    """
    for name, coord in ds.coords.items():
        attrs = COORDINATE_ATTRS.get(str(name))
        if attrs is None:
            numeric = coord.dtype.kind in "biuf"
            attrs = {"units": "1"} if numeric else {"long_name": str(name)}
        for key, value in attrs.items():
            coord.attrs.setdefault(key, value)
    return ds


def annotate(
    ds: Any,
    files: Mapping[str, str | Path | None] | None = None,
    crop_origin: Sequence[int] | None = None,
) -> Any:
    """Add :func:`provenance_attrs` (with the run's config) and :func:`coordinate_attrs` to a
    Dataset or DataArray about to be written; returns it."""
    ds.attrs.update(provenance_attrs(files, crop_origin=crop_origin))
    return coordinate_attrs(ds)


def annotate_store(
    path: str | Path,
    files: Mapping[str, str | Path | None] | None = None,
    crop_origin: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Complete a written zarr store's provenance and coordinate attributes, in place.

    The rule scripts call this after their writer finished, so that every store the workflow
    writes carries the same attributes whichever writer made it: the :func:`provenance_attrs`
    the store lacks (attributes a writer set are kept) and :func:`coordinate_attrs` on every
    coordinate array.  Only ``zarr.json`` attribute documents change (no array data);
    consolidated metadata is rewritten when the store has it.  Boolean variables without CF
    flags get ``flag_values`` [0, 1] and ``flag_meanings`` ``not_<name> <name>``.

    Returns
    -------
    dict
        The root attributes after the update.
    """
    import warnings

    import xarray as xr
    import zarr

    with warnings.catch_warnings():  # consolidated metadata is not in the zarr 3 spec: known
        warnings.simplefilter("ignore", zarr.errors.ZarrUserWarning)
        return _annotate_store(path, files, crop_origin, xr, zarr)


def _annotate_store(path, files, crop_origin, xr, zarr) -> dict[str, Any]:  # noqa: ANN001
    with xr.open_zarr(path, consolidated=None) as ds:
        coords = coordinate_attrs(ds.coords.to_dataset())
        wanted = {str(n): dict(c.attrs) for n, c in coords.coords.items()}
        for name, var in ds.data_vars.items():  # masks: CF flags (valid -> "not_valid valid")
            if var.dtype == bool and "flag_meanings" not in var.attrs:
                wanted[str(name)] = flag_attrs(str(name), f"not_{name}")
    group = zarr.open_group(str(path), mode="r+")
    new = provenance_attrs(files, crop_origin=crop_origin)
    group.attrs.update({k: v for k, v in new.items() if k not in group.attrs})
    for name, attrs in wanted.items():
        if name in group:
            array = group[name]
            array.attrs.update({k: v for k, v in attrs.items() if k not in array.attrs})
    if group.metadata.consolidated_metadata is not None:
        zarr.consolidate_metadata(str(path))
    return dict(zarr.open_group(str(path), mode="r").attrs)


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
        The run's config; attr ``config_sha256`` (default: the config recorded by
        :func:`set_run_config`; omitted when there is none).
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
    config = _RUN_CONFIG if config is None else config
    if config:
        attrs["config_sha256"] = config_hash(config)
    for name, path in (files or {}).items():
        if path is not None:
            attrs[f"sha256_{name}"] = file_sha256(path)
    if crop_origin is not None:
        attrs["crop_origin"] = [int(v) for v in crop_origin]
    return attrs
