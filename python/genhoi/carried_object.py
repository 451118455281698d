"""The object's trajectory under a re-targeted motion (``genhoi retarget``, :mod:`genhoi.motion_retarget`).

The recorded object trajectory carried rigidly to the new pose (:func:`moved_object_trajectory`) or carried by the
palms' planar frames (:func:`hands_frames`) through the re-targeted motion (:func:`carried_object_trajectory`);
where a motion without an object trajectory puts the object down (:func:`put_down_pose`); the recording on the
frames of a re-timed re-targeting (:func:`retimed_recording`).

Moved here whole from :mod:`genhoi.motion_retarget` (which imports back what it uses); behaviour unchanged.
"""

from __future__ import annotations

import numpy as np

from .planar_pose import PlanarPose
from .robot import Robot
from .sources.formats import ObjectTrajectory
from .trajectory import Trajectory

#: :func:`carried_object_trajectory`: an object that ends still for this long (s) was put down
REST_S = 0.3


def moved_object_trajectory(
    recorded: ObjectTrajectory, recorded_pose: np.ndarray, new_pose: np.ndarray
) -> ObjectTrajectory:
    """The recorded object trajectory carried rigidly so that ``recorded_pose`` lands on ``new_pose``."""
    return _object_trajectory(np.asarray(new_pose) @ np.linalg.inv(recorded_pose) @ recorded.poses(), recorded.fps)


def hands_frames(robot: Robot, qpos: np.ndarray) -> np.ndarray:
    """``(T, 4, 4)`` planar frames of the two palms at ``qpos (T, 36)``: origin the midpoint of the [left, right]
    palm contact frames (m, world), +x the horizontal direction from the right palm to the left, +z world up.
    The palms' common inward bias and their tilt cancel out of it."""
    palms = robot.hand_poses(np.asarray(qpos, dtype=float))[:, :, :3, 3]
    across = palms[:, 0] - palms[:, 1]
    heading = np.arctan2(across[:, 1], across[:, 0])
    frames = np.tile(np.eye(4), (len(palms), 1, 1))
    frames[:, 0, 0], frames[:, 0, 1] = np.cos(heading), -np.sin(heading)
    frames[:, 1, 0], frames[:, 1, 1] = np.sin(heading), np.cos(heading)
    frames[:, :3, 3] = palms.mean(axis=1)
    return frames


def carried_object_trajectory(
    robot: Robot,
    recorded: ObjectTrajectory,
    motion: Trajectory,
    retargeted: Trajectory,
    recorded_pose: np.ndarray,
    new_pose: np.ndarray,
) -> ObjectTrajectory:
    """The object's trajectory under the re-targeted motion (same frames and rate as ``recorded``).

    Until the recorded object first moves (:meth:`ObjectTrajectory.first_motion_frame`) it rests at ``new_pose``
    (the recorded trajectory carried rigidly from ``recorded_pose``); while it moves it is carried by the hands:
    ``H'(t) H(t)⁻¹ · recorded(t)`` with ``H``, ``H'`` the palms' :func:`hands_frames` of ``motion`` and of
    ``retargeted``; once it has come to rest again (a put-down: the frames from which it stays within 1 cm and
    0.05 rad of its final pose, for at least ``REST_S``) it rests where the hands left it — the recorded final pose
    moved by the planar part (heading and horizontal translation) of the hands' motion at that frame, its height
    and tilt as recorded.
    A motion shorter than the object trajectory leaves the object where the last frame leaves it."""
    poses = recorded.poses()
    rigid = np.asarray(new_pose) @ np.linalg.inv(recorded_pose) @ poses
    first = recorded.first_motion_frame()
    if first is None:
        return _object_trajectory(rigid, recorded.fps)
    frames = min(len(poses), len(motion), len(retargeted))
    carry = hands_frames(robot, retargeted.qpos[:frames]) @ np.linalg.inv(hands_frames(robot, motion.qpos[:frames]))
    out = rigid.copy()
    moving = np.arange(first + 1, frames)
    out[moving] = carry[moving] @ poses[moving]
    final = ObjectTrajectory(recorded.positions[::-1], recorded.quaternions_wxyz[::-1], recorded.fps)
    still = final.first_motion_frame()  # the frames from the end at the final pose, minus one
    settle = len(poses)
    if still is not None and still >= int(round(REST_S * recorded.fps)):
        settle = len(poses) - 1 - still
    if settle > first + 1:
        index = min(settle, frames - 1)
        planar = PlanarPose.from_matrix(carry[index])
        motion_at_release = PlanarPose(planar.x, planar.y, 0.0, planar.yaw_deg).matrix()
        out[settle:] = motion_at_release @ poses[settle:]
    out[frames:settle] = out[frames - 1]
    return _object_trajectory(out, recorded.fps)


def _object_trajectory(poses: np.ndarray, fps: float) -> ObjectTrajectory:
    from scipy.spatial.transform import Rotation

    quaternions = Rotation.from_matrix(poses[:, :3, :3]).as_quat(scalar_first=True)
    return ObjectTrajectory(poses[:, :3, 3], quaternions, fps)


def put_down_pose(
    robot: Robot, trajectory: Trajectory, key_frame: int, release_frame: int, object_pose: np.ndarray
) -> np.ndarray:
    """``(4, 4)`` where the motion ``trajectory`` puts the object down when the file records no object trajectory:
    ``object_pose`` (its pose at the ``key_frame``) moved by the planar motion (heading, horizontal translation) of
    the palms' :func:`hands_frames` from the key frame to ``release_frame``."""
    frames = hands_frames(robot, trajectory.qpos[[key_frame, min(release_frame, len(trajectory) - 1)]])
    planar = PlanarPose.from_matrix(frames[1] @ np.linalg.inv(frames[0]))
    return PlanarPose(planar.x, planar.y, 0.0, planar.yaw_deg).matrix() @ object_pose


def retimed_recording(
    motion: Trajectory, object_trajectory: ObjectTrajectory, source_frames: np.ndarray
) -> tuple[Trajectory, ObjectTrajectory]:
    """The recorded ``motion`` and ``object_trajectory`` on the frames of a re-timed re-targeting: frame ``t`` is
    recorded frame ``source_frames[t]`` (:attr:`genhoi.optimize.Retargeted.source_frames`); object frames past the
    motion's end follow as recorded."""
    source = np.asarray(source_frames, dtype=int)
    frames = np.concatenate([source, np.arange(len(motion), len(object_trajectory))])
    frames = frames[frames < len(object_trajectory)]
    warped = ObjectTrajectory(object_trajectory.positions[frames], object_trajectory.quaternions_wxyz[frames],
                              object_trajectory.fps)  # fmt: skip
    return Trajectory(motion.qpos[source], motion.fps, motion.joint_names), warped


__all__ = [
    "carried_object_trajectory",
    "hands_frames",
    "moved_object_trajectory",
    "put_down_pose",
    "retimed_recording",
]
