"""Rule board_flatfield: one camera's flat-field master -> the two planes of its board images."""

import logging

from spectropol.io import read_zarr, write_zarr
from spectropol.pipeline.runtime import job_setup
from spectropol.stereo.board_image import board_flat

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
master = read_zarr(sm.input[0], ("dark", "white", "dark_raw", "valid"))
flat = board_flat(master)
write_zarr(flat, sm.output[0])
logging.info("board flat of %s -> %s", sm.input[0], sm.output[0])
