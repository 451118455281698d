"""Motion sources: the ``gmr`` importer (resampling, start alignment, frame-rate warnings) and
the ``sim`` emulator's monocular error model (statistics over many seeds)."""

from __future__ import annotations

import warnings
import numpy as np
import pytest

from genhoi import Robot, Trajectory
from genhoi.errors import FileFormatError, InvalidInputError, UnknownNameError
from genhoi.rotations import quat_from_yaw, rotate_xy, wrap_angle, yaw_of_quat
from genhoi.sources.motion_gmr import GmrMotionSource, GvhmrFrameRateWarning, HeightAlignment
from genhoi.sim.motion import MonocularErrorModel, SimMotionSource, emulate_recovery
from genhoi.sources.motion_source import MotionSource, get_motion_source
from genhoi.video import Video

ROBOT = Robot.g1()


def canonical_motion(times: np.ndarray) -> np.ndarray:
    """A motion analytic in time: root moving linearly, yaw turning at a constant rate, joints
    linear in time (so linear interpolation / slerp resample it exactly)."""
    qpos = np.zeros((len(times), 36))
    qpos[:, 0] = 0.6 * times
    qpos[:, 1] = -0.2 * times
    qpos[:, 2] = 0.78
    qpos[:, 3:7] = quat_from_yaw(0.3 * times)
    qpos[:, 7:] = 0.05 + 0.02 * times[:, None] * np.linspace(-1, 1, 29)
    return qpos


def transformed(qpos: np.ndarray, offset_xy, yaw: float) -> np.ndarray:
    """``qpos`` moved by the planar rigid transform (rotate by ``yaw`` about the origin, then translate)."""
    out = qpos.copy()
    out[:, :2] = rotate_xy(qpos[:, :2], yaw) + np.asarray(offset_xy)
    yaws = yaw_of_quat(qpos[:, 3:7]) + yaw
    out[:, 3:7] = quat_from_yaw(yaws)
    return out


