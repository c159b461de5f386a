"""``activepick demo``: the whole loop runs and its report holds every section."""

import json

import pytest

from tools.cli import main


@pytest.mark.slow
def test_demo_report_holds_every_section(tmp_path):
    # --recalibrate: calibrate on the board even when an earlier run cached this rig's calibration
    rc = main(["demo", "--out", str(tmp_path), "--seed", "0", "--recalibrate"])
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report["stages"]) == {"calibrate", "scene", "active", "parse", "detect", "grasp"}
    assert report["stages"]["calibrate"]["source"] == "board"
    cal = report["stages"]["calibrate"]["error_vs_truth"]
    assert cal["translation_mm"] < 2.0 and cal["rotation_deg"] < 0.3  # vs 5 mm / 2 deg nominal error
    active = report["stages"]["active"]
    assert 1 <= active["views"] <= 4 and len(active["camera_pose_errors"]) == active["views"]
    # the settings the loop ran with, enough to run it again: they read back into their models
    from perception.parse_config import ParseConfig
    from planning.active import ActiveConfig

    loop_cfg = ActiveConfig.model_validate(report["config"]["loop"])
    assert loop_cfg.seed == 0 and loop_cfg.strategy == "nbv"
    assert ParseConfig.model_validate(report["config"]["parse"]) != ParseConfig()  # the target's, not the defaults
    for name in report["pictures"]:
        assert (tmp_path / name).stat().st_size > 10_000
    assert (rc == 0) == report["stages"]["grasp"]["picked"]
    # a second run reuses the calibration the first saved, and takes the same views to the same pick
    # (the paths may differ: OMPL seeds once per process)
    again = tmp_path / "again"
    assert main(["demo", "--out", str(again), "--seed", "0"]) == rc
    cached = json.loads((again / "report.json").read_text())["stages"]
    assert cached["calibrate"]["source"] == "cache"
    assert [v["q"] for v in cached["active"]["per_view"]] == [v["q"] for v in active["per_view"]]
    assert cached["detect"] == report["stages"]["detect"]
    assert cached["grasp"]["axis_offset_mm"] == report["stages"]["grasp"]["axis_offset_mm"]
