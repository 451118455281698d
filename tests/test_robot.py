"""Kinematics of the vendored G1 against MuJoCo (the oracle) and finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import random_qpos

import genhoi
from genhoi.robot import G1_JOINT_NAMES, ContactFrame


def _mujoco_poses(model, qpos):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return data


def test_joint_order_matches_mujoco(g1, g1_mujoco):
    names = [g1_mujoco.joint(i).name for i in range(1, g1_mujoco.njnt)]
    assert names == list(G1_JOINT_NAMES) == list(g1.joint_names)
    limits = np.array([g1_mujoco.jnt_range[i] for i in range(1, g1_mujoco.njnt)])
    np.testing.assert_allclose(g1.joint_limits, limits, atol=1e-5)  # the MJCF rounds ranges to 5 digits


def test_forward_kinematics_matches_mujoco(g1, g1_mujoco):
    rng = np.random.default_rng(7)
    bodies = {
        name: mujoco.mj_name2id(g1_mujoco, mujoco.mjtObj.mjOBJ_BODY, name)
        for name in g1.link_names
        if mujoco.mj_name2id(g1_mujoco, mujoco.mjtObj.mjOBJ_BODY, name) >= 0
    }
    assert len(bodies) >= 30
    indices = [g1.link_index(name) for name in bodies]
    batch = np.stack([random_qpos(g1, rng) for _ in range(200)])
    all_poses = g1.forward_kinematics(batch)
    assert all_poses.shape == (200, len(g1.link_names), 4, 4)
    for qpos, poses in zip(batch, all_poses):
        data = _mujoco_poses(g1_mujoco, qpos)
        for index, body in zip(indices, bodies.values()):
            np.testing.assert_allclose(poses[index, :3, 3], data.xpos[body], atol=1e-6)
            np.testing.assert_allclose(poses[index, :3, :3], data.xmat[body].reshape(3, 3), atol=1e-6)


def test_hand_poses_are_the_palm_contact_sites(g1, g1_mujoco):
    rng = np.random.default_rng(3)
    names = (g1.spec.left_hand.mjcf_site, g1.spec.right_hand.mjcf_site)
    assert names == ("left_palm_contact", "right_palm_contact")
    sites = [mujoco.mj_name2id(g1_mujoco, mujoco.mjtObj.mjOBJ_SITE, n) for n in names]
    for _ in range(50):
        qpos = random_qpos(g1, rng)
        data = _mujoco_poses(g1_mujoco, qpos)
        hands = g1.hand_poses(qpos)
        for hand, site in zip(hands, sites):
            np.testing.assert_allclose(hand[:3, 3], data.site_xpos[site], atol=1e-6)
            np.testing.assert_allclose(hand[:3, :3], data.site_xmat[site].reshape(3, 3), atol=1e-6)


def test_batch_hand_poses_equal_single(g1):
    rng = np.random.default_rng(5)
    batch = np.stack([random_qpos(g1, rng) for _ in range(80)])
    stacked = g1.hand_poses(batch)
    assert stacked.shape == (80, 2, 4, 4)
    for qpos, poses in zip(batch, stacked):
        np.testing.assert_array_equal(poses, g1.hand_poses(qpos))


def _log_so3(rotation):
    angle = np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1))
    if angle < 1e-12:
        return np.zeros(3)
    skew = (rotation - rotation.T) / (2 * np.sin(angle))
    return angle * np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


def test_hand_jacobian_matches_central_differences(g1):
    rng = np.random.default_rng(11)
    step = 1e-6
    for _ in range(20):
        qpos = random_qpos(g1, rng)
        # keep pitch moderate so the ZYX yaw is well defined
        roll, pitch = rng.uniform(-0.3, 0.3, size=2)
        yaw = rng.uniform(-np.pi, np.pi)
        qpos[3:7] = _quat_from_zyx(yaw, pitch, roll)
        state = g1.state_from_qpos(qpos)
        np.testing.assert_allclose(state[3], yaw, atol=1e-12)
        jacobian = g1.hand_jacobian(qpos)
        assert jacobian.shape == (2, 6, 19)
        numeric = np.zeros_like(jacobian)
        for k in range(19):
            delta = np.zeros(19)
            delta[k] = step
            plus = g1.hand_poses(g1.qpos_from_state(qpos, state + delta))
            minus = g1.hand_poses(g1.qpos_from_state(qpos, state - delta))
            numeric[:, :3, k] = (plus[:, :3, 3] - minus[:, :3, 3]) / (2 * step)
            for hand in range(2):
                numeric[hand, 3:, k] = _log_so3(plus[hand, :3, :3] @ minus[hand, :3, :3].T) / (2 * step)
        np.testing.assert_allclose(jacobian, numeric, atol=1e-6)


def test_left_arm_does_not_move_right_hand(g1):
    jacobian = g1.hand_jacobian(g1.default_qpos())
    np.testing.assert_array_equal(jacobian[1, :, 5:12], 0.0)
    np.testing.assert_array_equal(jacobian[0, :, 12:19], 0.0)


def test_state_round_trip_holds_other_coordinates(g1):
    rng = np.random.default_rng(2)
    qpos = random_qpos(g1, rng)
    qpos[3:7] = _quat_from_zyx(0.4, 0.1, -0.2)
    state = g1.state_from_qpos(qpos)
    np.testing.assert_allclose(g1.qpos_from_state(qpos, state), qpos, atol=1e-12)
    moved = state.copy()
    moved[3] += 0.3
    rebuilt = g1.qpos_from_state(qpos, moved)
    legs = list(range(7, 7 + 14))
    np.testing.assert_array_equal(rebuilt[legs], qpos[legs])
    np.testing.assert_allclose(g1.state_from_qpos(rebuilt)[3], 0.7, atol=1e-12)


def _quat_from_zyx(yaw, pitch, roll):
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


# -- bad input ---------------------------------------------------------------------------


def test_bad_qpos_raises_typed_errors(g1):
    with pytest.raises(genhoi.ShapeError, match="qpos"):
        g1.hand_poses(np.zeros(35))
    with pytest.raises(genhoi.ShapeError, match="qpos"):
        g1.forward_kinematics(np.zeros((4, 30)))
    bad = g1.default_qpos()
    bad[10] = np.nan
    with pytest.raises(genhoi.NonFiniteError, match="qpos"):
        g1.hand_poses(bad)
    with pytest.raises(ValueError):  # NonFiniteError is a ValueError too
        g1.hand_jacobian(bad)
    zero_quaternion = g1.default_qpos()
    zero_quaternion[3] = 0.0
    with pytest.raises(genhoi.InvalidInputError, match="quaternion"):
        g1.hand_poses(zero_quaternion)
    batch = np.stack([g1.default_qpos()] * 3)
    batch[2, 0] = np.inf
    with pytest.raises(genhoi.NonFiniteError, match=r"qpos\[2\]"):
        g1.hand_poses(batch)
    with pytest.raises(genhoi.ShapeError):
        g1.hand_poses("not an array")
    with pytest.raises(genhoi.UnknownNameError):
        g1.forward_kinematics(g1.default_qpos(), links=["no_such_link"])


def test_malformed_urdf_raises(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    frame = ContactFrame.at("a", (0, 0, 0))
    with pytest.raises(genhoi.UrdfError):
        genhoi.Robot.from_urdf(
            broken, joint_names=["j"], left_hand=frame, right_hand=frame,
            waist_pitch_joint="j", left_arm_joints=[], right_arm_joints=[],
        )  # fmt: skip
    cyclic = tmp_path / "two_roots.urdf"
    cyclic.write_text("<robot name='x'><link name='a'/><link name='b'/></robot>")
    with pytest.raises(genhoi.UrdfError, match="root"):
        genhoi.Robot.from_urdf(
            cyclic, joint_names=[], left_hand=frame, right_hand=frame,
            waist_pitch_joint="j", left_arm_joints=[], right_arm_joints=[],
        )  # fmt: skip
    with pytest.raises(genhoi.InvalidInputError, match="urdf_path"):
        genhoi.Robot.from_urdf(
            tmp_path / "missing.urdf", joint_names=[], left_hand=frame, right_hand=frame,
            waist_pitch_joint="j", left_arm_joints=[], right_arm_joints=[],
        )  # fmt: skip


TOY_URDF = """<robot name="toy">
  <link name="base"/><link name="torso"/><link name="l1"/><link name="l2"/><link name="r1"/>
  <joint name="waist" type="revolute"><parent link="base"/><child link="torso"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="ls" type="revolute"><parent link="torso"/><child link="l1"/>
    <origin xyz="0 0.2 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="le" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="rs" type="continuous"><parent link="torso"/><child link="r1"/>
    <origin xyz="0 -0.2 0" rpy="0 0 1.5707963267948966"/><axis xyz="1 0 0"/></joint>
