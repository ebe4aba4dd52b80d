"""Benchmark: compression ratio and encode speed of Blosc codecs on real stored arrays, as
computed (float32) and as stored (``spectropol.io.zarrio.Precision`` rounding).

    python benchmarks/bench_codecs.py FUSED_ZARR [REFLECTANCE_ZARR] [--rows 512]

Reads the first ``--rows`` rows of the fused cube's ``intensity`` (six channels) and, when
given, of a products ``reflectance.zarr`` (source I), encodes each with every codec below
(one thread each time, the same bytes), prints the table and writes
``benchmarks/out/codecs.json``. Speeds are MB of float32 input per second of encoding.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import xarray as xr
from numcodecs import Blosc

from spectropol.io.zarrio import INTENSITY, REFLECTANCE

OUT = Path(__file__).resolve().parents[1] / "benchmarks" / "out" / "codecs.json"
CODECS = {
    "zstd-3 shuffle (before: write_zarr)": ("zstd", 3, Blosc.SHUFFLE),
    "lz4-5 shuffle (before: products)": ("lz4", 5, Blosc.SHUFFLE),
    "zstd-1 bitshuffle (now: every store)": ("zstd", 1, Blosc.BITSHUFFLE),
    "lz4-5 bitshuffle": ("lz4", 5, Blosc.BITSHUFFLE),
    "zstd-1 shuffle": ("zstd", 1, Blosc.SHUFFLE),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fused", type=Path)
    parser.add_argument("reflectance", type=Path, nargs="?")
    parser.add_argument("--rows", type=int, default=512)
    args = parser.parse_args()
    Blosc.use_threads = False
    rows = slice(0, args.rows)
    a = xr.open_zarr(args.fused)["intensity"].isel(channel=slice(0, 6), y=rows).values
    arrays = {"intensity float32": a, f"intensity 2^-{INTENSITY.bits} grid": INTENSITY.round(a)}
    if args.reflectance:
        r = xr.open_zarr(args.reflectance)["reflectance"].isel(source=0, y=rows).values
        arrays |= {
            "reflectance float32": r,
            f"reflectance 2^-{REFLECTANCE.bits} grid": REFLECTANCE.round(r),
        }
    rows_out = []
    for name, x in arrays.items():
        x = np.ascontiguousarray(x, np.float32)
        for label, (cname, level, shuffle) in CODECS.items():
            codec = Blosc(cname, level, shuffle)
            start = time.perf_counter()
            size = len(codec.encode(x))
            seconds = time.perf_counter() - start
            row = {"array": name, "codec": label, "ratio": x.nbytes / size}
            row["MB_s"] = x.nbytes / 1e6 / seconds
            rows_out.append(row)
            print(f"{name:24s} {label:38s} ratio {row['ratio']:5.2f}  {row['MB_s']:6.0f} MB/s")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(rows_out, indent=2) + "\n")


if __name__ == "__main__":
    main()
