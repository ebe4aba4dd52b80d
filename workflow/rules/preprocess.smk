# preprocess stage: master dark/white per camera, then demosaicked flat-fielded 12-channel cubes.


rule master_dark:
    input:
        frames=lambda wc: PLAN.dark[wc.camera],
    output:
        directory(str(RESULTS.flatfield_dark("{camera}"))),
    log:
        "results/logs/master_dark/{camera}.log",
    benchmark:
        "results/benchmarks/master_dark/{camera}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("master_dark"),
        runtime=lambda wc: runtime_min("master_dark"),
    params:
        **demosaic_params(),
    script:
        "../scripts/master_dark.py"


rule master_white:
    input:
        frames=lambda wc: PLAN.white[wc.camera],
        dark=str(RESULTS.flatfield_dark("{camera}")),
    output:
        directory(str(RESULTS.flatfield("{camera}"))),
    log:
        "results/logs/master_white/{camera}.log",
    benchmark:
        "results/benchmarks/master_white/{camera}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("master_white"),
        runtime=lambda wc: runtime_min("master_white"),
    params:
        white_saturation=config.get("flatfield", {}).get("white_saturation", 0.98),
        bit_depth=demosaic_params()["bit_depth"],
    script:
        "../scripts/master_white.py"


rule preprocess_capture:
    input:
        raw=raw_frame,
        master=str(RESULTS.flatfield("{camera}")),
    output:
        # temporary unless storage.keep_camera_cubes: rebuilt from raw in seconds when needed
        camera_cube(str(RESULTS.cube("{kind}", "{name}", "{camera}"))),
    log:
        "results/logs/preprocess_capture/{kind}/{name}/{camera}.log",
    benchmark:
        "results/benchmarks/preprocess_capture/{kind}/{name}/{camera}.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("preprocess_capture"),
        runtime=lambda wc: runtime_min("preprocess_capture"),
    params:
        **demosaic_params(),
    script:
        "../scripts/preprocess_capture.py"


if PLAN.source != "published":
    CALIBRATE_TARGETS += [str(RESULTS.flatfield(cam)) for cam in CAMERAS]
