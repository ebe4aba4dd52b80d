# preprocess stage: master dark/white per camera, then demosaicked flat-fielded 12-channel cubes.


rule master_dark:
    input:
        frames=lambda wc: PLAN.dark[wc.camera],
    output:
        directory("results/calibration/flatfield/{camera}_dark.zarr"),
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
        dark="results/calibration/flatfield/{camera}_dark.zarr",
    output:
        directory("results/calibration/flatfield/{camera}.zarr"),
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
        master="results/calibration/flatfield/{camera}.zarr",
    output:
        directory("results/cubes/{kind}/{name}/{camera}.zarr"),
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
    CALIBRATE_TARGETS += expand(
        "results/calibration/flatfield/{camera}.zarr", camera=CAMERAS
    )
