import math

import numpy as np
import pytest

from perception.recording import read_recording, read_truth, read_truth_image
from tools.cli import main
from tools.scan import plan_scan_views


def _rotation_axes(Rs):
    """Unit axes of the relative rotations between all pairs of views (angle > 2 degrees)."""
    from scipy.spatial.transform import Rotation

    axes = []
    for i in range(len(Rs)):
        for j in range(i + 1, len(Rs)):
            v = Rotation.from_matrix(Rs[i].T @ Rs[j]).as_rotvec()
            if np.linalg.norm(v) > math.radians(2):
                axes.append(Rs[i] @ v / np.linalg.norm(v))
    return np.array(axes)


def test_scan_views_are_reachable_and_rotate_about_several_axes(cyton):
    target = np.array([0.30, 0.0, -0.165])
    views = plan_scan_views(cyton, target, 10, np.random.default_rng(0))
    assert len(views) == 10
    for v in views:
        assert cyton.within_limits(v.q)
        T = cyton.fk(v.q, "camera_optical")
        assert np.linalg.norm(T[:3, 3] - v.T_base_camera[:3, 3]) < 2e-3
        cos = np.clip((np.trace(T[:3, :3].T @ v.T_base_camera[:3, :3]) - 1) / 2, -1, 1)
        assert math.acos(cos) < math.radians(1.0)
        # the optical axis passes near the target
        d = target - T[:3, 3]
        assert np.linalg.norm(np.cross(T[:3, 2], d)) < 0.02
    # hand-eye needs rotations about at least two non-parallel axes: the axes span >= 2 dimensions
    s = np.linalg.svd(_rotation_axes([v.T_base_camera[:3, :3] for v in views]), compute_uv=False)
    assert s[1] / s[0] > 0.3


def test_scan_cli_writes_a_consistent_recording(tmp_path, cyton):
    out = tmp_path / "rec"
    assert main(["scan", "--sim", "--views", "4", "--out", str(out), "--tracker", "--seed", "3", "--objects", "3"]) == 0
    rec = read_recording(out)
    truth = read_truth(out)
    assert len(rec) == 4 and len(truth["frames"]) == 4 and len(truth["scene"]["objects"]) == 3
    X = np.array(truth["T_flange_camera"])
    assert not np.allclose(X, rec.meta.T_flange_camera_nominal, atol=1e-3)  # the truth differs from nominal
    offsets = np.array(truth["joint_offset_rad"])
    for f, t in zip(rec.frames, truth["frames"], strict=True):
        q_true = np.array(t["q_true"])
        # encoders read truth + offset + noise (0.05 deg)
        assert np.max(np.abs(f.q - q_true - offsets)) < math.radians(0.3)
        np.testing.assert_allclose(np.array(t["T_base_camera"]), cyton.fk(q_true, "flange") @ X, atol=1e-9)
        depth = f.load_depth()
        assert (depth > 0).mean() > 0.5 and f.tracker is not None
        labels = read_truth_image(out, t["labels"])
        assert np.all(depth[labels == 0] == 0)  # no return where nothing was hit or the projector is shadowed
        assert {1, 2} <= set(np.unique(labels)) and set(np.unique(labels)) <= {0, 1, 2, 3, 4, 5}
    assert main(["scan", "--sim", "--views", "2", "--out", str(out)]) == 1  # exists: refuse to overwrite


def test_scan_pipes_can_be_sized_for_the_gripper(tmp_path):
    """The generator's default radii (12-20 mm) are mostly more than the Cyton's gripper takes (13 mm)."""
    out = tmp_path / "rec"
    argv = ["scan", "--sim", "--views", "1", "--objects", "4", "--radius-range", "0.009", "0.012", "--out", str(out)]
    assert main(argv) == 0
    radii = [c["radius_m"] for o in read_truth(out)["scene"]["objects"] for c in o["cylinders_base"]]
    assert len(radii) >= 4 and all(0.009 <= r <= 0.012 for r in radii)


