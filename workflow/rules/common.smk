# Shared definitions: config validation, the run's plan, wildcard constraints, input functions.
import os

from snakemake.utils import validate

from spectropol.workflow import SYNTHETIC_RAW, SYNTHETIC_TRUTH, resolve_plan
from spectropol.resources import ResourceModel

validate(config, "../schemas/config.schema.yaml")

PLAN = resolve_plan(config)
CAMERAS = ["bg", "y"]


wildcard_constraints:
    camera="bg|y",
    kind="charts|scenes",
    name="[A-Za-z0-9][A-Za-z0-9_]*",
    scene="[A-Za-z0-9][A-Za-z0-9_]*",
    chart="[A-Za-z0-9][A-Za-z0-9_]*",


def raw_frame(wildcards):
    """Raw frame of one capture and camera."""
    return PLAN.frame(wildcards.kind, wildcards.name, wildcards.camera)


def output_root(path, levels):
    """The folder ``levels`` above output ``path`` (e.g. the synthetic raw or truth root)."""
    for _ in range(levels):
        path = os.path.dirname(path)
    return path


# Job resources from measured peak RSS and run time, scaled to this run's frame size.
RESOURCES = ResourceModel.for_plan(PLAN, config)


def mem_mb(rule):
    """Memory (MB) to request for one job of ``rule``."""
    return RESOURCES.mem_mb(rule)


def runtime_min(rule):
    """Run time (min) to request for one job of ``rule``."""
    return RESOURCES.runtime_min(rule)


def demosaic_params():
    """Demosaicking settings shared by the flat-field masters and the cubes."""
    return {
        "method": config.get("demosaic", {}).get("method", "eari"),
        "layout": PLAN.rig.get("layout", "IMX250MYR"),
        "bit_depth": int(PLAN.rig.get("bit_depth", 12)),
    }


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


# Stage files append the outputs their targets build.
SIMULATE_TARGETS = []
CALIBRATE_TARGETS = []
PRODUCT_TARGETS = []


def all_targets():
    """Everything the default target builds, growing as stages land."""
    return SIMULATE_TARGETS + CALIBRATE_TARGETS + PRODUCT_TARGETS
