"""The Cyton URDF's collision geometry: clear of itself at zero, covering every link."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from robot import load_robot

ARM_LINKS = [
    "shoulder_roll_link",
    "shoulder_pitch_link",
    "shoulder_yaw_link",
    "elbow_pitch_link",
    "elbow_yaw_link",
    "wrist_pitch_link",
    "wrist_roll_link",
]
CHILD_ORIGIN = {  # the next joint origin in each link's frame (../shared/facts/cyton.md)
    "shoulder_roll_link": (0.0205, 0, 0.12435),
    "shoulder_pitch_link": (-0.0215, -0.0205, 0.1255),
    "shoulder_yaw_link": (0.018, 0.0206, 0.1158),
    "elbow_pitch_link": (-0.0171, -0.018, 0.09746),
    "elbow_yaw_link": (0.02626, 0.018, 0.0718),
    "wrist_pitch_link": (-0.026255, 0, 0.051425),
    "wrist_roll_link": (-0.002316, 0.0079, 0.079425),
}


def _world_geometry(robot, q):
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata, q)
    return {g.name: (g, gdata.oMg[k]) for k, g in enumerate(robot.collision_model.geometryObjects)}


def _inside_box(box: coal.Box, oMg: pin.SE3, p_world: np.ndarray) -> bool:
    p = oMg.actInv(p_world)
    return bool(np.all(np.abs(p) <= box.halfSide + 1e-9))


def test_no_self_collision_at_zero_between_non_adjacent_links():
    robot = load_robot("cyton")
    gm = robot.collision_model.copy()
    parents = robot.model.parents
    for i, a in enumerate(gm.geometryObjects):
        for j in range(i + 1, len(gm.geometryObjects)):
            b = gm.geometryObjects[j]
            ja, jb = a.parentJoint, b.parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue  # rigidly attached or sharing a joint: always touching by design
            gm.addCollisionPair(pin.CollisionPair(i, j))
    assert len(gm.collisionPairs) > 20
    gdata = pin.GeometryData(gm)
    pin.computeCollisions(robot.model, robot.model.createData(), gm, gdata, np.zeros(7), False)
    hits = [
        (gm.geometryObjects[p.first].name, gm.geometryObjects[p.second].name)
        for k, p in enumerate(gm.collisionPairs)
        if gdata.collisionResults[k].isCollision()
    ]
    assert not hits, hits


@pytest.mark.parametrize("link", ARM_LINKS)
def test_collision_box_covers_the_link_from_joint_to_joint(link):
    robot = load_robot("cyton")
    rng = np.random.default_rng(0)
    for q in [np.zeros(7), *robot.random_q(rng, 5)]:
        geoms = _world_geometry(robot, q)
        g, oMg = geoms[f"{link}_0"]
        T_base_link = robot.fk(q, link)
        for s in np.linspace(0.0, 1.0, 21):
            p_link = s * np.asarray(CHILD_ORIGIN[link])
            p_world = T_base_link[:3, :3] @ p_link + T_base_link[:3, 3]
            assert _inside_box(g.geometry, oMg, p_world), (link, s)
        # the section holds an MX servo (40 x 41 mm)
        assert sorted(2 * g.geometry.halfSide)[:2] >= [0.041 - 1e-9, 0.041]


def test_every_moving_part_has_collision_geometry():
    robot = load_robot("cyton")
    names = {g.name.rsplit("_", 1)[0] for g in robot.collision_model.geometryObjects}
    assert {
        *ARM_LINKS,
        "base_link",
        "gripper_base_link",
        "finger_left_link",
        "finger_right_link",
        "camera_link",
    } <= names


@pytest.mark.parametrize("opening", [0.0, 0.012, 0.030])
def test_fingers_open_to_the_commanded_width_around_the_tcp(opening):
    robot = load_robot("cyton", gripper_opening_m=opening)
    geoms = _world_geometry(robot, np.zeros(7))
    T_tcp = robot.fk(np.zeros(7), "tcp")
    inner = []
    for side in ("left", "right"):
        g, oMg = geoms[f"finger_{side}_link_0"]
        centre_tcp = np.linalg.inv(T_tcp) @ np.r_[oMg.translation, 1]
        inner.append(abs(centre_tcp[1]) - g.geometry.halfSide[1])
        # the tcp is level with the middle of the finger pads
        assert abs(centre_tcp[2]) < 1e-9
    np.testing.assert_allclose(inner, [opening / 2, opening / 2], atol=1e-9)


def test_camera_body_holds_the_optical_frame_and_looks_along_the_approach():
    robot = load_robot("cyton")
    geoms = _world_geometry(robot, np.zeros(7))
    g, oMg = geoms["camera_link_0"]
    T_cam = robot.fk(np.zeros(7), "camera_optical")
    behind = T_cam[:3, 3] - 0.01 * T_cam[:3, 2]
    assert _inside_box(g.geometry, oMg, behind)
    X = robot.T_flange_camera_nominal
    np.testing.assert_allclose(X[:3, 2], [0, 0, 1], atol=1e-12)  # optical z = flange z (the approach)
    assert 2 * max(g.geometry.halfSide) == pytest.approx(0.18)  # an Xtion is 18 cm wide
