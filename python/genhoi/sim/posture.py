"""Posture building blocks of the simulated demonstrator (:mod:`genhoi.sim.demonstration`): the joint groups
and tolerances, IK targets for soles and palms, the collision check of a posture against the object, and the
grasp-posture solve."""

from __future__ import annotations

from enum import Enum

import mujoco
import numpy as np

from ..objects import Approach
from ..optimize import IKTarget, solve_ik
from ..robot import G1_HAND_LINKS, Robot
from ..rotations import quat_from_euler_zyx
from .gait import GaitPlan
from .grasp_plan import GraspPlan, HandTarget

SOLE_LINKS = ("left_foot_contact_point", "right_foot_contact_point")
LEG_JOINTS = tuple(
    f"{side}_{joint}_joint"
    for side in ("left", "right")
    for joint in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
)
ARM_JOINTS = tuple(
    f"{side}_{joint}_joint"
    for side in ("left", "right")
    for joint in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
)
WAIST_JOINTS = ("waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint")
BODY_JOINTS = ARM_JOINTS + LEG_JOINTS
LIFT_DOFS = ("root_z", "root_pitch", *WAIST_JOINTS, *ARM_JOINTS, *LEG_JOINTS)
#: the hands' and the forearms' bodies, [left, right] (the G1's ``elbow_link`` carries the forearm capsule)
HAND_BODIES = G1_HAND_LINKS
FOREARM_BODIES = ("left_elbow_link", "right_elbow_link")
#: robot bodies left out of the posture's body collision check (the hands, and the forearms, checked separately)
TOUCHING_BODIES = HAND_BODIES + FOREARM_BODIES
#: How close (m) a forearm may come to the object and its stand. Only the palm touches, except for a palm
#: going under a surface (``Approach.BELOW``, the table): there the forearm is meant to carry it too.
FOREARM_MARGIN = 0.01
#: A forearm closer than ``FOREARM_MARGIN`` gets its elbow pulled out of the way (a soft IK target, like a person
#: who keeps the elbow out to reach around a backrest or under a seat edge): ``CLEAR_ELBOW_BACK`` behind the palm
#: (along the heading) and ``CLEAR_ELBOW_OUT`` out along the contact normal.
CLEAR_ELBOW_BACK = 0.22
CLEAR_ELBOW_OUT = 0.10
POSITION_TOLERANCE = 1e-3
#: root height and pitch (rad) range of the grasp and lift postures
ROOT_HEIGHT_BOUNDS = (0.36, 0.76)
ROOT_PITCH_BOUNDS = (-0.05, 0.95)
#: fraction of the way from the final feet's centre to the grasp posture's pelvis where the walk ends
PELVIS_LEAD = 0.5
#: How far outside the contact surface (m, along its normal) the palms pause before closing in. Wider than
#: the optimizer's inward bias (0.06 m), so that biased hands still approach from outside the object.
PREGRASP_CLEARANCE = 0.12


class CollisionCheck(Enum):
    """Whether the grasp posture search keeps the robot's body out of the object."""

    #: collision capsules other than the hands stay ≥ 1 cm from the object and stand (the forearms too, unless
    #: their palm goes under a surface)
    AVOID = "avoid"
    IGNORE = "ignore"


class PostureStyle(Enum):
    """The start guess (and regularisation reference) of the grasp posture solve: how a person
    gets the hands down to a low object."""

    SQUAT = "squat"  #: knees bent deep, pelvis low, a little lean
    STOOP = "stoop"  #: hinge at the hips, legs straighter, pelvis high and pitched forward


#: stance half-widths tried for the final footholds (m): the walking width, then knees outside the object
STANCE_HALF_WIDTHS = (None, 0.2)
#: Palms going **under** a surface (``Approach.BELOW``, the table): the pre-grasp is this far behind the contact
#: (m, along the heading) and ``UNDER_PREGRASP_DROP`` below it, reached by going down first (:func:`reach_point`),
#: so the palm slides in under the edge instead of hitting it (the hand's collision capsule has a 0.05 m radius
#: around the palm site) ...
UNDER_PREGRASP_BACK = 0.10
UNDER_PREGRASP_DROP = 0.07
#: ... and the forearm is kept horizontal under the surface: the elbow ``UNDER_ELBOW_BACK`` behind the palm and
#: ``UNDER_ELBOW_DROP`` below the surface (the forearm capsule has a 0.035 m radius; a soft IK target).
UNDER_ELBOW_BACK = 0.25
UNDER_ELBOW_DROP = 0.06
#: A palm hooked under an edge (``Approach.HOOK``, the chair's seat) presses up and in once it touches: its target
#: goes ``HOOK_PRESS`` m into the edge along the contact normal within ``HOOK_PRESS_TIME`` s and stays there through
#: the lift. A person pulls the hand up against the edge; the sim's position-controlled hand grips by the same small
#: interpenetration (cf. the optimizer's inward bias of 0.06 m), so that a couple of centimetres of root drift
#: outward do not slip it off the edge. The contact frame itself has the palm on the surface.
HOOK_PRESS = 0.02
HOOK_PRESS_TIME = 0.25
#: Stance clearances tried, nearest first (m behind the object's near extent; those below the object's
#: ``ObjectModel.min_stance_clearance`` are skipped).
STANCE_CLEARANCES = (0.10, 0.14, 0.18, 0.22, 0.27, 0.33, 0.40)