@pytest.mark.parametrize("file_kind", ["pickle", "csv"])
def test_gmr_import_resamples_and_aligns(tmp_path, file_kind):
    file_fps = 50.0
    times = np.arange(101) / file_fps  # 2 s
    world = transformed(canonical_motion(times), (2.0, -1.0), 0.7)
    motion = Trajectory(world, file_fps)
    if file_kind == "pickle":
        path = motion.to_gmr_pickle(tmp_path / "motion.pkl")
        source = get_motion_source("gmr", path=path)
    else:
        path = motion.to_csv(tmp_path / "motion.csv")
        source = get_motion_source("gmr", path=path, csv_fps=file_fps)
    assert isinstance(source, MotionSource)
    recovered = source.recover()
    assert recovered.fps == 30.0
    assert len(recovered) == 61
    expected = canonical_motion(np.arange(61) / 30.0)
    np.testing.assert_allclose(recovered.qpos[:, :3], expected[:, :3], atol=1e-9)
    np.testing.assert_allclose(recovered.qpos[:, 7:], expected[:, 7:], atol=1e-9)
    dots = np.abs(np.sum(recovered.qpos[:, 3:7] * expected[:, 3:7], axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_gmr_alignment_to_a_given_start_pose_and_floor(tmp_path):
    times = np.arange(31) / 30.0
    qpos = canonical_motion(times)
    qpos[:, 7:] = 0.0
    qpos[:, 2] = ROBOT.spec.standing_height + 0.1  # floating 10 cm above the floor
    path = Trajectory(transformed(qpos, (-3.0, 4.0), -2.0), 30.0).to_gmr_pickle(tmp_path / "m.pkl")
    source = GmrMotionSource(path, start_xy=(1.0, 0.5), start_yaw=0.4, height=HeightAlignment.FEET_ON_FLOOR)
    recovered = source.recover()
    np.testing.assert_allclose(recovered.qpos[0, :2], [1.0, 0.5], atol=1e-12)
    assert yaw_of_quat(recovered.qpos[0, 3:7]) == pytest.approx(0.4, abs=1e-12)
    expected_xy = np.array([1.0, 0.5]) + rotate_xy(qpos[:, :2] - qpos[0, :2], 0.4)
    np.testing.assert_allclose(recovered.qpos[:, :2], expected_xy, atol=1e-9)
    soles = ROBOT.forward_kinematics(recovered.qpos[0], ["left_foot_contact_point", "right_foot_contact_point"])
    assert soles[:, 2, 3].min() == pytest.approx(0.0, abs=1e-9)


def test_gmr_warns_about_non_30fps_video(tmp_path):
    path = Trajectory(canonical_motion(np.arange(30) / 30.0), 30.0).to_gmr_pickle(tmp_path / "m.pkl")
    source = GmrMotionSource(path)
    video_24 = Video(np.zeros((24, 2, 2, 3), np.uint8), fps=24.0)
    with pytest.warns(GvhmrFrameRateWarning, match="30 fps"):
        source.recover(video_24)
    video_30 = Video(np.zeros((30, 2, 2, 3), np.uint8), fps=30.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        source.recover(video_30)


def test_gmr_rejects_unknown_files(tmp_path):
    bad = tmp_path / "motion.txt"
    bad.write_text("nothing")
    with pytest.raises(FileFormatError, match="path"):
        GmrMotionSource(bad).recover()
    with pytest.raises(UnknownNameError):
        get_motion_source("nope")


# -- sim emulator ------------------------------------------------------------------------


def straight_walk(length: float = 2.0, frames: int = 91) -> Trajectory:
    """Walk along +x over ``length`` m, joints at mid-range (never clipped)."""
    qpos = np.zeros((frames, 36))
    qpos[:, 0] = np.linspace(0.0, length, frames)
    qpos[:, 2] = 0.75
    qpos[:, 3] = 1.0
    qpos[:, 7:] = ROBOT.joint_limits.mean(axis=1)
    return Trajectory(qpos, 30.0)


def only(**fields) -> MonocularErrorModel:
    base = MonocularErrorModel.exact()
    return MonocularErrorModel(**{**base.__dict__, **fields})


SEEDS = range(400)


def test_exact_model_is_identity():
    truth = straight_walk()
    recovered, errors = emulate_recovery(truth, MonocularErrorModel.exact(), 3)
    np.testing.assert_allclose(recovered.qpos, truth.qpos, atol=1e-12)
    assert errors.scale == 1.0 and errors.path_length == pytest.approx(2.0)


def test_scale_error_statistics():
    truth = straight_walk()
    model = only(scale_range=(0.7, 1.3))
    ratios = []
    for seed in SEEDS:
        recovered, errors = emulate_recovery(truth, model, seed)
        ratio = (recovered.qpos[-1, 0] - recovered.qpos[0, 0]) / 2.0
        assert ratio == pytest.approx(errors.scale, abs=1e-12)
        np.testing.assert_allclose(recovered.qpos[:, 2], truth.qpos[:, 2], atol=1e-12)  # height not scaled
        ratios.append(ratio)
    ratios = np.array(ratios)
    assert ratios.min() >= 0.7 and ratios.max() <= 1.3
    assert ratios.mean() == pytest.approx(1.0, abs=0.03)
    assert ratios.std() == pytest.approx(0.6 / np.sqrt(12), rel=0.1)  # uniform distribution
    assert ratios.min() < 0.75 and ratios.max() > 1.25


def test_yaw_drift_grows_along_the_path():
    truth = straight_walk()
    rates = []
    for seed in SEEDS:
        recovered, errors = emulate_recovery(truth, only(yaw_drift_std=0.05), seed)
        yaw_error = wrap_angle(yaw_of_quat(recovered.qpos[:, 3:7]))
        travelled = truth.qpos[:, 0]
        np.testing.assert_allclose(yaw_error, errors.yaw_drift * travelled, atol=1e-9)
        rates.append(yaw_error[-1] / 2.0)
    rates = np.array(rates)
    assert rates.mean() == pytest.approx(0.0, abs=0.01)
    assert rates.std() == pytest.approx(0.05, rel=0.1)


def test_lateral_drift_grows_along_the_path():
    truth = straight_walk()
    rates = []
    for seed in SEEDS:
        recovered, errors = emulate_recovery(truth, only(lateral_drift_std=0.05), seed)
        np.testing.assert_allclose(recovered.qpos[:, 1], errors.lateral_drift * truth.qpos[:, 0], atol=1e-12)
        np.testing.assert_allclose(recovered.qpos[:, 0], truth.qpos[:, 0], atol=1e-12)
        rates.append(recovered.qpos[-1, 1] / 2.0)
    assert np.std(rates) == pytest.approx(0.05, rel=0.1)
    assert np.mean(rates) == pytest.approx(0.0, abs=0.01)


def test_joint_noise_and_jitter_statistics():
    truth = straight_walk(frames=301)
    biases, jitters = [], []
    for seed in range(100):
        recovered, errors = emulate_recovery(
            truth, only(joint_bias_std=0.03, joint_jitter_std=0.01), seed, ROBOT.joint_limits
        )
        error = recovered.qpos[:, 7:] - truth.qpos[:, 7:]
        np.testing.assert_allclose(error.mean(axis=0), errors.joint_bias, atol=0.004)
        biases.append(errors.joint_bias)
        jitters.append(error - error.mean(axis=0))
    assert np.std(biases) == pytest.approx(0.03, rel=0.05)
    assert np.std(jitters) == pytest.approx(0.01, rel=0.05)


def test_root_jitter_and_height_statistics():
    truth = straight_walk(frames=301)
    model = only(root_height_bias_std=0.02, root_jitter_std=0.005)
    biases, jitters = [], []
    for seed in range(100):
        recovered, errors = emulate_recovery(truth, model, seed)
        error = recovered.qpos[:, :3] - truth.qpos[:, :3]
        biases.append(errors.root_height_bias)
        jitters.append(error - np.array([0.0, 0.0, errors.root_height_bias]))
    assert np.std(biases) == pytest.approx(0.02, rel=0.15)
    assert np.std(jitters) == pytest.approx(0.005, rel=0.05)


def test_sim_source_is_seeded_and_clips_to_limits():
    truth = straight_walk()
    qpos = truth.qpos.copy()
    qpos[:, 7:] = ROBOT.joint_limits[:, 1]  # at the upper limits: noise would push past them
    truth = Trajectory(qpos, 30.0)
    first = get_motion_source("sim", trajectory=truth, seed=5).recover()
    again = SimMotionSource(trajectory=truth, seed=5).recover()
    other = SimMotionSource(trajectory=truth, seed=6).recover()
    np.testing.assert_array_equal(first.qpos, again.qpos)
    assert not np.allclose(first.qpos, other.qpos)
    assert np.all(first.qpos[:, 7:] <= ROBOT.joint_limits[:, 1] + 1e-12)
    assert first.fps == 30.0 and len(first) == len(truth)


def test_error_model_validates():
    with pytest.raises(InvalidInputError, match="scale_range"):
        MonocularErrorModel(scale_range=(1.3, 0.7))
    with pytest.raises(InvalidInputError, match="joint_jitter_std"):
        MonocularErrorModel(joint_jitter_std=-1.0)
    with pytest.raises(InvalidInputError):
        SimMotionSource()


def test_gmr_for_scene_uses_the_scene_start_pose(tmp_path):
    from genhoi.scene import Scene

    scene = Scene.default("box")
    start = ROBOT.default_qpos()
    start[:2] = (0.4, -0.3)
    start[3:7] = quat_from_yaw(0.5)
    scene = Scene(scene.object, scene.object_pose, robot_qpos=start)
    motion = Trajectory(transformed(canonical_motion(np.arange(31) / 30.0), (5.0, 5.0), 2.0), 30.0)
    path = motion.to_csv(tmp_path / "m.csv")
    recovered = GmrMotionSource.for_scene(path, scene).recover()
    np.testing.assert_allclose(recovered.qpos[0, :2], [0.4, -0.3], atol=1e-9)
    assert yaw_of_quat(recovered.qpos[0, 3:7]) == pytest.approx(0.5, abs=1e-9)


def test_task_prompt_defaults_and_override():
    from genhoi.objects import get_object
    from genhoi.sources import task_prompt

    chair = get_object("chair")
    assert task_prompt(chair) == chair.prompt and "backrest" in task_prompt(chair)
    assert task_prompt(chair, "  lift the chair  ") == "lift the chair"
    with pytest.raises(InvalidInputError, match="override"):
        task_prompt(chair, "   ")
