# publish stage: a self-contained release folder (products, calibration, catalog, provenance,
# and the database exported in the published layout).
RELEASE = "results/release"


def release_calibration():
    """Calibration files copied into the release, by name inside calibration/."""
    if PLAN.source == "published":
        return {}
    files = {
        "stereo.json": "results/calibration/stereo.json",
        "stereo_errors.png": "results/calibration/stereo_errors.png",
    }
    for name in ("M.csv", "metrics.csv", f"patches_{TRAIN_CHART}.csv"):
        files[f"spectral/{name}"] = f"{SPECTRAL}/{name}"
    for cam in CAMERAS:
        files[f"flatfield/{cam}.zarr"] = f"{FLATFIELD}/{cam}.zarr"
    return files


def release_fused():
    """Fused scene cubes exported in the published layout (not in published mode)."""
    if PLAN.source == "published":
        return {}
    return {s: f"results/cubes/scenes/{s}.zarr" for s in PLAN.scenes}


rule publish_release:
    input:
        products=PRODUCT_TARGETS,
        calibration=list(release_calibration().values()),
        fused=list(release_fused().values()),
    output:
        directory(RELEASE),
    log:
        "results/logs/publish_release.log",
    resources:
        mem_mb=1500,
    params:
        scenes=PLAN.scenes,
        calibration=release_calibration(),
        fused=release_fused(),
        matrix=None if PLAN.source == "published" else f"{SPECTRAL}/M.csv",
        left=PLAN.rig["left"],
        repo=workflow.basedir,
    script:
        "../scripts/publish_release.py"


rule publish:
    input:
        RELEASE,
