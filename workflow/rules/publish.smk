# publish stage: a self-contained release folder (products, calibration, catalog, provenance,
# and the database exported in the published layout).
RELEASE = "results/release"
CALIBRATION = "results/calibration"


def release_calibration():
    """Calibration files copied into the release, by name inside calibration/."""
    if PLAN.source == "published":
        return {}
    files = {
        "stereo.json": f"{CALIBRATION}/stereo.json",
        "stereo_errors.png": f"{CALIBRATION}/stereo_errors.png",
    }
    train = config.get("spectral", {}).get("train_chart", "train")
    for name in ("M.csv", "metrics.csv", f"patches_{train}.csv"):
        files[f"spectral/{name}"] = f"{CALIBRATION}/spectral/{name}"
    for cam in CAMERAS:
        files[f"flatfield/{cam}.zarr"] = f"{CALIBRATION}/flatfield/{cam}.zarr"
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
        matrix=None if PLAN.source == "published" else f"{CALIBRATION}/spectral/M.csv",
        left=PLAN.rig["left"],
        repo=workflow.basedir,
    script:
        "../scripts/publish_release.py"


rule publish:
    input:
        RELEASE,
