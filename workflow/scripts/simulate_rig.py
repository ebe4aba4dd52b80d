"""Rule simulate_rig: the synthetic rig's facts (raw rig.yaml) and truth (rig.json, rig.zarr)."""

from spectropol.pipeline.runtime import job_setup
from spectropol.synth import simulate_rig

sm = snakemake  # noqa: F821
log = job_setup(sm)
simulate_rig(sm.params.raw_dir, sm.params.truth_dir, sm.params.synthetic)
log.info("rig facts -> %s, truth -> %s, %s", sm.output.rig, sm.output.json, sm.output.zarr)
