"""Rule checkerboard_corners: one checkerboard view of both cameras -> its board corners."""

import logging

from spectropol.io import write_json
from spectropol.pipeline.runtime import job_setup
from spectropol.stereo.stage import detect_view_files, read_board_flat

job_setup(snakemake)  # noqa: F821
sm = snakemake  # noqa: F821
frames = dict(zip(sm.params.cameras, sm.input.frames, strict=True))
flats = {cam: read_board_flat(p) for cam, p in zip(sm.params.cameras, sm.input.flat, strict=True)}
view = detect_view_files(frames, flats, sm.params.rig)
write_json(sm.output[0], view)
found = [cam for cam, c in view["corners"].items() if c is not None]
logging.info("view %s: board found in %s -> %s", sm.wildcards.view, found, sm.output[0])
