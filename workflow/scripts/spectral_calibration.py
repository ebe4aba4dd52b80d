"""Rule spectral_calibration: measure the training chart and fit M (36 x 6)."""

import os

from spectropol.io.provenance import annotate_store
from spectropol.pipeline.runtime import job_setup
from spectropol.spectral import calibrate_chart

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
calibrate_chart(
    list(sm.input.cubes),
    sm.input.reference,
    sm.params.settings,
    sm.output.csv,
    sm.output.zarr,
    sm.output.patches,
    patches_csv=sm.input.get("patches"),
    stereo_json=sm.input.get("stereo"),
    truth_zarr=sm.params.truth,
    flatfield=sm.params.flatfield,  # exposure check against the white frames
    frames=sm.params.frames,  # the session noise model (reflectance_std's sensor term)
)
inputs = {"reference.csv": sm.input.reference, "stereo.json": sm.input.get("stereo")}
if sm.input.get("patches") and os.path.isfile(sm.input.patches):
    inputs["patches.csv"] = sm.input.patches
annotate_store(sm.output.zarr, inputs)
