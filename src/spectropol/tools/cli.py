"""The ``spectropol`` console command: check inputs, list results, export ENVI, open a viewer.

Exit codes (every subcommand): 0 = done, no problem; 1 = bad input (``check``: at least one
problem, each printed on its own line; other commands: the InputError's one line); 2 = usage
error (unknown option, missing argument: argparse's message).
"""

from __future__ import annotations

import argparse
import json
import sys
import webbrowser
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from ..core.errors import InputError

EXIT_OK, EXIT_BAD_INPUT, EXIT_USAGE = 0, 1, 2

EPILOG = "exit codes: 0 done / no problem, 1 bad input (each problem printed), 2 usage error"


def _config_value(text: str) -> tuple[list[str], Any]:
    """``a.b=value`` -> (['a', 'b'], YAML-parsed value), as ``snakemake --config``."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"{text!r} is not KEY=VALUE")
    key, value = text.split("=", 1)
    return key.split("."), yaml.safe_load(value) if value else None


def _overrides(items: Sequence[tuple[list[str], Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for keys, value in items:
        node = out
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return out


def cmd_check(args: argparse.Namespace) -> int:
    """``spectropol check DIR``: every problem of a raw session or published database."""
    from .check import check_input

    report = check_input(
        args.directory,
        source=args.source,
        config_files=args.configfile or (),
        overrides=_overrides(args.config or []),
        scenes=args.scene or (),
        pixels=not args.headers_only,
    )
    for line in report.checked:
        print(f"checked: {line}")
    for warning in report.warnings:
        print(f"warning: {warning}")
    for problem in report.problems:
        print(f"problem: {problem}")
    n = len(report.problems)
    print(f"{args.directory}: {report.source}, " + (f"{n} problem(s)" if n else "no problem"))
    return EXIT_BAD_INPUT if n else EXIT_OK


def _print_info(summary: dict[str, Any]) -> None:
    print(f"results: {summary['results']}")
    print(f"scenes: {len(summary['scenes'])}")
    for scene in summary["scenes"]:
        files = scene["files"]
        have = ", ".join(f"{k} {v} MB" for k, v in files.items() if v is not None)
        missing = [k for k, v in files.items() if v is None]
        line = f"  {scene['scene']}: {have}"
        if "shape" in scene:
            line += f"; {scene['shape'][1]} x {scene['shape'][0]} px"
        if "valid_fraction" in scene:
            line += f"; valid {100 * scene['valid_fraction']:.1f} %"
        if "coverage" in scene:
            line += f"; coverage {100 * scene['coverage']:.1f} % of the pixels seen by both"
        if "fusion_fraction" in scene:
            parts = ", ".join(f"{k} {100 * v:.1f} %" for k, v in scene["fusion_fraction"].items())
            line += f"; fusion {parts}"
        if missing:
            line += f"; not built: {', '.join(missing)}"
        print(line)
    cal = summary["calibration"]
    print("calibration:" + ("" if cal else " none"))
    for key, value in cal.items():
        if key == "stereo":
            flag = "ok" if value["status"] == "ok" else "ABOVE the threshold"
            print(
                f"  stereo: RMS {_fmt(value['rms_px'])} px ({flag}: stereo.max_rms_px = "
                f"{_fmt(value['max_rms_px'])} px), "
                + ", ".join(
                    f"{k} {_fmt(v)}"
                    for k, v in value.items()
                    if k not in ("rms_px", "max_rms_px", "status")
                )
            )
        elif key == "spectral_metrics":
            print("  spectral metrics:")
            for row in value:
                print("    " + ", ".join(f"{k} {_fmt(v)}" for k, v in row.items()))
        else:
            print(f"  {key}: " + ", ".join(f"{k} {_fmt(v)}" for k, v in value.items()))
    print("versions: " + ", ".join(f"{k} {v}" for k, v in summary["versions"].items()))


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def cmd_info(args: argparse.Namespace) -> int:
    """``spectropol info RESULTS``: scenes, coverage, calibration figures, versions."""
    from .inventory import results_summary

    root = Path(args.results)
    if not root.is_dir():
        raise InputError("results folder does not exist", path=root, fix="give the results/ path")
    summary = results_summary(root)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        _print_info(summary)
    return EXIT_OK


def scene_folders(path: str | Path, scenes: Sequence[str] = ()) -> list[Path]:
    """Scene product folders under ``path``: a scene folder, a products/ folder or a results/
    (or release) folder; only ``scenes`` when given (InputError for an unknown one)."""
    root = Path(path)
    if (root / "reflectance.zarr").is_dir():
        found = [root]
    else:
        base = root / "products" if (root / "products").is_dir() else root
        found = sorted(p for p in base.glob("*") if (p / "reflectance.zarr").is_dir())
    if not found:
        raise InputError(
            "no scene products here (no <scene>/reflectance.zarr)",
            path=root,
            fix="give results/, results/products/ or one scene's folder",
        )
    if scenes:
        names = {p.name: p for p in found}
        unknown = [s for s in scenes if s not in names]
        if unknown:
            raise InputError(
                f"scenes {unknown} are not built here (have {sorted(names)})",
                path=root,
                fix="choose built scenes or build them first",
            )
        found = [names[s] for s in scenes]
    return found


def cmd_export(args: argparse.Namespace) -> int:
    """``spectropol export PATH -o OUT``: ENVI files of every scene's reflectance."""
    from ..io.envi import export_reflectance

    for folder in scene_folders(args.path, args.scene or ()):
        hdrs = export_reflectance(
            folder / "reflectance.zarr", args.out, folder.name, sources=args.source or None
        )
        for hdr in hdrs:
            print(f"wrote {hdr} + {hdr.with_suffix('.img').name}")
    return EXIT_OK


