"""Rule simulate_checkerboard_truth: the per-view checkerboard truth files in one json."""

from spectropol.pipeline.runtime import job_setup
from spectropol.synth import merge_checkerboard_truth

sm = snakemake  # noqa: F821
log = job_setup(sm)
merge_checkerboard_truth(list(sm.input), sm.output[0])
log.info("%d views -> %s", len(sm.input), sm.output[0])
