# spectral stage: M (36 x 6) from the training chart; evaluation on the test chart and by LOO.
from spectropol.pipeline.inputs import chart_inputs, spectral_settings

SPECTRAL = str(RESULTS.spectral)
TRAIN_CHART = config.get("spectral", {}).get("train_chart", "train")
TEST_CHART = config.get("spectral", {}).get("test_chart", "test")
SPECTRAL_FUSED = rules.has("fuse_capture")


rule spectral_calibration:
    input:
        **chart_inputs(PLAN, TRAIN_CHART, SPECTRAL_FUSED),
        flatfield=[str(RESULTS.flatfield(cam)) for cam in CAMERAS],
        frames=[
            p
            for cam in CAMERAS
            for p in PLAN.dark.get(cam, []) + PLAN.white.get(cam, [])
        ],
    output:
        csv=f"{SPECTRAL}/M.csv",
        zarr=directory(f"{SPECTRAL}/M.zarr"),
        patches=f"{SPECTRAL}/patches_{TRAIN_CHART}.csv",
    log:
        "results/logs/spectral_calibration.log",
    benchmark:
        "results/benchmarks/spectral_calibration/spectral_calibration.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("spectral_calibration"),
        runtime=lambda wc: runtime_min("spectral_calibration"),
    params:
        settings=spectral_settings(config, PLAN.rig),
        truth=lambda wc, input: input.get("truth"),
        flatfield={cam: str(RESULTS.flatfield(cam)) for cam in CAMERAS},
        frames={
            cam: {"dark": PLAN.dark.get(cam, []), "white": PLAN.white.get(cam, [])}
            for cam in CAMERAS
        },
    script:
        "../scripts/spectral_calibration.py"


rule spectral_evaluation:
    input:
        **chart_inputs(PLAN, TEST_CHART, SPECTRAL_FUSED),
        train_patches=f"{SPECTRAL}/patches_{TRAIN_CHART}.csv",
        train_reference=PLAN.reference(TRAIN_CHART),
    output:
        metrics=f"{SPECTRAL}/metrics.csv",
        patches=f"{SPECTRAL}/patches_{TEST_CHART}.csv",
        spectra_train=f"{SPECTRAL}/spectra_train.png",
        spectra_test=f"{SPECTRAL}/spectra_test.png",
        metrics_train=f"{SPECTRAL}/metrics_train.png",
        metrics_test=f"{SPECTRAL}/metrics_test.png",
        channels=f"{SPECTRAL}/channels.png",
    log:
        "results/logs/spectral_evaluation.log",
    benchmark:
        "results/benchmarks/spectral_evaluation/spectral_evaluation.tsv"
    conda:
        "../envs/spectropol.yaml"
    threads: 1
    resources:
        mem_mb=lambda wc: mem_mb("spectral_evaluation"),
        runtime=lambda wc: runtime_min("spectral_evaluation"),
    params:
        settings=spectral_settings(config, PLAN.rig),
        truth=lambda wc, input: input.get("truth"),
    script:
        "../scripts/spectral_evaluation.py"


if PLAN.source != "published":
    CALIBRATE_TARGETS += rules.spectral_calibration.output
    CALIBRATE_TARGETS += rules.spectral_evaluation.output
