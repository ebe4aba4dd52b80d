# preprocess stage: master dark/white per camera, then demosaicked flat-fielded 12-channel cubes.
FLATFIELD = "results/calibration/flatfield"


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
        directory(FLATFIELD + "/{camera}_dark.zarr"),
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
        dark=FLATFIELD + "/{camera}_dark.zarr",
    output:
        directory(FLATFIELD + "/{camera}.zarr"),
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
        master=FLATFIELD + "/{camera}.zarr",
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
    CALIBRATE_TARGETS += expand(FLATFIELD + "/{camera}.zarr", camera=CAMERAS)