def joint_vector(robot: Robot, values: dict[str, float]) -> np.ndarray:
    joints = np.zeros(len(robot.joint_names))
    for name, value in values.items():
        joints[robot.joint_names.index(name)] = value
    return joints


def walking_arms(robot: Robot, swing: float) -> np.ndarray:
    """Arm joints of a relaxed walk; ``swing`` in [-1, 1] (+ = right foot ahead, left arm forward)."""
    amplitude = 0.22
    return joint_vector(
        robot,
        {
            "left_shoulder_pitch_joint": 0.2 - amplitude * swing,
            "right_shoulder_pitch_joint": 0.2 + amplitude * swing,
            "left_shoulder_roll_joint": 0.15,
            "right_shoulder_roll_joint": -0.15,
            "left_elbow_joint": 0.95,
            "right_elbow_joint": 0.95,
        },
    )


def sole_target(link: str, planar: np.ndarray, height: float, floor: float) -> IKTarget:
    """Sole frame at planar pose ``(x, y, yaw)`` lifted ``height`` m above the ``floor`` level."""
    c, s = np.cos(planar[2]), np.sin(planar[2])
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return IKTarget(link, np.eye(4), np.array([planar[0], planar[1], floor + height]), rotation, 1.0, 0.25)


def sole_targets(gait: GaitPlan, t: float, floor: float) -> tuple[list[IKTarget], np.ndarray]:
    """Both soles' targets [left, right] (:func:`sole_target`) on ``gait`` at time ``t`` (s) above the ``floor``
    level (m), and ``(2,)`` bool: whether each foot is planted then."""
    targets = []
    planted = np.zeros(2, dtype=bool)
    for foot in range(2):
        pose, lift, down = gait.foot_pose(foot, t)
        planted[foot] = down
        targets.append(sole_target(SOLE_LINKS[foot], pose, lift, floor))
    return targets, planted


def palm_target(robot: Robot, hand: int, position: np.ndarray, rotation: np.ndarray) -> IKTarget:
    """Palm contact frame (``robot.hand_poses``) of ``hand`` (0 left, 1 right) at a world pose."""
    frame = robot.spec.left_hand if hand == 0 else robot.spec.right_hand
    return IKTarget(frame.link, np.asarray(frame.link_from_frame), position, rotation, 1.0, 0.1)


class CollisionChecker:
    """Penetration of the robot's collision capsules into the object and its stand, measured with
    MuJoCo on the scene model: the body's capsules (all but hands and forearms) and, separately, the
    forearms of the hands in ``checked_forearms`` ([left, right])."""

    def __init__(
        self,
        scene,
        robot: Robot,
        model: mujoco.MjModel | None = None,
        checked_forearms: tuple[bool, bool] = (True, True),
    ):
        from ..scene import OBJECT_BODY, SUPPORT_BODY, build_model, set_object_pose, set_robot_qpos

        self._set_robot, self._set_object = set_robot_qpos, set_object_pose
        self.model = model if model is not None else build_model(scene)
        self.data = mujoco.MjData(self.model)
        self.robot = robot
        model = self.model
        body = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        root = body(robot.spec.root_link)
        touching = {body(name) for name in TOUCHING_BODIES}
        targets = {body(OBJECT_BODY), body(SUPPORT_BODY)} - {-1}
        forearms = [body(name) for name, checked in zip(FOREARM_BODIES, checked_forearms) if checked]
        robot_geoms, forearm_geoms, object_geoms = [], [], []
        for geom in range(model.ngeom):
            owner = int(model.geom_bodyid[geom])
            if model.geom_contype[geom] == 0 and model.geom_conaffinity[geom] == 0:
                continue
            if int(model.body_rootid[owner]) == root and owner not in touching:
                robot_geoms.append(geom)
            elif owner in forearms:
                forearm_geoms.append(geom)
            elif owner in targets:
                object_geoms.append(geom)
        self.pairs = [(a, b) for a in robot_geoms for b in object_geoms]
        self.forearm_pairs = [(a, b) for a in forearm_geoms for b in object_geoms]

    def _pose(self, qpos: np.ndarray, object_pose: np.ndarray) -> None:
        self._set_robot(self.model, self.data, qpos, self.robot.spec)
        self._set_object(self.model, self.data, object_pose)
        mujoco.mj_kinematics(self.model, self.data)

    def _sum(self, pairs: list[tuple[int, int]], margin: float) -> float:
        total = 0.0
        for a, b in pairs:
            distance = mujoco.mj_geomDistance(self.model, self.data, a, b, margin, None)
            if distance < margin:
                total += margin - distance
        return total

    def penetration(self, qpos: np.ndarray, object_pose: np.ndarray, margin: float = 0.01) -> float:
        """Sum over the body's and the checked forearms' geom pairs of how much closer than ``margin``
        (m; ``FOREARM_MARGIN`` for the forearms) they are (0 = clear)."""
        self._pose(qpos, object_pose)
        return self._sum(self.pairs, margin) + self._sum(self.forearm_pairs, FOREARM_MARGIN)

    def forearm_penetration(self, qpos: np.ndarray, object_pose: np.ndarray) -> float:
        """The checked forearms' part of :meth:`penetration` (m)."""
        self._pose(qpos, object_pose)
        return self._sum(self.forearm_pairs, FOREARM_MARGIN)


