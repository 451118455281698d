"""A minimal tracking test scene (until the scene module provides one): the vendored G1 MJCF,
a floor plane named ``floor``, a static box ``support`` and a free box body ``object``."""

from __future__ import annotations

import mujoco
import numpy as np

import genhoi

BOX_HALF_SIZE = np.array([0.13, 0.115, 0.21])  # 0.26 × 0.23 × 0.42 m
BOX_MASS = 2.0
SQUEEZE = 0.025  # hand targets this far inside the side faces (m)
GRIP_ABOVE_CENTER = 0.06  # grip above the centre of mass: the box hangs stably (m)
SUPPORT_TOP = 0.678
BOX_CENTER = np.array([0.40, 0.0, SUPPORT_TOP + BOX_HALF_SIZE[2]])


def build_scene(with_object: bool = True, object_friction: float = 1.0) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(genhoi.Robot.g1().mjcf_path))
    world = spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10, 10, 0.1])
    if with_object:
        support = world.add_body(name="support_body", pos=[BOX_CENTER[0] + 0.05, 0.0, SUPPORT_TOP / 2])
        support.add_geom(name="support", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.15, 0.15, SUPPORT_TOP / 2])
        body = world.add_body(name="object", pos=BOX_CENTER.tolist())
        body.add_freejoint(name="object_free")
        body.add_geom(
            name="object_geom",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=BOX_HALF_SIZE.tolist(),
            mass=BOX_MASS,
            friction=[object_friction, 0.02, 0.0001],
        )
    return spec.compile()


def solve_hands(robot: genhoi.Robot, qpos_seed: np.ndarray, targets: np.ndarray, iterations: int = 60) -> np.ndarray:
    """Damped-least-squares IK of both hand frames on the 14 arm joints of the reduced state:
    position ``targets (2, 3)`` (m, world) and the orientation of the all-zero arm pose."""
    rotation_target = robot.hand_poses(robot.default_qpos())[:, :3, :3]
    qpos = qpos_seed.copy()
    columns = np.arange(5, 19)  # arm joints in the reduced state
    for _ in range(iterations):
        poses = robot.hand_poses(qpos)
        jacobian = robot.hand_jacobian(qpos)
        errors, rows = [], []
        for side in range(2):
            errors.append(targets[side] - poses[side, :3, 3])
            delta = rotation_target[side] @ poses[side, :3, :3].T
            angle_axis = 0.5 * np.array(
                [delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]]
            )
            errors.append(0.3 * angle_axis)
            rows.append(jacobian[side, :3][:, columns])
            rows.append(0.3 * jacobian[side, 3:][:, columns])
        error = np.concatenate(errors)
        matrix = np.vstack(rows)
        step = matrix.T @ np.linalg.solve(matrix @ matrix.T + 1e-3 * np.eye(len(error)), error)
        state = robot.state_from_qpos(qpos)
        state[columns] += step
        qpos = robot.qpos_from_state(qpos, state)
        limits = robot.joint_limits
        qpos[7:] = np.clip(qpos[7:], limits[:, 0], limits[:, 1])
    return qpos


HAND_RADIUS = 0.05  # the MJCF hand collision capsule: palm site to hand surface (m)


def axis_robot(robot: genhoi.Robot) -> genhoi.Robot:
    """``robot`` with its hand frames on the hand capsules' axes (the MJCF ``*_palm`` sites), where
    this script's ``HAND_RADIUS`` arithmetic places them (the G1's own contact frames are on the
    palm surface, one radius further along the palm normal)."""
    spec = robot.spec
    left = genhoi.ContactFrame.at(spec.left_hand.link, (0.08, 0.0, 0.0), "left_palm")
    right = genhoi.ContactFrame.at(spec.right_hand.link, (0.08, 0.0, 0.0), "right_palm")
    return genhoi.Robot(spec.replace(left_hand=left, right_hand=right))


