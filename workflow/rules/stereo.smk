# stereo stage: checkerboard calibration, then one fused 24-channel cube per capture.
STEREO_JSON = "results/calibration/stereo.json"


rule stereo_calibration:
    input:
        frames=[
            PLAN.frame("checkerboard", v, cam)
            for cam in CAMERAS
            for v in PLAN.checkerboard
        ],
        flatfield=expand("results/calibration/flatfield/{camera}.zarr", camera=CAMERAS),
    output:
        json=STEREO_JSON,
        figure="results/calibration/stereo_errors.png",
    log:
        "results/logs/stereo_calibration.log",
    resources:
        mem_mb=4000,
    params:
        views=PLAN.checkerboard,
        cameras=CAMERAS,
        frame_paths={
            cam: {v: PLAN.frame("checkerboard", v, cam) for v in PLAN.checkerboard}
            for cam in CAMERAS
        },
        rig=PLAN.rig,
        stereo=config.get("stereo", {}),
    script:
        "../scripts/stereo_calibration.py"


rule fuse_capture:
    input:
        cubes=expand("results/cubes/{{kind}}/{{name}}/{camera}.zarr", camera=CAMERAS),
        stereo=STEREO_JSON,
    output:
        cube=directory("results/cubes/{kind}/{name}.zarr"),
        preview="results/cubes/{kind}/{name}_disparity.png",
    log:
        "results/logs/fuse_capture/{kind}/{name}.log",
    resources:
        mem_mb=3000,
    params:
        cameras=CAMERAS,
        stereo=config.get("stereo", {}),
    script:
        "../scripts/fuse_capture.py"


if PLAN.source != "published":
    CALIBRATE_TARGETS.append(STEREO_JSON)
