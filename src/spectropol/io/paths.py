"""Where every file lives: the raw session layout, the synthetic truth and the results tree.

One module spells every path.  The raw reader (``io.session``), the simulator's writer
(``synth.session``), the workflow plan and the rules all ask these classes; a method given
Snakemake wildcards (``"{name}"``) returns the rule's pattern, given names the file.

Raw session root (``RawLayout``)::

    rig.yaml                                  left, bit_depth, layout, checkerboard
    dark/<camera>/*.tif   white/<camera>/*.tif
    checkerboard/<camera>/<view>.tif          same view names for both cameras
    charts/<chart>/<camera>.tif               + reference.csv (+ patches.csv)
    scenes/<scene>/<camera>.tif

Results root (``ResultsLayout``, default ``results/``): ``synthetic/raw`` (a ``RawLayout``),
``synthetic/truth`` (a ``TruthLayout``), ``calibration/``, ``cubes/``, ``products/``,
``release/`` (see docs/ARCHITECTURE.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

CUBE_KINDS: tuple[str, ...] = ("charts", "scenes")
"""Captures with a folder of their own (one frame per camera) and cubes under ``results/cubes``."""

FRAME_SUFFIXES: tuple[str, ...] = (".tif", ".tiff")
"""File suffixes of raw frames (``.tif`` is what the project writes)."""

PRODUCT_FILES: dict[str, str] = {
    "stokes": "stokes.zarr",
    "reflectance": "reflectance.zarr",
    "srgb": "srgb.png",
    "srgb_unpolarized": "srgb_unpolarized.png",
    "dolp": "dolp.png",
    "aolp": "aolp.png",
    "preview": "preview.png",
    "srgb_diffuse": "srgb_diffuse.png",
    "specular": "specular.png",
}
"""The files of ``results/products/<scene>/``, keyed by product."""


def root_of(path: str | Path, relative: str | Path) -> str:
    """The root folder of file ``path``, which lies at ``relative`` below it.

    ``relative`` comes from a layout rooted at ``""`` (e.g. ``RawLayout("").flat(...)``), so a
    rule can pass its output's root to a script without spelling the folder depth.

    Examples
    --------
    >>> root_of("results/synthetic/raw/dark/bg/d00.tif", RawLayout("").flat("dark", "c", "n"))
    'results/synthetic/raw'
    """
    depth = len(Path(relative).parts)
    return Path(path).parents[depth - 1].as_posix()


def product_paths(scene: str, root: str | Path = "results/products") -> dict[str, str]:
    """Output paths of one scene's products under ``root``, keyed as in ``PRODUCT_FILES``.

    Parameters
    ----------
    scene : str
        Scene name (or a wildcard such as ``"{scene}"``).
    root : str or pathlib.Path
        The products folder.

    Returns
    -------
    dict of str to str
        ``<root>/<scene>/<file>`` for every key of ``PRODUCT_FILES``.

    Examples
    --------
    >>> product_paths("s1", "out")["srgb"]
    'out/s1/srgb.png'
    """
    return {key: str(Path(root) / scene / name) for key, name in PRODUCT_FILES.items()}


@dataclass(frozen=True)
class RawLayout:
    """Paths inside a raw session root.

    Parameters
    ----------
    root : str or pathlib.Path
        The session root (kept as ``pathlib.Path`` in ``.root``).

    Examples
    --------
    >>> raw = RawLayout("session")
    >>> raw.frame("checkerboard", "v00", "bg").as_posix()
    'session/checkerboard/bg/v00.tif'
    >>> raw.frame("scenes", "{name}", "{camera}").as_posix()
    'session/scenes/{name}/{camera}.tif'
    >>> raw.reference("train").as_posix()
    'session/charts/train/reference.csv'
    """

    root: Path

    def __init__(self, root: str | Path) -> None:
        object.__setattr__(self, "root", Path(root))

    @property
    def rig(self) -> Path:
        """The rig facts ``rig.yaml``."""
        return self.root / "rig.yaml"

    def kind_dir(self, kind: str) -> Path:
        """Folder of a frame set or capture kind (dark, white, checkerboard, charts, scenes)."""
        return self.root / kind

    def flat_dir(self, kind: str, camera: str) -> Path:
        """Folder of one camera's dark or white frames."""
        return self.root / kind / camera

    def flat(self, kind: str, camera: str, name: str) -> Path:
        """One dark or white frame ``<kind>/<camera>/<name>.tif``."""
        return self.flat_dir(kind, camera) / f"{name}.tif"

    def checkerboard_dir(self, camera: str) -> Path:
        """Folder of one camera's checkerboard views."""
        return self.root / "checkerboard" / camera

    def capture_dir(self, kind: str, name: str) -> Path:
        """Folder of one chart or scene."""
        return self.root / kind / name

    def frame(self, kind: str, name: str, camera: str) -> Path:
        """Frame of capture ``kind/name`` (kind: checkerboard, charts, scenes) of ``camera``."""
        if kind == "checkerboard":
            return self.checkerboard_dir(camera) / f"{name}.tif"
        return self.capture_dir(kind, name) / f"{camera}.tif"

    def reference(self, chart: str) -> Path:
        """A chart's reference reflectance table."""
        return self.capture_dir("charts", chart) / "reference.csv"

    def patches(self, chart: str) -> Path:
        """A chart's optional patch-centre table."""
        return self.capture_dir("charts", chart) / "patches.csv"