def cmd_view(args: argparse.Namespace) -> int:
    """``spectropol view SCENE``: open the scene's viewer page (build it if missing)."""
    target = Path(args.scene)
    if target.suffix == ".html":
        page = target
    elif target.is_dir():
        page = target / "viewer.html"
    else:
        page = Path(args.results) / "products" / args.scene / "viewer.html"
    if not page.is_file():
        folder = page.parent
        if not (folder / "reflectance.zarr").is_dir():
            raise InputError(
                "no viewer page and no products to build it from",
                path=page,
                fix="give a scene name under --results, a scene folder or a viewer.html",
            )
        from ..viewer import build_viewer

        info = build_viewer(folder, page)
        print(f"built {page} ({info['bytes'] / 2**20:.1f} MB)")
    uri = page.resolve().as_uri()
    opened = False if args.no_browser else webbrowser.open(uri)
    print(f"{'opened' if opened else 'open this page in a browser'}: {page.resolve()}")
    return EXIT_OK


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``spectropol`` and its subcommands."""
    top = argparse.ArgumentParser(
        prog="spectropol",
        description="Snapshot spectropolarimetric imaging: check inputs, inspect and export "
        "results. The workflow itself runs with snakemake (see README.md).",
        epilog=EPILOG,
    )
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    check = sub.add_parser(
        "check",
        help="validate a raw session or a published database as the workflow would",
        description="Validate a raw session or a published database with the workflow's own "
        "checks and messages (config, folders, rig.yaml, TIFF headers, frame sizes, then the "
        "pixels as the rules read them) and print every problem. Checks that need calibration "
        "results (chart patches, checkerboard detection, stereo RMS) are left to the rules.",
        epilog=EPILOG,
    )
    check.add_argument("directory", help="raw session root or published database root")
    check.add_argument(
        "--source",
        choices=("raw", "published"),
        help="default: published if DIR/Data or DIR/Misc exists",
    )
    check.add_argument(
        "--configfile", action="append", metavar="FILE", help="config merged over the defaults"
    )
    check.add_argument(
        "--config",
        action="append",
        type=_config_value,
        metavar="KEY=VALUE",
        help="config value, e.g. rig.bit_depth=12 (as snakemake --config)",
    )
    check.add_argument(
        "--scene", action="append", metavar="NAME", help="also look up this scene name"
    )
    check.add_argument("--headers-only", action="store_true", help="skip the pixel checks (faster)")
    check.set_defaults(func=cmd_check)

    info = sub.add_parser(
        "info",
        help="list what a results folder holds",
        description="List the scenes built (products, size, coverage, fusion labels), the "
        "calibration figures (stereo RMS, spectral metrics, flat-field masks) and versions.",
        epilog=EPILOG,
    )
    info.add_argument("results", help="results/ (or a release folder)")
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.set_defaults(func=cmd_info)

    export = sub.add_parser(
        "export",
        help="write reflectance cubes as ENVI files",
        description="Write each scene's reflectance (r, r', and r_d when present) as ENVI "
        "<scene>_<r|r_prime|r_d>.hdr + .img: float32, little-endian, band-sequential (BSQ), "
        "wavelengths in nm.",
        epilog=EPILOG,
    )
    export.add_argument("path", help="results/, results/products/ or one scene's folder")
    export.add_argument("-o", "--out", required=True, help="output folder")
    export.add_argument("--scene", action="append", metavar="NAME", help="only this scene")
    export.add_argument(
        "--source", action="append", choices=("I", "U", "D"), help="only this source"
    )
    export.set_defaults(func=cmd_export)

    view = sub.add_parser(
        "view",
        help="open a scene's viewer page",
        description="Open results/products/<scene>/viewer.html in the web browser (built "
        "first if missing); prints the page's path, which is all it does without a browser.",
        epilog=EPILOG,
    )
    view.add_argument("scene", help="scene name, scene folder or viewer.html")
    view.add_argument("--results", default="results", help="results folder (default: results)")
    view.add_argument("--no-browser", action="store_true", help="only print the page's path")
    view.set_defaults(func=cmd_view)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``spectropol``; returns the exit code (module doc)."""
    args = parser().parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
