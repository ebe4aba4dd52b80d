"""Rule flatfield_figure: report figure of one camera's flat-field masters."""

from spectropol.figures import flatfield_figure
from spectropol.runtime import job_setup

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
flatfield_figure(sm.input[0], sm.output[0], sm.wildcards.camera)