def test_board_session_matches_the_truth(tmp_path):
    """End to end: the board's PnP pose in each frame agrees with the simulator's true camera pose."""
    from perception.board import Checkerboard, estimate_board_pose, find_corners

    out = tmp_path / "cal"
    assert main(["scan", "--sim", "--board", "--views", "4", "--out", str(out), "--seed", "1"]) == 0
    rec, truth = read_recording(out), read_truth(out)
    board = Checkerboard.from_dict(rec.meta.board)
    T_base_board = np.array(truth["board"]["T_base_board"])
    found = 0
    for f, t in zip(rec.frames, truth["frames"], strict=True):
        corners = find_corners(f.load_board_image(), board)
        if corners is None:
            continue
        found += 1
        T_est = estimate_board_pose(corners, board, rec.meta.intrinsics)
        T_true = np.linalg.inv(np.array(t["T_base_camera"])) @ T_base_board
        assert np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]) < 2e-3
    assert found >= 3


def test_scan_requires_sim(tmp_path):
    assert main(["scan", "--views", "2", "--out", str(tmp_path / "x")]) == 1


def test_same_seed_same_recording(tmp_path):
    args = ["scan", "--sim", "--views", "2", "--objects", "2", "--seed", "11", "--out"]
    assert main([*args, str(tmp_path / "a")]) == 0
    assert main([*args, str(tmp_path / "b")]) == 0
    a, b = read_recording(tmp_path / "a"), read_recording(tmp_path / "b")
    assert (tmp_path / "a" / "frames.jsonl").read_text() == (tmp_path / "b" / "frames.jsonl").read_text()
    for fa, fb in zip(a.frames, b.frames, strict=True):
        np.testing.assert_array_equal(fa.load_depth(), fb.load_depth())
    assert read_truth(tmp_path / "a") == read_truth(tmp_path / "b")


@pytest.mark.slow
def test_board_recording_calibrates_to_the_encoder_zero_truth(tmp_path, cyton):
    """`scan --sim --board` then `calibrate`: as accurate as the in-memory bench (0.1 deg, 0.8 mm), against
    the hand-eye at the wrist roll's encoder zero. Against the true flange the error is that joint's
    zero offset (here 0.40 deg, drawn by seed 3), which no recording can reveal."""
    import json

    from estimation.poses import pose_error

    rec, out = tmp_path / "rec", tmp_path / "cal.json"
    scan = ["scan", "--sim", "--board", "--views", "12", "--joint-offset-deg", "0.2", "--seed", "3", "--out", str(rec)]
    assert main(scan) == 0
    assert main(["calibrate", str(rec), "--json", str(out)]) == 0
    truth, X = read_truth(rec), np.array(json.loads(out.read_text())["T_flange_camera"])
    t, r = pose_error(X, np.array(truth["T_flange_camera_encoder_zero"]))
    assert t < 0.8e-3 and r < math.radians(0.1)
    d_last = abs(truth["joint_offset_rad"][-1])
    assert d_last > math.radians(0.3)  # the case is one where the two truths differ plainly
    assert abs(pose_error(X, np.array(truth["T_flange_camera"]))[1] - d_last) < math.radians(0.1)


def test_calibrated_joint_offsets_come_off_the_readings_of_a_session(tmp_path, cyton):
    from estimation.session import load_session

    out = tmp_path / "rec"
    assert main(["scan", "--sim", "--views", "3", "--out", str(out), "--seed", "5", "--objects", "1"]) == 0
    rec, truth = read_recording(out), read_truth(out)
    offsets = np.array(truth["joint_offset_rad"])
    q_true = np.array([t["q_true"] for t in truth["frames"]])
    raw = load_session(rec, cyton, 1e-3, board=False)
    corrected = load_session(rec, cyton, 1e-3, board=False, joint_offset_rad=offsets)
    # what is left is the encoder noise (0.05 deg), not the offsets
    assert np.max(np.abs(corrected.q_measured - q_true)) < math.radians(0.3)
    np.testing.assert_allclose(raw.q_measured - corrected.q_measured, np.tile(offsets, (3, 1)), atol=1e-12)
    np.testing.assert_allclose(corrected.T_base_flange[0], cyton.fk(corrected.q_measured[0], "flange"), atol=1e-12)
