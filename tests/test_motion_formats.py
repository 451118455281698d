"""Motion file formats (genhoi.sources.formats): hand-built files in each layout are read with the right
quaternion order, joint order and frame rate; write → read round trips; detection by content; typed errors."""

from __future__ import annotations

import pickle

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.errors import FileFormatError, InvalidInputError, ShapeError, UnknownJointNameError, UnknownNameError
from genhoi.robot import G1_JOINT_NAMES
from genhoi.sources.formats import (
    MotionFormat,
    ObjectTrajectory,
    WholeBodyLayout,
    detect_format,
    read_motion_record,
    write_motion,
)

#: the G1's joints in Isaac Lab's (breadth-first) order, as BeyondMimic-style trackers store them — typed out
#: by hand, not derived from genhoi's order
ISAAC_ORDER = (
    "left_hip_pitch_joint", "right_hip_pitch_joint", "waist_yaw_joint", "left_hip_roll_joint",
    "right_hip_roll_joint", "waist_roll_joint", "left_hip_yaw_joint", "right_hip_yaw_joint", "waist_pitch_joint",
    "left_knee_joint", "right_knee_joint", "left_shoulder_pitch_joint", "right_shoulder_pitch_joint",
    "left_ankle_pitch_joint", "right_ankle_pitch_joint", "left_shoulder_roll_joint", "right_shoulder_roll_joint",
    "left_ankle_roll_joint", "right_ankle_roll_joint", "left_shoulder_yaw_joint", "right_shoulder_yaw_joint",
    "left_elbow_joint", "right_elbow_joint", "left_wrist_roll_joint", "right_wrist_roll_joint",
    "left_wrist_pitch_joint", "right_wrist_pitch_joint", "left_wrist_yaw_joint", "right_wrist_yaw_joint",
)  # fmt: skip


def _motion(frames: int = 30, seed: int = 0, fps: float = 50.0) -> genhoi.Trajectory:
    """A smooth random motion: root drifting and turning, joints within ±0.5 rad."""
    rng = np.random.default_rng(seed)
    times = np.arange(frames) / fps
    qpos = np.zeros((frames, 36))
    qpos[:, :3] = np.array([0.3, -0.2, 0.75]) + np.outer(times, rng.normal(scale=0.3, size=3))
    rotvec = rng.normal(scale=0.4, size=3) + np.outer(times, rng.normal(scale=0.8, size=3))
    qpos[:, 3:7] = Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)
    phases = rng.uniform(0, 2 * np.pi, size=29)
    qpos[:, 7:] = 0.5 * np.sin(2.0 * times[:, None] + phases)
    return genhoi.Trajectory(qpos, fps)


def _object(motion: genhoi.Trajectory, seed: int = 1) -> ObjectTrajectory:
    rng = np.random.default_rng(seed)
    frames = len(motion)
    positions = np.array([1.0, 0.1, 0.9]) + np.cumsum(rng.normal(scale=0.003, size=(frames, 3)), axis=0)
    quaternions = Rotation.from_rotvec(np.outer(np.arange(frames), [0.0, 0.0, 0.02])).as_quat(scalar_first=True)
    return ObjectTrajectory(positions, quaternions, motion.fps)


# -- the whole-body-tracking layout, hand-built ------------------------------------------------------------------


def test_hand_built_root_and_joints_file_with_isaac_joint_order(tmp_path):
    motion = _motion()
    columns = [G1_JOINT_NAMES.index(name) for name in ISAAC_ORDER]
    joint_pos = np.concatenate([motion.qpos[:, :7], motion.joints[:, columns]], axis=1)  # (T, 36), root wxyz
    joint_vel = np.zeros((len(motion), 35))
    path = tmp_path / "motion.npz"
    np.savez(path, fps=np.array([50]), joint_pos=joint_pos, joint_vel=joint_vel, joint_names=np.array(ISAAC_ORDER))
    record = read_motion_record(path)
    assert record.format is MotionFormat.WHOLE_BODY_NPZ and record.layout is WholeBodyLayout.ROOT_AND_JOINTS
    assert record.trajectory.fps == 50.0 and record.object_trajectory is None
    np.testing.assert_allclose(record.trajectory.qpos, motion.qpos, atol=1e-12)
    # a joint checked by name: the right elbow is column 7 + 22 of the Isaac-ordered file
    np.testing.assert_array_equal(record.trajectory.joints[:, G1_JOINT_NAMES.index("right_elbow_joint")],
                                  joint_pos[:, 7 + 22])  # fmt: skip
    # the error message of the old reader: (T, 36) is now read, by Trajectory.load and from_hdmi_npz alike
    np.testing.assert_allclose(genhoi.Trajectory.from_hdmi_npz(path).qpos, motion.qpos, atol=1e-12)
    np.testing.assert_allclose(genhoi.Trajectory.load(path).qpos, motion.qpos, atol=1e-12)


