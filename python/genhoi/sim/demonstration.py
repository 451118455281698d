"""The offline **demonstrator**: synthesizes the motion a good generated video shows (:func:`demonstrate`);
the ``sim`` video source (:class:`genhoi.sim.demonstrator.SimDemonstratorSource`) renders it from the scene
camera.

What it emulates: an image-to-video model (Seedance) asked, with the object's prompt, to show the
robot of the first frame walking to the object and lifting it. Instead of generating pixels, it
builds the motion kinematically on the digital twin and renders it, so the video is always a
*successful* demonstration with a known truth:

1. **walk** (from 0.35 s): a root path from the start pose to a stance in front of the object,
   facing it (:mod:`genhoi.sim.gait`): cosine speed ramps, footholds that stay planted while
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

Grasps (from :attr:`ObjectModel.contact_regions`, :mod:`genhoi.sim.grasp_plan`): side squeeze
of the box, the asymmetric chair grasp (backrest face + a hook under the seat edge, with torso roll),
palms up under the table top past its centroid (forearms horizontal under it, reached from below the
edge), arms enveloping the cylinder; a user mesh without regions gets the generic side grasp. Objects on
legs keep the stance back (:attr:`ObjectModel.min_stance_clearance`). The palm site is on the contact point, so the
G1's curled rubber fingers
(up to ≈ 5 cm on the palm side) visibly dip into the surface. The synthesis without rendering is :func:`demonstrate`;
:class:`SimDemonstratorSource` renders it at 30 fps to an MP4 and writes ``ground_truth.json``
(:class:`~genhoi.sim.ground_truth.GroundTruth`) beside it: that file is for emulators and
evaluation only.
"""

from __future__ import annotations

import enum
import itertools
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..errors import InvalidInputError
from ..optimize import solve_ik
from ..robot import Robot
from ..trajectory import Trajectory
from ..rotations import euler_zyx_of_quat, quat_from_euler_zyx, wrap_angle, yaw_of_quat
from .balance import BALANCE_MARGIN, SupportBalance
from .gait import LEFT, GaitParameters, GaitPlan, blend, plan_gait
from ..objects import Approach
from .grasp_plan import GraspPlan, HandTarget, plan_grasp
from .posture import (
    ARM_JOINTS,
    BODY_JOINTS,
    CollisionCheck,
    CollisionChecker,
    HOOK_PRESS,
    HOOK_PRESS_TIME,
    LEG_JOINTS,
    LIFT_DOFS,
    PELVIS_LEAD,
    POSITION_TOLERANCE,
    PostureStyle,
    ROOT_HEIGHT_BOUNDS,
    ROOT_PITCH_BOUNDS,
    SOLE_LINKS,
    STANCE_CLEARANCES,
    STANCE_HALF_WIDTHS,
    WAIST_JOINTS,
    grasp_posture,
    lerp_rotation,
    palm_target,
    pregrasp_point,
    reach_point,
    sole_targets,
    stance_for,
    walking_arms,
)
from ..validation import require_positive

VIDEO_FILE = "video.mp4"
#: An object picked up from the floor is raised this many times the seeded lift height (0.15–0.20 m): to the
#: robot's waist as it stands up out of the squat or stoop, instead of a few centimetres off the floor.
FLOOR_LIFT_SCALE = 2.0


class Pickup(enum.Enum):
    """How the demonstrator picks the object up (the task: :class:`genhoi.config.TaskName`)."""

    #: the paper's ``lift``: the first collision-free grasp posture (squat before stoop), lifted 0.15–0.20 m
    FROM_SUPPORT = "from_support"
    #: ``floor-pickup`` / ``carry``: the nearest collision-free grasp posture whose centre of mass stays over the
    #: feet (:mod:`genhoi.sim.balance`), lifted ``FLOOR_LIFT_SCALE`` times as high (to the waist)
    FROM_FLOOR = "from_floor"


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