@dataclass(frozen=True)
class TruthLayout:
    """Paths of the synthetic ground truth (``synth.truth``) under its root.

    Parameters
    ----------
    root : str or pathlib.Path
        The truth root (``results/synthetic/truth`` in the workflow).

    Examples
    --------
    >>> TruthLayout("t").capture("charts", "train").as_posix()
    't/charts/train.zarr'
    """

    root: Path

    def __init__(self, root: str | Path) -> None:
        object.__setattr__(self, "root", Path(root))

    @property
    def rig_json(self) -> Path:
        """The rig (K, D, poses, responses) as JSON."""
        return self.root / "rig.json"

    @property
    def rig_zarr(self) -> Path:
        """The rig's arrays."""
        return self.root / "rig.zarr"

    def checkerboard_view(self, view: str) -> Path:
        """Board pose and true corners of one checkerboard view."""
        return self.root / "checkerboard" / f"{view}.json"

    @property
    def checkerboard(self) -> Path:
        """All views' checkerboard truth, merged."""
        return self.root / "checkerboard.json"

    def capture(self, kind: str, name: str) -> Path:
        """Truth store of a chart or scene."""
        return self.root / kind / f"{name}.zarr"


@dataclass(frozen=True)
class ResultsLayout:
    """Paths of everything the workflow writes, under ``root`` (``results``).

    Parameters
    ----------
    root : str or pathlib.Path
        The results root, default ``results`` (relative to the working directory).

    Examples
    --------
    >>> res = ResultsLayout()
    >>> res.cube("scenes", "s1", "bg").as_posix()
    'results/cubes/scenes/s1/bg.zarr'
    >>> res.fused("charts", "train").as_posix()
    'results/cubes/charts/train.zarr'
    >>> res.product("{scene}", "srgb").as_posix()
    'results/products/{scene}/srgb.png'
    """

    root: Path

    def __init__(self, root: str | Path = "results") -> None:
        object.__setattr__(self, "root", Path(root))

    @property
    def synthetic_raw(self) -> RawLayout:
        """The simulated raw session."""
        return RawLayout(self.root / "synthetic" / "raw")

    @property
    def synthetic_truth(self) -> TruthLayout:
        """The simulated session's ground truth."""
        return TruthLayout(self.root / "synthetic" / "truth")

    @property
    def calibration(self) -> Path:
        """Folder of every calibration result."""
        return self.root / "calibration"

    def flatfield(self, camera: str) -> Path:
        """Flat-field master (dark, white, valid) of one camera."""
        return self.calibration / "flatfield" / f"{camera}.zarr"

    def flatfield_dark(self, camera: str) -> Path:
        """Master dark of one camera."""
        return self.calibration / "flatfield" / f"{camera}_dark.zarr"

    def flatfield_figure(self, camera: str) -> Path:
        """Report figure of one camera's flat-field masters."""
        return self.calibration / "flatfield" / f"{camera}.png"

    @property
    def stereo_json(self) -> Path:
        """The stereo calibration record."""
        return self.calibration / "stereo.json"

    @property
    def stereo_errors(self) -> Path:
        """Figure of the per-view reprojection errors."""
        return self.calibration / "stereo_errors.png"

    def board_flat(self, camera: str) -> Path:
        """One camera's flat-field master reduced for the board images (rule board_flatfield)."""
        return self.calibration / "checkerboard" / f"flat_{camera}.zarr"

    def checkerboard_corners(self, view: str) -> Path:
        """Both cameras' board corners of one checkerboard view (rule checkerboard_corners)."""
        return self.calibration / "checkerboard" / f"{view}.json"

    @property
    def spectral(self) -> Path:
        """Folder of M and its evaluation."""
        return self.calibration / "spectral"

    def cube(self, kind: str, name: str, camera: str) -> Path:
        """Flat-fielded 12-channel cube of one capture and camera."""
        return self.root / "cubes" / kind / name / f"{camera}.zarr"

    def fused(self, kind: str, name: str) -> Path:
        """Fused 24-channel cube of one capture."""
        return self.root / "cubes" / kind / f"{name}.zarr"

    def disparity_preview(self, kind: str, name: str) -> Path:
        """Disparity map figure of one fused capture."""
        return self.root / "cubes" / kind / f"{name}_disparity.png"

    @property
    def products(self) -> Path:
        """Folder of every scene's products."""
        return self.root / "products"

    def product(self, scene: str, key: str) -> Path:
        """One product file of a scene (``key`` of ``PRODUCT_FILES``)."""
        return Path(product_paths(scene, self.products)[key])

    @property
    def release(self) -> Path:
        """The release folder."""
        return self.root / "release"


RESULTS = ResultsLayout()
"""The workflow's results tree (paths relative to the working directory)."""