def grasp_posture(
    robot: Robot,
    grasp: GraspPlan,
    feet: np.ndarray,
    floor: float,
    start_qpos: np.ndarray,
    checker: CollisionChecker | None,
    object_pose: np.ndarray,
    style: PostureStyle = PostureStyle.SQUAT,
) -> tuple[np.ndarray, float, float]:
    """Solves the contact posture: palms on the contacts, soles on ``feet`` (planar, [left,
    right]), starting from (and regularised toward) a ``style`` posture; returns ``(qpos, hand
    error m, collision-clearance violation m)``."""
    height = float(np.mean([h.point[2] for h in grasp.hands]))
    low = float(np.clip((0.75 - height) / 0.45, 0.0, 1.0))  # 0 for high contacts, 1 for ground level
    centre = 0.5 * (feet[0, :2] + feet[1, :2])
    qpos = start_qpos.copy()
    if style is PostureStyle.SQUAT:
        root_height, root_pitch, hip, knee, ankle, waist = (
            0.70 - 0.22 * low,
            0.35 * low,
            -0.5 - 0.8 * low,
            0.8 + 0.9 * low,
            -0.3 - 0.3 * low,
            0.25 * low,
        )
    else:
        root_height, root_pitch, hip, knee, ankle, waist = (
            0.72 - 0.08 * low,
            0.8 * low,
            -0.35 - 0.9 * low,
            0.35 + 0.3 * low,
            -0.1 - 0.2 * low,
            0.4 * low,
        )
    qpos[:2] = centre - 0.04 * low * grasp.forward[:2]
    qpos[2] = root_height
    qpos[3:7] = quat_from_euler_zyx(grasp.heading, root_pitch)
    joints = walking_arms(robot, 0.0) + joint_vector(
        robot,
        {
            "left_hip_pitch_joint": hip, "right_hip_pitch_joint": hip,
            "left_knee_joint": knee, "right_knee_joint": knee,
            "left_ankle_pitch_joint": ankle, "right_ankle_pitch_joint": ankle,
            "waist_pitch_joint": waist,
            "left_shoulder_pitch_joint": -0.6, "right_shoulder_pitch_joint": -0.6,
        },
    )  # fmt: skip
    qpos[7:] = joints
    dofs = ["root_x", "root_y", "root_z", "root_roll", "root_pitch", "root_yaw", *WAIST_JOINTS, *BODY_JOINTS]
    bounds = np.array(
        [[-np.inf, np.inf], [-np.inf, np.inf], [ROOT_HEIGHT_BOUNDS[0], 0.76], [-0.2, 0.2], list(ROOT_PITCH_BOUNDS)]
        + [[grasp.heading - 0.4, grasp.heading + 0.4], [-0.6, 0.6]]
        + [list(robot.joint_limits[robot.joint_names.index(j)]) for j in dofs[7:]]
    )
    targets = [
        palm_target(robot, 0, grasp.hands[0].point, grasp.hands[0].rotation),
        palm_target(robot, 1, grasp.hands[1].point, grasp.hands[1].rotation),
        sole_target(SOLE_LINKS[0], feet[0], 0.0, floor),
        sole_target(SOLE_LINKS[1], feet[1], 0.0, floor),
    ]

    def solve(elbow_targets) -> np.ndarray:
        first = solve_ik(
            robot, qpos, targets + elbow_targets(grasp, 0.3), dofs, bounds, regularization=2e-3, reference=qpos,
            max_iterations=80,
        )  # fmt: skip
        return solve_ik(
            robot, first.qpos, targets + elbow_targets(grasp, 0.02), dofs, bounds, regularization=1e-6,
            reference=qpos, max_iterations=60,
        ).qpos  # fmt: skip

    solution = solve(under_elbow_targets)
    if checker is not None and checker.forearm_penetration(solution, object_pose) > 0.0:
        # a forearm touches the object (e.g. reaching around a backrest): the elbows go out of the way, then the
        # palms settle exactly onto their contacts next to that posture
        solution = solve(lambda plan, weight: under_elbow_targets(plan, weight) + clear_elbow_targets(plan, weight))
        solution = solve_ik(
            robot, solution, targets + under_elbow_targets(grasp, 0.02), dofs, bounds, regularization=1e-4,
            reference=solution, max_iterations=30,
        ).qpos  # fmt: skip
    palms = robot.hand_poses(solution)
    error = max(float(np.linalg.norm(palms[i, :3, 3] - grasp.hands[i].point)) for i in range(2))
    penetration = checker.penetration(solution, object_pose) if checker is not None else 0.0
    return solution, error, penetration