def squeeze_lift_trajectory(
    robot: genhoi.Robot,
    contact_points: np.ndarray,
    normals: np.ndarray,
    squeeze: float = SQUEEZE,
    lift: float = 0.10,
    release_at_s: float | None = None,
    fps: float = 30.0,
):
    """A scripted bimanual squeeze-and-lift at world ``contact_points (2, 3)`` [left, right] with
    outward surface ``normals (2, 3)``: palm sites 2 × hand radius out (0–0.5 s), move in to
    ``squeeze`` m inside the surface (0.5–1.5 s: the palm site sits one hand radius out of its
    contact point, minus the squeeze), lift by ``lift`` m (1.5–2.5 s), hold to 4 s. With
    ``release_at_s`` the hands open back out over 0.3 s from that time (a drop)."""
    normals = np.asarray(normals, dtype=float)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    up = np.array([0.0, 0.0, lift])
    keys = {
        "open": contact_points + 2 * HAND_RADIUS * normals,
        "squeeze": contact_points + (HAND_RADIUS - squeeze) * normals,
        "lifted": contact_points + (HAND_RADIUS - squeeze) * normals + up,
        "open_lifted": contact_points + 2 * HAND_RADIUS * normals + up,
    }
    seed = robot.default_qpos()
    axis = axis_robot(robot)
    poses = {name: solve_hands(axis, seed, targets) for name, targets in keys.items()}

    def smooth(a, b, s):
        s = np.clip(s, 0.0, 1.0)
        s = s * s * (3 - 2 * s)
        return a + (b - a) * s

    times = np.arange(int(4.0 * fps) + 1) / fps
    frames = []
    for t in times:
        if t < 1.5:
            q = smooth(poses["open"], poses["squeeze"], (t - 0.5) / 1.0)
        else:
            q = smooth(poses["squeeze"], poses["lifted"], (t - 1.5) / 1.0)
        if release_at_s is not None and t >= release_at_s:
            q = smooth(q, poses["open_lifted"], (t - release_at_s) / 0.3)
        frames.append(q)
    return genhoi.Trajectory(np.array(frames), fps=fps), poses


def grasp_trajectory(robot: genhoi.Robot, release_at_s: float | None = None, fps: float = 30.0):
    """:func:`squeeze_lift_trajectory` on the side faces of the test box, GRIP_ABOVE_CENTER above
    its centre."""
    height = BOX_CENTER[2] + GRIP_ABOVE_CENTER
    points = np.array([[BOX_CENTER[0], BOX_HALF_SIZE[1], height], [BOX_CENTER[0], -BOX_HALF_SIZE[1], height]])
    normals = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    return squeeze_lift_trajectory(robot, points, normals, release_at_s=release_at_s, fps=fps)


def squat_trajectory(robot: genhoi.Robot, drop: float = 0.2, seconds: float = 1.5, fps: float = 30.0):
    """Standing → squatting with the pelvis ``drop`` m lower, feet flat and fixed on the floor:
    each frame bends hip pitch −a, knee 2a, ankle pitch −a with ``a`` solved (bisection) so the
    ankle stays at its standing height, and shifts the root so it stays above the same spot."""
    from scipy.optimize import brentq

    base = robot.default_qpos()
    ankle = ["left_ankle_roll_link"]
    foot = robot.forward_kinematics(base, ankle)[0, :3, 3]

    def pose(depth: float, bend: float) -> np.ndarray:
        q = base.copy()
        q[2] -= depth
        for offset in (0, 6):
            q[7 + offset + 0], q[7 + offset + 3], q[7 + offset + 4] = -bend, 2 * bend, -bend
        return q

    frames = []
    for t in np.arange(int(seconds * fps) + 1) / fps:
        s = min(t / seconds, 1.0)
        depth = drop * s * s * (3 - 2 * s)
        bend = brentq(lambda a, d=depth: robot.forward_kinematics(pose(d, a), ankle)[0, 2, 3] - foot[2], 0.0, 1.5)
        q = pose(depth, bend)
        q[0] -= robot.forward_kinematics(q, ankle)[0, 0, 3] - foot[0]
        frames.append(q)
    return genhoi.Trajectory(np.array(frames), fps=fps)
