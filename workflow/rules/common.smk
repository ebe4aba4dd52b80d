# Shared definitions: config validation, the run's plan, wildcard constraints, input functions.
# Every path comes from spectropol.io.paths (RESULTS: the results tree; PLAN.raw: the raw session).
from snakemake.utils import validate

from spectropol.core.constants import CAMERAS
from spectropol.core.layouts import DEFAULT_LAYOUT
from spectropol.io.paths import CUBE_KINDS, RESULTS
from spectropol.pipeline.config import validate_config
from spectropol.pipeline.plan import command_line_targets, resolve_plan
from spectropol.pipeline.resources import ResourceModel
from spectropol.pipeline.runtime import parse_guard

# Bad input found here prints one line (InputError: file: what -> fix) and exits 1: a misspelt
# config key or value (naming its key path and the nearest valid key), the raw session (folders,
# rig.yaml, frame headers, chart tables), a target of an unknown scene or capture.
with parse_guard():
    validate_config(config, source="config")
    validate(config, "../schemas/config.schema.yaml", set_default=True)
    PLAN = resolve_plan(config)
    PLAN.check_targets(command_line_targets())
CAMERAS = list(CAMERAS)


wildcard_constraints:
    camera="|".join(CAMERAS),
    kind="|".join(CUBE_KINDS),
    name="[A-Za-z0-9][A-Za-z0-9_]*",
    scene="[A-Za-z0-9][A-Za-z0-9_]*",
    chart="[A-Za-z0-9][A-Za-z0-9_]*",
    view="[A-Za-z0-9][A-Za-z0-9_]*",


def raw_frame(wildcards):
    """Raw frame of one capture and camera."""
    return PLAN.frame(wildcards.kind, wildcards.name, wildcards.camera)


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
        "layout": PLAN.rig.get("layout", DEFAULT_LAYOUT),
        "bit_depth": int(PLAN.rig.get("bit_depth", 12)),
    }


def camera_cube(path):
    """The per-camera cube output: a directory, temp() unless storage.keep_camera_cubes."""
    out = directory(path)
    return (
        out if config.get("storage", {}).get("keep_camera_cubes", False) else temp(out)
    )


RELEASE = str(RESULTS.release)
CALIBRATION = str(RESULTS.calibration)


def release_calibration():
    """Calibration files copied into the release, by name inside calibration/."""
    if PLAN.source == "published":
        return {}
    paths = [RESULTS.stereo_json, RESULTS.stereo_errors]
    train = config.get("spectral", {}).get("train_chart", "train")
    paths += [
        RESULTS.spectral / n for n in ("M.csv", "metrics.csv", f"patches_{train}.csv")
    ]
    paths += [RESULTS.flatfield(cam) for cam in CAMERAS]
    return {p.relative_to(RESULTS.calibration).as_posix(): str(p) for p in paths}


def release_fused():
    """Fused scene cubes exported in the published layout (not in published mode)."""
    if PLAN.source == "published":
        return {}
    return {s: str(RESULTS.fused("scenes", s)) for s in PLAN.scenes}


# Stage files append the outputs their targets build.
SIMULATE_TARGETS = []
CALIBRATE_TARGETS = []
PRODUCT_TARGETS = []


def all_targets():
    """Everything the default target builds, growing as stages land."""
    return SIMULATE_TARGETS + CALIBRATE_TARGETS + PRODUCT_TARGETS
