"""Rule simulate_checkerboard: one synthetic checkerboard view (both cameras) and its truth."""

from spectropol.pipeline.runtime import job_setup
from spectropol.synth import simulate_checkerboard

sm = snakemake  # noqa: F821
log = job_setup(sm)
simulate_checkerboard(
    sm.params.raw_dir, sm.params.truth_dir, sm.wildcards.view, sm.params.synthetic
)
log.info("view %s -> %s, truth %s", sm.wildcards.view, list(sm.output.frames), sm.output.truth)
