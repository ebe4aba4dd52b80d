"""Rule fuse_capture: both cameras' cubes of one capture -> the fused 24-channel cube."""

import logging

from spectropol.io import write_zarr
from spectropol.io.provenance import annotate_store
from spectropol.io.zarrio import FUSED_PRECISION
from spectropol.pipeline.runtime import job_setup
from spectropol.products.fusion import cube_labels, label_attrs
from spectropol.stereo.figures import disparity_figure
from spectropol.stereo.stage import check_fused, fuse_files

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
cubes = dict(zip(sm.params.cameras, sm.input.cubes, strict=True))
fused = fuse_files(cubes, sm.input.stereo, sm.params.stereo)
# rounded in place: the cube is not held twice; the lossless labels read below are unchanged
write_zarr(fused, sm.output.cube, chunks={"y": 256}, precision=FUSED_PRECISION, in_place=True)
annotate_store(sm.output.cube, {"stereo.json": sm.input.stereo})
check_fused(fused, sm.output.cube)
labels = cube_labels(fused)  # fusion / confidence, or their rule for cubes without them
disparity_figure(
    fused["disparity"].values,
    labels.fusion,
    labels.confidence,
    sm.output.preview,
    label_attrs(fused)["fusion"]["flag_meanings"].split(),
    f"{sm.wildcards.kind}/{sm.wildcards.name}",
)
logging.info("fused cube %.1f %% valid -> %s", 100 * float(fused["valid"].mean()), sm.output.cube)
