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


# --- strict schema: defaults from the schema, unknown keys rejected with the nearest key ------


def _defaults(schema):
    """The config the schema's ``default:`` values spell, section by section."""
    out = {}
    for key, sub in schema["properties"].items():
        if sub.get("type") == "object" and "properties" in sub:
            out[key] = {k: s["default"] for k, s in sub["properties"].items() if "default" in s}
        else:
            out[key] = sub["default"]
    return out


def test_config_yaml_spells_the_schema_defaults(repo):
    """config/config.yaml and the schema's defaults are the same values (no drift)."""
    import yaml

    from spectropol.pipeline.config import load_schema

    written = yaml.safe_load((repo / "config" / "config.yaml").read_text(encoding="utf-8"))
    assert written == _defaults(load_schema())


def test_load_config_fills_missing_keys_from_the_schema(tmp_path):
    from spectropol.pipeline.config import validate_config

    partial = {"source": "synthetic", "products": {"tile_rows": 32}}
    validate_config(partial, set_default=True)
    assert partial["products"] == {"tile_rows": 32, "intensity": "auto", "recipe": "auto",
                                   "illuminant": "D65", "min_s0": "auto",
                                   "envi_release": False}  # fmt: skip
    assert partial["spectral"]["train_chart"] == "train"
    assert partial["stereo"]["depth_range_mm"] == [350.0, 1000.0]
    assert partial["raw_dir"] is None


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"products": {"min_S0": 0.01}}, "unknown key 'products.min_S0', did you mean "
                                         "'products.min_s0'?"),
        ({"stereo": {"rms_polcy": "fail"}}, "did you mean 'stereo.rms_policy'?"),
        ({"synthetic": {"n_scene": 2}}, "did you mean 'synthetic.n_scenes'?"),
        ({"demosaic": {"methd": "eari"}}, "did you mean 'demosaic.method'?"),
        ({"flatfield": {"white_sat": 0.9}}, "did you mean 'flatfield.white_saturation'?"),
        ({"spectral": {"train": "t"}}, "did you mean 'spectral.train_chart'?"),
        ({"rig": {"bitdepth": 12}}, "did you mean 'rig.bit_depth'?"),
        ({"sorce": "raw"}, "unknown key 'sorce', did you mean 'source'?"),
        ({"synthetic": {"illuminant": "D66"}}, "config key 'synthetic.illuminant'"),
        ({"products": {"illuminant": "D66"}}, "did you mean 'D65'?"),
        ({"spectral": {"method": "pinverse"}}, "config key 'spectral.method'"),
        ({"stereo": {"rms_policy": "warning"}}, "did you mean 'warn'?"),
    ],
)  # fmt: skip
def test_a_misspelt_key_or_value_names_its_path_and_the_nearest_one(override, message):
    with pytest.raises(InputError) as err:
        load_config(overrides=override)
    assert message in str(err.value), str(err.value)


def test_a_typo_fails_the_dry_run_at_parse_time(repo, tmp_path):
    """What the user sees: `snakemake -n` stops at parse time, in well under 5 s of CPU."""
    import resource
    import subprocess
    import sys

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    cmd = [sys.executable, "-m", "snakemake", "-n", "-s", str(repo / "Snakefile")]
    cmd += ["--directory", str(tmp_path), "--config", 'products={"min_S0": 0.01}']
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert run.returncode != 0
    said = run.stdout + run.stderr
    assert "unknown key 'products.min_S0', did you mean 'products.min_s0'?" in said
    assert cpu_s < 5.0, cpu_s
