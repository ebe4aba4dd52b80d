"""spectropol: snapshot spectropolarimetric imaging with two CPFA cameras.

Layers, each importing only the ones before it (docs/ARCHITECTURE.md)::

    core -> io -> preprocess -> stereo -> spectral -> products -> publish
    synth (uses core and io; every simulator)     pipeline (the Snakemake rules' plumbing)

Each stage takes and returns labelled xarray objects.  Old module paths (``spectropol.demosaic``,
``spectropol.flatfield``, ``spectropol.workflow``, ..) still import (``spectropol._compat``).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spectropol")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

from . import _compat

_compat.install()

__all__ = ["__version__"]
