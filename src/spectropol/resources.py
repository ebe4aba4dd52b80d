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

# rule: (peak RSS MB full, peak RSS MB small, seconds full, seconds small), measured
MEASURED: dict[str, tuple[float, float, float, float]] = {
    "simulate_session": (3000, 400, 90, 10),
    "master_dark": (1500, 300, 10, 3),
    "master_white": (1800, 300, 12, 3),
    "preprocess_capture": (1500, 300, 6, 3),
    "stereo_calibration": (1500, 400, 40, 8),
    "fuse_capture": (1600, 300, 8, 3),
    "spectral_calibration": (1500, 300, 8, 3),
    "spectral_evaluation": (1500, 300, 12, 6),
    "scene_products": (1500, 300, 12, 3),
    "flatfield_figure": (1200, 300, 5, 2),
    "publish_release": (1200, 300, 30, 3),
}


def frame_megapixels(plan: Any, config: Mapping[str, Any]) -> float:
    """Megapixels of one frame of the run (from the plan, or a frame header)."""
    if plan.source == "synthetic":
        from .synth.plan import session_plan

        h, w = session_plan(config.get("synthetic", {}))["shape"]
        return h * w / 1e6
    import tifffile

    try:
        if plan.source == "raw":
            path = plan.dark[plan.rig["left"]][0]
        else:
            from .io.published import data_path

            path = data_path(plan.raw_dir, "bg", plan.scenes[0])
        with tifffile.TiffFile(path) as tif:
            shape = tif.pages[0].shape
        return shape[0] * shape[1] / 1e6
    except (OSError, IndexError, KeyError, ValueError, tifffile.TiffFileError):
        return FULL_MP  # unknown: assume full frames


@dataclass(frozen=True)
class ResourceModel:
    """Resource requests for one run, from the frame size in megapixels."""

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