def test_hand_built_joints_file_takes_the_root_from_the_pelvis_body(tmp_path):
    motion = _motion(fps=30.0)
    frames = len(motion)
    body_names = np.array(["torso_link", "pelvis", "left_wrist_yaw_link"])  # the root is not body 0
    body_pos = np.zeros((frames, 3, 3))
    body_pos[:, 1] = motion.root_pos
    body_pos[:, 0] = motion.root_pos + [0, 0, 0.3]
    body_quat = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 3, 1))
    body_quat[:, 1] = motion.root_quat_wxyz
    path = tmp_path / "motion.npz"
    np.savez(path, fps=np.float32(30.0), joint_pos=motion.joints, body_pos_w=body_pos, body_quat_w=body_quat,
             body_names=body_names)  # fmt: skip
    record = read_motion_record(path)
    assert record.layout is WholeBodyLayout.JOINTS and record.trajectory.fps == 30.0
    np.testing.assert_allclose(record.trajectory.qpos, motion.qpos, atol=1e-12)


def test_a_whole_body_file_keeps_its_frame_rate_and_defaults_to_50(tmp_path):
    motion = _motion(frames=5)
    path = tmp_path / "motion.npz"
    np.savez(path, joint_pos=motion.qpos)
    assert genhoi.Trajectory.load(path).fps == 50.0
    np.savez(path, joint_pos=motion.qpos, fps=np.array(120.0))
    assert genhoi.Trajectory.load(path).fps == 120.0


def test_hand_built_object_trajectory_is_read(tmp_path):
    motion = _motion()
    frames = len(motion)
    positions = np.tile([1.2, 0.0, 0.8], (frames, 1))
    positions[20:, 2] += np.linspace(0.01, 0.2, frames - 20)  # lifted from frame 20 on
    yaw = np.deg2rad(30.0)
    quaternions = np.tile([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)], (frames, 1))  # wxyz, about +z
    path = tmp_path / "motion.npz"
    np.savez(path, fps=50.0, joint_pos=motion.qpos, object_pos_w=positions, object_quat_w=quaternions)
    record = read_motion_record(path)
    obj = record.object_trajectory
    assert obj is not None and len(obj) == frames and obj.fps == 50.0
    np.testing.assert_allclose(obj.positions, positions)
    expected = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    np.testing.assert_allclose(obj.poses()[0, :3, :3], expected, atol=1e-12)
    assert obj.first_motion_frame() == 19


# -- round trips ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("layout", list(WholeBodyLayout))
def test_whole_body_round_trip_with_object(tmp_path, layout, g1):
    motion = _motion()
    obj = _object(motion)
    path = write_motion(motion, tmp_path / "motion.npz", MotionFormat.WHOLE_BODY_NPZ, layout=layout,
                        object_trajectory=obj, robot=g1)  # fmt: skip
    record = read_motion_record(path)
    assert record.format is MotionFormat.WHOLE_BODY_NPZ and record.layout is layout
    assert record.trajectory.fps == motion.fps and record.trajectory.joint_names == G1_JOINT_NAMES
    _assert_same_motion(record.trajectory, motion)
    np.testing.assert_allclose(record.object_trajectory.positions, obj.positions, atol=1e-9)
    np.testing.assert_allclose(record.object_trajectory.quaternions_wxyz, obj.quaternions_wxyz, atol=1e-9)
    with np.load(path) as archive:
        expected = (len(motion), 36 if layout is WholeBodyLayout.ROOT_AND_JOINTS else 29)
        assert archive["joint_pos"].shape == expected
        assert archive["joint_vel"].shape == (len(motion), expected[1] - 1 if expected[1] == 36 else 29)
        assert archive["fps"].shape == (1,)


