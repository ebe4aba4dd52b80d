"""Importing spectropol changes nothing global: the matplotlib backend stays the user's, and
modules that draw no figure do not import matplotlib at all."""

from __future__ import annotations

import subprocess
import sys

WALK = """
import importlib, pkgutil, sys
import spectropol
names = sorted(m.name for m in pkgutil.walk_packages(spectropol.__path__, "spectropol."))
for name in names:
    importlib.import_module(name)
print(len(names))
"""


def _python(code: str, env_backend: str | None = None) -> str:
    import os

    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    if env_backend:
        env["MPLBACKEND"] = env_backend
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env
    )
    assert run.returncode == 0, run.stderr
    return run.stdout


def test_importing_every_module_keeps_the_backend():
    code = "import matplotlib\nmatplotlib.use('svg')\n" + WALK
    code += "print(matplotlib.get_backend())\n"
    n, backend = _python(code).split()
    assert int(n) > 60  # every module was imported
    assert backend == "svg"


def test_the_users_default_backend_is_not_forced():
    code = WALK + "import matplotlib\nprint(matplotlib.get_backend())\n"
    _, backend = _python(code, env_backend="pdf").split()
    assert backend == "pdf"


def test_non_figure_modules_do_not_import_matplotlib():
    """The stages that draw figures import matplotlib only when they draw.  (The spectral and
    products stages use colour-science, which itself imports matplotlib, so they are not listed.)"""
    code = (
        "import sys\n"
        "import spectropol.pipeline.plan, spectropol.preprocess.flatfield\n"
        "import spectropol.preprocess.figures, spectropol.stereo.stage, spectropol.stereo.figures\n"
        "print('matplotlib' in sys.modules)\n"
    )
    assert _python(code).strip() == "False"


def test_checkerboard_jobs_do_not_load_the_matcher():
    """A checkerboard job (``stereo.stage``'s detection) loads neither numba nor the fusion;
    the package's ``fuse`` and ``disparity`` stay the functions whichever way they load."""
    code = (
        "import sys\n"
        "import spectropol.stereo.stage, spectropol.stereo.calibrate\n"
        "print('numba' in sys.modules, 'spectropol.stereo.fuse' in sys.modules)\n"
        "import spectropol.stereo.fuse, spectropol.stereo.disparity\n"  # submodules first
        "from spectropol import stereo\n"
        "from spectropol.stereo import DEFAULT_METHOD, disparity, fuse\n"
        "print(callable(fuse), callable(disparity), stereo.fuse is fuse, DEFAULT_METHOD)\n"
        "print(fuse is sys.modules['spectropol.stereo.fuse'].fuse)\n"
    )
    first, second, third = _python(code).splitlines()
    assert first == "False False"
    assert second == "True True True robust"
    assert third == "True"


def test_depth_and_viewer_jobs_do_not_load_colour_science():
    """``spectropol.products`` loads its modules on first use: the depth and viewer rules
    (which compute no colour) import neither colour-science nor matplotlib, and the package's
    public names still resolve to their modules' objects."""
    code = (
        "import sys\n"
        "import spectropol.products.depth, spectropol.viewer\n"
        "print('colour' in sys.modules, 'matplotlib' in sys.modules)\n"
        "from spectropol import products\n"
        "from spectropol.products.stage import build_scene_products\n"
        "print(products.build_scene_products is build_scene_products, 'colour' in sys.modules)\n"
    )
    first, second = _python(code).splitlines()
    assert first == "False False"
    assert second == "True True"
