"""Old import paths of modules that moved in the layered layout (issue 15), kept importable.

``import spectropol.demosaic`` (and every other name in ``MOVED``) returns the very module object
of its new home, so ``spectropol.demosaic.demosaic is spectropol.preprocess.demosaic.demosaic``.
The new paths are the documented ones (docs/API.md); the old ones are for existing code.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

MOVED: dict[str, str] = {
    "spectropol.constants": "spectropol.core.constants",
    "spectropol.errors": "spectropol.core.errors",
    "spectropol.layouts": "spectropol.core.layouts",
    "spectropol.validate": "spectropol.io.validate",
    "spectropol.demosaic": "spectropol.preprocess.demosaic",
    "spectropol.flatfield": "spectropol.preprocess.flatfield",
    "spectropol.figures": "spectropol.preprocess.figures",
    "spectropol.polarimetry": "spectropol.products.polarimetry",
    "spectropol.colour": "spectropol.products.colour",
    "spectropol.products.scene": "spectropol.products.stage",
    "spectropol.stereo.session": "spectropol.stereo.stage",
    "spectropol.stereo.simulate": "spectropol.synth.stereo_toy",
    "spectropol.spectral.simulate": "spectropol.synth.spectral_toy",
    "spectropol.spectral.workflow_io": "spectropol.pipeline.inputs",
    "spectropol.workflow": "spectropol.pipeline.plan",
    "spectropol.config": "spectropol.pipeline.config",
    "spectropol.resources": "spectropol.pipeline.resources",
    "spectropol.runtime": "spectropol.pipeline.runtime",
}
"""Old module name -> new module name (sub-modules follow their package)."""


def new_name(name: str) -> str | None:
    """The new module name of old module ``name``, None when it did not move.

    Examples
    --------
    >>> new_name("spectropol.demosaic.eari")
    'spectropol.preprocess.demosaic.eari'
    >>> new_name("spectropol.io") is None
    True
    """
    for old, new in MOVED.items():
        if name == old or name.startswith(old + "."):
            return new + name[len(old) :]
    return None


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds an old name and hands out the module of its new name."""

    def find_spec(self, fullname, path=None, target=None):  # noqa: ANN001, D102
        target_name = new_name(fullname)
        if target_name is None:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):  # noqa: ANN001, D102
        return importlib.import_module(new_name(spec.name))

    def exec_module(self, module):  # noqa: ANN001, D102
        return None


def install() -> None:
    """Put the alias finder first on ``sys.meta_path`` (before the path finder), once."""
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.insert(0, _Alias())
