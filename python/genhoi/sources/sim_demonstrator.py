"""``sim`` video source: an offline **demonstrator** that synthesizes what a good generated
video shows, and renders it from the scene camera.

What it emulates: an image-to-video model (Seedance) asked, with the object's prompt, to show the
robot of the first frame walking to the object and lifting it. Instead of generating pixels, it
builds the motion kinematically on the digital twin and renders it, so the video is always a
*successful* demonstration with a known truth:

1. **walk** (from 0.35 s): a root path from the start pose to a stance in front of the object,
   facing it (:mod:`genhoi.sources.gait`): cosine speed ramps, footholds that stay planted while
   the root moves, swing feet on smooth arcs, slight sway toward the stance foot, arm swing. The
   number of steps adapts to the distance (0.5–3 m: from no step at all to ~8 steps).
2. **squat / bend and reach**: root height, pelvis pitch and waist pitch/roll go down to a grasp
   posture solved once by multi-frame IK (palms on the contact regions, soles on the final
   footholds, the robot's collision capsules kept out of the object and its stand: only the palms
   touch it, and the forearms of palms going under a surface; a forearm that would touch gets its
   elbow pulled out of the way, as a person reaching around a backrest or under a seat edge does);
   the palms travel to a pre-grasp 12 cm off the surface and then straight onto the contact points.
3. **contact** at ``contact_time`` (≈3.2 s of 5 s, randomised ±0.15 s by the seed: inside the
   last 3 s, where the key-frame selector samples every 0.5 s), held still for 0.35 s (a palm
   hooked under an edge pulls up against it meanwhile: ``HOOK_PRESS``).
4. **lift**: the palms rise by ``lift_height`` (0.15–0.20 m, seeded) over 1 s while the robot
   straightens its legs; the object follows the hands rigidly. The rest of the video holds it.

Every frame's legs and arms come from the core's multi-frame IK (:func:`genhoi.optimize.solve_ik`;
frames = the two soles and, from the reach on, the two palm contact frames = ``robot.hand_poses``),
warm-started from the previous frame; while reaching, the arms' redundancy is regularised toward
a joint-space blend into the grasp posture so that the motion has no IK branch jumps. Palms
touch their contact points to ≲ 1 mm at the contact frame; planted soles stay put to ≲ 1 mm.

Grasps (from :attr:`ObjectModel.contact_regions`, :mod:`genhoi.sources.grasp_plan`): side squeeze
of the box, the asymmetric chair grasp (backrest face + a hook under the seat edge, with torso roll),
palms up under the table top past its centroid (forearms horizontal under it, reached from below the
edge), arms enveloping the cylinder; a user mesh without regions gets the generic side grasp. Objects on
legs keep the stance back (:attr:`ObjectModel.min_stance_clearance`). The palm site is on the contact point, so the G1's curled rubber fingers
(up to ≈ 5 cm on the palm side) visibly dip into the surface. The synthesis without rendering is :func:`demonstrate`;
:class:`SimDemonstratorSource` renders it at 30 fps to an MP4 and writes ``ground_truth.json``
(:class:`~genhoi.sources.ground_truth.GroundTruth`) beside it: that file is for emulators and
evaluation only.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import mujoco
import numpy as np

from ..errors import InvalidInputError
from ..optimize import IKTarget, solve_ik
from ..robot import Robot
from ..trajectory import Trajectory
from ..video import Video, write_video
from .ground_truth import GroundTruth
from .video_source import VideoSource, register_video_source
from .._planar import wrap_angle, yaw_of_quat
from .gait import LEFT, GaitParameters, GaitPlan, blend, plan_gait
from ..objects import Approach
from .grasp_plan import GraspPlan, HandTarget, plan_grasp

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
HAND_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")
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
VIDEO_FILE = "video.mp4"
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
#: (m, along the heading) and ``UNDER_PREGRASP_DROP`` below it, reached by going down first (:func:`_reach_point`),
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


@dataclass(frozen=True)
class DemonstrationTiming:
    """When things happen (s). ``contact_time`` is the first instant both palms touch."""

    walk_start: float
    walk_end: float
    reach_start: float
    squat_start: float
    pregrasp_time: float
    contact_time: float
    lift_start: float
    lift_end: float

    @staticmethod
    def for_duration(duration_s: float, rng: np.random.Generator) -> DemonstrationTiming:
        """The schedule of a ``duration_s`` video: contact ≈ 1.8 s before the end (±0.15 s),
        compressed proportionally for videos shorter than 5 s."""
        if not duration_s >= 2.0:
            raise InvalidInputError(f"duration_s: need at least 2 s of video, got {duration_s}")
        squeeze = min(1.0, duration_s / 5.0)
        contact = duration_s - (1.8 + rng.uniform(-0.15, 0.15)) * squeeze
        return DemonstrationTiming(
            walk_start=0.35 * squeeze,
            walk_end=contact - 0.6 * squeeze,
            reach_start=contact - 0.9 * squeeze,
            squat_start=contact - 0.75 * squeeze,
            pregrasp_time=contact - 0.25 * squeeze,
            contact_time=contact,
            lift_start=contact + 0.35 * squeeze,
            lift_end=contact + 1.35 * squeeze,
        )


@dataclass
class Demonstration:
    """The synthesized demonstration (no pixels).

    Attributes:
        trajectory: robot motion ``qpos (T, 36)`` at ``fps`` (root quaternion wxyz).
        object_poses: ``(T, 4, 4)`` world pose of the object per frame.
        contact_frame: first frame with both palms on the contact points.
        contact_points: ``(2, 3)`` [left, right] contact points, world (m).
        grasp: the :class:`GraspPlan` (regions, normals, palm orientations, heading).
        gait: the :class:`GaitPlan` (footsteps).
        planted: ``(T, 2)`` whether each [left, right] foot is planted.
        timing: the schedule.
        lift_height: how far the object is raised (m).
        seed: the seed.
        hand_errors: ``(2,)`` distance (m) of each palm from its contact point at the contact frame.
    """

    trajectory: Trajectory
    object_poses: np.ndarray
    contact_frame: int
    contact_points: np.ndarray
    grasp: GraspPlan
    gait: GaitPlan
    planted: np.ndarray
    timing: DemonstrationTiming
    lift_height: float
    seed: int
    hand_errors: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def fps(self) -> float:
        return self.trajectory.fps

    @property
    def contact_time(self) -> float:
        return self.contact_frame / self.fps

    @property
    def contact_points_object(self) -> np.ndarray:
        return np.array([h.point_object for h in self.grasp.hands])

    @property
    def contact_normals_object(self) -> np.ndarray:
        return np.array([h.normal_object for h in self.grasp.hands])


# -- postures --------------------------------------------------------------------------------


def _joint_vector(robot: Robot, values: dict[str, float]) -> np.ndarray:
    joints = np.zeros(len(robot.joint_names))
    for name, value in values.items():
        joints[robot.joint_names.index(name)] = value
    return joints


def _walking_arms(robot: Robot, swing: float) -> np.ndarray:
    """Arm joints of a relaxed walk; ``swing`` in [-1, 1] (+ = right foot ahead, left arm forward)."""
    amplitude = 0.22
    return _joint_vector(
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


def _root_quat(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """wxyz quaternion of ``Rz(yaw) Ry(pitch) Rx(roll)`` (rad)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])  # fmt: skip


