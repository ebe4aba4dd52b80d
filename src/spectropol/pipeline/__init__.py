"""Layer 7: what the Snakemake rules need and nothing else imports.

``plan`` (a config resolved into the run's captures and rig facts), ``inputs`` (input functions
of the rules), ``resources`` (mem_mb / runtime per rule), ``runtime`` (job set-up in rule
scripts), ``config`` (load, defaults and validation outside Snakemake).  Importing this package
loads neither colour-science nor the synthetic renderer; a synthetic plan imports
``spectropol.synth.plan`` (names only) when it is resolved.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .plan import Plan, resolve_plan

__all__ = ["Plan", "resolve_plan"]


def __getattr__(name: str) -> Any:
    """``Plan`` / ``resolve_plan`` on first use: a rule script importing ``pipeline.runtime``
    (every job) does not load the plan's readers (xarray, tifffile, jsonschema)."""
    if name in __all__:
        from . import plan

        return getattr(plan, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
