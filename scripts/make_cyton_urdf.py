"""Writes robot/urdf/cyton_gamma_1500.urdf from the facts' joint chain (run: python scripts/make_cyton_urdf.py)."""

from pathlib import Path

import numpy as np

J = [  # name, xyz in parent, axis, limit, servo
    ("shoulder_roll", (0, 0, 0.05315), (0, 0, 1), 2.618, "MX-64"),
    ("shoulder_pitch", (0.0205, 0, 0.12435), (1, 0, 0), 1.8326, "MX-106"),
    ("shoulder_yaw", (-0.0215, -0.0205, 0.1255), (0, -1, 0), 1.8326, "MX-64"),
    ("elbow_pitch", (0.018, 0.0206, 0.1158), (1, 0, 0), 1.8326, "MX-64"),
    ("elbow_yaw", (-0.0171, -0.018, 0.09746), (0, -1, 0), 1.8326, "MX-28"),
    ("wrist_pitch", (0.02626, 0.018, 0.0718), (1, 0, 0), 1.8326, "MX-28"),
    ("wrist_roll", (-0.026255, 0, 0.051425), (0, 0, 1), 2.618, "MX-28"),
]
FLANGE = (-0.002316, 0.0079, 0.079425)
SERVO = {"MX-28": (2.5, 55), "MX-64": (6.0, 63), "MX-106": (8.4, 45)}  # N m, rpm at 12 V
MASS = [0.30, 0.30, 0.25, 0.22, 0.18, 0.12, 0.10]  # kg, links after each joint (estimated)
links = ["base_link"] + [j[0] + "_link" for j in J]
segs = [J[i + 1][1] if i + 1 < len(J) else FLANGE for i in range(len(J))]
W, D = 0.052, 0.048  # box cross-section covering an MX servo (40 x 41 mm) plus its bracket


def rpy_z_to(v):
    """rpy whose rotation maps +z onto unit vector v (URDF fixed-axis roll, pitch, yaw)."""
    v = np.asarray(v, float)
    v = v / np.linalg.norm(v)
    z = np.array([0, 0, 1.0])
    a = np.cross(z, v)
    s = np.linalg.norm(a)
    c = z @ v
    if s < 1e-12:
        R = np.eye(3)
    else:
        a = a / s
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        R = np.eye(3) + s * K + (1 - c) * K @ K
    pitch = -np.arcsin(R[2, 0])
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def f(x):
    return " ".join(f"{v:.6g}" if abs(v) > 1e-12 else "0" for v in x)


def box_inertia(m, sx, sy, sz):
    return m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12


def inertial(m, xyz, rpy, size):
    ixx, iyy, izz = box_inertia(m, *size)
    return (
        f'    <inertial>\n      <origin xyz="{f(xyz)}" rpy="{f(rpy)}"/>\n      <mass value="{m}"/>\n'
        f'      <inertia ixx="{ixx:.4g}" ixy="0" ixz="0" iyy="{iyy:.4g}" iyz="0" izz="{izz:.4g}"/>\n    </inertial>\n'
    )


def geom(kind, xyz, rpy, shape, name):
    return (
        f'    <{kind} name="{name}">\n      <origin xyz="{f(xyz)}" rpy="{f(rpy)}"/>\n'
        f"      <geometry>{shape}</geometry>\n    </{kind}>\n"
    )


def link(name, parts, m, mass_part):
    s = f'  <link name="{name}">\n'
    if m:
        s += inertial(m, *mass_part)
    for i, (xyz, rpy, shape) in enumerate(parts):
        s += geom("visual", xyz, rpy, shape, f"{name}_visual_{i}")
        s += geom("collision", xyz, rpy, shape, f"{name}_collision_{i}")
    return s + "  </link>\n"


out = [
    '<?xml version="1.0"?>\n<!--\n  Cyton Gamma 1500 (Robai), written for activepick from ../shared/facts/cyton.md.\n'
    "  Kinematics: the nominal chain (joint origins in the parent link frame, rpy = 0).\n"
    "  Velocity and effort limits: the Dynamixel MX servo on each joint at 12 V (no-load speed, stall torque).\n"
    "  Masses: estimated from the servos (the public URDFs hold dummies); about 2 kg for the arm.\n"
    "  Collision geometry: one box per link along the segment to the next joint (3 mm past each end),\n"
    "  52 x 48 mm in section (an MX servo, 40 x 41 mm, with its bracket), plus the base, gripper palm,\n"
    "  fingers and camera body.\n"
    "  Gripper: two parallel fingers on prismatic joints, the right one mimicking the left; the opening\n"
    '  between the finger pads is twice the joint value, 0 (closed) to 0.030 m (Robai\'s "open", 0.015).\n-->\n'
    '<robot name="cyton_gamma_1500">\n'
]
# base: a plate with the first servo, up to the shoulder_roll joint
out.append(
    link(
        "base_link",
        [((0, 0, 0.0265), (0, 0, 0), '<box size="0.13 0.13 0.053"/>')],
        0.35,
        ((0, 0, 0.0265), (0, 0, 0), (0.13, 0.13, 0.053)),
    )
)
parent = "base_link"
for i, (name, xyz, axis, lim, servo) in enumerate(J):
    seg = np.asarray(segs[i])
    L = np.linalg.norm(seg)
    mid = seg / 2
    rpy = rpy_z_to(seg)
    torque, rpm = SERVO[servo]
    out.append(
        f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n    <child link="{name}_link"/>\n'
        f'    <origin xyz="{f(xyz)}" rpy="0 0 0"/>\n    <axis xyz="{f(axis)}"/>\n'
        f'    <limit lower="{-lim}" upper="{lim}" velocity="{rpm * 2 * np.pi / 60:.4f}" effort="{torque}"/>\n'
        f"    <!-- {servo} -->\n  </joint>\n"
    )
    Lb = L + 0.006  # 3 mm past each joint origin: the servo horn and bracket around it
    out.append(link(f"{name}_link", [(mid, rpy, f'<box size="{W} {D} {Lb:.6g}"/>')], MASS[i], (mid, rpy, (W, D, Lb))))
    parent = f"{name}_link"
