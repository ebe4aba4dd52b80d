"""Rule scene_viewer: one scene's self-contained viewer page."""

import logging
from pathlib import Path

from spectropol.pipeline.runtime import job_setup
from spectropol.viewer import build_viewer

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
info = build_viewer(Path(sm.input.stokes).parent, sm.output[0], sm.wildcards.scene)
logging.info("viewer %s: %s", sm.output[0], info)