def under_elbow_targets(grasp: GraspPlan, weight: float) -> list[IKTarget]:
    """Soft elbow targets (position ``weight`` per m²) for the palms going **under** a surface
    (``Approach.BELOW``): the forearm horizontal below it (``UNDER_ELBOW_BACK``/``UNDER_ELBOW_DROP``),
    so that it does not pass through the top the palm lifts (the collision check skips the forearms)."""
    targets = []
    for link, hand in zip(("left_elbow_link", "right_elbow_link"), grasp.hands):
        if hand.approach is Approach.BELOW:
            position = hand.point - UNDER_ELBOW_BACK * grasp.forward + UNDER_ELBOW_DROP * hand.normal
            targets.append(IKTarget(link, np.eye(4), position, None, weight, 0.0))
    return targets


def clear_elbow_targets(grasp: GraspPlan, weight: float) -> list[IKTarget]:
    """Soft elbow targets (position ``weight`` per m²) that keep the forearms of the palms *not* going under a
    surface off the object: the elbow ``CLEAR_ELBOW_BACK`` behind the palm and ``CLEAR_ELBOW_OUT`` out along the
    contact normal, so that the forearm leaves the surface at an angle instead of lying along (or through) it."""
    targets = []
    for link, hand in zip(FOREARM_BODIES, grasp.hands):
        if hand.approach is not Approach.BELOW:
            position = hand.point - CLEAR_ELBOW_BACK * grasp.forward + CLEAR_ELBOW_OUT * hand.normal
            targets.append(IKTarget(link, np.eye(4), position, None, weight, 0.0))
    return targets


def pregrasp_point(hand: HandTarget, forward: np.ndarray) -> np.ndarray:
    """Where a palm pauses before closing in on its contact (world, m): ``PREGRASP_CLEARANCE`` out along
    the surface normal and 0.06 m back, or, under a surface, ``UNDER_PREGRASP_BACK`` back and
    ``UNDER_PREGRASP_DROP`` below (it then slides in under the edge)."""
    if hand.approach is Approach.BELOW:
        return hand.point - UNDER_PREGRASP_BACK * forward + UNDER_PREGRASP_DROP * hand.normal
    return hand.point + PREGRASP_CLEARANCE * hand.normal - 0.06 * forward


def reach_point(hand: HandTarget, origin: np.ndarray, pregrasp: np.ndarray, w: float) -> np.ndarray:
    """The palm on its way from ``origin`` to the pre-grasp (``w`` from 0 to 1): a straight line, or, for a
    palm going under a surface, down first (all of the drop by ``w = 0.5``) and forward later (``w²``), so
    that it passes below the edge."""
    if hand.approach is not Approach.BELOW:
        return (1 - w) * origin + w * pregrasp
    point = origin + w * w * (pregrasp - origin)
    point[2] = origin[2] + min(1.0, 2.0 * w) * (pregrasp[2] - origin[2])
    return point


def stance_for(
    grasp: GraspPlan, standoff: float, half_width: float, shift: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Planar root pose of the final stance ``standoff`` m behind the contacts' midpoint and
    ``shift`` m to its left, and its ``(2, 3)`` planar sole poses."""
    from .gait import stance_feet

    left = np.array([-grasp.forward[1], grasp.forward[0]])
    centre = grasp.midpoint[:2] - standoff * grasp.forward[:2] + shift * left
    pose = np.array([centre[0], centre[1], grasp.heading])
    return pose, stance_feet(pose, half_width)


def lerp_rotation(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation, Slerp

    return Slerp([0.0, 1.0], Rotation.from_matrix([a, b]))([w]).as_matrix()[0]


__all__ = ["CollisionCheck", "PostureStyle", "SOLE_LINKS", "HOOK_PRESS", "HOOK_PRESS_TIME"]
