"""spectropol: snapshot spectropolarimetric imaging with two CPFA cameras.

Each stage is a module that takes and returns labelled xarray objects:
``layouts``/``demosaic`` (mosaic geometry, interpolation), ``flatfield``, ``stereo``,
``spectral``, ``polarimetry``, ``colour``, ``io`` (readers and atomic writers) and
``synth`` (the physically based synthetic rig).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spectropol")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
