"""The ``carry`` demonstration (issue 14): pick the object up, walk with it to a target pose, put it down there and
step back.

Built from two :func:`~genhoi.sim.demonstration.demonstrate` runs with the same seed (the same timing offsets, lift
height and, the object being the same, the same grasp relative to it):

1. **pick-up**: the first run (object at its scene pose) up to the end of its lift, held ``HOLD_S``;
2. **carry**: a walk (:func:`~genhoi.sim.gait.plan_gait`) from the pick-up stance to the stance of the second run,
   whose object rests at the target pose: the pelvis follows the planned root path at the lifted posture's height,
   the legs come from the core's IK on the planned soles, the waist and arms blend from the pick-up's lifted posture
   to the put-down's (both hold the object the same way relative to the palms); the object moves rigidly with the
   left palm;
3. **put-down**: the second run's reach, squat, contact and lift **played backwards** (from its lift end back to its
   reach start): the object is lowered onto the floor at the target pose, the palms let go along their contact
   normals and the arms return to the walking pose while the robot stands up;
4. **step back**: ``STEP_BACK_M`` straight back, feet re-planted.

Times in s, lengths in m, angles in rad unless named ``_deg``; root quaternions wxyz.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import InvalidInputError
from ..optimize import solve_ik
from ..robot import Robot
from ..rotations import euler_zyx_of_quat, quat_from_euler_zyx, wrap_angle
from ..trajectory import Trajectory
from .demonstration import Demonstration, Pickup, _unlock_knees, demonstrate
from .gait import GaitParameters, blend, plan_gait
from .posture import ARM_JOINTS, LEG_JOINTS, SOLE_LINKS, WAIST_JOINTS, sole_target, sole_targets

#: hold after the pick-up's lift and before the walk (s)
HOLD_S = 0.4
#: pause after the put-down before stepping back (s)
RELEASE_PAUSE_S = 0.3
#: how far the robot steps back after the put-down (m), and the time for it (s)
STEP_BACK_M = 0.3
STEP_BACK_S = 1.4
#: the default carry: this far from the object's start, to the robot's left, the object turned with it (m, deg)
DEFAULT_CARRY_DISTANCE = 1.5
DEFAULT_CARRY_TURN_DEG = 90.0


@dataclass(frozen=True)
class CarryTarget:
    """Where the object is carried to: its centroid at world ``x``, ``y`` (m) on the floor it started on, turned to
    heading ``yaw_deg`` (deg, about world +z; the object's start orientation has heading 0)."""

    x: float
    y: float
    yaw_deg: float

    def __post_init__(self) -> None:
        if not all(np.isfinite(v) for v in (self.x, self.y, self.yaw_deg)):
            raise InvalidInputError(f"carry_to: X Y YAW must be finite, got {self.x}, {self.y}, {self.yaw_deg}")

    @staticmethod
    def default_for(object_pose: np.ndarray) -> CarryTarget:
        """``DEFAULT_CARRY_DISTANCE`` to the left (+y) of the object's start, turned ``DEFAULT_CARRY_TURN_DEG``."""
        pose = np.asarray(object_pose, dtype=float)
        start_yaw = float(np.degrees(np.arctan2(pose[1, 0], pose[0, 0])))
        return CarryTarget(float(pose[0, 3]), float(pose[1, 3] + DEFAULT_CARRY_DISTANCE),
                           start_yaw + DEFAULT_CARRY_TURN_DEG)  # fmt: skip

    def pose(self, object_pose: np.ndarray) -> np.ndarray:
        """``(4, 4)`` world target pose of an object whose start pose is ``object_pose``: upright, the centroid at
        the same height, turned about z to ``yaw_deg`` (deg)."""
        pose = np.array(object_pose, dtype=float, copy=True)
        start_yaw = np.arctan2(pose[1, 0], pose[0, 0])
        turn = np.radians(self.yaw_deg) - start_yaw
        c, s = np.cos(turn), np.sin(turn)
        pose[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ pose[:3, :3]
        pose[:2, 3] = (self.x, self.y)
        return pose


@dataclass
class CarryDemonstration:
    """The synthesized carry (no pixels).

    Attributes:
        demonstration: the whole motion as a :class:`Demonstration` (its ``contact_frame``/``contact_points``/
            ``grasp``/``timing`` are the pick-up's: the key frame of the pipeline is the first contact).
        target_pose: ``(4, 4)`` world pose the object is put down at.
        carry_start_frame: first frame of the walk with the object.
        put_contact_frame: the frame the object touches down at the target (its lowest point on the floor).
        release_frame: the first frame after the palms have left it.
    """

    demonstration: Demonstration
    target_pose: np.ndarray
    carry_start_frame: int
    put_contact_frame: int
    release_frame: int

    @property
    def fps(self) -> float:
        return self.demonstration.fps


def demonstrate_carry(
    scene,
    target: CarryTarget | None = None,
    duration_s: float = 5.0,
    fps: float = 30.0,
    seed: int = 0,
    robot: Robot | None = None,
    model: mujoco.MjModel | None = None,
    gait_parameters: GaitParameters = GaitParameters(),
) -> CarryDemonstration:
    """Synthesizes the carry for ``scene`` (see the module docstring): ``duration_s`` (s) is the pick-up part's
    video length (as for :func:`demonstrate`); the whole motion is longer (walk, put-down, step back)."""
    from ..scene import Scene

    robot = robot or Robot(scene.robot)
    target = target or CarryTarget.default_for(scene.object_pose)
    target_pose = target.pose(scene.object_pose)
    pick = demonstrate(scene, duration_s, fps, seed, robot, model=model, pickup=Pickup.FROM_FLOOR)
    put_scene = Scene(scene.object, target_pose, scene.camera, scene.robot, scene.robot_qpos)
    put = demonstrate(put_scene, duration_s, fps, seed, robot, pickup=Pickup.FROM_FLOOR)
    if put.hand_errors.max() > 0.02:
        raise InvalidInputError(f"carry_to: the robot cannot reach the object at {target} (palms "
                                f"{put.hand_errors.max():.3f} m off)")  # fmt: skip

    frame_of = lambda t: int(round(t * fps))  # noqa: E731
    pick_end = min(frame_of(pick.timing.lift_end + HOLD_S), len(pick.trajectory) - 1)
    put_lifted = min(frame_of(put.timing.lift_end), len(put.trajectory) - 1)
    put_reach = frame_of(put.timing.walk_end)  # both feet planted at the put-down stance
    lifted_a, lifted_b = pick.trajectory.qpos[pick_end], put.trajectory.qpos[put_lifted]
    lifted_object_a, lifted_object_b = pick.object_poses[pick_end], put.object_poses[put_lifted]
    # stand up straight with the object before the walk (and bend down again at the put-down stance)
    qpos_a, object_a = _upright_hold(robot, lifted_a, lifted_object_a)
    qpos_b, object_b = _upright_hold(robot, lifted_b, lifted_object_b)
    stand_up, stand_up_objects = _posture_blend(robot, lifted_a, lifted_object_a, qpos_a, object_a, fps)
    sit_down, sit_down_objects = _posture_blend(robot, qpos_b, object_b, lifted_b, lifted_object_b, fps)

    # -- carry walk ---------------------------------------------------------------------------------------------
    planar = lambda q: np.array([q[0], q[1], euler_zyx_of_quat(q[3:7])[0]])  # noqa: E731
    start, goal = planar(qpos_a), planar(qpos_b)
    feet_a = _planar_soles(robot, qpos_a)
    feet_b = _planar_soles(robot, qpos_b)
    distance = float(np.linalg.norm(goal[:2] - start[:2]))
    turn = abs(float(wrap_angle(goal[2] - start[2])))
    walk_s = 1.2 + distance / 0.45 + turn / 0.9
    gait = plan_gait(start, goal, 0.0, walk_s, gait_parameters, feet_a, feet_b)
    soles_height = float(np.mean(robot.forward_kinematics(qpos_a, list(SOLE_LINKS))[:, 2, 3]))
    left_a = robot.hand_poses(qpos_a)[0]
    left_b = robot.hand_poses(qpos_b)[0]
    palm_object_a = np.linalg.inv(left_a) @ object_a
    palm_object_b = np.linalg.inv(left_b) @ object_b
    euler_a, euler_b = euler_zyx_of_quat(qpos_a[3:7]), euler_zyx_of_quat(qpos_b[3:7])
    leg_columns = np.array([7 + robot.joint_names.index(j) for j in LEG_JOINTS])
    upper = np.setdiff1d(np.arange(7, len(qpos_a)), leg_columns)
    knee_columns = [7 + robot.joint_names.index(f"{side}_knee_joint") for side in ("left", "right")]
    frames = int(np.ceil(walk_s * fps)) + 1
    walk_qpos = np.zeros((frames, len(qpos_a)))
    walk_objects = np.zeros((frames, 4, 4))
    walk_planted = np.ones((frames, 2), dtype=bool)
    previous = qpos_a.copy()
    for index in range(frames):
        t = index / fps
        w = float(blend(t, 0.0, walk_s))
        root = gait.root_planar(t)
        sway = gait.support_shift(t)
        qpos = previous.copy()
        qpos[:2] = root[:2] + sway * np.array([-np.sin(root[2]), np.cos(root[2])])
        qpos[2] = (1 - w) * qpos_a[2] + w * qpos_b[2]
        pitch = (1 - w) * euler_a[1] + w * euler_b[1]
        roll = (1 - w) * euler_a[2] + w * euler_b[2]
        qpos[3:7] = quat_from_euler_zyx(root[2], pitch, roll)
        qpos[upper] = (1 - w) * qpos_a[upper] + w * qpos_b[upper]
        _unlock_knees(qpos, knee_columns)
        targets, walk_planted[index] = sole_targets(gait, t, soles_height)
        qpos = solve_ik(robot, qpos, targets, LEG_JOINTS, max_iterations=20).qpos
        left = robot.hand_poses(qpos)[0]
        walk_objects[index] = _blend_poses(left @ palm_object_a, left @ palm_object_b, w)
        walk_qpos[index] = qpos
        previous = qpos

    # -- put-down (the second run backwards) and step back -------------------------------------------------------
    put_frames = np.arange(put_lifted, put_reach - 1, -1)
    put_qpos = put.trajectory.qpos[put_frames]
    put_objects = put.object_poses[put_frames]
    put_planted = put.planted[put_frames]
    stand = put.trajectory.qpos[put_reach]
    pause = np.repeat(stand[None], int(round(RELEASE_PAUSE_S * fps)), axis=0)
    walking = pick.trajectory.qpos[max(0, frame_of(pick.timing.reach_start) - 1)]  # arms of the walk
    back_qpos, back_planted = _step_back(robot, stand, walking, gait_parameters, fps, soles_height)
    qpos_all = np.concatenate([pick.trajectory.qpos[: pick_end + 1], stand_up[1:], walk_qpos[1:], sit_down[1:],
                               put_qpos[1:], pause, back_qpos])  # fmt: skip
    tail = len(pause) + len(back_qpos)
    resting = np.repeat(target_pose[None], tail, axis=0)
    objects_all = np.concatenate([pick.object_poses[: pick_end + 1], stand_up_objects[1:], walk_objects[1:],
                                  sit_down_objects[1:], put_objects[1:], resting])  # fmt: skip
    still = lambda n: np.ones((n, 2), dtype=bool)  # noqa: E731
    planted_all = np.concatenate([pick.planted[: pick_end + 1], still(len(stand_up) - 1), walk_planted[1:],
                                  still(len(sit_down) - 1), put_planted[1:], still(len(pause)),
                                  back_planted])  # fmt: skip
    carry_start = pick_end + len(stand_up) - 1
    put_start = carry_start + frames - 1 + len(sit_down) - 1
    # reversed, the put-down run's lift start is the touch-down and its contact frame the release
    put_contact = put_start + (put_lifted - frame_of(put.timing.lift_start))
    release = put_start + (put_lifted - put.contact_frame) + 1
    demonstration = Demonstration(
        trajectory=Trajectory(qpos_all, fps, robot.joint_names),
        object_poses=objects_all,
        contact_frame=pick.contact_frame,
        contact_points=pick.contact_points,
        grasp=pick.grasp,
        gait=pick.gait,
        planted=planted_all,
        timing=pick.timing,
        lift_height=pick.lift_height,
        seed=int(seed),
        hand_errors=pick.hand_errors,
    )
    return CarryDemonstration(demonstration, target_pose, carry_start, put_contact, release)


#: the upright carrying posture: pelvis height (m) and pitch (rad); the object's centroid this far ahead of the
#: pelvis and this high above it (m)
CARRY_PELVIS_HEIGHT = 0.72
CARRY_PELVIS_PITCH = 0.05
CARRY_OBJECT_AHEAD = 0.34
CARRY_OBJECT_RISE = 0.05
#: the stand-up with the object before the walk (and the bend down after it) takes this long (s)
STAND_UP_S = 1.2


def _upright_hold(robot: Robot, lifted: np.ndarray, lifted_object: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The upright posture holding the object in front of the torso, feet where they are in ``lifted (36,)``:
    the pelvis at ``CARRY_PELVIS_HEIGHT``, pitched ``CARRY_PELVIS_PITCH``, the waist straight, the object (its
    ``lifted_object (4, 4)`` pose turned with the pelvis' heading) ``CARRY_OBJECT_AHEAD`` ahead of the pelvis and
    ``CARRY_OBJECT_RISE`` above it, the palms where they held it (core IK: arms and legs); returns the posture and
    the object pose."""
    from .posture import ARM_JOINTS, palm_target

    yaw = float(euler_zyx_of_quat(lifted[3:7])[0])
    forward = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    qpos = lifted.copy()
    qpos[3:7] = quat_from_euler_zyx(yaw, CARRY_PELVIS_PITCH, 0.0)
    qpos[2] = CARRY_PELVIS_HEIGHT
    waist = [7 + robot.joint_names.index(j) for j in WAIST_JOINTS]
    qpos[waist] = 0.0
    feet = robot.forward_kinematics(lifted, list(SOLE_LINKS))
    centre = feet[:, :2, 3].mean(axis=0)
    qpos[:2] = centre - 0.02 * forward[:2]
    held = np.array(lifted_object, dtype=float, copy=True)
    held[:3, 3] = [*(qpos[:2] + CARRY_OBJECT_AHEAD * forward[:2]), qpos[2] + CARRY_OBJECT_RISE]
    palms = robot.hand_poses(lifted)
    moved = held @ np.linalg.inv(lifted_object)
    targets = [
        palm_target(robot, hand, (moved @ palms[hand])[:3, 3], (moved @ palms[hand])[:3, :3]) for hand in range(2)
    ]
    for foot in range(2):
        planar = [feet[foot, 0, 3], feet[foot, 1, 3], np.arctan2(feet[foot, 1, 0], feet[foot, 0, 0])]
        targets.append(sole_target(SOLE_LINKS[foot], np.array(planar), 0.0, float(feet[foot, 2, 3])))
    arms = [7 + robot.joint_names.index(j) for j in ARM_JOINTS]
    qpos[arms] = 0.0
    qpos[[7 + robot.joint_names.index(f"{side}_elbow_joint") for side in ("left", "right")]] = 1.0
    solved = solve_ik(robot, qpos, targets, (*ARM_JOINTS, *LEG_JOINTS), regularization=1e-4, reference=qpos,
                      max_iterations=80).qpos  # fmt: skip
    return np.asarray(solved), held


def _posture_blend(
    robot: Robot,
    qpos_from: np.ndarray,
    object_from: np.ndarray,
    qpos_to: np.ndarray,
    object_to: np.ndarray,
    fps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``STAND_UP_S`` of frames from ``qpos_from`` to ``qpos_to`` (minimum jerk in the generalised coordinates,
    the feet planted: the same in both), the object rigid with the left palm (blended between the two grasps)."""
    count = int(round(STAND_UP_S * fps)) + 1
    euler_from, euler_to = euler_zyx_of_quat(qpos_from[3:7]), euler_zyx_of_quat(qpos_to[3:7])
    left_from, left_to = robot.hand_poses(qpos_from)[0], robot.hand_poses(qpos_to)[0]
    grip_from, grip_to = np.linalg.inv(left_from) @ object_from, np.linalg.inv(left_to) @ object_to
    qpos_all = np.zeros((count, len(qpos_from)))
    objects = np.zeros((count, 4, 4))
    for index in range(count):
        w = float(blend(index / fps, 0.0, STAND_UP_S))
        qpos = (1 - w) * qpos_from + w * qpos_to
        euler = (1 - w) * np.asarray(euler_from) + w * np.asarray(euler_to)
        qpos[3:7] = quat_from_euler_zyx(*euler)
        left = robot.hand_poses(qpos)[0]
        objects[index] = _blend_poses(left @ grip_from, left @ grip_to, w)
        qpos_all[index] = qpos
    return qpos_all, objects


def _planar_soles(robot: Robot, qpos: np.ndarray) -> np.ndarray:
    soles = robot.forward_kinematics(qpos, list(SOLE_LINKS))
    return np.array([[s[0, 3], s[1, 3], np.arctan2(s[1, 0], s[0, 0])] for s in soles])


def _blend_poses(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    from .posture import lerp_rotation

    out = np.eye(4)
    out[:3, :3] = lerp_rotation(a[:3, :3], b[:3, :3], w)
    out[:3, 3] = (1 - w) * a[:3, 3] + w * b[:3, 3]
    return out


def _step_back(
    robot: Robot, stand: np.ndarray, walking: np.ndarray, parameters: GaitParameters, fps: float, floor: float
) -> tuple[np.ndarray, np.ndarray]:
    """Frames of the robot stepping ``STEP_BACK_M`` straight back from ``stand`` — the left foot, then the right,
    each on a ``parameters.swing_height`` arc in the first and second half of ``STEP_BACK_S``, the pelvis moving
    back meanwhile — its waist and arms blending to those of ``walking``, then holding; ``(N, 36)`` and the
    ``(N, 2)`` planted flags."""
    yaw = float(euler_zyx_of_quat(stand[3:7])[0])
    back = -STEP_BACK_M * np.array([np.cos(yaw), np.sin(yaw)])
    feet = _planar_soles(robot, stand)
    half = STEP_BACK_S / 2
    count = int(round((STEP_BACK_S + 0.5) * fps))
    qpos_all = np.zeros((count, len(stand)))
    planted = np.ones((count, 2), dtype=bool)
    previous = stand.copy()
    upper = [7 + robot.joint_names.index(j) for j in (*WAIST_JOINTS, *ARM_JOINTS)]
    knee_columns = [7 + robot.joint_names.index(f"{side}_knee_joint") for side in ("left", "right")]
    for index in range(count):
        t = (index + 1) / fps
        w = float(blend(t, 0.0, STEP_BACK_S))
        qpos = previous.copy()
        qpos[:2] = stand[:2] + w * back
        qpos[2] = (1 - w) * stand[2] + w * walking[2]
        qpos[upper] = (1 - w) * stand[upper] + w * walking[upper]
        _unlock_knees(qpos, knee_columns)
        targets = []
        for foot in range(2):
            u = float(blend(t, foot * half + 0.05, (foot + 1) * half - 0.05))
            pose = feet[foot].copy()
            pose[:2] += u * back
            lift = parameters.swing_height * np.sin(np.pi * u)
            planted[index, foot] = u <= 0.0 or u >= 1.0
            targets.append(sole_target(SOLE_LINKS[foot], pose, lift, floor))
        qpos = solve_ik(robot, qpos, targets, LEG_JOINTS, max_iterations=20).qpos
        qpos_all[index] = qpos
        previous = qpos
    return qpos_all, planted


__all__ = ["CarryTarget", "CarryDemonstration", "demonstrate_carry", "DEFAULT_CARRY_DISTANCE"]
