"""Property-based fuzzing of the raw-frame reader and the config loader.

Default run: a few dozen cases each.  Full run (>= 500 each):
``HYPOTHESIS_PROFILE=full pytest tests/test_fuzz_readers.py``.
"""

from __future__ import annotations

import io
import os

import numpy as np
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spectropol.core.errors import InputError
from spectropol.io import read_raw_frame
from spectropol.pipeline.config import load_config
from spectropol.pipeline.plan import resolve_plan

settings.register_profile(
    "full", max_examples=500, deadline=None, suppress_health_check=list(HealthCheck)
)
settings.register_profile(
    "default", max_examples=40, deadline=None, suppress_health_check=list(HealthCheck)
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

DTYPES = [np.uint8, np.uint16, np.int16, np.uint32, np.float32]


@st.composite
def tiff_files(draw):
    """A TIFF of random pages/shape/dtype/values, possibly truncated or with flipped bytes."""
    dtype = draw(st.sampled_from(DTYPES))
    pages = draw(st.integers(1, 3))
    h = draw(st.sampled_from([4, 8, 12]) | st.integers(1, 12))
    w = draw(st.sampled_from([4, 8, 12]) | st.integers(1, 12))
    extra = draw(st.sampled_from([(), (3,)]))
    seed = draw(st.integers(0, 2**32 - 1))
    peak = draw(st.sampled_from([1, 4095, 4096, 65535]))
    rng = np.random.default_rng(seed)
    arr = (rng.random((pages, h, w, *extra)) * peak).astype(dtype)
    buf = io.BytesIO()
    photometric = "rgb" if extra else "minisblack"
    tifffile.imwrite(buf, arr if pages > 1 else arr[0], photometric=photometric)
    data = bytearray(buf.getvalue())
    damage = draw(st.sampled_from(["none", "truncate", "flip"]))
    if damage == "truncate":
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif damage == "flip":
        for _ in range(draw(st.integers(1, 8))):
            pos = draw(st.integers(0, len(data) - 1))
            data[pos] ^= draw(st.integers(1, 255))
    return bytes(data), arr, pages, damage


@given(tiff_files(), st.sampled_from([8, 12, 16]))
def test_raw_reader_accepts_only_contract_frames(tmp_path_factory, case, bit_depth):
    data, arr, pages, damage = case
    path = tmp_path_factory.mktemp("fz") / "frame.tif"
    path.write_bytes(data)
    try:
        frame = read_raw_frame(path, bit_depth=bit_depth)
    except InputError as err:
        assert str(path) in str(err)
        return
    # accepted: it must satisfy the contract, and equal what was written when undamaged
    assert frame.dtype == np.uint16 and frame.ndim == 2
    assert frame.shape[0] % 4 == 0 and frame.shape[1] % 4 == 0
    assert int(frame.max()) < 2**bit_depth
    if damage == "none":
        assert pages == 1
        np.testing.assert_array_equal(frame, arr[0])


SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5000),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["synthetic", "raw", "published", "small", "full", "bg", "y", "eari"]),
)
KEYS = st.sampled_from(
    [
        "source",
        "raw_dir",
        "published_dir",
        "rig",
        "synthetic",
        "demosaic",
        "stereo",
        "spectral",
        "products",
        "size",
        "seed",
        "left",
        "bit_depth",
        "method",
        "min_views",
        "n_scenes",
        "scene_names",
        "depth_range_mm",
        "window_px",
        "bogus",
    ]
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(KEYS, inner, max_size=3),
    max_leaves=6,
)


@given(st.dictionaries(KEYS, VALUES, max_size=4))
def test_config_loader_raises_only_input_error(overrides):
    try:
        config = load_config(overrides=overrides)
    except InputError as err:
        assert "config key" in str(err) or "config" in str(err)
        return
    # accepted configs resolve to a plan or fail with InputError, never anything else
    try:
        plan = resolve_plan(config)
    except InputError:
        return
    assert plan.source == config["source"]
