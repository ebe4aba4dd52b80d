"""Rule preprocess_capture: demosaic and flat-field one raw frame into a 12-channel cube."""

import logging

from spectropol.core.constants import CUBE_CHUNKS
from spectropol.io import read_zarr, write_zarr
from spectropol.io.provenance import annotate_store
from spectropol.pipeline.runtime import job_setup
from spectropol.preprocess.flatfield import preprocess_frame
from spectropol.preprocess.separation import add_separation, illuminant_from_master

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
# lazily: the flat-field reads one band of the master at a time (flatfield.correct)
master = read_zarr(
    sm.input.master, ("dark", "dark_raw", "white", "valid", "white_mean", "dark_mean"), load=False
)
cube = preprocess_frame(sm.input.raw, master, sm.params.method, sm.params.layout)
if sm.wildcards.kind == "scenes":  # diffuse/specular per camera, before fusion
    cube = add_separation(cube, illuminant_from_master(master))
write_zarr(cube, sm.output[0], chunks=CUBE_CHUNKS)
annotate_store(sm.output[0])
logging.info("%s -> %s (%d masked pixels)", sm.input.raw, sm.output[0], cube.attrs["n_masked"])
