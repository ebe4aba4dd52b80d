"""Rule publish_release: assemble the release folder."""

import logging

from spectropol.pipeline.runtime import job_setup
from spectropol.publish import build_release

sm = snakemake  # noqa: F821 - injected by Snakemake
job_setup(snakemake)  # noqa: F821
table = build_release(
    sm.output[0],
    sm.params.scenes,
    "results/products",
    sm.params.calibration,
    sm.config,
    sm.params.repo,
    fused=sm.params.fused,
    matrix_path=sm.input.matrix[0] if sm.input.matrix else None,
    left=sm.params.left,
    envi=sm.params.envi,
)
logging.info("release %s: %d catalogued products", sm.output[0], len(table))
