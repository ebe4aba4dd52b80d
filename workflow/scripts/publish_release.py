"""Rule publish_release: assemble the release folder."""

import logging

from spectropol.publish import build_release

sm = snakemake  # noqa: F821 - injected by Snakemake
logging.basicConfig(filename=sm.log[0], level=logging.INFO)
table = build_release(
    sm.output[0],
    sm.params.scenes,
    "results/products",
    sm.params.calibration,
    sm.config,
    sm.params.repo,
    fused=sm.params.fused,
    matrix_path=sm.params.matrix,
    left=sm.params.left,
)
logging.info("release %s: %d catalogued products", sm.output[0], len(table))
