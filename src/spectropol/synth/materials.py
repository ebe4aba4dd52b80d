"""Material reflectance library from colour-science spectral sets, and the two chart layouts.

Every material is a diffuse reflectance spectrum on ``spectra.FINE_NM`` (linear interpolation of
the source data, held constant beyond its range).  Names carry their source set:
``BabelColor/<patch>``, ``TCS/<TCSnn>`` (CIE 2024 test colour samples), ``VS/<VSn>`` (NIST CQS 9.0),
``PMC/<name>`` and a few neutral ``lab/*`` references (white diffuser, board print).

* Training chart ``train``: the 24 ColorChecker patches (``SDS_COLOURCHECKERS['BabelColor
  Average']``), 6 x 4, in chart order.
* Test chart ``test``: CIE 2024 TCS01..TCS15 then NIST CQS VS1..VS15, 6 x 5 - spectra not in
  the training set.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .plan import WHITE_REFLECTANCE
from .spectra import FINE_NM

BLUES: tuple[str, ...] = (
    "PMC/Smurf", "TCS/TCS06", "VS/VS9", "VS/VS8", "PMC/Blue Sky", "BabelColor/cyan",
    "VS/VS10", "BabelColor/blue sky", "BabelColor/purplish blue", "VS/VS11",
)  # fmt: skip
"""Blue / cyan candidates: relatively brighter behind BG39 than behind GG475."""

WARMS: tuple[str, ...] = (
    "VS/VS2", "BabelColor/orange", "PMC/Orange", "VS/VS3", "BabelColor/orange yellow",
    "PMC/Orange Yellow", "VS/VS4", "PMC/Carrot", "BabelColor/moderate red", "VS/VS1",
)  # fmt: skip
"""Orange / red candidates: the opposite (see ``captures.flip_pairs``)."""


@dataclass(frozen=True)
class Chart:
    """A flat chart: patch names (reference.csv columns), material keys, grid shape, sizes (mm)."""

    name: str
    patches: tuple[str, ...]
    materials: tuple[str, ...]
    columns: int
    rows: int
    patch_mm: float
    gap_mm: float
    border_mm: float
    frame_material: str


def _resample(wl: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.clip(np.interp(FINE_NM, wl, values), 0.0, 1.0)


@functools.cache
def library() -> dict[str, np.ndarray]:
    """All materials: name -> reflectance on FINE_NM (float64, 0..1)."""
    import colour
    from colour.quality import SDS_TCS, SDS_VS

    out: dict[str, np.ndarray] = {}
    sets = {
        "BabelColor": colour.SDS_COLOURCHECKERS["BabelColor Average"],
        "PMC": colour.SDS_COLOURCHECKERS["PMC"],
        "TCS": SDS_TCS["CIE 2024"],
        "VS": SDS_VS["NIST CQS 9.0"],
    }
    for prefix, sds in sets.items():
        for key, sd in sds.items():
            out[f"{prefix}/{key}"] = _resample(sd.wavelengths, sd.values)
    flat = np.ones_like(FINE_NM)
    out["lab/white diffuser"] = WHITE_REFLECTANCE * flat
    # board print: a slightly warm paper white and a carbon black
    out["lab/paper white"] = np.clip(0.80 + 0.06 * (FINE_NM - 380) / 350, 0, 1) * (
        1 - 0.25 * np.exp(-0.5 * ((FINE_NM - 385) / 15) ** 2)
    )
    out["lab/carbon black"] = 0.035 + 0.01 * (FINE_NM - 380) / 350
    out["lab/chart frame"] = 0.045 * flat
    return out


@functools.cache
def charts() -> dict[str, Chart]:
    """The ``train`` and ``test`` charts."""
    import colour

    babel = list(colour.SDS_COLOURCHECKERS["BabelColor Average"])
    tcs = [f"TCS{i:02d}" for i in range(1, 16)]
    vs = [f"VS{i}" for i in range(1, 16)]
    train = Chart(
        "train", tuple(babel), tuple(f"BabelColor/{p}" for p in babel),
        6, 4, 34.0, 7.0, 12.0, "lab/chart frame",
    )  # fmt: skip
    test = Chart(
        "test", tuple(tcs + vs), tuple([f"TCS/{p}" for p in tcs] + [f"VS/{p}" for p in vs]),
        6, 5, 28.0, 6.0, 12.0, "lab/chart frame",
    )  # fmt: skip
    return {"train": train, "test": test}


def material_names(prefix: str | None = None) -> list[str]:
    """Library names, optionally only those of one source set (e.g. ``"PMC"``)."""
    names = sorted(library())
    return [n for n in names if prefix is None or n.startswith(prefix + "/")]
