"""Shared fixtures: paths of the repository and of the shared reference data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("SPECTROPOL_SHARED", REPO.parent / "shared"))
# the published database folder (its Misc/ holds the real published files)
PUBLISHED = SHARED / "published-database"


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope="session")
def small_build(tmp_path_factory) -> Path:
    """One complete small synthetic build (targets ``all`` and ``publish``) for the session.

    Shared by the workflow tests and the SLURM test (its local reference). Developers may point
    SPECTROPOL_TEST_BUILD at an existing build directory to reuse it.
    """
    from .workflow_helpers import SMALL, snakemake

    reuse = os.environ.get("SPECTROPOL_TEST_BUILD")
    workdir = Path(reuse) if reuse else tmp_path_factory.mktemp("build")
    snakemake(workdir, f"--configfile={SMALL}", "--cores", "2", "--", "all", "publish")
    return workdir


@pytest.fixture(scope="session")
def sample_session() -> Path:
    """The independent simulator's raw session in ../shared (skips when absent)."""
    path = SHARED / "sample-session"
    if not path.is_dir():
        pytest.skip(f"{path} is absent")
    return path


@pytest.fixture(scope="session")
def published_misc() -> Path:
    """The real published Misc folder in ../shared (skips when absent)."""
    path = PUBLISHED / "Misc"
    if not path.is_dir():
        pytest.skip(f"{path} is absent")
    return path


@pytest.fixture(scope="session")
def charts():
    """Noiseless responses (K, N) and reflectances (36, N) of the ColorChecker (train) and the
    TCS + VS spectra (test) on the simulated rig: (I_train, R_train, I_test, R_test)."""
    from spectropol.spectral import simulate as sm

    r_tr, _ = sm.reflectances("colorchecker")
    r_te, _ = sm.reflectances("tcs_vs")
    return sm.responses(r_tr), r_tr, sm.responses(r_te), r_te
