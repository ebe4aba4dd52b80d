"""Rule preprocess_capture: demosaic and flat-field one raw frame into a 12-channel cube."""

import logging

from spectropol.io import read_zarr, write_zarr
from spectropol.pipeline.runtime import job_setup
from spectropol.preprocess.flatfield import preprocess_frame

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
master = read_zarr(sm.input.master, ("dark", "dark_raw", "white", "valid"))
cube = preprocess_frame(sm.input.raw, master, sm.params.method, sm.params.layout)
write_zarr(cube, sm.output[0], chunks={"y": 512})
logging.info("%s -> %s (%d masked pixels)", sm.input.raw, sm.output[0], cube.attrs["n_masked"])
