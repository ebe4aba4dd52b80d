"""Property-based fuzzing of the published Data-TIFF reader (``read_published_tiff``, ``to_unit``).

Random page counts, page shapes (RGB interleaved or planar, grey, RGBA), sample types (uint8,
uint16, int16, float32 with +-inf and NaN), truncation and byte flips.  Properties: the reader
raises nothing but InputError (naming the file); an undamaged or truncated file it accepts
equals what was written, as (angle, y, x, colour), and ``to_unit`` scales it as documented
(integers / type max, floats as they are with +inf -> 1).  A flipped byte inside pixel data is
undetectable (TIFF has no checksum): there only the structure is checked.

Default run: a few dozen cases.  Full run (>= 500):
``HYPOTHESIS_PROFILE=full pytest tests/test_fuzz_published.py``.
"""

from __future__ import annotations

import io
import os

import numpy as np
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spectropol.core.errors import InputError
from spectropol.io.published import read_published_tiff, to_unit

settings.register_profile(
    "full", max_examples=500, deadline=None, suppress_health_check=list(HealthCheck)
)
settings.register_profile(
    "default", max_examples=40, deadline=None, suppress_health_check=list(HealthCheck)
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

DTYPES = [np.uint8, np.uint16, np.int16, np.float32]
SIDES = st.sampled_from([3, 4, 6, 8]) | st.integers(1, 9)


def _page(rng: np.random.Generator, dtype, h: int, w: int, samples: int, specials: bool):
    shape = (h, w) if samples == 1 else (h, w, samples)
    if np.dtype(dtype).kind == "f":
        arr = rng.random(shape).astype(dtype) * np.float32(1.2)
        if specials:
            flat = arr.reshape(-1)
            idx = rng.integers(0, flat.size, 3)
            flat[idx] = [np.inf, np.nan, -np.inf][: len(idx)]
        return arr
    info = np.iinfo(dtype)
    return rng.integers(info.min, int(info.max) + 1, shape, endpoint=False).astype(dtype)


@st.composite
def published_files(draw):
    """(bytes, written pages (n, h, w, 3) or None when not 4 equal RGB pages, damage)."""
    dtype = draw(st.sampled_from(DTYPES))
    n_pages = draw(st.sampled_from([4, 4, 4, 1, 3, 5]) | st.integers(0, 6))
    h, w = draw(SIDES), draw(SIDES)
    samples = draw(st.sampled_from([3, 3, 3, 1, 4]))
    planar = draw(st.sampled_from(["contig", "separate"]))
    odd_page = draw(st.sampled_from([None, None, None, "shape", "samples"]))
    specials = draw(st.booleans())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pages = []
    for i in range(n_pages):
        ph, pw, ps = h, w, samples
        if odd_page == "shape" and i == n_pages - 1:
            ph = h + 1
        if odd_page == "samples" and i == n_pages - 1:
            ps = 1 if samples == 3 else 3
        pages.append(_page(rng, dtype, ph, pw, ps, specials))
    buf = io.BytesIO()
    with tifffile.TiffWriter(buf) as tif:
        for page in pages:
            if page.ndim == 3:
                extra = {"extrasamples": ["unspecified"]} if page.shape[-1] == 4 else {}
                data = page if planar == "contig" else np.moveaxis(page, -1, 0)
                tif.write(data, photometric="rgb", planarconfig=planar, **extra)
            else:
                tif.write(page, photometric="minisblack")
    data = bytearray(buf.getvalue())
    damage = draw(st.sampled_from(["none", "none", "truncate", "flip"]))
    if damage == "truncate" and data:
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif damage == "flip" and data:
        for _ in range(draw(st.integers(1, 8))):
            data[draw(st.integers(0, len(data) - 1))] ^= draw(st.integers(1, 255))
    good = n_pages == 4 and samples == 3 and odd_page is None
    return bytes(data), np.stack(pages) if good else None, damage


@given(published_files())
def test_published_reader_accepts_only_what_was_written(tmp_path_factory, case):
    data, written, damage = case
    path = tmp_path_factory.mktemp("fzp") / "bg_scene.tif"
    path.write_bytes(data)
    try:
        pages = read_published_tiff(path)
    except InputError as err:
        assert str(path) in str(err)
        assert damage != "none" or written is None, f"a valid file was rejected: {err}"
        return
    assert written is not None or damage == "flip", "accepted a file that is not 4 RGB pages"
    assert pages.ndim == 4 and pages.shape[0] == 4 and pages.shape[-1] == 3
    unit = to_unit(pages)
    assert unit.dtype == np.float32 and unit.shape == pages.shape
    assert not np.isposinf(unit).any()
    if damage == "flip":  # pixel bytes may differ undetectably; the structure may not
        return
    np.testing.assert_array_equal(pages, written)
    assert pages.dtype == written.dtype
    if written.dtype.kind in "ui":
        scale = np.float32(1.0 / np.iinfo(written.dtype).max)
        np.testing.assert_allclose(unit, written.astype(np.float32) * scale, rtol=1e-6)
    else:
        expected = np.where(np.isposinf(written), np.float32(1), written)
        np.testing.assert_array_equal(unit, expected)
