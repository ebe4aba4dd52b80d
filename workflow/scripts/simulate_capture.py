"""Rules simulate_chart, simulate_scene: one synthetic capture (both frames) and its truth."""

from spectropol.pipeline.runtime import job_setup
from spectropol.synth import simulate_capture

sm = snakemake  # noqa: F821
log = job_setup(sm)
kind, name = sm.params.kind, sm.wildcards.name
simulate_capture(sm.params.raw_dir, sm.params.truth_dir, kind, name, sm.params.synthetic)
log.info("%s/%s -> %s", kind, name, list(sm.output))
