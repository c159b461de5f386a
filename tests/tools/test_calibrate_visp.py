"""``activepick calibrate`` on a folder as ViSP's eye-in-hand acquisition writes it (poses and board images)."""

import json
import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from estimation.poses import exp_se3, inv, pose_error
from perception.board import Checkerboard
from perception.camera import Intrinsics
from perception.sim.board import render_board_image
from perception.views import look_at
from tools.cli import main

K = Intrinsics(fx=600.0, fy=600.0, cx=320.0, cy=240.0, width=640, height=480)
INNER = (9, 6)  # inner corners (cols, rows), as ViSP's chessboard-data.txt gives them
SQUARE_M = 0.0236
X_TRUE = exp_se3(np.r_[0.02, -0.03, 1.6, 0.05, -0.03, 0.04])  # T_flange_camera


def _write_visp(folder, n_views=10, pose_noise=(0.0, 0.0), seed=0, robot="ur"):
    """The board seen from ``n_views`` flange poses, written in ViSP's layout; returns the folder."""
    rng = np.random.default_rng(seed)
    folder.mkdir()
    board = Checkerboard(rows=INNER[1] + 1, cols=INNER[0] + 1, square_m=SQUARE_M)
    T_base_board = np.diag([1.0, -1.0, -1.0, 1.0])  # its z into the table: the printed side faces up
    T_base_board[:3, 3] = [0.5, -0.1, 0.0]
    centre_board = [board.size_m[0] / 2 - board.margin_m, board.size_m[1] / 2 - board.margin_m, 0.0, 1.0]
    centre = (T_base_board @ centre_board)[:3]
    for i in range(1, n_views + 1):
        tilt, az = math.radians(rng.uniform(10, 30)), rng.uniform(-math.pi, math.pi)
        eye = centre + 0.45 * np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)])
        T_base_camera = look_at(eye, centre, up=(1.0, 0.0, 0.0), roll_rad=rng.uniform(-0.5, 0.5))
        img = render_board_image(board, K, inv(T_base_camera) @ T_base_board)
        cv2.imwrite(str(folder / f"{robot}_image-{i}.png"), img)
        # the poses as the arm reports them: off by its (absolute) accuracy
        T = (
            T_base_camera
            @ inv(X_TRUE)
            @ exp_se3(np.r_[rng.normal(0, pose_noise[1], 3), rng.normal(0, pose_noise[0], 3)])
        )
        values = [*T[:3, 3], *Rotation.from_matrix(T[:3, :3]).as_rotvec()]
        lines = "".join(f"  - [{v:.9f}]\n" for v in values)
        (folder / f"{robot}_pose_rPe_{i}.yaml").write_text(f"rows: 6\ncols: 1\ndata: \n{lines}")
    (folder / f"{robot}_camera.xml").write_text(
        f"<?xml version='1.0'?><root><camera><name>Camera</name><model><type>perspectiveProjWithDistortion</type>"
        f"<px>{K.fx}</px><py>{K.fy}</py><u0>{K.cx}</u0><v0>{K.cy}</v0><kud>-0</kud><kdu>0</kdu></model>"
        "</camera></root>"
    )
    (folder / "chessboard-data.txt").write_text(f"Chessboard\n{INNER[0]} x {INNER[1]}\nsquare size: {SQUARE_M} m\n")
    return folder


@pytest.mark.slow
def test_a_visp_folder_is_calibrated_on_its_board_beside_every_opencv_method(tmp_path, capsys):
    """Flange poses off by 0.3 mm and 0.03 degree a view (a good arm's absolute accuracy), ten
    noise-free board images: the hand-eye within 1 mm and 0.1 degree of the truth."""
    folder = _write_visp(tmp_path / "ur-eye-in-hand", pose_noise=(3e-4, math.radians(0.03)))
    out = tmp_path / "cal.json"
    argv = ["calibrate", str(folder), "--json", str(out), "--pose-sigma-mm", "0.3", "--pose-sigma-deg", "0.03"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "10 of 10 views with the board found" in printed and "OpenCV on the same views" in printed
    r = json.loads(out.read_text())
    dt, dr = pose_error(np.array(r["T_flange_camera"]), X_TRUE)
    assert dt < 1e-3 and math.degrees(dr) < 0.1
    assert r["format"] == "visp" and r["views"] == list(range(1, 11))
    assert set(r["opencv"]) == {"tsai", "park", "horaud", "andreff", "daniilidis", "shah", "li"}
    assert max(r["corner_rms_px"]) < 0.5


def test_a_visp_folder_missing_an_image_or_with_lens_distortion_is_refused_naming_the_file(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["calibrate", str(tmp_path / "empty"), "--json", str(tmp_path / "cal.json")]) == 1
    assert "neither a recording (no meta.json" in capsys.readouterr().err
    folder = _write_visp(tmp_path / "visp", n_views=3)
    (folder / "ur_image-2.png").unlink()
    assert main(["calibrate", str(folder), "--json", str(tmp_path / "cal.json")]) == 1
    assert "ur_image-2.png: missing or not an image" in capsys.readouterr().err
    folder = _write_visp(tmp_path / "distorted", n_views=3)
    xml = folder / "ur_camera.xml"
    xml.write_text(xml.read_text().replace("<kud>-0</kud>", "<kud>-0.12</kud>"))
    assert main(["calibrate", str(folder), "--json", str(tmp_path / "cal.json")]) == 1
    assert "lens distortion" in capsys.readouterr().err
    # options of the other kind of input: refused, not ignored
    argv = ["calibrate", str(tmp_path / "visp"), "--json", str(tmp_path / "cal.json"), "--no-joint-offsets"]
    assert main(argv) == 1
    assert (
        "is a ViSP folder (flange poses, no joint readings): --no-joint-offsets do not apply" in capsys.readouterr().err
    )
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "meta.json").write_text("{}")
    assert main(["calibrate", str(tmp_path / "rec"), "--json", str(tmp_path / "cal.json"), "--pose-sigma-mm", "1"]) == 1
    assert "is a recording (joint readings): --pose-sigma-mm do not apply" in capsys.readouterr().err
    assert not (tmp_path / "cal.json").exists()
