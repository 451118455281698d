"""A small simulated demonstrator for the extraction tests and benches.

The G1 stands in front of an object of the library; both palms approach the object's contact regions,
touch them at ``CONTACT_FRAME`` (pressed onto them: facing against the regions' normals, as far as the IK
reaches), hold, and lift the object. Poses come from a reduced-state IK (scipy
``least_squares`` with the robot's analytic hand Jacobian). Frames are rendered lazily through the scene
camera (:class:`genhoi.sim.truth.RenderedFrames`), so a test touches only the frames it reads.

Ground truth: the true contact points (the contact regions' surface points, world), the contact frame, the
true trajectory (video-rate ``qpos``), and whether each hand shows in the contact frame's segmentation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from genhoi.objects import Hand
from genhoi.robot import Robot
from genhoi.scene import Scene, SegmentLabel
from genhoi.sim.truth import RenderedFrames, RenderedTruth, TruthQuality

FPS = 30.0
FRAME_COUNT = 60  # 2 s
CONTACT_FRAME = 30
LIFT_START = 45
LIFT_HEIGHT = 0.08
PALM_STANDOFF = 0.0  # the hand contact frames are on the palm surface: touching means on the surface


@dataclass
class FakeVideo:
    frames: object
    fps: float


@dataclass
class Scenario:
    scene: Scene
    truth: RenderedTruth
    video: FakeVideo
    qpos: np.ndarray  # (T, 36) true motion at video rate
    contact_points: np.ndarray  # (2, 3) world, [left, right]
    contact_frame: int
    hand_pixels: tuple[int, int]  # hand label pixels in the contact frame's segmentation

    @property
    def hand_visible(self) -> tuple[bool, bool]:
        return tuple(bool(p >= 30) for p in self.hand_pixels)


#: palm facing direction in each hand's contact frame (the G1's palms face −y on the left, +y on the right)
PALM_AXES = (np.array([0.0, -1.0, 0.0]), np.array([0.0, 1.0, 0.0]))
PALM_WEIGHT = 0.1  # m per unit of palm-direction error: palms pressed onto the contact surfaces


def _ik(
    robot: Robot, qpos_ref: np.ndarray, state0: np.ndarray, targets: np.ndarray, facing: np.ndarray | None = None
) -> np.ndarray:
    """Reduced state placing the palms at ``targets (2, 3)`` (and, given ``facing (2, 3)``, the palms facing
    those directions, weighted by :data:`PALM_WEIGHT`)."""
    limits = robot.joint_limits
    lower = np.full(19, -np.inf)
    upper = np.full(19, np.inf)
    lower[2], upper[2] = 0.45, 0.80
    lower[4], upper[4] = 0.0, 0.58
    lower[5:12], upper[5:12] = limits[15:22, 0], limits[15:22, 1]
    lower[12:19], upper[12:19] = limits[22:29, 0], limits[22:29, 1]
    regularisation = 0.03

    def residual(state):
        qpos = robot.qpos_from_state(qpos_ref, state)
        poses = robot.hand_poses(qpos)
        parts = [(poses[:, :3, 3] - targets).ravel()]
        if facing is not None:
            directions = np.stack([poses[h, :3, :3] @ PALM_AXES[h] for h in range(2)])
            parts.append(PALM_WEIGHT * (directions - facing).ravel())
        return np.concatenate([*parts, regularisation * (state - state0)])

    def jacobian(state):
        qpos = robot.qpos_from_state(qpos_ref, state)
        full = robot.hand_jacobian(qpos)
        rows = [full[:, :3, :].reshape(6, 19)]
        if facing is not None:
            poses = robot.hand_poses(qpos)
            for h in range(2):
                direction = poses[h, :3, :3] @ PALM_AXES[h]
                skew = np.array(
                    [
                        [0, -direction[2], direction[1]],
                        [direction[2], 0, -direction[0]],
                        [-direction[1], direction[0], 0],
                    ]
                )
                rows.append(PALM_WEIGHT * (-skew @ full[h, 3:6, :]))  # d(R a)/dq = ω × (R a)
        return np.vstack([*rows, regularisation * np.eye(19)])

    start = np.clip(state0, lower + 1e-9, upper - 1e-9)
    result = least_squares(
        residual, start, jac=jacobian, bounds=(lower, upper), xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400
    )
    return result.x


def build_scenario(
    object_name: str, azimuth_deg: float, *, width: int = 640, height: int = 480, distance: float | None = None
) -> Scenario:
    robot = Robot.g1()
    scene = Scene.default(object_name, distance=distance, azimuth_deg=azimuth_deg, width=width, height=height)
    model = scene.object
    pose = scene.object_pose
    regions = [model.contact_region(Hand.LEFT), model.contact_region(Hand.RIGHT)]
    contact_points = np.array([pose[:3, :3] @ r.point + pose[:3, 3] for r in regions])
    normals = np.array([pose[:3, :3] @ r.normal for r in regions])
    palm_targets = contact_points + PALM_STANDOFF * normals

    qpos_ref = scene.robot_qpos.copy()
    state0 = robot.state_from_qpos(qpos_ref)
    state0[0] = pose[0, 3] - 0.45 - 0.5 * float(model.extents[0])
    state0[4] = 0.2
    contact_state = _ik(robot, qpos_ref, state0, palm_targets, -normals)
    approach = palm_targets + 0.15 * normals + np.array([-0.35, 0.0, 0.05])  # from the robot's side
    pre_state = _ik(robot, qpos_ref, contact_state, approach)
    lifted_state = _ik(robot, qpos_ref, contact_state, palm_targets + [0.0, 0.0, LIFT_HEIGHT], -normals)

    states, object_poses = [], []
    for frame in range(FRAME_COUNT):
        if frame <= CONTACT_FRAME:
            s = frame / CONTACT_FRAME
            blend = 10 * s**3 - 15 * s**4 + 6 * s**5
            state = pre_state + blend * (contact_state - pre_state)
            lift = 0.0
        elif frame < LIFT_START:
            state, lift = contact_state, 0.0
        else:
            s = (frame - LIFT_START) / (FRAME_COUNT - 1 - LIFT_START)
            blend = 10 * s**3 - 15 * s**4 + 6 * s**5
            state = contact_state + blend * (lifted_state - contact_state)
            lift = blend * LIFT_HEIGHT
        states.append(robot.qpos_from_state(qpos_ref, state))
        object_pose = pose.copy()
        object_pose[2, 3] += lift
        object_poses.append(object_pose)
    qpos = np.array(states)
    truth = RenderedTruth(scene, qpos, np.array(object_poses), robot, TruthQuality.FAST)
    segmentation = truth.frame(CONTACT_FRAME).segmentation
    pixels = (
        int(np.count_nonzero(segmentation == SegmentLabel.LEFT_HAND)),
        int(np.count_nonzero(segmentation == SegmentLabel.RIGHT_HAND)),
    )
    return Scenario(scene, truth, FakeVideo(RenderedFrames(truth), FPS), qpos, contact_points, CONTACT_FRAME, pixels)