def demonstrate(
    scene,
    duration_s: float = 5.0,
    fps: float = 30.0,
    seed: int = 0,
    robot: Robot | None = None,
    gait_parameters: GaitParameters = GaitParameters(),
    collisions: CollisionCheck = CollisionCheck.AVOID,
    model: mujoco.MjModel | None = None,
    pickup: Pickup = Pickup.FROM_SUPPORT,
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
        pickup: :class:`Pickup` — the paper's lift from a support, or a balanced floor pick-up lifted to the waist.
    """
    require_positive("fps", fps)
    rng = np.random.default_rng(seed)
    robot = robot or Robot(scene.robot)
    timing = DemonstrationTiming.for_duration(float(duration_s), rng)
    lift_height = float(rng.uniform(0.15, 0.20))
    pickup = Pickup(pickup)
    if pickup is Pickup.FROM_FLOOR:  # from the floor up to the waist (the robot stands up)
        lift_height *= FLOOR_LIFT_SCALE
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
        CollisionChecker(scene, robot, model, checked_forearms)
        if CollisionCheck(collisions) is CollisionCheck.AVOID
        else None
    )

    # -- the grasp posture: nearest collision-free stance that reaches -----------------------
    start_planar = np.array([start_qpos[0], start_qpos[1], start_yaw])
    drop = grasp.hands[0].point[2] - grasp.hands[1].point[2]  # > 0: the right contact is lower
    shifts = (0.0, -0.06 * np.sign(drop)) if abs(drop) > 0.1 else (0.0,)
    # preference order: clear of the object, then, for a floor pick-up, balanced (the centre of mass over the feet,
    # before and after the object's weight comes onto the hands: a posture the robot can hold; the paper's lift
    # keeps its postures as measured), then squat before stoop, the nearest stance, the walking width
    balance = None
    if pickup is Pickup.FROM_FLOOR:
        balance = SupportBalance(checker.model if checker is not None else (model or _build_model(scene)), robot)
    carried_at = grasp.midpoint
    candidates = []  # (violation, unbalanced, error, order, goal, feet, qpos)
    clearances = [c for c in STANCE_CLEARANCES if c >= scene.object.min_stance_clearance - 1e-9]
    for order, (style, clearance, width, shift) in enumerate(
        itertools.product(PostureStyle, clearances, STANCE_HALF_WIDTHS, shifts)
    ):
        stance_width = half_width if width is None else width
        goal, feet = stance_for(grasp, grasp.near_extent + clearance, stance_width, shift)
        near_start = np.linalg.norm(goal[:2] - start_planar[:2]) < gait_parameters.still_distance
        if near_start and abs(goal[2] - start_planar[2]) < gait_parameters.still_turn and width is None:
            goal, feet = start_planar.copy(), initial_feet.copy()
        qpos, error, violation = grasp_posture(robot, grasp, feet, floor, start_qpos, checker, object_pose, style)
        unbalanced = False
        if balance is not None:
            offsets = (balance.offset(qpos), balance.offset(qpos, scene.object.mass, carried_at))
            unbalanced = max(float(np.linalg.norm(o)) for o in offsets) > BALANCE_MARGIN
        candidates.append((violation, unbalanced, error, order, goal, feet, qpos))
        if error < POSITION_TOLERANCE and violation == 0.0 and not unbalanced:
            break
    reaching = [c for c in candidates if c[2] < POSITION_TOLERANCE] or [min(candidates, key=lambda c: c[2])]
    best = min(reaching, key=lambda c: (c[0], c[1], c[3]))
    goal, feet, grasp_qpos = best[4], best[5], best[6]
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
    grasp_yaw, grasp_pitch, grasp_roll = euler_zyx_of_quat(grasp_qpos[3:7])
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
        qpos[3:7] = quat_from_euler_zyx(yaw, pitch, squat * grasp_roll)
        qpos[waist_columns] = squat * grasp_waist
        _unlock_knees(qpos, knee_columns)
        targets, planted[frame] = sole_targets(gait, t, floor)
        if t < timing.reach_start:
            swing = _arm_swing(gait, t)
            qpos[arm_columns] = settle * walking_arms(robot, swing)[np.array(arm_columns) - 7]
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
                    pregrasp = pregrasp_point(grasp.hands[hand], grasp.forward)
                    if t < timing.pregrasp_time:
                        w = float(blend(t, timing.reach_start, timing.pregrasp_time))
                        position = reach_point(grasp.hands[hand], reach_origin[hand, :3, 3], pregrasp, w)
                        rotation = lerp_rotation(reach_origin[hand, :3, :3], target[:3, :3], w)
                    else:
                        w = float(blend(t, timing.pregrasp_time, timing.contact_time))
                        position = (1 - w) * pregrasp + w * target[:3, 3]
                        rotation = target[:3, :3]
                targets.append(palm_target(robot, hand, position, rotation))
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


def _build_model(scene) -> mujoco.MjModel:
    from ..scene import build_model

    return build_model(scene)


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


__all__ = [
    "CollisionCheck",
    "PostureStyle",
    "Demonstration",
    "DemonstrationTiming",
    "Pickup",
    "demonstrate",
    "VIDEO_FILE",
]
