"""Real data (ViSP Franka eye-in-hand): the graph agrees with the OpenCV methods' consensus."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

DATA = Path(os.environ.get("ACTIVEPICK_DATA", Path(__file__).resolve().parents[3] / "shared" / "data"))
VISP = DATA / "handeye" / "visp_franka_hand_eye" / "data-eye-in-hand"

pytestmark = pytest.mark.data


@pytest.mark.skipif(not VISP.is_dir(), reason=f"ViSP hand-eye data not found at {VISP} (set ACTIVEPICK_DATA)")
def test_visp_graph_agrees_with_opencv_consensus() -> None:
    from tools.bench_estimation import visp

    r = visp()
    assert r["views_detected"] == "8/8"
    t_mm, r_deg = r["vs_consensus_mm_deg"]
    assert t_mm <= 2.0 and r_deg <= 0.3
    assert np.all(np.array(r["corner_rms_px"]) < 1.0)
