"""Re-timing of the recorded walk (:mod:`genhoi.retime`, issue 15 item 1), on closed-form walks: a constant-speed
straight walk whose legs swing with a known period, stretched to a longer path (or shortened) by whole gait
cycles, keeps its speed (finite differences of the root against the walk's speed), its cadence (the legs' period
against the closed form) and reaches the goal; the re-targeting with ``RETIMED`` moves the key frame by the
inserted cycles and puts the root there on the terminal solve."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.optimize import RootPath, TerminalConstraints, retarget_with_result
from genhoi.retime import LEG_COLUMNS, RetargetTiming, RetimeSettings, gait_period, retime_walk, walk_frames
from genhoi.trajectory import Trajectory

FPS = 30.0
SPEED = 0.4  # m/s
PERIOD = 30  # frames of one gait cycle (1 s)
WALK_START, WALK_STOP, KEY = 15, 15 + 3 * PERIOD, 130
HEADING = 0.3  # rad, the walk's direction in the world


def straight_walk(frames: int = 160) -> np.ndarray:
    """``(frames, 36)``: standing until ``WALK_START``, then ``SPEED`` along ``HEADING`` for three gait cycles
    (the legs ``0.3 sin(2π t / PERIOD)`` with a per-joint phase), then standing until the end."""
    qpos = np.zeros((frames, 36))
    index = np.arange(frames)
    walking = np.clip(index - WALK_START, 0, WALK_STOP - WALK_START)
    direction = np.array([np.cos(HEADING), np.sin(HEADING)])
    qpos[:, :2] = (SPEED * walking / FPS)[:, None] * direction
    qpos[:, 2] = 0.75
    qpos[:, 3:7] = Rotation.from_euler("z", HEADING).as_quat(scalar_first=True)
    phases = np.linspace(0.0, np.pi, 12)
    swing = 0.3 * np.sin(2 * np.pi * walking[:, None] / PERIOD + phases[None])
    qpos[:, LEG_COLUMNS] = np.where(((index >= WALK_START) & (index <= WALK_STOP))[:, None], swing, 0.0)
    return qpos


def walk_speeds(qpos: np.ndarray, start: int, stop: int) -> np.ndarray:
    return np.linalg.norm(np.diff(qpos[start : stop + 1, :2], axis=0), axis=1) * FPS


def goal_at(qpos: np.ndarray, extra_m: float) -> np.ndarray:
    """A goal ``extra_m`` (m) farther from frame 0's root than the key frame's root, on the walk's line."""
    direction = np.array([np.cos(HEADING), np.sin(HEADING)])
    return qpos[KEY, :2] + extra_m * direction


def test_the_walk_and_its_period_are_found():
    qpos = straight_walk()
    start, stop = walk_frames(qpos, KEY, 0.05)
    assert WALK_START < start <= WALK_START + 5  # 0.05 m at 0.4 m/s: the fourth frame
    assert stop == WALK_STOP - 3  # within 0.05 m of the stop from the frame 4 before it
    lag, correlation = gait_period(qpos[start:stop, LEG_COLUMNS], 15, 48)
    assert lag == PERIOD and correlation > 0.99


