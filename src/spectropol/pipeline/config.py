"""Workflow configuration: load, merge and validate against the schema, outside Snakemake too.

Snakemake validates the same schema (``workflow/schemas/config.schema.yaml``) at start; this
module gives notebooks and tests the identical check with errors that name the key path.
"""

from __future__ import annotations

import copy
import difflib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from ..core.errors import InputError

REPO_ROOT = Path(__file__).resolve().parents[3]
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


def load_schema() -> dict[str, Any]:
    """The workflow's config schema (``workflow/schemas/config.schema.yaml``).

    Returns
    -------
    dict
        The JSON schema, parsed from YAML.

    Examples
    --------
    >>> schema = load_schema()
    >>> schema["type"], "synthetic" in schema["properties"]
    ('object', True)
    """
    return yaml.safe_load(SCHEMA_PATH.read_text(encoding="utf-8"))


def _with_defaults(validator_class: type) -> type:
    """A validator that fills ``default:`` values as it checks (Snakemake's set_default)."""
    check_properties = validator_class.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):  # noqa: ANN001, ANN202
        if isinstance(instance, dict):
            for key, sub in properties.items():
                if "default" in sub:
                    instance.setdefault(key, copy.deepcopy(sub["default"]))
        yield from check_properties(validator, properties, instance, schema)

    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})


def _unknown_keys(err: jsonschema.ValidationError, path: list[str]) -> str:
    """Each unexpected key of an ``additionalProperties`` error with the nearest valid key."""
    allowed = sorted(err.schema.get("properties", {}))
    lines = []
    for key in sorted(set(err.instance) - set(allowed)):
        full = ".".join([*path, str(key)])
        near = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
        hint = f"did you mean '{'.'.join([*path, near[0]])}'?" if near else "valid keys: "
        lines.append(f"unknown key '{full}', {hint}" + ("" if near else ", ".join(allowed)))
    return "; ".join(lines)


def validate_config(
    config: dict[str, Any], source: str | Path = "config", set_default: bool = False
) -> None:
    """Raise one InputError naming the key path of every schema violation (sorted by path).

    A misspelt key is reported with the nearest valid key (``difflib``), e.g.
    ``config key 'products': unknown key 'products.min_S0', did you mean 'products.min_s0'?``.
    With ``set_default`` the missing keys are filled in place from the schema's ``default:``.

    Parameters
    ----------
    config
        The merged config (Snakemake's ``config``).
    source
        What to name as the config's origin in the error.
    set_default
        Fill missing keys with the schema's defaults, as Snakemake's ``validate`` does.

    Examples
    --------
    >>> try:
    ...     validate_config({"source": "synthetic", "products": {"min_S0": 0.01}})
    ... except InputError as err:
    ...     print(err.what)
    config key 'products': unknown key 'products.min_S0', did you mean 'products.min_s0'?
    """
    schema = load_schema()
    base = jsonschema.Draft202012Validator
    validator = (_with_defaults(base) if set_default else base)(schema)
    target = config if set_default else copy.deepcopy(dict(config))
    errors = sorted(validator.iter_errors(target), key=lambda e: [str(p) for p in e.path])
    if errors:
        lines = []
        for err in errors:
            path = [str(p) for p in err.absolute_path]
            what = err.message
            if err.validator == "additionalProperties" and isinstance(err.instance, dict):
                what = _unknown_keys(err, path)
            elif err.validator == "enum":
                near = difflib.get_close_matches(
                    str(err.instance), [str(v) for v in err.validator_value], n=1
                )
                what += f", did you mean {near[0]!r}?" if near else ""
            lines.append(f"config key '{'.'.join(path) or '<top level>'}': {what}")
        raise InputError(
            "; ".join(dict.fromkeys(lines)),
            path=source,
            fix="see workflow/schemas/config.schema.yaml and config/README.md",
        )


def load_config(*paths: str | Path, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Default config, then each file in ``paths``, then ``overrides``; validated, and every
    key the files do not give filled from the schema's ``default:`` (as Snakemake does).

    Parameters
    ----------
    *paths : str or pathlib.Path
        YAML config files, merged in order over the default config.
    overrides : mapping, optional
        Merged last (like ``--config``).

    Returns
    -------
    dict
        The validated config with defaults filled.

    Raises
    ------
    InputError
        An unreadable file, a file not holding a mapping, or every schema violation with its
        key path (``validate_config``).

    Examples
    --------
    >>> config = load_config(overrides={"synthetic": {"size": "small"}})
    >>> config["source"], config["synthetic"]["size"]
    ('synthetic', 'small')
    """
    config = _read_yaml(DEFAULT_CONFIG)
    for path in paths:
        config = merge(config, _read_yaml(Path(path)))
    if overrides:
        config = merge(config, overrides)
    source = str(paths[-1] if paths else DEFAULT_CONFIG)
    validate_config(
        config, source=f"{source} + overrides" if overrides else source, set_default=True
    )
    return config
