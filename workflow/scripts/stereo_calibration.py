"""Rule stereo_calibration: checkerboard frames of both cameras -> stereo.json + error figure."""

import logging

from spectropol.io import write_json
from spectropol.io.provenance import provenance_attrs
from spectropol.pipeline.runtime import job_setup
from spectropol.stereo.figures import error_figure
from spectropol.stereo.stage import calibrate_session

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
views, cameras = list(sm.params.views), list(sm.params.cameras)
frames = {cam: {v: sm.params.frame_paths[cam][v] for v in views} for cam in cameras}
flatfields = dict(zip(cameras, sm.input.flatfield, strict=True))
params = calibrate_session(frames, flatfields, sm.params.rig, sm.params.stereo)
record = params.to_dict()
record["provenance"] = provenance_attrs()  # version, git revision, config_sha256
write_json(sm.output.json, record)
error_figure(params, sm.output.figure)
logging.info("stereo calibration -> %s (RMS %.4f px)", sm.output.json, params.rms)