def test_written_bodies_match_mujoco(tmp_path, g1, g1_mujoco):
    """The bodies the writer computes are MuJoCo's own forward kinematics and velocities of the G1 MJCF."""
    motion = _motion(frames=12, fps=100.0)
    path = motion.to_whole_body_npz(tmp_path / "motion.npz", layout="root_and_joints", robot=g1)
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    names = [str(name) for name in arrays["body_names"]]
    model, data = g1_mujoco, mujoco.MjData(g1_mujoco)
    checked = ["pelvis", "torso_link", "left_wrist_yaw_link", "right_ankle_roll_link", "right_elbow_link"]
    for frame in (0, 5, 11):
        data.qpos[:] = motion.qpos[frame]
        mujoco.mj_kinematics(model, data)
        for body in checked:
            index, mj = names.index(body), model.body(body).id
            np.testing.assert_allclose(arrays["body_pos_w"][frame, index], data.xpos[mj], atol=1e-9)
            quat = arrays["body_quat_w"][frame, index]
            assert abs(abs(quat @ data.xquat[mj]) - 1.0) < 1e-9  # the same rotation (q and −q)
    # MuJoCo's qvel layout from its own finite difference of two qpos (root angular velocity in the root frame)
    frame, step = 6, 1.0 / motion.fps
    qvel = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, qvel, 2 * step, motion.qpos[frame - 1], motion.qpos[frame + 1])
    np.testing.assert_allclose(arrays["joint_vel"][frame], qvel, atol=2e-3)
    # the world-frame angular velocity of the pelvis is the root-frame one rotated to the world
    rotation = Rotation.from_quat(motion.root_quat_wxyz[frame], scalar_first=True).as_matrix()
    np.testing.assert_allclose(arrays["body_ang_vel_w"][frame, 0], rotation @ qvel[3:6], atol=2e-3)


def test_genhoi_npz_round_trip(tmp_path):
    motion = _motion(fps=24.0)
    path = write_motion(motion, tmp_path / "motion.npz", MotionFormat.GENHOI_NPZ)
    assert detect_format(path) is MotionFormat.GENHOI_NPZ
    loaded = genhoi.Trajectory.load(path)
    np.testing.assert_array_equal(loaded.qpos, motion.qpos)
    assert loaded.fps == 24.0


