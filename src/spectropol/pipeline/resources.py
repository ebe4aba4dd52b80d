"""Job resources (memory, run time) sized from measurement and scaled to the frame size.

The table holds, per rule, the peak RSS (MB) and run time (s) measured with Snakemake's
``benchmark:`` files (``python benchmarks/bench_workflow.py``) on a 2-core machine at the two
synthetic sizes: full (2448 x 2048, 5.01 MP) and small (612 x 512, 0.31 MP). Requests are
interpolated linearly in megapixels, then given a margin (memory x1.3 + 200 MB, run time x3 +
2 min) so a slower node does not kill a job.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

FULL_MP = 2448 * 2048 / 1e6
SMALL_MP = 612 * 512 / 1e6

# rule: (peak RSS MB full, peak RSS MB small, seconds full, seconds small), measured on
# 2026-12-14 with benchmarks/bench_workflow.py's reading of the benchmark: files (2 cores, other
# jobs running: load ~5; full = 4-scene default session, small = config/small.yaml).
# The simulate_* rows: max over each rule's jobs of `snakemake simulate` runs, measured on
# 2026-12-15 (2 cores, other work running: load 3-5 full, 2.6-3.7 small; small RSS: max of two
# runs). One process per job (threads: 1), so max_rss is that process's.
MEASURED: dict[str, tuple[float, float, float, float]] = {
    "simulate_rig": (551, 229, 8.8, 4.4),
    "simulate_dark": (446, 205, 6.4, 4.5),
    "simulate_white": (702, 235, 14.9, 6.1),
    "simulate_checkerboard": (926, 252, 20.6, 6.1),
    "simulate_checkerboard_truth": (157, 174, 1.4, 1.4),
    "simulate_chart": (1309, 307, 22.0, 5.8),
    "simulate_scene": (753, 324, 44.5, 7.6),
    "master_dark": (711, 133, 4.7, 2.3),
    "master_white": (981, 208, 10.3, 2.0),
    "preprocess_capture": (1319, 245, 15.3, 3.2),
    "fuse_capture": (1879, 286, 21.7, 6.4),
    "spectral_calibration": (388, 252, 3.0, 2.2),
    "spectral_evaluation": (378, 345, 7.9, 6.7),
    "scene_products": (1297, 473, 12.7, 3.1),
    "flatfield_figure": (754, 225, 4.9, 6.3),
    "publish_release": (1200, 571, 62.6, 3.6),
    # issue 16 (calib4), measured 2026-12-18 with benchmarks/bench_calibration.py (benchmark:
    # files, max over the jobs; full: load ~5, small: load ~6): the board image without demosaic
    "board_flatfield": (1050, 230, 8.7, 4.7),
    "checkerboard_corners": (578, 212, 10.6, 5.1),
    "stereo_calibration": (195, 196, 1.6, 2.2),
    # issue 18, measured 2026-12-18 (load ~5): small = the benchmark: files of a small build
    # (max of 4 scenes); full = the rule's function alone under /usr/bin/time on a full-size
    # product of random values (the viewer's worst case: PNG layers compress worst)
    "scene_viewer": (803, 342, 24.8, 17.2),
    "scene_depth": (401, 218, 14.2, 15.8),
}


def frame_megapixels(plan: Any, config: Mapping[str, Any]) -> float:
    """Megapixels of one frame of the run (from the plan, or a frame header)."""
    if plan.source == "synthetic":
        from ..synth.plan import session_plan

        h, w = session_plan(config.get("synthetic", {}))["shape"]
        return h * w / 1e6
    import tifffile

    try:
        if plan.source == "raw":
            path = plan.dark[plan.rig["left"]][0]
        else:
            from ..io.published import data_path

            path = data_path(plan.raw_dir, "bg", plan.scenes[0])
        with tifffile.TiffFile(path) as tif:
            shape = tif.pages[0].shape
        return shape[0] * shape[1] / 1e6
    except (OSError, IndexError, KeyError, ValueError, tifffile.TiffFileError):
        return FULL_MP  # unknown: assume full frames


@dataclass(frozen=True)
class ResourceModel:
    """Resource requests for one run, from the frame size in megapixels.

    Requests interpolate linearly between the measured small- and full-size figures of each
    rule (``MEASURED``).

    Parameters
    ----------
    megapixels : float
        Frame size, MP (``frame_megapixels``).

    Examples
    --------
    >>> small, full = ResourceModel(SMALL_MP), ResourceModel(FULL_MP)
    >>> small.mem_mb("fuse_capture") < full.mem_mb("fuse_capture")
    True
    >>> full.runtime_min("fuse_capture") >= small.runtime_min("fuse_capture")
    True
    """

    megapixels: float

    @classmethod
    def for_plan(cls, plan: Any, config: Mapping[str, Any]) -> ResourceModel:
        """The model of a workflow run."""
        return cls(frame_megapixels(plan, config))

    def _interp(self, full: float, small: float) -> float:
        t = (self.megapixels - SMALL_MP) / (FULL_MP - SMALL_MP)
        return small + max(0.0, t) * (full - small)

    def mem_mb(self, rule: str) -> int:
        """Memory request (MB) of one job of ``rule``."""
        full, small, _, _ = MEASURED[rule]
        return int(round(self._interp(full, small) * 1.3 + 200, -1))

    def runtime_min(self, rule: str) -> int:
        """Run-time request (minutes) of one job of ``rule``."""
        _, _, full, small = MEASURED[rule]
        return int(self._interp(full, small) * 3 / 60) + 2
