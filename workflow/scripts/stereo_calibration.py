"""Rule stereo_calibration: every checkerboard view's corners -> stereo.json + error figure."""

import json
import logging
from pathlib import Path

from spectropol.io import write_json
from spectropol.io.provenance import provenance_attrs
from spectropol.pipeline.runtime import job_setup
from spectropol.stereo.figures import error_figure
from spectropol.stereo.stage import calibrate_views

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
views = {
    v: json.loads(Path(p).read_text(encoding="utf-8"))
    for v, p in zip(sm.params.views, sm.input.corners, strict=True)
}
params = calibrate_views(views, sm.params.rig, sm.params.stereo, sm.params.folder)
record = params.to_dict()
record["provenance"] = provenance_attrs()  # version, git revision, config_sha256
write_json(sm.output.json, record)
error_figure(params, sm.output.figure)
logging.info("stereo calibration -> %s (RMS %.4f px)", sm.output.json, params.rms)
