"""Trajectory formats: round trips, quaternion order at the file boundary, validation."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import genhoi
from genhoi.trajectory import wxyz_to_xyzw, xyzw_to_wxyz


def _trajectory(frames=40, seed=0, fps=30.0):
    rng = np.random.default_rng(seed)
    qpos = np.zeros((frames, 36))
    qpos[:, :3] = np.cumsum(rng.normal(scale=0.01, size=(frames, 3)), axis=0)
    qpos[:, 3:7] = xyzw_to_wxyz(Rotation.from_rotvec(rng.normal(scale=0.5, size=(frames, 3))).as_quat())
    qpos[:, 7:] = rng.uniform(-1, 1, size=(frames, 29))
    return genhoi.Trajectory(qpos, fps)


def test_npz_round_trip(tmp_path):
    trajectory = _trajectory()
    loaded = genhoi.Trajectory.load(trajectory.save(tmp_path / "motion.npz"))
    np.testing.assert_array_equal(loaded.qpos, trajectory.qpos)
    assert loaded.fps == trajectory.fps and loaded.joint_names == trajectory.joint_names


def test_gmr_pickle_round_trip_and_order(tmp_path):
    trajectory = _trajectory()
    path = trajectory.to_gmr_pickle(tmp_path / "motion.pkl")
    with open(path, "rb") as handle:
        raw = pickle.load(handle)
    # GMR stores xyzw: scipy (xyzw) must read the same rotation as our wxyz
    np.testing.assert_allclose(
        Rotation.from_quat(raw["root_rot"]).as_matrix(),
        Rotation.from_quat(trajectory.root_quat_wxyz, scalar_first=True).as_matrix(),
        atol=1e-12,
    )
    loaded = genhoi.Trajectory.from_gmr_pickle(path)
    np.testing.assert_allclose(loaded.qpos, trajectory.qpos, atol=1e-9)


def test_csv_round_trip_and_order(tmp_path):
    trajectory = _trajectory()
    path = trajectory.to_csv(tmp_path / "motion.csv")
    raw = np.loadtxt(path, delimiter=",")
    np.testing.assert_allclose(raw[:, 3:7], trajectory.root_quat_wxyz[:, [1, 2, 3, 0]], atol=1e-15)
    loaded = genhoi.Trajectory.from_csv(path)
    np.testing.assert_allclose(loaded.qpos, trajectory.qpos, atol=1e-9)


def test_hdmi_motion_npz(tmp_path):
    trajectory = _trajectory(fps=50.0)
    frames = len(trajectory)
    body_pos = np.zeros((frames, 3, 3))
    body_pos[:, 0] = trajectory.root_pos
    body_quat = np.tile([1.0, 0, 0, 0], (frames, 3, 1))
    body_quat[:, 0] = trajectory.root_quat_wxyz
    path = tmp_path / "motion.npz"
    np.savez(path, joint_pos=trajectory.joints, body_pos_w=body_pos, body_quat_w=body_quat)
    loaded = genhoi.Trajectory.from_hdmi_npz(path)
    assert loaded.fps == 50.0
    np.testing.assert_allclose(loaded.qpos, trajectory.qpos, atol=1e-12)
    np.testing.assert_allclose(genhoi.Trajectory.load(path).qpos, trajectory.qpos, atol=1e-12)


def test_resample_against_scipy():
    trajectory = _trajectory(frames=25, fps=24.0)
    resampled = trajectory.resample(30.0)
    assert resampled.fps == 30.0
    assert len(resampled) == int(np.floor(trajectory.duration * 30 + 1e-9)) + 1
    times = resampled.times
    for column in (0, 1, 2, 10, 35):
        expected = np.interp(times, trajectory.times, trajectory.qpos[:, column])
        np.testing.assert_allclose(resampled.qpos[:, column], expected)
    slerp = Slerp(trajectory.times, Rotation.from_quat(trajectory.root_quat_wxyz, scalar_first=True))
    np.testing.assert_allclose(
        Rotation.from_quat(resampled.root_quat_wxyz, scalar_first=True).as_matrix(), slerp(times).as_matrix(), atol=1e-9
    )


def test_quaternion_helpers_are_inverse():
    q = np.random.default_rng(1).normal(size=(5, 4))
    np.testing.assert_array_equal(wxyz_to_xyzw(xyzw_to_wxyz(q)), q)


def test_quaternion_helpers_on_known_values():
    """Independent of each other: a 90° turn about z is xyzw (0, 0, s, s) = wxyz (s, 0, 0, s), s = √½,
    as scipy (xyzw) writes it; and the GMR pickle stores it in xyzw."""
    from scipy.spatial.transform import Rotation

    s = np.sqrt(0.5)
    xyzw = Rotation.from_euler("z", 90, degrees=True).as_quat()
    np.testing.assert_allclose(xyzw, [0.0, 0.0, s, s], atol=1e-15)
    np.testing.assert_allclose(xyzw_to_wxyz(xyzw), [s, 0.0, 0.0, s], atol=1e-15)
    np.testing.assert_array_equal(wxyz_to_xyzw([1.0, 2.0, 3.0, 4.0]), [2.0, 3.0, 4.0, 1.0])
    np.testing.assert_array_equal(xyzw_to_wxyz([[1.0, 2.0, 3.0, 4.0]]), [[4.0, 1.0, 2.0, 3.0]])
    import mujoco  # MuJoCo's own wxyz: the same turn maps x to y

    rotated = np.zeros(3)
    mujoco.mju_rotVecQuat(rotated, np.array([1.0, 0.0, 0.0]), xyzw_to_wxyz(xyzw))
    np.testing.assert_allclose(rotated, [0.0, 1.0, 0.0], atol=1e-15)


def test_validation_errors(tmp_path):
    with pytest.raises(genhoi.ShapeError, match="qpos"):
        genhoi.Trajectory(np.zeros((10, 35)))
    qpos = _trajectory().qpos
    qpos[3, 12] = np.nan
    with pytest.raises(genhoi.NonFiniteError, match="frame 3"):
        genhoi.Trajectory(qpos)
    qpos = _trajectory().qpos
    qpos[5, 3:7] = [2, 0, 0, 0]
    with pytest.raises(genhoi.InvalidInputError, match="quaternion"):
        genhoi.Trajectory(qpos)
    with pytest.raises(genhoi.InvalidInputError, match="fps"):
        genhoi.Trajectory(_trajectory().qpos, fps=0)
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("1,2,3\n")
    with pytest.raises(genhoi.ShapeError, match="columns"):
        genhoi.Trajectory.from_csv(bad_csv)
    not_pickle = tmp_path / "x.pkl"
    not_pickle.write_bytes(b"garbage")
    with pytest.raises(genhoi.FileFormatError):
        genhoi.Trajectory.from_gmr_pickle(not_pickle)
    with open(tmp_path / "wrong.pkl", "wb") as handle:
        pickle.dump({"fps": 30}, handle)
    with pytest.raises(genhoi.FileFormatError, match="missing"):
        genhoi.Trajectory.from_gmr_pickle(tmp_path / "wrong.pkl")


def test_save_is_atomic_on_failure(tmp_path, monkeypatch):
    trajectory = _trajectory()
    target = trajectory.save(tmp_path / "motion.npz")
    before = target.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError):
        _trajectory(seed=3).save(target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["motion.npz"]


def test_resampling_an_absurd_frame_rate_is_refused():
    """A subnormal fps makes the duration infinite: resampling names the fps instead of overflowing
    (found by tests/test_fuzz.py)."""
    from genhoi.errors import InvalidInputError

    qpos = np.zeros((3, 36))
    qpos[:, 3] = 1.0
    trajectory = genhoi.Trajectory(qpos, 2.225073858507e-311)
    with pytest.raises(InvalidInputError, match="fps"):
        trajectory.resample(30.0)
