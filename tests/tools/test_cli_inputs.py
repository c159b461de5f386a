"""What the commands do with inputs they cannot use well: they say so, before any work where they can."""

import json

import cv2
import numpy as np
import pytest

from perception.cloud_io import write_ply
from tools.align import _scan_edges_verdict
from tools.cli import main


@pytest.fixture()
def cloud(tmp_path):
    """A plane of 2000 points 0.8 m in front of the origin (the sensor a PLY implies)."""
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.2, 0.2, (2000, 2)), np.full(2000, 0.8)])
    path = tmp_path / "plane.ply"
    write_ply(path, pts)
    return path


@pytest.mark.parametrize(
    "points, reason",
    [
        (np.zeros((0, 3)), "(0 points, 0 finite)"),
        (np.full((10, 3), np.nan), "(10 points, 0 finite)"),
        (np.full((10, 3), 3.0), "none within voxel.max_range_m = 1.5 m of the sensor"),
    ],
)
def test_a_cloud_with_nothing_to_parse_is_refused_with_its_counts(tmp_path, capsys, points, reason):
    path = tmp_path / "c.ply"
    write_ply(path, points)
    assert main(["parse", str(path), "--json", str(tmp_path / "out.json")]) == 1
    err = capsys.readouterr().err
    assert "no points to parse" in err and reason in err
    assert not (tmp_path / "out.json").exists()


def test_points_beyond_the_range_are_counted_when_left_out(tmp_path, capsys):
    pts = np.vstack([np.column_stack([np.zeros((30, 2)), np.linspace(0.5, 1.0, 30)]), np.full((20, 3), 2.0)])
    path = tmp_path / "c.ply"
    write_ply(path, pts)
    assert main(["parse", str(path), "--json", str(tmp_path / "out.json")]) == 0
    assert "20 of 50 points lie beyond voxel.max_range_m = 1.5 m" in capsys.readouterr().err


def test_outputs_that_would_overwrite_an_input_or_cannot_be_written_are_refused_first(tmp_path, cloud, capsys):
    before = cloud.read_bytes()
    assert main(["parse", str(cloud), "--json", str(cloud)]) == 1
    assert cloud.read_bytes() == before and f"would overwrite the input {cloud}" in capsys.readouterr().err
    cfg = tmp_path / "my.config.yaml"
    cfg.write_text("voxel: {voxel_m: 0.004}  # mine\n")
    assert main(["parse", str(cloud), "--json", str(tmp_path / "my.json"), "--config", str(cfg)]) == 1
    assert "# mine" in cfg.read_text() and f"would overwrite the input {cfg}" in capsys.readouterr().err
    assert main(["parse", str(cloud), "--json", str(tmp_path / "a.json"), "--png", str(tmp_path / "a.jpeg")]) == 1
    assert "--png" in capsys.readouterr().err and not (tmp_path / "a.json").exists()


