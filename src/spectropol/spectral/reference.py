"""Readers of a chart's ``reference.csv`` and ``patches.csv``: defined in
``spectropol.io.chart_tables`` (so that the parse-time session check reads them without loading
the spectral stage) and re-exported here."""

from ..io.chart_tables import read_patch_centres, read_reference, resample_reflectance

__all__ = ["read_patch_centres", "read_reference", "resample_reflectance"]
