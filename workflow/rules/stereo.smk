# stereo stage: checkerboard calibration, then one fused 24-channel cube per capture.
STEREO_JSON = str(RESULTS.stereo_json)


rule board_flatfield:
    input:
        str(RESULTS.flatfield("{camera}")),
    output:
        temp(directory(str(RESULTS.board_flat("{camera}")))),
    log:
        "results/logs/board_flatfield/{camera}.log",
    benchmark:
        "results/benchmarks/board_flatfield/{camera}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("board_flatfield"),
        runtime=lambda wc: runtime_min("board_flatfield"),
    script:
        "../scripts/board_flatfield.py"


rule checkerboard_corners:
    input:
        frames=lambda wc: [PLAN.frame("checkerboard", wc.view, cam) for cam in CAMERAS],
        flat=[str(RESULTS.board_flat(cam)) for cam in CAMERAS],
    output:
        str(RESULTS.checkerboard_corners("{view}")),
    log:
        "results/logs/checkerboard_corners/{view}.log",
    benchmark:
        "results/benchmarks/checkerboard_corners/{view}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("checkerboard_corners"),
        runtime=lambda wc: runtime_min("checkerboard_corners"),
    params:
        cameras=CAMERAS,
        rig=PLAN.rig,
    script:
        "../scripts/checkerboard_corners.py"


rule stereo_calibration:
    input:
        corners=[str(RESULTS.checkerboard_corners(v)) for v in PLAN.checkerboard],
    output:
        json=STEREO_JSON,
        figure=str(RESULTS.stereo_errors),
    log:
        "results/logs/stereo_calibration.log",
    benchmark:
        "results/benchmarks/stereo_calibration/stereo_calibration.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 2
    resources:
        mem_mb=lambda wc: mem_mb("stereo_calibration"),
        runtime=lambda wc: runtime_min("stereo_calibration"),
    params:
        views=PLAN.checkerboard,
        folder=str(PLAN.raw.checkerboard_dir(PLAN.rig["left"]).parent),
        rig=PLAN.rig,
        stereo=config.get("stereo", {}),
    script:
        "../scripts/stereo_calibration.py"


rule fuse_capture:
    input:
        cubes=[str(RESULTS.cube("{kind}", "{name}", cam)) for cam in CAMERAS],
        stereo=STEREO_JSON,
    output:
        cube=directory(str(RESULTS.fused("{kind}", "{name}"))),
        preview=str(RESULTS.disparity_preview("{kind}", "{name}")),
    log:
        "results/logs/fuse_capture/{kind}/{name}.log",
    benchmark:
        "results/benchmarks/fuse_capture/{kind}/{name}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("fuse_capture"),
        runtime=lambda wc: runtime_min("fuse_capture"),
    params:
        cameras=CAMERAS,
        stereo=config.get("stereo", {}),
    script:
        "../scripts/fuse_capture.py"


if PLAN.source != "published":
    CALIBRATE_TARGETS.append(STEREO_JSON)