def _root_euler(quat: np.ndarray) -> tuple[float, float, float]:
    """``(yaw, pitch, roll)`` ZYX Euler angles (rad) of a wxyz quaternion."""
    w, x, y, z = quat
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return float(yaw), float(pitch), float(roll)


def _sole_target(link: str, planar: np.ndarray, height: float, floor: float) -> IKTarget:
    """Sole frame at planar pose ``(x, y, yaw)`` lifted ``height`` m above the ``floor`` level."""
    c, s = np.cos(planar[2]), np.sin(planar[2])
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return IKTarget(link, np.eye(4), np.array([planar[0], planar[1], floor + height]), rotation, 1.0, 0.25)


def _palm_target(robot: Robot, hand: int, position: np.ndarray, rotation: np.ndarray) -> IKTarget:
    """Palm contact frame (``robot.hand_poses``) of ``hand`` (0 left, 1 right) at a world pose."""
    frame = robot.spec.left_hand if hand == 0 else robot.spec.right_hand
    return IKTarget(frame.link, np.asarray(frame.link_from_frame), position, rotation, 1.0, 0.1)


class _CollisionChecker:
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


def _grasp_posture(
    robot: Robot,
    grasp: GraspPlan,
    feet: np.ndarray,
    floor: float,
    start_qpos: np.ndarray,
    checker: _CollisionChecker | None,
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
        root_height, root_pitch, hip, knee, ankle, waist = 0.70 - 0.22 * low, 0.35 * low, -0.5 - 0.8 * low, \
            0.8 + 0.9 * low, -0.3 - 0.3 * low, 0.25 * low
    else:
        root_height, root_pitch, hip, knee, ankle, waist = 0.72 - 0.08 * low, 0.8 * low, -0.35 - 0.9 * low, \
            0.35 + 0.3 * low, -0.1 - 0.2 * low, 0.4 * low
    qpos[:2] = centre - 0.04 * low * grasp.forward[:2]
    qpos[2] = root_height
    qpos[3:7] = _root_quat(grasp.heading, root_pitch)
    joints = _walking_arms(robot, 0.0) + _joint_vector(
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
        _palm_target(robot, 0, grasp.hands[0].point, grasp.hands[0].rotation),
        _palm_target(robot, 1, grasp.hands[1].point, grasp.hands[1].rotation),
        _sole_target(SOLE_LINKS[0], feet[0], 0.0, floor),
        _sole_target(SOLE_LINKS[1], feet[1], 0.0, floor),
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

    solution = solve(_under_elbow_targets)
    if checker is not None and checker.forearm_penetration(solution, object_pose) > 0.0:
        # a forearm touches the object (e.g. reaching around a backrest): the elbows go out of the way, then the
        # palms settle exactly onto their contacts next to that posture
        solution = solve(lambda plan, weight: _under_elbow_targets(plan, weight) + _clear_elbow_targets(plan, weight))
        solution = solve_ik(
            robot, solution, targets + _under_elbow_targets(grasp, 0.02), dofs, bounds, regularization=1e-4,
            reference=solution, max_iterations=30,
        ).qpos  # fmt: skip
    palms = robot.hand_poses(solution)
    error = max(float(np.linalg.norm(palms[i, :3, 3] - grasp.hands[i].point)) for i in range(2))
    penetration = checker.penetration(solution, object_pose) if checker is not None else 0.0
    return solution, error, penetration


def _under_elbow_targets(grasp: GraspPlan, weight: float) -> list[IKTarget]:
    """Soft elbow targets (position ``weight`` per m²) for the palms going **under** a surface
    (``Approach.BELOW``): the forearm horizontal below it (``UNDER_ELBOW_BACK``/``UNDER_ELBOW_DROP``),
    so that it does not pass through the top the palm lifts (the collision check skips the forearms)."""
    targets = []
    for link, hand in zip(("left_elbow_link", "right_elbow_link"), grasp.hands):
        if hand.approach is Approach.BELOW:
            position = hand.point - UNDER_ELBOW_BACK * grasp.forward + UNDER_ELBOW_DROP * hand.normal
            targets.append(IKTarget(link, np.eye(4), position, None, weight, 0.0))
    return targets


def _clear_elbow_targets(grasp: GraspPlan, weight: float) -> list[IKTarget]:
    """Soft elbow targets (position ``weight`` per m²) that keep the forearms of the palms *not* going under a
    surface off the object: the elbow ``CLEAR_ELBOW_BACK`` behind the palm and ``CLEAR_ELBOW_OUT`` out along the
    contact normal, so that the forearm leaves the surface at an angle instead of lying along (or through) it."""
    targets = []
    for link, hand in zip(FOREARM_BODIES, grasp.hands):
        if hand.approach is not Approach.BELOW:
            position = hand.point - CLEAR_ELBOW_BACK * grasp.forward + CLEAR_ELBOW_OUT * hand.normal
            targets.append(IKTarget(link, np.eye(4), position, None, weight, 0.0))
    return targets


def _pregrasp(hand: HandTarget, forward: np.ndarray) -> np.ndarray:
    """Where a palm pauses before closing in on its contact (world, m): ``PREGRASP_CLEARANCE`` out along
    the surface normal and 0.06 m back, or, under a surface, ``UNDER_PREGRASP_BACK`` back and
    ``UNDER_PREGRASP_DROP`` below (it then slides in under the edge)."""
    if hand.approach is Approach.BELOW:
        return hand.point - UNDER_PREGRASP_BACK * forward + UNDER_PREGRASP_DROP * hand.normal
    return hand.point + PREGRASP_CLEARANCE * hand.normal - 0.06 * forward


def _reach_point(hand: HandTarget, origin: np.ndarray, pregrasp: np.ndarray, w: float) -> np.ndarray:
    """The palm on its way from ``origin`` to the pre-grasp (``w`` from 0 to 1): a straight line, or, for a
    palm going under a surface, down first (all of the drop by ``w = 0.5``) and forward later (``w²``), so
    that it passes below the edge."""
    if hand.approach is not Approach.BELOW:
        return (1 - w) * origin + w * pregrasp
    point = origin + w * w * (pregrasp - origin)
    point[2] = origin[2] + min(1.0, 2.0 * w) * (pregrasp[2] - origin[2])
    return point


def _stance_for(
    grasp: GraspPlan, standoff: float, half_width: float, shift: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Planar root pose of the final stance ``standoff`` m behind the contacts' midpoint and
    ``shift`` m to its left, and its ``(2, 3)`` planar sole poses."""
    from .gait import stance_feet

    left = np.array([-grasp.forward[1], grasp.forward[0]])
    centre = grasp.midpoint[:2] - standoff * grasp.forward[:2] + shift * left
    pose = np.array([centre[0], centre[1], grasp.heading])
    return pose, stance_feet(pose, half_width)


def _lerp_rotation(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation, Slerp

    return Slerp([0.0, 1.0], Rotation.from_matrix([a, b]))([w]).as_matrix()[0]


def demonstrate(
    scene,
    duration_s: float = 5.0,
    fps: float = 30.0,
    seed: int = 0,
    robot: Robot | None = None,
    gait_parameters: GaitParameters = GaitParameters(),
    collisions: CollisionCheck = CollisionCheck.AVOID,
    model: mujoco.MjModel | None = None,
) -> Demonstration:
    """Synthesizes the demonstration for ``scene`` (a :class:`genhoi.scene.Scene`) without
    rendering: see the module docstring.

    Args:
        scene: the digital twin (robot start pose, object and its pose).
        duration_s: video length (s), at least 2.
        fps: frames per second; the trajectory has ``round(duration_s * fps)`` frames.
        seed: seeds the contact time (±0.15 s) and the lift height (0.15–0.20 m).
        robot: kinematics (default: built from ``scene.robot``).
        gait_parameters: shape of the walk.
        collisions: :attr:`CollisionCheck.AVOID` keeps the grasp posture's collision capsules
            (all but the hands, and the forearms of palms going under a surface) ≥ 1 cm from the
            object and its stand (MuJoCo's ``mj_geomDistance`` on the scene model), pulling the
            elbows out of the way when a forearm would touch.
        model: the compiled scene model (``build_model(scene)``), to avoid compiling it again.
    """
    if not (np.isfinite(fps) and fps > 0):
        raise InvalidInputError(f"fps: must be positive, got {fps}")
    rng = np.random.default_rng(seed)
    robot = robot or Robot(scene.robot)
    timing = DemonstrationTiming.for_duration(float(duration_s), rng)
    lift_height = float(rng.uniform(0.15, 0.20))
    count = int(round(duration_s * fps))
    times = np.arange(count) / fps
    start_qpos = np.asarray(scene.robot_qpos, dtype=float).copy()
    start_yaw = float(yaw_of_quat(start_qpos[3:7]))
    soles0 = robot.forward_kinematics(start_qpos, list(SOLE_LINKS))
    floor = float(np.mean(soles0[:, 2, 3]))
    initial_feet = np.array([[s[0, 3], s[1, 3], np.arctan2(s[1, 0], s[0, 0])] for s in soles0])
    half_width = float(np.linalg.norm(soles0[0, :2, 3] - soles0[1, :2, 3]) / 2)
    gait_parameters = GaitParameters(**{**gait_parameters.__dict__, "foot_half_width": half_width})

    object_pose = np.asarray(scene.object_pose, dtype=float)
    grasp = plan_grasp(scene.object, object_pose, start_qpos[:2])
    checked_forearms = (grasp.hands[0].approach is not Approach.BELOW, grasp.hands[1].approach is not Approach.BELOW)
    checker = (
        _CollisionChecker(scene, robot, model, checked_forearms)
        if CollisionCheck(collisions) is CollisionCheck.AVOID
        else None
    )

    # -- the grasp posture: nearest collision-free stance that reaches -----------------------
    start_planar = np.array([start_qpos[0], start_qpos[1], start_yaw])
    drop = grasp.hands[0].point[2] - grasp.hands[1].point[2]  # > 0: the right contact is lower
    shifts = (0.0, -0.06 * np.sign(drop)) if abs(drop) > 0.1 else (0.0,)
    # preference order: squat before stoop, then the nearest stance, then the walking width
    candidates = []  # (violation, error, order, goal, feet, qpos)
    clearances = [c for c in STANCE_CLEARANCES if c >= scene.object.min_stance_clearance - 1e-9]
    for order, (style, clearance, width, shift) in enumerate(
        itertools.product(PostureStyle, clearances, STANCE_HALF_WIDTHS, shifts)
    ):
        stance_width = half_width if width is None else width
        goal, feet = _stance_for(grasp, grasp.near_extent + clearance, stance_width, shift)
        near_start = np.linalg.norm(goal[:2] - start_planar[:2]) < gait_parameters.still_distance
        if near_start and abs(goal[2] - start_planar[2]) < gait_parameters.still_turn and width is None:
            goal, feet = start_planar.copy(), initial_feet.copy()
        qpos, error, violation = _grasp_posture(robot, grasp, feet, floor, start_qpos, checker, object_pose, style)
        candidates.append((violation, error, order, goal, feet, qpos))
        if error < POSITION_TOLERANCE and violation == 0.0:
            break
    reaching = [c for c in candidates if c[1] < POSITION_TOLERANCE] or [min(candidates, key=lambda c: c[1])]
    best = min(reaching, key=lambda c: (c[0], c[2]))
    goal, feet, grasp_qpos = best[3], best[4], best[5]
    # the walk ends with the pelvis part of the way from over the feet to where the grasp posture
    # has it (behind the feet when stooping), so the thighs do not sweep through the object
    if not np.array_equal(goal, start_planar):
        goal = goal.copy()
        goal[:2] += PELVIS_LEAD * (grasp_qpos[:2] - goal[:2])
    gait = plan_gait(
        start_planar, goal, timing.walk_start, timing.walk_end, gait_parameters, initial_feet, final_feet=feet
    )

    # -- per-frame synthesis -----------------------------------------------------------------
    contact_frame = int(np.ceil(timing.contact_time * fps - 1e-9))
    timing = DemonstrationTiming(**{**timing.__dict__, "contact_time": contact_frame / fps})
    walk_height = 0.70
    grasp_height = grasp_qpos[2]
    grasp_yaw, grasp_pitch, grasp_roll = _root_euler(grasp_qpos[3:7])
    grasp_waist = grasp_qpos[7 + np.array([robot.joint_names.index(j) for j in WAIST_JOINTS])]
    stand_height = robot.spec.standing_height
    lift_bounds = np.array(
        [[ROOT_HEIGHT_BOUNDS[0], stand_height - 0.01], list(ROOT_PITCH_BOUNDS)]
        + [list(robot.joint_limits[robot.joint_names.index(j)]) for j in LIFT_DOFS[2:]]
    )
    rise = float(np.clip((stand_height - 0.035 - grasp_height) / lift_height, 0.0, 1.0))
    contact_poses = [grasp.hands[i].pose() for i in range(2)]
    qpos_all = np.zeros((count, len(start_qpos)))
    object_poses = np.repeat(object_pose[None], count, axis=0)
    planted = np.ones((count, 2), dtype=bool)
    previous = start_qpos.copy()
    reach_origin = None
    waist_columns = [7 + robot.joint_names.index(j) for j in WAIST_JOINTS]
    arm_columns = [7 + robot.joint_names.index(j) for j in ARM_JOINTS]
    knee_columns = [7 + robot.joint_names.index(f"{side}_knee_joint") for side in ("left", "right")]
    pressing = any(hand.approach is Approach.HOOK for hand in grasp.hands)  # then the hold is solved per frame
    for frame, t in enumerate(times):
        if frame >= contact_frame and t < timing.lift_start and not pressing:
            qpos_all[frame] = grasp_qpos
            previous = grasp_qpos.copy()
            continue
        settle = float(blend(t, 0.0, timing.walk_start + 0.3))
        squat = float(blend(t, timing.squat_start, timing.contact_time - 0.1))
        lift = lift_height * float(blend(t, timing.lift_start, timing.lift_end))
        planar = gait.root_planar(t)
        sway = gait.support_shift(t)
        xy = planar[:2] + sway * np.array([-np.sin(planar[2]), np.cos(planar[2])])
        xy = (1 - squat) * xy + squat * grasp_qpos[:2]
        height = start_qpos[2] + settle * (walk_height - start_qpos[2])
        height = (1 - squat) * height + squat * grasp_height + rise * lift
        pitch = (1 - squat) * 0.04 * settle + squat * grasp_pitch
        qpos = previous.copy()
        qpos[:3] = [xy[0], xy[1], height]
        yaw = planar[2] + squat * float(wrap_angle(grasp_yaw - planar[2]))
        qpos[3:7] = _root_quat(yaw, pitch, squat * grasp_roll)
        qpos[waist_columns] = squat * grasp_waist
        _unlock_knees(qpos, knee_columns)
        targets = []
        for foot in range(2):
            pose, lift_foot, down = gait.foot_pose(foot, t)
            planted[frame, foot] = down
            targets.append(_sole_target(SOLE_LINKS[foot], pose, lift_foot, floor))
        if t < timing.reach_start:
            swing = _arm_swing(gait, t)
            qpos[arm_columns] = settle * _walking_arms(robot, swing)[np.array(arm_columns) - 7]
            if frame == 0:
                qpos[7:] = start_qpos[7:]
                qpos_all[frame] = qpos
                continue
            qpos = solve_ik(robot, qpos, targets, LEG_JOINTS, max_iterations=20).qpos
        else:
            if reach_origin is None:
                reach_origin = robot.hand_poses(previous)
                reach_arms = previous[arm_columns].copy()
            for hand in range(2):
                target = contact_poses[hand]
                if t >= timing.contact_time:  # holding (a hooked palm presses into its edge) and lifting
                    press = _press_depth(grasp.hands[hand], t, timing.contact_time)
                    position = target[:3, 3] - press * grasp.hands[hand].normal + np.array([0.0, 0.0, lift])
                    rotation = target[:3, :3]
                else:
                    pregrasp = _pregrasp(grasp.hands[hand], grasp.forward)
                    if t < timing.pregrasp_time:
                        w = float(blend(t, timing.reach_start, timing.pregrasp_time))
                        position = _reach_point(grasp.hands[hand], reach_origin[hand, :3, 3], pregrasp, w)
                        rotation = _lerp_rotation(reach_origin[hand, :3, :3], target[:3, :3], w)
                    else:
                        w = float(blend(t, timing.pregrasp_time, timing.contact_time))
                        position = (1 - w) * pregrasp + w * target[:3, 3]
                        rotation = target[:3, :3]
                targets.append(_palm_target(robot, hand, position, rotation))
            if t >= timing.contact_time:  # the torso may give a little to keep the palms on the object
                qpos = solve_ik(
                    robot, qpos, targets, LIFT_DOFS, lift_bounds, regularization=1e-3, reference=qpos, max_iterations=25
                ).qpos
            else:  # reaching: the arms' redundancy follows a joint-space blend into the grasp posture
                reference = qpos.copy()
                w = float(blend(t, timing.reach_start, timing.contact_time))
                reference[arm_columns] = (1 - w) * reach_arms + w * grasp_qpos[arm_columns]
                qpos = solve_ik(
                    robot, qpos, targets, BODY_JOINTS, regularization=3e-3, reference=reference, max_iterations=25
                ).qpos
        if t >= timing.lift_start:
            object_poses[frame, 2, 3] = object_pose[2, 3] + lift
        qpos_all[frame] = qpos
        previous = qpos
    trajectory = Trajectory(qpos_all, fps, robot.joint_names)
    palms = robot.hand_poses(qpos_all[contact_frame])
    hand_errors = np.linalg.norm(palms[:, :3, 3] - grasp.points(), axis=1)
    return Demonstration(
        trajectory=trajectory,
        object_poses=object_poses,
        contact_frame=contact_frame,
        contact_points=grasp.points(),
        grasp=grasp,
        gait=gait,
        planted=planted,
        timing=timing,
        lift_height=lift_height,
        seed=int(seed),
        hand_errors=hand_errors,
    )


def _press_depth(hand: HandTarget, t: float, contact_time: float) -> float:
    """How far (m) a palm's target is inside its contact surface at time ``t`` (s): 0 until ``contact_time``,
    then, for a palm hooked under an edge (``Approach.HOOK``), ``HOOK_PRESS`` within ``HOOK_PRESS_TIME``."""
    if hand.approach is not Approach.HOOK:
        return 0.0
    return HOOK_PRESS * float(blend(t, contact_time, contact_time + HOOK_PRESS_TIME))


def _unlock_knees(qpos: np.ndarray, knee_columns: list[int], minimum: float = 0.15) -> None:
    """Bends straight knees of an IK start guess (a straight leg is singular for the foot
    height): the knee to ``minimum`` rad, the hip and ankle pitch (the joints 3 before and 1
    after it) by half of that each, so the foot stays about where it was."""
    for column in knee_columns:
        missing = minimum - qpos[column]
        if missing > 0:
            qpos[column] += missing
            qpos[column - 3] -= missing / 2
            qpos[column + 1] -= missing / 2


def _arm_swing(gait: GaitPlan, t: float) -> float:
    """+1 when the right foot is a full step ahead of the left (root frame), −1 the reverse."""
    left, _, _ = gait.foot_pose(LEFT, t)
    right, _, _ = gait.foot_pose(1 - LEFT, t)
    yaw = gait.root_planar(t)[2]
    ahead = (right[:2] - left[:2]) @ np.array([np.cos(yaw), np.sin(yaw)])
    return float(np.clip(ahead / max(gait.parameters.step_length_max, 1e-6), -1.0, 1.0))


# -- the video source -------------------------------------------------------------------------


def hand_pixel_counts(segmentation: np.ndarray) -> tuple[int, int]:
    """Pixels labelled left hand and right hand in a :class:`~genhoi.scene.SegmentLabel` image."""
    from ..scene import SegmentLabel

    return int(np.sum(segmentation == SegmentLabel.LEFT_HAND)), int(np.sum(segmentation == SegmentLabel.RIGHT_HAND))


def visibility_threshold(width: int, height: int) -> int:
    """Fewest hand pixels that count as visible: 30 at 640×480, scaled with the image area."""
    return max(4, int(round(30 * width * height / (640 * 480))))


class SimDemonstratorSource(VideoSource):
    """The offline ``sim`` video source (module docstring: what it emulates).

    ``generate`` ignores the pixels of ``first_frame`` except for its size (the video has the
    same width and height, like an image-to-video model) and records ``prompt`` in the ground
    truth; the motion comes from :func:`demonstrate` on the scene this source was built with.

    Args:
        scene: the digital twin (:class:`genhoi.scene.Scene`).
        seed: seed of :func:`demonstrate`.
        out_dir: if given, each ``generate`` writes ``out_dir/video.mp4`` and
            ``out_dir/ground_truth.json`` (+ ``ground_truth_motion.npz``).
        fps: frame rate (30).
        robot: kinematics (default: from ``scene.robot``).
    """

    name = "sim"

    def __init__(self, scene, seed: int = 0, out_dir: str | Path | None = None, fps: float = 30.0,
                 robot: Robot | None = None):
        from ..scene import VisualDetail, build_model

        self.scene = scene
        self.seed = int(seed)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.fps = float(fps)
        self.robot = robot or Robot(scene.robot)
        self.model = build_model(scene)
        #: the same scene with decimated robot meshes, for the colour frames (about 2× faster)
        self.colour_model = build_model(scene, VisualDetail.REDUCED)
        #: the last generated demonstration and its ground truth
        self.last_demonstration: Demonstration | None = None
        self.last_ground_truth: GroundTruth | None = None

    def generate(self, first_frame: np.ndarray, prompt: str, duration_s: float = 5.0) -> Video:
        """Synthesizes and renders the demonstration (30 fps, ``first_frame``'s size)."""
        frame = self.check_inputs(first_frame, prompt, duration_s)
        height, width = frame.shape[:2]
        demonstration = demonstrate(self.scene, duration_s, self.fps, self.seed, self.robot, model=self.model)
        video, pixels = render_demonstration(self.model, self.scene, demonstration, width, height, self.colour_model)
        threshold = visibility_threshold(width, height)
        truth = GroundTruth(
            trajectory=demonstration.trajectory,
            object_poses=demonstration.object_poses,
            fps=self.fps,
            seed=self.seed,
            contact_frame=demonstration.contact_frame,
            contact_time=demonstration.contact_time,
            contact_points_world=demonstration.contact_points,
            contact_points_object=demonstration.contact_points_object,
            contact_normals_object=demonstration.contact_normals_object,
            hand_visible=(pixels[0] >= threshold, pixels[1] >= threshold),
            hand_pixels=pixels,
            object_name=self.scene.object.name,
            prompt=prompt,
            lift_height=demonstration.lift_height,
            video_file=VIDEO_FILE if self.out_dir is not None else "",
        )
        if self.out_dir is not None:
            write_video(self.out_dir / VIDEO_FILE, video)
            truth.save(self.out_dir)
        self.last_demonstration, self.last_ground_truth = demonstration, truth
        return video


def render_demonstration(
    model: mujoco.MjModel,
    scene,
    demonstration: Demonstration,
    width: int,
    height: int,
    colour_model: mujoco.MjModel | None = None,
) -> tuple[Video, tuple[int, int]]:
    """Renders every frame from the scene camera (``RenderQuality.FAST`` colour, from
    ``colour_model`` if given, e.g. ``build_model(scene, VisualDetail.REDUCED)``); returns the
    video and the hands' pixel counts in the contact frame's segmentation (from ``model``)."""
    from ..scene import RenderQuality, SceneRenderer

    frames = np.empty((len(demonstration.trajectory), height, width, 3), dtype=np.uint8)
    with SceneRenderer(
        model, width, height, scene.camera.name, scene.robot, RenderQuality.FAST, colour_model
    ) as renderer:
        for index, (qpos, pose) in enumerate(zip(demonstration.trajectory.qpos, demonstration.object_poses)):
            renderer.set_state(qpos, pose)
            frames[index] = renderer.render_rgb()
        contact = demonstration.contact_frame
        renderer.set_state(demonstration.trajectory.qpos[contact], demonstration.object_poses[contact])
        pixels = hand_pixel_counts(renderer.render_segmentation())
    return Video(frames, demonstration.fps), pixels


register_video_source("sim", SimDemonstratorSource)

__all__ = [
    "CollisionCheck",
    "PostureStyle",
    "Demonstration",
    "DemonstrationTiming",
    "SimDemonstratorSource",
    "demonstrate",
    "render_demonstration",
    "hand_pixel_counts",
    "visibility_threshold",
    "VIDEO_FILE",
]