@pytest.mark.parametrize("command", [["demo", "--out"], ["parse", "CLOUD", "--json"]])
def test_an_output_whose_folder_cannot_be_made_is_refused_naming_the_option(tmp_path, cloud, capsys, command):
    """A file where the output's folder would go: one line naming the option and the path, before any work."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    out = blocker / "sub" / "out.json"
    argv = [str(cloud) if a == "CLOUD" else a for a in command]
    assert main([*argv, str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{command[-1]} {out}" in err and "cannot make" in err


@pytest.mark.parametrize(
    "text, message",
    [
        ("voxel: [\n", "not YAML"),
        ("- 1\n- 2\n", "a mapping of stages"),
        ("seed: -3\n", "seed: Input should be greater than or equal to 0"),
        ("seed: true\n", "seed: Input should be a valid integer"),
    ],
)
def test_a_bad_config_file_is_one_line_naming_it(tmp_path, cloud, capsys, text, message):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(text)
    assert main(["parse", str(cloud), "--json", str(tmp_path / "o.json"), "--config", str(cfg)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(cfg) in err and message in err


def test_a_missing_mesh_template_is_called_missing(tmp_path, cloud, capsys):
    assert main(["parse", str(cloud), "--json", str(tmp_path / "o.json"), "--template", "nosuch.stl"]) == 1
    assert "no such mesh file: nosuch.stl" in capsys.readouterr().err


def test_align_fails_when_no_scan_edge_agrees_with_the_kinematics(capsys):
    assert _scan_edges_verdict(3, ()) == 1
    assert "no pair of views overlapped" in capsys.readouterr().err
    assert _scan_edges_verdict(3, (0.0, 0.02, 0.3)) == 1
    assert "every scan edge was rejected" in capsys.readouterr().err
    assert _scan_edges_verdict(3, (1.0, 0.02, 0.9)) == 0
    assert "1 of 3 scan edges disagree" in capsys.readouterr().err
    assert _scan_edges_verdict(1, ()) == 0  # one view: nothing to align


@pytest.mark.slow
def test_a_board_recording_whose_board_is_never_found_is_refused_not_calibrated_without_it(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["scan", "--sim", "--board", "--views", "4", "--out", str(rec), "--seed", "2", "--objects", "1"]) == 0
    for png in (rec / "board").glob("*.png"):
        cv2.imwrite(str(png), np.full_like(cv2.imread(str(png), cv2.IMREAD_GRAYSCALE), 128))  # blank boards
    assert main(["calibrate", str(rec), "--json", str(tmp_path / "cal.json")]) == 1
    assert "found in none of its 4 board images" in capsys.readouterr().err
    assert not (tmp_path / "cal.json").exists()


def test_parse_of_an_uncalibrated_recording_warns_and_overwriting_it_drops_its_calibration(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert main(["scan", "--sim", "--views", "2", "--out", str(rec), "--seed", "4", "--objects", "1"]) == 0
    assert main(["parse", str(rec), "--json", str(tmp_path / "p.json")]) == 0
    assert "no calibration.json: the views are fused with the nominal hand-eye" in capsys.readouterr().err
    (rec / "calibration.json").write_text(json.dumps({"T_flange_camera": np.eye(4).tolist()}))
    assert main(["scan", "--sim", "--views", "2", "--out", str(rec), "--seed", "5", "--overwrite"]) == 0
    assert not (rec / "calibration.json").exists()  # the old rig's calibration does not carry over


def test_a_scan_whose_frames_hold_no_depth_fails(tmp_path, capsys):
    # a D405 held 10-20 cm from the box's centre: every return is nearer than its range or missing
    argv = ["scan", "--sim", "--views", "2", "--camera", "d405", "--distance", "0.1", "0.2", "--objects", "1"]
    assert main([*argv, "--out", str(tmp_path / "rec")]) == 1
    assert "2 of 2 frames have no depth at all" in capsys.readouterr().err


def test_robot_names_a_missing_frame_before_printing_anything(capsys):
    assert main(["robot", "cyton", "--frame", "nosuch"]) == 1
    out = capsys.readouterr()
    assert out.out == "" and "--frame nosuch: cyton has no such frame" in out.err


@pytest.mark.slow
def test_align_writes_each_fused_point_with_its_camera_for_parse(tmp_path):
    from perception.cloud_io import read_cloud

    rec = tmp_path / "rec"
    assert main(["scan", "--sim", "--views", "3", "--out", str(rec), "--seed", "1", "--objects", "2"]) == 0
    out, ply = tmp_path / "al.json", tmp_path / "fused.ply"
    assert main(["align", str(rec), "--json", str(out), "--cloud", str(ply)]) == 0
    cameras = np.array([np.array(T)[:3, 3] for T in json.loads(out.read_text())["T_base_camera"]])
    sensors = read_cloud(ply).point_viewpoints
    # every point's sensor is one of the aligned cameras, and every camera saw some of them
    d = np.linalg.norm(sensors[:, None] - cameras[None], axis=2)
    assert np.all(d.min(axis=1) < 1e-9) and len(np.unique(d.argmin(axis=1))) == len(cameras)


def test_ctrl_c_ends_a_scan_after_the_view_in_hand_with_its_truth(tmp_path, monkeypatch, capsys):
    import signal

    from perception.recording import read_recording, read_truth
    from robot import SimulatedArm

    moves = []
    original = SimulatedArm.move_to

    def move_to(self, *a, **kw):
        moves.append(1)
        if len(moves) == 2:
            signal.raise_signal(signal.SIGINT)  # during the second view's move
        return original(self, *a, **kw)

    monkeypatch.setattr(SimulatedArm, "move_to", move_to)
    rec = tmp_path / "rec"
    before = signal.getsignal(signal.SIGINT)  # Python's own, or ignored in a background job
    assert main(["scan", "--sim", "--views", "5", "--out", str(rec), "--seed", "2", "--objects", "1"]) == 1
    assert "interrupted: " in capsys.readouterr().err
    assert len(read_recording(rec)) == 2 and len(read_truth(rec)["frames"]) == 2
    assert signal.getsignal(signal.SIGINT) is before  # Ctrl-C is what it was again


def test_an_output_may_not_replace_a_recordings_own_files_or_the_scene_but_its_calibration(tmp_path, capsys):
    from tools.errors import ToolError, check_output

    rec = tmp_path / "rec"
    (rec / "depth").mkdir(parents=True)
    for name in ("meta.json", "frames.jsonl", "truth.json", "depth/000000.png"):
        (rec / name).write_text("keep")
        with pytest.raises(ToolError, match="would overwrite the input"):
            check_output("--json", rec / name, inputs=[rec])
    check_output("--json", rec / "calibration.json", inputs=[rec])  # a calibration's place
    scene = tmp_path / "scene.json"
    scene.write_text("{}")
    argv = ["plan", "--scene", str(scene), "--target", "0", "--json", str(scene)]
    assert main(argv) == 1 and "would overwrite the input" in capsys.readouterr().err
    assert scene.read_text() == "{}"


@pytest.mark.parametrize(
    "argv, named",
    [
        (["bench", "planning", "--part", "mbm", "--problems"], "no MotionBenchMaker problems there"),
        (["bench", "perception", "--scenes", "1", "--data"], "no such folder"),
    ],
)
def test_a_benchmarks_data_folder_given_by_name_must_be_there(tmp_path, capsys, argv, named):
    """Absent shared data is skipped (the default folder); a folder asked for that is not there is an error."""
    out = tmp_path / "bench.json"
    assert main([*argv, str(tmp_path / "nope"), "--json", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{tmp_path / 'nope'}: {named}" in err and not out.exists()
