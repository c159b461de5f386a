"""Kinematics of the Cyton model: the facts' chain, Jacobians, batch FK and IK."""

import numpy as np
import pytest
from tolerances import pose_error

from robot import ConfigurationError, FrameNotFoundError


def test_zero_pose_matches_the_chain_in_the_facts(cyton):
    q0 = np.zeros(7)
    # Sum of the nominal joint origins of ../shared/facts/cyton.md (all rpy = 0 at zero).
    np.testing.assert_allclose(cyton.fk(q0, "flange")[:3, 3], [-0.002411, 0.008, 0.71891], atol=1e-6)
    np.testing.assert_allclose(cyton.fk(q0, "flange")[:3, :3], np.eye(3), atol=1e-12)
    tip = cyton.fk(q0, "fingertip")[:3, 3]
    assert tip[2] == pytest.approx(0.76, abs=0.005)  # "base to fingertip about 0.76 m"
    # the fingertip is 0.123 m beyond the wrist_roll origin
    assert tip[2] - cyton.fk(q0, "wrist_roll_link")[2, 3] == pytest.approx(0.123, abs=1e-6)


def test_joint_names_limits_and_servo_speeds(cyton):
    assert cyton.joint_names == (
        "shoulder_roll",
        "shoulder_pitch",
        "shoulder_yaw",
        "elbow_pitch",
        "elbow_yaw",
        "wrist_pitch",
        "wrist_roll",
    )
    np.testing.assert_allclose(cyton.upper, [2.618, 1.8326, 1.8326, 1.8326, 1.8326, 1.8326, 2.618])
    np.testing.assert_allclose(cyton.lower, -cyton.upper)
    rpm = np.array([63, 45, 63, 63, 55, 55, 55])  # MX-64, MX-106, MX-64, MX-64, MX-28 x3 no-load at 12 V
    np.testing.assert_allclose(cyton.velocity_limits, rpm * 2 * np.pi / 60, rtol=1e-4)


def test_mass_is_that_of_the_real_arm(cyton):
    mass = sum(inertia.mass for inertia in cyton.model.inertias)
    assert 1.8 < mass < 2.6  # "the whole arm weighs roughly 2 kg" (+ the Xtion's 0.17 kg)


@pytest.mark.parametrize("reference", ["world_aligned", "local"])
def test_jacobian_matches_finite_differences(cyton, reference):
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in cyton.random_q(rng, 20):
        J = cyton.jacobian(q, "tcp", reference)
        T = cyton.fk(q, "tcp")
        J_num = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = cyton.fk(q + dq, "tcp"), cyton.fk(q - dq, "tcp")
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            dR = Tp[:3, :3] @ Tm[:3, :3].T  # world-frame rotation increment
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2 / (2 * h)
            if reference == "local":
                v, w = T[:3, :3].T @ v, T[:3, :3].T @ w
            J_num[:, i] = np.r_[v, w]
        np.testing.assert_allclose(J, J_num, atol=1e-6)


def test_batch_fk_equals_single_fk(cyton):
    Q = cyton.random_q(np.random.default_rng(1), 200)
    for frame in ("tcp", "camera_optical", "elbow_pitch_link"):
        T_batch = cyton.fk_batch(Q, frame)
        T_single = np.array([cyton.fk(q, frame) for q in Q])
        np.testing.assert_allclose(T_batch, T_single, atol=1e-12)


def test_ik_reaches_99_percent_of_random_reachable_targets(cyton):
    rng = np.random.default_rng(42)
    Q = cyton.random_q(rng, 1000)
    ok = 0
    for k, q in enumerate(Q):
        T = cyton.fk(q, "tcp")
        res = cyton.ik(T, "tcp", seed=k)
        dp, dr = pose_error(cyton.fk(res.q, "tcp"), T)
        assert cyton.within_limits(res.q)
        ok += res.success and dp <= 1e-3 and np.degrees(dr) <= 0.1
    assert ok >= 990, f"IK reached {ok}/1000 targets within 1 mm and 0.1 deg"


def test_ik_reports_failure_for_an_unreachable_target(cyton):
    T = np.eye(4)
    T[:3, 3] = (1.5, 0, 0.3)  # twice the arm's reach
    res = cyton.ik(T, "tcp", max_restarts=3)
    assert not res.success and res.position_error_m > 0.5


def test_ik_is_deterministic_for_a_seed(cyton):
    T = cyton.fk(np.full(7, 0.4), "tcp")
    a = cyton.ik(T, q_seed=np.full(7, -1.0), seed=5)
    b = cyton.ik(T, q_seed=np.full(7, -1.0), seed=5)
    np.testing.assert_array_equal(a.q, b.q)


def test_bad_inputs_name_what_is_valid(cyton):
    with pytest.raises(FrameNotFoundError, match=r"no frame 'hand'.*tcp"):
        cyton.fk(np.zeros(7), "hand")
    with pytest.raises(ConfigurationError, match=r"shape \(7,\)"):
        cyton.fk(np.zeros(6))
    with pytest.raises(ConfigurationError, match="finite"):
        cyton.fk(np.full(7, np.nan))
    with pytest.raises(ConfigurationError, match=r"\(K, 7\)"):
        cyton.fk_batch(np.zeros(7))
    with pytest.raises(ConfigurationError, match="reference"):
        cyton.jacobian(np.zeros(7), reference="spatial")