@pytest.mark.parametrize("cycles", [1, 2, 4])
def test_a_longer_path_gets_more_cycles_at_the_same_speed_and_cadence(cycles):
    qpos = straight_walk()
    step = SPEED * PERIOD / FPS  # m per cycle
    result = retime_walk(qpos, FPS, KEY, goal_at(qpos, cycles * step))
    assert result.cycles == cycles and result.period_frames == PERIOD
    np.testing.assert_allclose(result.cycle_displacement, step * np.array([np.cos(HEADING), np.sin(HEADING)]))
    assert len(result.qpos) == len(qpos) + cycles * PERIOD
    assert result.key_frame == KEY + cycles * PERIOD
    np.testing.assert_allclose(result.qpos[result.key_frame, :2], goal_at(qpos, cycles * step), atol=1e-12)
    stop = WALK_STOP + cycles * PERIOD
    speeds = walk_speeds(result.qpos, WALK_START, stop)
    np.testing.assert_allclose(speeds, SPEED, rtol=1e-9)  # the video's speed throughout the longer walk
    assert walk_speeds(result.qpos, stop, result.key_frame).max() < 1e-12  # then standing, as recorded
    # the legs keep the closed form's cadence: the same sine, continued over the inserted cycles
    walking = np.arange(stop - WALK_START + 1)
    phases = np.linspace(0.0, np.pi, 12)
    expected = 0.3 * np.sin(2 * np.pi * walking[:, None] / PERIOD + phases[None])
    np.testing.assert_allclose(result.qpos[WALK_START : stop + 1, LEG_COLUMNS], expected, atol=1e-12)
    # the frames after the walk are the recorded ones, moved by the inserted displacement
    np.testing.assert_array_equal(result.qpos[result.key_frame :, 2:], qpos[KEY:, 2:])
    np.testing.assert_array_equal(result.qpos[: WALK_START + 1], qpos[: WALK_START + 1])
    # the time map: each frame's joints and height are those of the recorded frame it names
    assert len(result.source_frames) == len(result.qpos) and result.source_frames[result.key_frame] == KEY
    np.testing.assert_array_equal(result.qpos[:, 2:], qpos[result.source_frames, 2:])


def test_a_shorter_path_loses_cycles_at_the_same_speed():
    qpos = straight_walk()
    step = SPEED * PERIOD / FPS
    result = retime_walk(qpos, FPS, KEY, goal_at(qpos, -1.1 * step))  # one cycle: the rest is shortened
    assert result.cycles == -1 and result.key_frame == KEY - PERIOD and len(result.qpos) == len(qpos) - PERIOD
    np.testing.assert_allclose(result.qpos[result.key_frame, :2], goal_at(qpos, -step), atol=1e-12)
    np.testing.assert_allclose(walk_speeds(result.qpos, WALK_START, WALK_STOP - PERIOD), SPEED, rtol=1e-9)
    assert len(result.source_frames) == len(result.qpos) and result.source_frames[result.key_frame] == KEY
    np.testing.assert_array_equal(result.qpos[:, 2:], qpos[result.source_frames, 2:])
    # far nearer than the walk: at most the walk's own cycles go (three here, the walk is 3 periods)
    nearest = retime_walk(qpos, FPS, KEY, qpos[0, :2])
    assert nearest.cycles == -2  # the walk between start and stop holds two whole periods


def test_the_right_length_or_no_walk_leaves_the_trajectory_unchanged():
    qpos = straight_walk()
    same = retime_walk(qpos, FPS, KEY, goal_at(qpos, 0.1))  # 1.3 m of a 1.2 m walk: within max_stretch 1.1
    assert same.cycles == 0 and same.period_frames == PERIOD and same.key_frame == KEY
    longer = retime_walk(qpos, FPS, KEY, goal_at(qpos, 0.2))  # 1.4 m: more than 1.1 × 1.2 m, so a cycle more
    assert longer.cycles == 1
    shorter = retime_walk(qpos, FPS, KEY, goal_at(qpos, -0.3))  # 0.9 m: a cycle less would stretch 0.8 m by 1.125
    assert shorter.cycles == 0
    assert retime_walk(qpos, FPS, KEY, goal_at(qpos, 0.2), RetimeSettings(max_stretch=1.2)).cycles == 0
    np.testing.assert_array_equal(same.qpos, qpos)
    gliding = qpos.copy()
    gliding[:, LEG_COLUMNS] = 0.0  # the root moves, the legs do not: no gait to repeat
    still = retime_walk(gliding, FPS, KEY, goal_at(qpos, 2.0))
    assert still.cycles == 0 and still.period_frames == 0
    np.testing.assert_array_equal(still.qpos, gliding)


