"""Real clouds (../shared/data/real): the PCL mug on its table, the mOSD cylindric objects."""

import numpy as np
import pytest

from perception.cloud_io import read_cloud
from perception.parse import parse_scene
from perception.parse_config import ParseConfig

PCL_TABLE_NORMAL = np.array([0.0162, -0.8376, -0.5461])  # PCL 1.13's SACMODEL_NORMAL_PLANE on this cloud


def _angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip(abs(float(np.dot(a, b))) / np.linalg.norm(a) / np.linalg.norm(b), 0, 1))))


@pytest.fixture(scope="module")
def mug_scene(shared_data):
    path = shared_data / "real" / "pcl" / "table_scene_mug_stereo_textured.pcd"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    cloud = read_cloud(path).without_depth_edges()  # as `activepick parse` reads it
    return parse_scene(cloud.points, viewpoint=cloud.viewpoint_position)


def test_mug_table_plane_and_upright_mug_cylinder(mug_scene):
    # the table is the plane with the most input points (voxel counts favour the far wall)
    vo = mug_scene.voxel_of_input
    plane_of_input = mug_scene.point_plane[vo[vo >= 0]]
    table = mug_scene.planes[int(np.argmax(np.bincount(plane_of_input[plane_of_input >= 0])))]
    assert _angle_deg(table.normal, PCL_TABLE_NORMAL) < 2.0
    # the mug: a cylinder standing on the table (axis along its normal, bottom on it)
    standing = [
        c
        for c in mug_scene.cylinders
        if _angle_deg(c.axis, table.normal) < 5.0
        and abs(abs(table.distance(c.center[None])[0]) - c.length_m / 2) < 0.03
    ]
    assert len(standing) == 1
    # and nothing else: what lies beyond the working range (objects 2 m away) is left out
    assert len(mug_scene.cylinders) == 1
    mug = standing[0]
    assert _angle_deg(mug.axis, table.normal) < 2.0
    # The 37-41 mm (PCL's fit, 38.8 mm, blends the outer wall with the inner one seen
    # through the opening, ~35 mm). Measured: 40.9 mm; 41.8 mm with the stereo silhouette's
    # pixels kept, which widen the fit (40.8-40.9 mm dropping 1-3 pixels of the edges).
    assert 0.037 <= mug.radius_m <= 0.041


def test_mosd_cylindric_objects_each_get_a_cylinder(shared_data):
    folder = shared_data / "real" / "mosd"
    files = sorted(folder.glob("*.pcd")) if folder.is_dir() else []
    if not files:
        pytest.skip(f"no mOSD clouds in {folder}")
    # household objects: pots and cans up to ~10 cm radius, beyond the pipe default of 8 cm
    cfg = ParseConfig(cylinders={"radius_max_m": 0.15, "pair_max_distance_m": 0.15})
    results = []
    for f in files:
        cloud = read_cloud(f).without_depth_edges()
        label = cloud.fields["label"].astype(np.int64).ravel() // 10
        sm = parse_scene(cloud.points, cfg, viewpoint=cloud.viewpoint_position)
        vo = sm.voxel_of_input
        cyl = np.where(vo >= 0, sm.point_cylinder[np.maximum(vo, 0)], -1)
        for obj in sorted(set(np.unique(label)) - {0}):
            mine = label == obj
            # precision of the best cylinder: share of its inliers on this object
            best = max(((cyl == c.id) & mine).sum() / max((cyl == c.id).sum(), 1) for c in sm.cylinders)
            results.append(best)
    results = np.array(results)
    assert len(results) == 15
    # measured: 0.98-1.0 on every object (test40's stacked pair included, cut apart where the
    # residuals of one cylinder over both step)
    assert (results >= 0.8).all(), results.round(2)
