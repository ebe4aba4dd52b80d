# preprocess stage: master dark/white per camera, then demosaicked flat-fielded 12-channel cubes.


def _demosaic_params():
    return {
        "method": config.get("demosaic", {}).get("method", "eari"),
        "layout": PLAN.rig.get("layout", "IMX250MYR"),
        "bit_depth": int(PLAN.rig.get("bit_depth", 12)),
    }


rule master_dark:
    input:
        frames=lambda wc: PLAN.dark[wc.camera],
    output:
        directory("results/calibration/flatfield/{camera}_dark.zarr"),
    log:
        "results/logs/master_dark/{camera}.log",
    resources:
        mem_mb=3000,
    params:
        **_demosaic_params(),
    script:
        "../scripts/master_dark.py"


rule master_white:
    input:
        frames=lambda wc: PLAN.white[wc.camera],
        dark="results/calibration/flatfield/{camera}_dark.zarr",
    output:
        directory("results/calibration/flatfield/{camera}.zarr"),
    log:
        "results/logs/master_white/{camera}.log",
    resources:
        mem_mb=4000,
    params:
        white_saturation=config.get("flatfield", {}).get("white_saturation", 0.98),
        bit_depth=_demosaic_params()["bit_depth"],
    script:
        "../scripts/master_white.py"


rule preprocess_capture:
    input:
        raw=raw_frame,
        master="results/calibration/flatfield/{camera}.zarr",
    output:
        directory("results/cubes/{kind}/{name}/{camera}.zarr"),
    log:
        "results/logs/preprocess_capture/{kind}/{name}/{camera}.log",
    resources:
        mem_mb=3000,
    params:
        **_demosaic_params(),
    script:
        "../scripts/preprocess_capture.py"


if PLAN.source != "published":
    CALIBRATE_TARGETS += expand(
        "results/calibration/flatfield/{camera}.zarr", camera=CAMERAS
    )
