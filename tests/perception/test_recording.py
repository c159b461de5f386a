import json

import numpy as np
import pytest

from perception.camera import Intrinsics
from perception.errors import RecordingError
from perception.recording import (
    RecordingMeta,
    RecordingWriter,
    read_recording,
    read_truth,
    read_truth_image,
    write_truth_image,
)
from perception.sim.tracker import TrackerSample

K = Intrinsics(300.0, 300.0, 79.5, 59.5, 160, 120)


def _meta():
    X = np.eye(4)
    X[:3, 3] = [0.05, 0.0, 0.03]
    return RecordingMeta(
        K,
        "cyton",
        tuple(f"j{i}" for i in range(7)),
        T_flange_camera_nominal=X,
        board={"rows": 6, "cols": 9, "square_m": 0.025, "margin_m": 0.02},
        extra={"simulated": True},
    )


def _frames(rng, n=3):
    out = []
    for i in range(n):
        depth = (rng.integers(0, 4000, K.shape) * 0.001).astype(np.float32)  # on the millimetre grid
        T = np.eye(4)
        T[:3, 3] = rng.normal(size=3)
        out.append(
            dict(
                depth=depth,
                q=rng.normal(size=7),
                time_s=float(rng.uniform(0, 10)),
                T_world_base=T,
                board_image=rng.integers(0, 256, K.shape, dtype=np.uint8) if i != 1 else None,
                tracker=TrackerSample(0.1 * i, rng.normal(size=(4, 4)), rng.normal(size=(4, 4))) if i != 2 else None,
            )
        )
    return out


def test_recording_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(0)
    frames = _frames(rng)
    with RecordingWriter(tmp_path / "rec", _meta()) as w:
        for f in frames:
            w.add(**f)
        w.write_truth({"T_flange_camera": np.eye(4), "q_true": [f["q"] for f in frames], "x": np.float64(1.5)})
    rec = read_recording(tmp_path / "rec")
    assert len(rec) == 3 and rec.has_truth()
    assert rec.meta.intrinsics == K and rec.meta.robot == "cyton" and rec.meta.joint_names == _meta().joint_names
    np.testing.assert_array_equal(rec.meta.T_flange_camera_nominal, _meta().T_flange_camera_nominal)
    assert rec.meta.board == _meta().board and rec.meta.extra == {"simulated": True}
    for f, r in zip(frames, rec.frames, strict=True):
        np.testing.assert_array_equal(r.load_depth(), f["depth"])
        np.testing.assert_array_equal(r.q, f["q"])
        assert r.time_s == f["time_s"]
        np.testing.assert_array_equal(r.T_world_base, f["T_world_base"])
        if f["board_image"] is None:
            assert r.board_file is None and r.load_board_image() is None
        else:
            np.testing.assert_array_equal(r.load_board_image(), f["board_image"])
        if f["tracker"] is None:
            assert r.tracker is None
        else:
            assert r.tracker.time_s == f["tracker"].time_s
            np.testing.assert_array_equal(r.tracker.T_tracker_flange_marker, f["tracker"].T_tracker_flange_marker)
            np.testing.assert_array_equal(r.tracker.T_tracker_board_marker, f["tracker"].T_tracker_board_marker)
    truth = read_truth(tmp_path / "rec")
    assert truth["x"] == 1.5 and np.array_equal(truth["q_true"][0], frames[0]["q"])


def test_truth_images_round_trip_and_overwrite_leaves_no_stale_frames(tmp_path):
    rng = np.random.default_rng(2)
    labels = rng.integers(0, 9, K.shape).astype(np.int32)
    with RecordingWriter(tmp_path, _meta()) as w:
        for f in _frames(rng, 3):
            w.add(**f)
        rel = write_truth_image(tmp_path, "labels", 0, labels)
    np.testing.assert_array_equal(read_truth_image(tmp_path, rel), labels)
    with RecordingWriter(tmp_path, _meta(), overwrite=True) as w:
        w.add(**_frames(rng, 1)[0])
    assert len(read_recording(tmp_path)) == 1
    assert sorted(p.name for p in (tmp_path / "depth").iterdir()) == ["000000.png"]
    assert not (tmp_path / "truth").exists()


def test_files_follow_the_design_format(tmp_path):
    import cv2

    rng = np.random.default_rng(1)
    with RecordingWriter(tmp_path, _meta()) as w:
        w.add(**_frames(rng, 1)[0])
    assert json.loads((tmp_path / "meta.json").read_text())["depth_scale_m"] == 0.001
    line = json.loads((tmp_path / "frames.jsonl").read_text().splitlines()[0])
    assert set(line) >= {"index", "time_s", "q", "T_world_base", "depth"} and line["depth"] == "depth/000000.png"
    img = cv2.imread(str(tmp_path / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint16 and img.shape == K.shape  # millimetres, as ROS and TUM RGB-D


def test_off_grid_depth_rounds_to_the_nearest_millimetre(tmp_path):
    d = np.full(K.shape, 1.23456, dtype=np.float32)
    d[0, 0] = np.nan
    with RecordingWriter(tmp_path, _meta()) as w:
        w.add(d, np.zeros(7), 0.0)
    back = read_recording(tmp_path).frames[0].load_depth()
    assert back[1, 1] == pytest.approx(1.235, abs=1e-6) and back[0, 0] == 0


def test_errors_name_the_problem(tmp_path):
    with RecordingWriter(tmp_path / "a", _meta()) as w:
        with pytest.raises(RecordingError, match="joints"):
            w.add(np.zeros(K.shape, np.float32), np.zeros(6), 0.0)
        with pytest.raises(RecordingError, match="shape"):
            w.add(np.zeros((10, 10), np.float32), np.zeros(7), 0.0)
        with pytest.raises(RecordingError, match="cannot be stored"):
            w.add(np.full(K.shape, 70.0, np.float32), np.zeros(7), 0.0)
    with pytest.raises(RecordingError, match="already holds"):
        RecordingWriter(tmp_path / "a", _meta())
    with pytest.raises(FileNotFoundError):
        read_recording(tmp_path / "missing")
    (tmp_path / "b").mkdir()
    with pytest.raises(RecordingError, match=r"meta\.json"):
        read_recording(tmp_path / "b")
    (tmp_path / "a" / "frames.jsonl").write_text('{"index": 0}\n')
    with pytest.raises(RecordingError, match=r"frames\.jsonl:1"):
        read_recording(tmp_path / "a")
    with pytest.raises(RecordingError, match="truth"):
        read_truth(tmp_path / "a")


@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda d: d.update(q=d["q"][:5]), "q must be 7 finite joint positions"),
        (lambda d: d["q"].__setitem__(0, float("nan")), "q must be 7 finite joint positions"),
        (lambda d: d["T_world_base"][0].__setitem__(0, 2.0), "T_world_base must be a rigid 4 x 4 pose"),
    ],
)
def test_a_frame_unlike_the_others_is_refused_with_its_line(tmp_path, corrupt, message):
    import json

    with RecordingWriter(tmp_path, _meta()) as w:
        for f in _frames(np.random.default_rng(1), n=2):
            w.add(**f)
    lines = (tmp_path / "frames.jsonl").read_text().splitlines()
    d = json.loads(lines[1])
    corrupt(d)
    (tmp_path / "frames.jsonl").write_text(lines[0] + "\n" + json.dumps(d) + "\n")
    with pytest.raises(RecordingError, match=r"frames\.jsonl:2: " + message):
        read_recording(tmp_path)
