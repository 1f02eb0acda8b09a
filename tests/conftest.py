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
