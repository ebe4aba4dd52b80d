"""The package's layers: imports point only downstream, no cycle, light workflow plumbing."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "spectropol"

RANK = {
    "core": 0,
    "io": 1,
    "synth": 2,
    "preprocess": 2,
    "stereo": 3,
    "spectral": 4,
    "products": 5,
    "publish": 6,
    "pipeline": 7,
    "viewer": 6,
    "tools": 8,
}
"""Layer of each sub-package; a module may import its own layer's package or lower ones."""

SYNTH_MAY_USE = {"core", "io", "synth"}
ROOT_MODULES = {"spectropol", "spectropol._compat"}


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every spectropol module ``path`` imports (top level or inside functions)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "spectropol"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == "spectropol":
                target = node.module
            else:
                continue
            folder = PKG.parent.joinpath(*target.split("."))
            subs = {  # `from . import x` may name a sub-module: then x is what is imported
                f"{target}.{a.name}"
                for a in node.names
                if (folder / f"{a.name}.py").exists() or (folder / a.name).is_dir()
            }
            found |= subs if len(subs) == len(node.names) else subs | {target}
    return found


def graph() -> dict[str, set[str]]:
    mods = {module_name(p): p for p in PKG.rglob("*.py")}
    return {m: {i for i in imports_of(p) if i in mods} for m, p in mods.items()}


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else None


def test_every_subpackage_has_a_layer():
    packages = {p.parent.name for p in PKG.glob("*/__init__.py")}
    assert packages == set(RANK), packages ^ set(RANK)
    assert {p.stem for p in PKG.glob("*.py")} == {"__init__", "_compat"}


def test_imports_point_downstream_only():
    upward = []
    for mod, deps in graph().items():
        if mod in ROOT_MODULES:
            assert not deps - ROOT_MODULES, (mod, deps)
            continue
        here = layer(mod)
        for dep in deps:
            there = layer(dep)
            if dep in ROOT_MODULES or there == here:
                continue
            if here == "synth" and there not in SYNTH_MAY_USE:
                upward.append(f"{mod} -> {dep} (synth uses only core and io)")
            elif there == "synth" and here != "pipeline":
                upward.append(f"{mod} -> {dep} (only the pipeline may reach the simulator)")
            elif RANK[there] > RANK[here] or (RANK[there] == RANK[here] and there != here):
                upward.append(f"{mod} -> {dep}")
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    g = graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for dep in sorted(g[node]):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep) :] + [dep] if dep in stack else [node, dep])
            elif dep not in state:
                visit(dep, [*stack, dep])
        state[node] = 2

    for node in sorted(g):
        if node not in state:
            visit(node, [node])
    assert not cycles, cycles


def test_walker_resolves_relative_imports():
    """The walk resolves relative imports (so an upward one cannot hide behind dots)."""
    deps = imports_of(PKG / "stereo" / "fuse.py")
    assert "spectropol.stereo.disparity" in deps
    assert "spectropol.core.constants" in deps


@pytest.mark.parametrize(
    "config",
    [
        {"source": "raw", "raw_dir": "RAW"},
        {"source": "published", "published_dir": "PUB"},
    ],
)
def test_pipeline_loads_no_renderer_nor_colour(config, tmp_path):
    """Resolving a raw or published plan imports neither colour-science nor the simulator."""
    # the plan imports what it needs before it looks at the folders: empty folders will do
    if config["source"] == "raw":
        config = dict(config, raw_dir=str(tmp_path / "raw"))
    else:
        data = tmp_path / "pub" / "Data"
        data.mkdir(parents=True)
        for cam in ("bg", "y"):
            (data / f"{cam}_pens.tif").touch()
        config = dict(config, published_dir=str(tmp_path / "pub"))
    code = (
        "import json, sys\n"
        "import spectropol.pipeline\n"
        "from spectropol.pipeline.inputs import chart_inputs, scene_inputs\n"
        "from spectropol.pipeline.resources import ResourceModel\n"
        "try:\n"
        f"    spectropol.pipeline.resolve_plan(json.loads({json.dumps(json.dumps(config))}))\n"
        "except Exception as exc:\n"
        "    print(type(exc).__name__, exc, file=sys.stderr)\n"
        "print(json.dumps(sorted(m for m in sys.modules if m == 'colour' or m.startswith(("
        "'colour.', 'spectropol.synth', 'spectropol.products')))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == [], out.stdout


def test_synthetic_parse_loads_no_renderer_nor_colour():
    """What simulate.smk and a synthetic plan import at parse time (the plan, ``rig_config``)
    loads only ``spectropol.synth.plan``: no renderer, material library, xarray or colour."""
    code = (
        "import json, sys\n"
        "import spectropol.pipeline\n"
        "from spectropol.synth import rig_config\n"
        "from spectropol.io.paths import RawLayout\n"
        "plan = spectropol.pipeline.resolve_plan({'source': 'synthetic', "
        "'synthetic': {'n_scenes': 28, 'size': 'small'}})\n"
        "assert len(plan.scenes) == 28 and rig_config({'size': 'small'})['size'] == 'small'\n"
        "print(json.dumps(sorted(m for m in sys.modules if m in ('colour', 'xarray', 'scipy') "
        "or (m.startswith('spectropol.synth') and m != 'spectropol.synth.plan'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == ["spectropol.synth"], out.stdout
