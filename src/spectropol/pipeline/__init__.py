"""Layer 7: what the Snakemake rules need and nothing else imports.

``plan`` (a config resolved into the run's captures and rig facts), ``inputs`` (input functions
of the rules), ``resources`` (mem_mb / runtime per rule), ``runtime`` (job set-up in rule
scripts), ``config`` (load, defaults and validation outside Snakemake).  Importing this package
loads neither colour-science nor the synthetic renderer; a synthetic plan imports
``spectropol.synth.plan`` (names only) when it is resolved.
"""

from .plan import Plan, resolve_plan

__all__ = ["Plan", "resolve_plan"]
