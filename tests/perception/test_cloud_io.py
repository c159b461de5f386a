"""PCD (ascii, binary, binary_compressed with LZF) and PLY reading, organised clouds with NaNs."""

import re

import numpy as np
import pytest

from perception.cloud_io import lzf_decompress, read_cloud, write_pcd, write_ply
from perception.errors import CloudFileError


def _cloud(n=500, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, (n, 3)).astype(np.float32).astype(np.float64)
    pts[::7] = np.nan  # invalid pixels of an organised cloud
    return pts, rng.integers(0, 50, n).astype(np.uint32)


@pytest.mark.parametrize("data", ["ascii", "binary", "binary_compressed"])
def test_pcd_round_trip_keeps_nans_labels_and_organisation(tmp_path, data):
    pts, label = _cloud()
    path = tmp_path / f"c_{data}.pcd"
    write_pcd(path, pts, {"label": label}, data=data, width=25, height=20)
    cloud = read_cloud(path)
    assert cloud.points.shape == (500, 3) and (cloud.width, cloud.height) == (25, 20)
    np.testing.assert_array_equal(np.isnan(cloud.points), np.isnan(pts))
    np.testing.assert_allclose(cloud.points[cloud.finite], pts[~np.isnan(pts).any(axis=1)], atol=1e-6)
    np.testing.assert_array_equal(cloud.fields["label"].ravel(), label)


def test_lzf_back_references_including_overlapping_runs():
    # literal "abc", then a back reference of length 7 at distance 3 (overlapping: "abcabca"),
    # then a long reference (length >= 9, extra length byte) at distance 1
    stream = bytes([2]) + b"abc" + bytes([(5 << 5) | 0, 2]) + bytes([(7 << 5) | 0, 3, 0])
    out = lzf_decompress(stream, 3 + 7 + 12)
    assert out == b"abc" + b"abcabca" + b"a" * 12


def test_lzf_rejects_corrupt_streams():
    with pytest.raises(CloudFileError):
        lzf_decompress(bytes([(1 << 5) | 0, 10]), 5)  # reference before the start
    with pytest.raises(CloudFileError):
        lzf_decompress(bytes([5]) + b"ab", 6)  # truncated literal


def test_ply_binary_round_trip_with_normals(tmp_path):
    pts, _ = _cloud(200, 1)
    pts = pts[np.isfinite(pts).all(axis=1)]
    n = np.tile([0, 0, 1.0], (len(pts), 1))
    write_ply(tmp_path / "c.ply", pts, n)
    cloud = read_cloud(tmp_path / "c.ply")
    np.testing.assert_array_equal(cloud.points, pts)
    np.testing.assert_allclose(cloud.fields["normal_z"], 1.0)


def test_ascii_ply(tmp_path):
    (tmp_path / "a.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n1 2 3\n4 5 6\n"
    )
    np.testing.assert_array_equal(read_cloud(tmp_path / "a.ply").points, [[1, 2, 3], [4, 5, 6]])


def test_bad_files_raise_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_cloud(tmp_path / "missing.pcd")
    (tmp_path / "x.xyz").write_text("1 2 3\n")
    with pytest.raises(CloudFileError, match="extension"):
        read_cloud(tmp_path / "x.xyz")
    (tmp_path / "bad.pcd").write_text("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA lzma\n")
    with pytest.raises(CloudFileError, match="DATA"):
        read_cloud(tmp_path / "bad.pcd")
    fields = "".join(f"property float {c}\n" for c in "xyz")
    header = f"ply\nformat ascii 1.0\nelement vertex 3\n{fields}end_header\n"
    for name, body in (("word.ply", "1 2 3\na b c\n4 5 6\n"), ("short.ply", "1 2 3\n")):
        (tmp_path / name).write_text(header + body)
        with pytest.raises(CloudFileError, match=re.escape(f"{name}: malformed PLY data")):
            read_cloud(tmp_path / name)
    (tmp_path / "word.pcd").write_text(
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n"
        "DATA ascii\na b c\n"
    )
    with pytest.raises(CloudFileError, match=re.escape("word.pcd: malformed PCD data")):
        read_cloud(tmp_path / "word.pcd")


