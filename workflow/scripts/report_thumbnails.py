"""Rules report_thumbnails_*: JPEG thumbnails of a job's figures for the HTML report."""

import logging

from spectropol.pipeline.runtime import job_setup
from spectropol.tools.report import write_thumbnail

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
for source, thumbnail in zip(sm.input, sm.output, strict=True):
    height, width = write_thumbnail(source, thumbnail)
    logging.info("%s -> %s (%d x %d px)", source, thumbnail, width, height)
