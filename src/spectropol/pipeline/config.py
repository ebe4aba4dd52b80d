"""Workflow configuration: load, merge and validate against the schema, outside Snakemake too.

Snakemake validates the same schema (``workflow/schemas/config.schema.yaml``) at start; this
module gives notebooks and tests the identical check with errors that name the key path.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from ..core.errors import InputError

REPO_ROOT = Path(__file__).resolve().parents[2]
SCHEMA_PATH = REPO_ROOT / "workflow" / "schemas" / "config.schema.yaml"
DEFAULT_CONFIG = REPO_ROOT / "config" / "config.yaml"


def merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive dict merge, as Snakemake merges ``--configfile`` over ``configfile:``."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("config file does not exist", path=path) from None
    except yaml.YAMLError as exc:
        raise InputError(f"config file is not valid YAML ({exc})", path=path) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError("config file must hold a mapping", path=path)
    return data


def validate_config(config: Mapping[str, Any], source: str | Path = "config") -> None:
    """Raise one InputError naming the key path of every schema violation (sorted by path)."""
    schema = yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(dict(config)), key=lambda e: [str(p) for p in e.path])
    if errors:
        lines = [
            f"config key '{'.'.join(str(p) for p in err.absolute_path) or '<top level>'}': "
            f"{err.message}"
            for err in errors
        ]
        raise InputError(
            "; ".join(dict.fromkeys(lines)),
            path=source,
            fix="see workflow/schemas/config.schema.yaml and config/README.md",
        )


def load_config(*paths: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Default config, then each file in ``paths``, then ``overrides``; validated."""
    config = _read_yaml(DEFAULT_CONFIG)
    for path in paths:
        config = merge(config, _read_yaml(Path(path)))
    if overrides:
        config = merge(config, overrides)
    source = str(paths[-1] if paths else DEFAULT_CONFIG)
    validate_config(config, source=f"{source} + overrides" if overrides else source)
    return config
