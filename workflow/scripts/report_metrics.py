"""Rule report_metrics: the report's metrics page (stereo RMS, spectral metrics, coverage)."""

import logging

from spectropol.pipeline.runtime import job_setup
from spectropol.tools.report import write_metrics_html

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
write_metrics_html(sm.params.results, list(sm.params.scenes), sm.output[0])
logging.info("metrics page -> %s", sm.output[0])
