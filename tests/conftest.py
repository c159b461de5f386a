"""Shared fixtures: robot models built once per session, the real-data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """The real recordings of others: $ACTIVEPICK_DATA, else ``shared/data`` beside the repository."""
    return Path(os.environ.get("ACTIVEPICK_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = data_dir()
    if not d.is_dir():
        pytest.skip(f"real data folder {d} is absent (set ACTIVEPICK_DATA to its path)")
    return d


@pytest.fixture(scope="session")
def cyton():
    from robot import load_robot

    return load_robot("cyton")
