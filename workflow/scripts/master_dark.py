"""Rule master_dark: average and demosaic one camera's dark frames."""

import logging

from spectropol.core.constants import CUBE_CHUNKS
from spectropol.io import read_raw_stack, write_zarr
from spectropol.io.provenance import annotate_store
from spectropol.pipeline.runtime import job_setup
from spectropol.preprocess.flatfield import master_dark

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
frames = read_raw_stack(list(sm.input.frames), sm.params.bit_depth)
dark = master_dark(frames, sm.params.method, sm.params.layout, sm.params.bit_depth)
write_zarr(dark, sm.output[0], chunks=CUBE_CHUNKS)
annotate_store(sm.output[0])
logging.info("master dark from %d frames -> %s", len(frames), sm.output[0])
