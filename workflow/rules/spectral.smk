# spectral stage: M (36 x 6) from the training chart; evaluation on the test chart and by LOO.
import os

SPECTRAL = "results/calibration/spectral"
SPECTRAL_CFG = config.get("spectral", {})
TRAIN_CHART = SPECTRAL_CFG.get("train_chart", "train")
TEST_CHART = SPECTRAL_CFG.get("test_chart", "test")
STEREO_JSON = "results/calibration/stereo.json"


def chart_cubes(chart):
    """The fused cube of a chart, or both per-camera cubes until fuse_capture exists."""
    if rules.has("fuse_capture"):
        return [f"results/cubes/charts/{chart}.zarr"]
    cams = [PLAN.rig["left"], PLAN.rig["right"]]
    return [f"results/cubes/charts/{chart}/{cam}.zarr" for cam in cams]


def chart_inputs(chart):
    """Captures, reference, optional patch centres and (fused input) the stereo record."""
    inputs = {"cubes": chart_cubes(chart), "reference": PLAN.reference(chart)}
    if PLAN.source == "synthetic" or os.path.exists(PLAN.patches(chart)):
        inputs["patches"] = PLAN.patches(chart)
    if rules.has("fuse_capture"):
        inputs["stereo"] = STEREO_JSON
    if PLAN.source == "synthetic":
        inputs["truth"] = SYNTHETIC_TRUTH
    return inputs


def chart_truth(chart):
    """The synthetic truth of a chart (patch centres), None for a real session."""
    if PLAN.source == "synthetic":
        return f"{SYNTHETIC_TRUTH}/charts/{chart}.zarr"
    return None


def spectral_settings():
    """The spectral config the measurement and the estimators read."""
    keys = ("method", "intensity", "window_px", "patches")
    return {k: SPECTRAL_CFG.get(k) for k in keys if k in SPECTRAL_CFG}


rule spectral_calibration:
    input:
        **chart_inputs(TRAIN_CHART),
    output:
        csv=SPECTRAL + "/M.csv",
        zarr=directory(SPECTRAL + "/M.zarr"),
        patches=SPECTRAL + f"/patches_{TRAIN_CHART}.csv",
    log:
        "results/logs/spectral_calibration.log",
    resources:
        mem_mb=2000,
    params:
        settings=spectral_settings(),
        truth=chart_truth(TRAIN_CHART),
    script:
        "../scripts/spectral_calibration.py"


rule spectral_evaluation:
    input:
        **chart_inputs(TEST_CHART),
        train_patches=SPECTRAL + f"/patches_{TRAIN_CHART}.csv",
        train_reference=PLAN.reference(TRAIN_CHART),
    output:
        metrics=SPECTRAL + "/metrics.csv",
        patches=SPECTRAL + f"/patches_{TEST_CHART}.csv",
        spectra_train=SPECTRAL + "/spectra_train.png",
        spectra_test=SPECTRAL + "/spectra_test.png",
        metrics_train=SPECTRAL + "/metrics_train.png",
        metrics_test=SPECTRAL + "/metrics_test.png",
    log:
        "results/logs/spectral_evaluation.log",
    resources:
        mem_mb=2000,
    params:
        settings=spectral_settings(),
        truth=chart_truth(TEST_CHART),
    script:
        "../scripts/spectral_evaluation.py"


if PLAN.source != "published":
    CALIBRATE_TARGETS += rules.spectral_calibration.output
    CALIBRATE_TARGETS += rules.spectral_evaluation.output
