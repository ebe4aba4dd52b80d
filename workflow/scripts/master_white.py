"""Rule master_white: average and demosaic one camera's white frames into the flat-field master."""

import logging

from spectropol.core.constants import CUBE_CHUNKS
from spectropol.io import read_raw_stack, read_zarr, write_zarr
from spectropol.io.provenance import annotate_store
from spectropol.io.zarrio import MASTER_WHITE_PRECISION
from spectropol.pipeline.runtime import job_setup
from spectropol.preprocess.flatfield import master_white

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
dark = read_zarr(sm.input.dark, ("dark", "dark_raw"))
frames = read_raw_stack(list(sm.input.frames), sm.params.bit_depth, dark["dark_raw"].shape)
master = master_white(frames, dark, sm.params.white_saturation, path=str(sm.input.frames[0]))
write_zarr(master, sm.output[0], chunks=CUBE_CHUNKS, precision=MASTER_WHITE_PRECISION)
annotate_store(sm.output[0])
logging.info("flat-field master: %d masked pixels -> %s", master.attrs["n_masked"], sm.output[0])