def test_genhoi_npz_with_the_objects_poses(tmp_path):
    """``object_poses (T, 4, 4)`` (the sim demonstrator's ``ground_truth_motion.npz`` layout): hand-built, read as
    the object trajectory (quaternions wxyz against scipy's); written and read back within 1e-9; malformed poses
    refused with typed errors."""
    motion = _motion(fps=24.0)
    rotations = Rotation.from_rotvec(np.outer(np.arange(len(motion)), [0.01, -0.02, 0.05]))
    poses = np.tile(np.eye(4), (len(motion), 1, 1))
    poses[:, :3, :3] = rotations.as_matrix()
    poses[:, :3, 3] = np.array([1.5, 0.2, 0.3]) + 0.01 * np.arange(len(motion))[:, None]
    path = tmp_path / "ground_truth_motion.npz"
    np.savez(path, qpos=motion.qpos, fps=np.float64(24.0), joint_names=np.array(G1_JOINT_NAMES), object_poses=poses)
    record = read_motion_record(path)
    assert record.format is MotionFormat.GENHOI_NPZ and record.object_trajectory is not None
    np.testing.assert_allclose(record.object_trajectory.positions, poses[:, :3, 3], atol=1e-12)
    expected = rotations.as_quat(scalar_first=True)
    dots = np.abs(np.sum(record.object_trajectory.quaternions_wxyz * expected, axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)  # the same rotation (q and −q alike)
    assert record.object_trajectory.fps == 24.0
    written = read_motion_record(write_motion(motion, tmp_path / "again.npz", MotionFormat.GENHOI_NPZ,
                                              object_trajectory=record.object_trajectory))  # fmt: skip
    np.testing.assert_allclose(written.object_trajectory.poses(), poses, atol=1e-9)
    np.testing.assert_array_equal(written.trajectory.qpos, motion.qpos)
    bare = write_motion(motion, tmp_path / "bare.npz", MotionFormat.GENHOI_NPZ)
    assert read_motion_record(bare).object_trajectory is None
    sheared = poses.copy()
    sheared[3, 0, 1] += 0.1
    short = poses[:-1]
    for bad, error, match in ((sheared, FileFormatError, "frame 3 is not a rigid"), (short, ShapeError, "4, 4"),
                              (np.full_like(poses, np.nan), FileFormatError, "non-finite")):  # fmt: skip
        np.savez(tmp_path / "bad.npz", qpos=motion.qpos, object_poses=bad)
        with pytest.raises(error, match=match):
            read_motion_record(tmp_path / "bad.npz")


def test_gmr_pickle_hand_built_xyzw_and_round_trip(tmp_path):
    motion = _motion(fps=30.0)
    xyzw = Rotation.from_quat(motion.root_quat_wxyz, scalar_first=True).as_quat()  # scipy's default: xyzw
    path = tmp_path / "gmr_output"  # no suffix: detected by content
    with open(path, "wb") as handle:
        pickle.dump({"fps": 30, "root_pos": motion.root_pos, "root_rot": xyzw, "dof_pos": motion.joints,
                     "local_body_pos": None, "link_body_list": None}, handle)  # fmt: skip
    assert detect_format(path) is MotionFormat.GMR_PICKLE
    np.testing.assert_allclose(genhoi.Trajectory.load(path).qpos, motion.qpos, atol=1e-12)
    written = write_motion(motion, tmp_path / "again.pkl", MotionFormat.GMR_PICKLE)
    _assert_same_motion(read_motion_record(written).trajectory, motion)


def test_csv_hand_built_xyzw_and_round_trip(tmp_path):
    motion = _motion(frames=8, fps=30.0)
    rows = np.concatenate([motion.root_pos, motion.root_quat_wxyz[:, [1, 2, 3, 0]], motion.joints], axis=1)
    path = tmp_path / "motion.txt"
    path.write_text("\n".join(",".join(f"{value:.17g}" for value in row) for row in rows) + "\n")
    assert detect_format(path) is MotionFormat.GMR_CSV
    loaded = genhoi.Trajectory.load(path, csv_fps=60.0)
    assert loaded.fps == 60.0
    np.testing.assert_allclose(loaded.qpos, motion.qpos, atol=1e-12)
    written = write_motion(motion, tmp_path / "again.csv", MotionFormat.GMR_CSV)
    _assert_same_motion(read_motion_record(written).trajectory, motion)


def test_an_old_text_protocol_pickle_is_read_by_its_suffix(tmp_path):
    motion = _motion(frames=4, fps=30.0)
    xyzw = motion.root_quat_wxyz[:, [1, 2, 3, 0]]
    data = {
        "fps": 30.0,
        "root_pos": motion.root_pos.tolist(),
        "root_rot": xyzw.tolist(),
        "dof_pos": motion.joints.tolist(),
    }
    path = tmp_path / "old.pkl"
    path.write_bytes(pickle.dumps(data, protocol=0))
    np.testing.assert_allclose(genhoi.Trajectory.load(path).qpos, motion.qpos, atol=1e-12)


def _assert_same_motion(loaded: genhoi.Trajectory, expected: genhoi.Trajectory) -> None:
    np.testing.assert_allclose(loaded.qpos[:, :3], expected.qpos[:, :3], atol=1e-9)
    np.testing.assert_allclose(loaded.qpos[:, 7:], expected.qpos[:, 7:], atol=1e-9)
    dots = np.abs(np.sum(loaded.root_quat_wxyz * expected.root_quat_wxyz, axis=1))  # q and −q are one rotation
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)


# -- typed errors ---------------------------------------------------------------------------------------------


def test_unknown_joint_names_are_refused(tmp_path):
    motion = _motion(frames=3)
    names = list(G1_JOINT_NAMES)
    names[4] = "left_toe_joint"
    path = tmp_path / "motion.npz"
    np.savez(path, joint_pos=motion.qpos, joint_names=np.array(names))
    with pytest.raises(UnknownJointNameError, match="left_toe_joint") as raised:
        genhoi.Trajectory.load(path)
    assert isinstance(raised.value, FileFormatError) and isinstance(raised.value, UnknownNameError)
    assert isinstance(raised.value, ValueError)