def test_bad_input_is_refused():
    qpos = straight_walk()
    with pytest.raises(ShapeError, match="qpos"):
        retime_walk(qpos[:, :30], FPS, KEY, np.zeros(2))
    with pytest.raises(ShapeError, match="goal_xy"):
        retime_walk(qpos, FPS, KEY, np.zeros(3))
    with pytest.raises(InvalidInputError, match="key_frame"):
        retime_walk(qpos, FPS, len(qpos), np.zeros(2))
    with pytest.raises(InvalidInputError, match="fps"):
        retime_walk(qpos, 0.0, KEY, np.zeros(2))
    with pytest.raises(InvalidInputError, match="qpos, goal_xy"):
        retime_walk(qpos, FPS, KEY, np.array([np.nan, 0.0]))
    with pytest.raises(InvalidInputError, match="max_stretch"):
        RetimeSettings(max_stretch=0.9)
    with pytest.raises(InvalidInputError, match="min_period_s"):
        RetimeSettings(min_period_s=2.0, max_period_s=1.0)


def test_retimed_retargeting_moves_the_key_frame_and_reaches_the_solved_root():
    robot = genhoi.Robot.g1()
    qpos = straight_walk()
    qpos[:, 7:] = np.where(np.abs(qpos[:, 7:]) > 0, qpos[:, 7:], robot.default_qpos()[7:])
    qpos[:, 7 + 14] = 0.3  # waist pitch
    recorded = np.eye(4)
    recorded[:2, 3] = qpos[KEY, :2] + 0.45 * np.array([np.cos(HEADING), np.sin(HEADING)])
    recorded[:3, :3] = Rotation.from_euler("z", HEADING).as_matrix()
    recorded[2, 3] = 0.55
    hands = np.tile(np.eye(4), (2, 1, 1))
    hands[:, :3, 3] = [[0.0, 0.16, 0.0], [0.0, -0.16, 0.0]]
    constraints = TerminalConstraints.from_world(recorded @ hands, recorded, KEY)
    moved = recorded.copy()
    moved[:2, 3] += 2 * SPEED * PERIOD / FPS * np.array([np.cos(HEADING), np.sin(HEADING)])  # two cycles on
    trajectory = Trajectory(qpos, fps=FPS)
    blend = retarget_with_result(
        trajectory, None, constraints, moved, robot=robot, recorded_object_pose=recorded, root_path=RootPath.SIMILARITY
    )
    retimed = retarget_with_result(trajectory, None, constraints, moved, robot=robot, recorded_object_pose=recorded,
                                   root_path=RootPath.SIMILARITY, timing=RetargetTiming.RETIMED)  # fmt: skip
    assert blend.key_frame == KEY and blend.cycles == 0 and len(blend.trajectory.qpos) == len(qpos)
    assert retimed.cycles == 2 and retimed.key_frame == KEY + 2 * PERIOD
    assert len(retimed.trajectory.qpos) == len(qpos) + 2 * PERIOD
    np.testing.assert_allclose(retimed.terminal.qpos, blend.terminal.qpos)  # the same terminal solve
    np.testing.assert_allclose(retimed.trajectory.qpos[retimed.key_frame, :3], retimed.terminal.qpos[:3], atol=1e-9)
    # the re-timed walk keeps the recorded speed up to the similarity's small remainder (the solved root vs the
    # recorded key frame moved by the two cycles: a straight path scales its speed by the ratio of the lengths);
    # the paper's blend walks the two extra cycles (0.8 m) in the recorded time
    origin = qpos[0, :2]
    remainder = np.linalg.norm(retimed.terminal.qpos[:2] - origin) / np.linalg.norm(goal_at(qpos, 0.8) - origin)
    assert abs(remainder - 1.0) < 0.1
    frames = slice(WALK_START, WALK_START + 20)
    np.testing.assert_allclose(walk_speeds(retimed.trajectory.qpos[frames], 0, 19), SPEED * remainder, rtol=1e-6)
    assert walk_speeds(blend.trajectory.qpos[frames], 0, 19).mean() > 1.5 * SPEED