def test_pcl_mug_cloud_loads_like_open3d(shared_data):
    path = shared_data / "real" / "pcl" / "table_scene_mug_stereo_textured.pcd"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    cloud = read_cloud(path)
    assert cloud.points.shape == (307200, 3) and (cloud.width, cloud.height) == (640, 480)
    assert int(cloud.finite.sum()) == 209280  # the count PCL reports for this file
    import open3d as o3d

    ref = o3d.t.io.read_point_cloud(str(path), remove_nan_points=False).point.positions.numpy()
    np.testing.assert_array_equal(np.isnan(cloud.points), np.isnan(ref))
    np.testing.assert_allclose(cloud.points[cloud.finite], ref[cloud.finite], atol=1e-7)


def test_mosd_cloud_has_its_labels(shared_data):
    path = shared_data / "real" / "mosd" / "test31.pcd"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    cloud = read_cloud(path)
    labels = np.unique(cloud.fields["label"])
    assert labels[0] == 0 and (labels >= 20).any()
    assert np.isnan(cloud.points[cloud.fields["label"].ravel() == 0]).all()


def test_depth_edges_are_dropped_on_both_sides_of_a_silhouette_and_around_holes():
    from perception.cloud_io import Cloud

    h, w = 40, 50
    v, u = np.mgrid[0:h, 0:w]
    z = np.where((u >= 20) & (u < 30) & (v >= 10) & (v < 20), 0.8, 1.0)  # a square before a wall
    pts = np.stack([(u - 25) * z / 500, (v - 20) * z / 500, z], axis=-1).reshape(-1, 3)
    pts[(v * w + u).reshape(-1) == 35 * w + 10] = np.nan  # one invalid pixel
    label = np.arange(h * w)
    cloud = Cloud(pts, {"label": label}, w, h)

    kept = np.isfinite(cloud.without_depth_edges().points).all(axis=1).reshape(h, w)
    square_rim = np.zeros((h, w), bool)
    square_rim[9:21, 19:31] = True
    square_rim[11:19, 21:29] = False  # one pixel in and one out of the silhouette's border
    hole_ring = np.zeros((h, w), bool)
    hole_ring[34:37, 9:12] = True
    assert not kept[square_rim].any() and not kept[hole_ring].any()
    assert kept[~square_rim & ~hole_ring].all()  # the rest, the image's own border included
    assert cloud.without_depth_edges().fields["label"] is label  # rows stay aligned
    unorganised = Cloud(pts, {}, h * w, 1)
    # a 20 % jump is no edge at rel_jump 0.5: only the hole's ring goes
    loose = np.isfinite(cloud.without_depth_edges(rel_jump=0.5).points).all(axis=1).reshape(h, w)
    np.testing.assert_array_equal(loose, ~hole_ring)
    assert unorganised.without_depth_edges() is unorganised
    with pytest.raises(ValueError, match="rel_jump"):
        cloud.without_depth_edges(rel_jump=0.0)


def test_per_point_viewpoints_round_trip_through_ply_and_are_the_sensors(tmp_path):
    rng = np.random.default_rng(0)
    pts, vps = rng.normal(size=(50, 3)), np.repeat([[0.1, 0.2, 0.9], [0.3, -0.1, 0.8]], 25, axis=0)
    write_ply(tmp_path / "fused.ply", pts, viewpoints=vps)
    cloud = read_cloud(tmp_path / "fused.ply")
    np.testing.assert_array_equal(cloud.point_viewpoints, vps)
    np.testing.assert_array_equal(cloud.sensors, vps)
    write_ply(tmp_path / "plain.ply", pts)
    plain = read_cloud(tmp_path / "plain.ply")
    assert plain.point_viewpoints is None and np.array_equal(plain.sensors, np.zeros(3))  # a PLY's origin
