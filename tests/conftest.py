"""Shared test fixtures: paths to the read-only reference data of ../shared/data."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The reference-data folder (../shared/data from the project root)."""
    if not SHARED_DATA.is_dir():
        raise FileNotFoundError(f"reference data folder not found: {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session", autouse=True)
def _session_codegen_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every compiled library of the test session is built into one fresh cache folder.

    A test run therefore builds what it uses (as on a fresh machine) but builds each bundle
    once; subprocesses inherit the variable.
    """
    import os

    path = tmp_path_factory.getbasetemp() / "gnc_cache"
    os.environ["GNC_CACHE_DIR"] = str(path)
    return path


@pytest.fixture(scope="session")
def voyager_library(_session_codegen_cache: Path) -> Path:
    """Path of the compiled C/S Voyager vessel bundle (plant 100 Hz, control 50 Hz)."""
    from gnc.sim.verify import build_vessel_library

    return build_vessel_library("voyager", plant_dt=0.01, control_dt=0.02)
