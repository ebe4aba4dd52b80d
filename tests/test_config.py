"""Config loading and schema validation (the same schema Snakemake validates)."""

from __future__ import annotations

import pytest

from spectropol.core.errors import InputError
from spectropol.pipeline.config import load_config
from spectropol.pipeline.plan import resolve_plan


def test_default_and_small_configs_are_valid(repo):
    full = load_config()
    small = load_config(repo / "config" / "small.yaml")
    db28 = load_config(repo / "config" / "database28.yaml")
    assert full["source"] == "synthetic" and full["synthetic"]["size"] == "full"
    assert small["synthetic"]["size"] == "small"
    assert small["synthetic"]["seed"] == full["synthetic"]["seed"]  # merged, not replaced
    assert len(db28["synthetic"]["scene_names"]) == 28


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ({"source": "camera"}, "source"),
        ({"stereo": {"min_views": 1}}, "stereo.min_views"),
        ({"synthetic": {"scene_names": ["ok", "bad name"]}}, "synthetic.scene_names.1"),
        ({"rig": {"left": "x"}}, "rig.left"),
        ({"unknown_key": 1}, "<top level>"),
    ],
)
def test_schema_errors_name_the_key_path(override, key):
    with pytest.raises(InputError, match=f"config key '{key}'"):
        load_config(overrides=override)


def test_synthetic_plan_lists_contract_paths():
    plan = resolve_plan(load_config())
    assert plan.rig["left"] == "bg" and plan.rig["right"] == "y"
    assert len(plan.dark["bg"]) == 4 and plan.dark["y"][0].endswith("dark/y/d00.tif")
    assert len(plan.checkerboard) == 14
    assert plan.frame("charts", "train", "y").endswith("charts/train/y.tif")
    assert len(plan.raw_frames()) == 2 * (4 + 4 + 14 + 2 + len(plan.scenes))


def test_raw_plan_on_sample_session(sample_session):
    plan = resolve_plan(load_config(overrides={"source": "raw", "raw_dir": str(sample_session)}))
    assert plan.rig["left"] == "y" and plan.rig["right"] == "bg"
    assert {"train", "test"} <= set(plan.charts) and plan.scenes


def test_raw_plan_needs_raw_dir():
    with pytest.raises(InputError, match="raw_dir"):
        resolve_plan(load_config(overrides={"source": "raw"}))
