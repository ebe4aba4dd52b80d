"""The runnable examples in the docstrings of the small pure modules."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = (
    "spectropol._compat",
    "spectropol.core.errors",
    "spectropol.core.fresnel",
    "spectropol.core.illuminants",
    "spectropol.core.layouts",
    "spectropol.core.rig",
    "spectropol.io.atomic",
    "spectropol.io.paths",
    "spectropol.io.raw",
    "spectropol.io.session",
    "spectropol.io.validate",
    "spectropol.io.zarrio",
    "spectropol.preprocess.demosaic",
    "spectropol.preprocess.flatfield",
    "spectropol.pipeline.config",
    "spectropol.pipeline.inputs",
    "spectropol.pipeline.plan",
    "spectropol.pipeline.resources",
    "spectropol.products.colour",
    "spectropol.products.images",
    "spectropol.products.polarimetry",
    "spectropol.products.settings",
    "spectropol.products.sources",
    "spectropol.publish.stage",
    "spectropol.spectral.detect",
    "spectropol.spectral.estimators",
    "spectropol.spectral.evaluate",
    "spectropol.spectral.metrics",
    "spectropol.spectral.patches",
    "spectropol.io.chart_tables",
    "spectropol.spectral.stage",
    "spectropol.stereo.board",
    "spectropol.stereo.params",
    "spectropol.stereo.rectify",
    "spectropol.synth.captures",
    "spectropol.synth.plan",
    "spectropol.synth.rig",
    "spectropol.synth.session",
    "spectropol.viewer.data",
)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed"
