"""User tools on top of every layer: ``check`` (the workflow's validation without Snakemake),
``inventory`` (what a results folder holds), ``cli`` (the ``spectropol`` console command)."""
