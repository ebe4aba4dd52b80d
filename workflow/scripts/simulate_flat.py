"""Rules simulate_dark, simulate_white: one camera's synthetic dark or white frames."""

from spectropol.pipeline.runtime import job_setup
from spectropol.synth import simulate_flat

sm = snakemake  # noqa: F821
log = job_setup(sm)
paths = simulate_flat(sm.params.raw_dir, sm.params.kind, sm.params.synthetic, [sm.wildcards.camera])
log.info("%d %s frames -> %s", len(paths), sm.params.kind, [str(p) for p in paths])
