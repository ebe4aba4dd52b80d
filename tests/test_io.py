"""Raw reader, session scan, rig facts and atomic writers."""

from __future__ import annotations

import numpy as np
import pytest
import tifffile
import xarray as xr

from spectropol.core.errors import InputError
from spectropol.io import (
    atomic_path,
    load_rig,
    read_raw_frame,
    read_zarr,
    scan_session,
    validate_zarr,
    write_json,
    write_zarr,
)

RIG_YAML = (
    "left: y\nbit_depth: 12\nlayout: IMX250MYR\n"
    "checkerboard: {columns: 9, rows: 6, square_mm: 25.0}\n"
)


def _frame(path, value=100, shape=(8, 12), dtype=np.uint16):
    path.parent.mkdir(parents=True, exist_ok=True)
    tifffile.imwrite(path, np.full(shape, value, dtype=dtype))


def _session(root):
    (root / "rig.yaml").parent.mkdir(parents=True, exist_ok=True)
    (root / "rig.yaml").write_text(RIG_YAML)
    for cam in ("bg", "y"):
        _frame(root / "dark" / cam / "d0.tif", 10)
        _frame(root / "white" / cam / "w0.tif", 3000)
        for v in ("a", "b"):
            _frame(root / "checkerboard" / cam / f"{v}.tif")
        for c in ("train", "test"):
            _frame(root / "charts" / c / f"{cam}.tif")
        _frame(root / "scenes" / "s1" / f"{cam}.tif")
    for c in ("train", "test"):
        (root / "charts" / c / "reference.csv").write_text("wavelength_nm,p1\n380,0.5\n")
    return root


def test_raw_frame_round_trip(tmp_path):
    data = np.arange(8 * 12, dtype=np.uint16).reshape(8, 12)
    tifffile.imwrite(tmp_path / "f.tif", data)
    np.testing.assert_array_equal(read_raw_frame(tmp_path / "f.tif"), data)


@pytest.mark.parametrize(
    ("writer", "message"),
    [
        (lambda p: _frame(p, 5000), r"above 2\^12-1"),
        (lambda p: _frame(p, 5, dtype=np.uint8), "dtype uint8"),
        (lambda p: _frame(p, 5, shape=(8, 10)), "multiple of the 4x4"),
        (lambda p: tifffile.imwrite(p, np.zeros((2, 8, 8), np.uint16)), "pages"),
        (lambda p: p.write_bytes(b"II*\x00garbage"), "cannot read TIFF"),
        (lambda p: None, "missing"),
    ],
)
def test_raw_frame_errors_name_file(tmp_path, writer, message):
    path = tmp_path / "bad.tif"
    writer(path)
    with pytest.raises(InputError, match=message) as err:
        read_raw_frame(path, bit_depth=12)
    assert str(path) in str(err.value)


def test_truncated_tiff_is_reported(tmp_path):
    path = tmp_path / "t.tif"
    tifffile.imwrite(path, np.ones((64, 64), np.uint16))
    path.write_bytes(path.read_bytes()[:-3000])
    with pytest.raises(InputError, match="t.tif"):
        read_raw_frame(path)


def test_scan_session_and_rig(tmp_path):
    root = _session(tmp_path / "s")
    session = scan_session(root, required_charts=("train", "test"))
    assert session.checkerboard == ["a", "b"]
    assert session.charts == ["test", "train"]
    assert session.scenes == ["s1"]
    assert "1 dark" in session.summary()
    rig = load_rig(root)
    assert (rig["left"], rig["right"]) == ("y", "bg")
    assert load_rig(root, {"left": "bg", "bit_depth": None})["right"] == "y"


def test_scan_session_reports_missing_parts(tmp_path):
    root = _session(tmp_path / "s")
    (root / "checkerboard" / "y" / "b.tif").unlink()
    with pytest.raises(InputError, match=r"\['b'\] are in one camera only"):
        scan_session(root)
    _frame(root / "checkerboard" / "y" / "b.tif")
    (root / "scenes" / "s1" / "y.tif").unlink()
    with pytest.raises(InputError, match="no frame for camera 'y'"):
        scan_session(root)


def test_rig_errors(tmp_path):
    (tmp_path / "rig.yaml").write_text("left: z\nbit_depth: 12\nlayout: X\ncheckerboard: {}\n")
    with pytest.raises(InputError, match="rig 'left'"):
        load_rig(tmp_path)
    (tmp_path / "rig.yaml").write_text("bit_depth: 12\n")
    with pytest.raises(InputError, match="missing"):
        load_rig(tmp_path)


def test_atomic_path_keeps_old_output_on_failure(tmp_path):
    target = tmp_path / "out.json"
    write_json(target, {"a": 1})
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert target.read_text().strip().startswith("{")
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_zarr_round_trip_and_validation(tmp_path):
    da = xr.DataArray(
        np.random.default_rng(0).random((3, 4, 4, 6), dtype=np.float32),
        dims=("colour", "angle", "y", "x"),
        coords={"colour": ["R", "G", "B"], "angle": [0, 45, 90, 135]},
        attrs={"units": "1"},
        name="intensity",
    )
    write_zarr(da, tmp_path / "c.zarr", chunks={"y": 2})
    ds = read_zarr(tmp_path / "c.zarr", ("intensity",))
    np.testing.assert_array_equal(ds.intensity.values, da.values)
    assert list(ds.colour.values) == ["R", "G", "B"]
    with pytest.raises(InputError, match="lacks variables"):
        validate_zarr(tmp_path / "c.zarr", ("disparity",))
    (tmp_path / "empty.zarr").mkdir()
    with pytest.raises(InputError):
        validate_zarr(tmp_path / "empty.zarr")
