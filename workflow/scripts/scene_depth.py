"""Rule scene_depth: one scene's depth.zarr and coloured point cloud."""

import logging

from spectropol.io.provenance import annotate_store
from spectropol.pipeline.runtime import job_setup
from spectropol.products.depth import scene_depth

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
summary = scene_depth(
    sm.input.cube, sm.input.stereo, sm.input.srgb, sm.output.depth, sm.output.points
)
annotate_store(sm.output.depth, {"stereo.json": sm.input.stereo})
logging.info("depth %s: %s", sm.wildcards.scene, summary)