</robot>"""


def test_other_humanoid_urdf_closed_form(tmp_path):
    """A planar toy arm whose hand position has a closed form."""
    path = tmp_path / "toy.urdf"
    path.write_text(TOY_URDF)
    robot = genhoi.Robot.from_urdf(
        path,
        joint_names=["waist", "ls", "le", "rs"],
        left_hand=ContactFrame.at("l2", (0.25, 0, 0)),
        right_hand=ContactFrame.at("r1", (0.1, 0, 0)),
        waist_pitch_joint="waist",
        left_arm_joints=["ls", "le"],
        right_arm_joints=["rs"],
    )
    assert robot.spec.root_link == "base"
    assert robot.state_len == 5 + 2 + 1
    assert np.isinf(robot.joint_limits[3]).all()
    qpos = np.array([0.1, -0.2, 0.0, 1, 0, 0, 0, 0.0, 0.3, 0.4, 0.0])
    left, right = robot.hand_poses(qpos)
    # rotations about +y by angle a map x̂ to (cos a, 0, -sin a)
    a1, a2 = 0.3, 0.7
    expected = np.array([0.1, -0.2 + 0.2, 0.5]) + 0.3 * np.array([np.cos(a1), 0, -np.sin(a1)])
    expected += 0.25 * np.array([np.cos(a2), 0, -np.sin(a2)])
    np.testing.assert_allclose(left[:3, 3], expected, atol=1e-12)
    # right link yawed by 90°: its x axis is world +y
    np.testing.assert_allclose(right[:3, 3], [0.1, -0.2 - 0.2 + 0.1, 0.5], atol=1e-12)


def test_fortran_ordered_and_strided_qpos_read_correctly(g1):
    rng = np.random.default_rng(9)
    batch = np.stack([random_qpos(g1, rng) for _ in range(5)])
    expected = g1.hand_poses(batch)
    np.testing.assert_array_equal(g1._core.hand_poses(np.asfortranarray(batch)), expected)
    wide = np.zeros((5, 72))
    wide[:, ::2] = batch
    np.testing.assert_array_equal(g1._core.hand_poses(wide[:, ::2]), expected)
