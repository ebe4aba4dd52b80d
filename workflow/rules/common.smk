# Shared definitions: config validation, the run's plan, wildcard constraints, input functions.
from snakemake.utils import validate

from spectropol.workflow import SYNTHETIC_RAW, SYNTHETIC_TRUTH, resolve_plan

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


# Stage files append the outputs their targets build.
CALIBRATE_TARGETS = []
PRODUCT_TARGETS = []


def all_targets():
    """Everything the default target builds, growing as stages land."""
    return CALIBRATE_TARGETS + PRODUCT_TARGETS