@pytest.mark.parametrize(
    "arrays, error, match",
    [
        ({"joint_pos": np.zeros((4, 30))}, ShapeError, "joint_pos"),
        ({"joint_pos": np.zeros((4, 29))}, FileFormatError, "body_pos_w"),
        ({"joint_pos": "text"}, FileFormatError, "joint_pos"),
        ({"joint_pos": np.zeros((4, 36), dtype=np.complex128)}, FileFormatError, "joint_pos .*complex values"),
        ({"joint_pos": "Q36", "joint_vel": np.zeros((4, 29))}, ShapeError, "joint_vel"),
        ({"joint_pos": "Q36", "fps": np.array(["fifty"])}, InvalidInputError, "fps"),
        ({"joint_pos": "Q36", "fps": np.array([30.0, 50.0])}, InvalidInputError, "fps"),
        ({"joint_pos": "Q36", "object_pos_w": np.zeros((4, 3))}, FileFormatError, "object_quat_w"),
        ({"joint_pos": "Q36", "object_pos_w": np.zeros((4, 3)), "object_quat_w": np.zeros((4, 4))},
         InvalidInputError, "object_quat_w"),
        ({"joint_pos": "Q36", "object_pos_w": np.zeros((3, 3)), "object_quat_w": np.tile([1.0, 0, 0, 0], (3, 1))},
         ShapeError, "object_pos_w"),
        ({"joint_pos": "Q29", "body_pos_w": np.zeros((4, 2, 3)), "body_quat_w": np.zeros((4, 2, 4)),
          "body_names": np.array(["a", "b"])}, FileFormatError, "pelvis"),
        ({"joint_pos": "Q29", "body_pos_w": np.zeros((4, 2, 3))}, FileFormatError, "body_quat_w"),
        ({"joint_pos": "Q36", "joint_names": np.array(G1_JOINT_NAMES[:28] + G1_JOINT_NAMES[:1])}, FileFormatError,
         "more than once"),
        ({"joint_pos": "Q35", "joint_names": np.array(G1_JOINT_NAMES[:28])}, FileFormatError, "lacks"),
        ({"joint_pos": "Q36", "joint_names": np.arange(29)}, FileFormatError, "joint_names"),
    ],
)  # fmt: skip
def test_malformed_whole_body_files_give_typed_errors(tmp_path, arrays, error, match):
    motion = _motion(frames=4)
    stand_ins = {"Q36": motion.qpos, "Q29": motion.joints, "Q35": motion.qpos[:, :35]}
    arrays = {key: stand_ins.get(value, value) if isinstance(value, str) else value for key, value in arrays.items()}
    path = tmp_path / "motion.npz"
    np.savez(path, **arrays)
    with pytest.raises(error, match=match):
        read_motion_record(path)


def test_files_of_no_supported_format_are_refused(tmp_path):
    cases = {
        "motion.json": b'{"qpos": [[0, 0, 0, 1]]}',
        "motion.npz": b"not a zip",
        "empty.csv": b"",
        "binary.bin": bytes(range(256)),
    }
    for name, content in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(FileFormatError):
            genhoi.Trajectory.load(path)
    other = tmp_path / "other.npz"
    np.savez(other, something=np.zeros(3))
    with pytest.raises(FileFormatError, match="joint_pos"):
        detect_format(other)
    with pytest.raises(FileFormatError, match="not found"):
        genhoi.Trajectory.load(tmp_path / "missing.npz")


def test_object_trajectory_record_checks_its_arrays():
    with pytest.raises(ShapeError, match="object_pos_w"):
        ObjectTrajectory(np.zeros((3, 2)), np.tile([1.0, 0, 0, 0], (3, 1)), 30.0)
    with pytest.raises(InvalidInputError, match="fps"):
        ObjectTrajectory(np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), 0.0)
    obj = ObjectTrajectory(np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), 30.0)
    assert obj.first_motion_frame() is None
    with pytest.raises(ValueError):
        obj.positions[0, 0] = 1.0  # frozen record, read-only arrays
