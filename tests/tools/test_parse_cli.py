"""`activepick parse`: a cloud file in, the documented JSON (and a picture) out."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "perception"))
from parse_synth import view_cylinder, view_plane

from perception.cloud_io import write_pcd
from tools.cli import main


@pytest.fixture()
def scene_pcd(tmp_path):
    rng = np.random.default_rng(0)
    pts = np.vstack(
        [
            view_plane([0, 0, -1.0], 0.8, 0.3, 0.001, rng),
            # a T of the default template's size (r 2 cm, run 20 cm, branch 8 cm beyond the run)
            view_cylinder([0.0, 0.0, 0.78], [1.0, 0, 0], 0.02, 0.2, 0.001, rng)[0],
            view_cylinder([0.0, 0.06, 0.78], [0, 1.0, 0], 0.02, 0.08, 0.001, rng)[0],
        ]
    )
    pts = np.vstack([pts, np.full((50, 3), np.nan)])
    path = tmp_path / "scene.pcd"
    write_pcd(path, pts, data="binary_compressed")
    return path


def test_parse_writes_the_schema_and_a_picture(tmp_path, scene_pcd, monkeypatch):
    monkeypatch.setenv("ACTIVEPICK_CACHE", str(tmp_path / "cache"))
    out, png = tmp_path / "out.json", tmp_path / "out.png"
    assert main(["parse", str(scene_pcd), "--json", str(out), "--png", str(png), "--template", "tee"]) == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"planes", "cylinders", "objects", "detections", "timings_s"}
    assert len(doc["planes"]) >= 1 and len(doc["cylinders"]) >= 2
    assert len(doc["detections"]) == 1 and doc["detections"][0]["completeness"] == 1.0
    for det in doc["detections"]:
        assert set(det) == {"template", "object", "pose", "score", "completeness", "matches"}
        assert np.asarray(det["pose"]).shape == (4, 4)
    assert png.stat().st_size > 10_000
    assert out.with_suffix(".config.yaml").is_file()  # the effective configuration beside the result
    assert list((tmp_path / "cache").glob("templates/tee-*.json"))  # the template was cached


def test_parse_rejects_bad_input_clearly(tmp_path, capsys):
    bad = tmp_path / "scene.txt"
    bad.write_text("1 2 3\n")
    assert main(["parse", str(bad), "--json", str(tmp_path / "o.json")]) == 1
    assert "INPUT must be" in capsys.readouterr().err
    cfg = tmp_path / "c.yaml"
    cfg.write_text("cylinders:\n  radius_min_m: -1\n")
    good = tmp_path / "g.pcd"
    write_pcd(good, np.random.default_rng(0).uniform(size=(100, 3)))
    assert main(["parse", str(good), "--json", str(tmp_path / "o.json"), "--config", str(cfg)]) == 1
    assert "radius_min_m" in capsys.readouterr().err
