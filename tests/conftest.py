"""Shared fixtures: robot models built once per session, the real-data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    """The real recordings of others: $ACTIVEPICK_DATA, else ``shared/data`` beside the repository."""
    return Path(os.environ.get("ACTIVEPICK_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session", autouse=True)
def _own_cache(tmp_path_factory):
    """Templates and calibrations the tests make are cached in a folder of their own, not the user's
    (``~/.cache/activepick``, which the demo reads), unless ACTIVEPICK_CACHE says where."""
    if "ACTIVEPICK_CACHE" in os.environ:
        yield
        return
    os.environ["ACTIVEPICK_CACHE"] = str(tmp_path_factory.mktemp("activepick-cache"))
    yield
    del os.environ["ACTIVEPICK_CACHE"]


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