# flange, gripper, camera
out.append(
    f'  <joint name="flange_joint" type="fixed">\n    <parent link="wrist_roll_link"/>\n    <child link="flange"/>\n'
    f'    <origin xyz="{f(FLANGE)}" rpy="0 0 0"/>\n  </joint>\n  <link name="flange"/>\n'
)
G = 0.0887 - 0.079425  # gripper mount above the flange
TIP = 0.123 - 0.079425  # fingertip above the flange
PALM_H = 0.012
FL = TIP - G - PALM_H  # finger length
out.append(
    f'  <joint name="gripper_mount" type="fixed">\n    <parent link="flange"/>\n    <child link="gripper_base_link"/>\n'
    f'    <origin xyz="0 0 {G:.6g}" rpy="0 0 0"/>\n  </joint>\n'
)
out.append(
    link(
        "gripper_base_link",
        [((0, 0, PALM_H / 2), (0, 0, 0), f'<box size="0.03 0.066 {PALM_H}"/>')],
        0.08,
        ((0, 0, PALM_H / 2), (0, 0, 0), (0.03, 0.066, PALM_H)),
    )
)
FT = 0.006  # finger thickness
for side, sgn in (("left", 1), ("right", -1)):
    mimic = "" if side == "left" else '    <mimic joint="gripper_finger_left" multiplier="1" offset="0"/>\n'
    out.append(
        f'  <joint name="gripper_finger_{side}" type="prismatic">\n    <parent link="gripper_base_link"/>\n'
        f'    <child link="finger_{side}_link"/>\n    <origin xyz="0 0 {PALM_H}" rpy="0 0 0"/>\n'
        f'    <axis xyz="0 {sgn} 0"/>\n    <limit lower="0" upper="0.015" velocity="0.05" effort="10"/>\n'
        f"{mimic}  </joint>\n"
    )
    c = (0, sgn * FT / 2, FL / 2)
    out.append(
        link(
            f"finger_{side}_link",
            [(c, (0, 0, 0), f'<box size="0.014 {FT} {FL:.6g}"/>')],
            0.01,
            (c, (0, 0, 0), (0.014, FT, FL)),
        )
    )
for fname, z in (("tcp", TIP - FL / 2), ("fingertip", TIP)):
    out.append(
        f'  <joint name="{fname}_joint" type="fixed">\n    <parent link="flange"/>\n    <child link="{fname}"/>\n'
        f'    <origin xyz="0 0 {z:.6g}" rpy="0 0 0"/>\n  </joint>\n  <link name="{fname}"/>\n'
    )
# Xtion-sized camera body on the wrist beside the gripper, its front well behind the fingertips so that
# it clears a pipe the fingers straddle, looking along the flange z axis; optical frame x right
# (flange +y), y down (flange -x), z forward (flange +z).
# Its bottom sits 5 mm above the wrist-pitch servo's box, so wrist roll never swings it into the wrist.
CX, CZ = 0.05, -0.034  # front face 0.9 cm behind the flange: 5.3 cm of clearance behind the fingertips
out.append(
    f'  <joint name="camera_mount" type="fixed">\n    <parent link="flange"/>\n    <child link="camera_link"/>\n'
    f'    <origin xyz="{CX} 0 {CZ}" rpy="0 0 0"/>\n  </joint>\n'
)
out.append(
    link(
        "camera_link",
        [((0, 0, 0), (0, 0, 0), '<box size="0.035 0.18 0.05"/>')],
        0.17,
        ((0, 0, 0), (0, 0, 0), (0.035, 0.18, 0.05)),
    )
)
out.append(
    f'  <joint name="camera_optical_joint" type="fixed">\n    <parent link="camera_link"/>\n'
    f'    <child link="camera_optical"/>\n'
    f'    <origin xyz="0 0 0.025" rpy="0 0 {np.pi / 2:.10f}"/>\n  </joint>\n  <link name="camera_optical"/>\n'
)
out.append("</robot>\n")
(Path(__file__).resolve().parents[1] / "robot" / "urdf" / "cyton_gamma_1500.urdf").write_text("".join(out))
