"""Rule flatfield_figure: report figure of one camera's flat-field masters."""

from spectropol.pipeline.runtime import job_setup
from spectropol.preprocess.figures import flatfield_figure

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
flatfield_figure(sm.input[0], sm.output[0], sm.wildcards.camera)
