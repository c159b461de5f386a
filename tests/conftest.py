"""Shared fixtures: robot models built once per session, the real-data folder, tolerances."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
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


def rotation_angle(R: np.ndarray) -> float:
    """Angle (rad) of a rotation matrix."""
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation distance m, rotation angle rad) between two poses."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), rotation_angle(T_a[:3, :3].T @ T_b[:3, :3])
