"""The whole-body-tracking motion ``.npz`` of BeyondMimic-style trackers (and of HDMI's ``motion.npz``).

Arrays (``T`` frames, ``n`` joints, ``B`` bodies; world frame, metres, **wxyz** quaternions):

- ``fps``: frames per second, a scalar or a ``(1,)`` array (50 when absent, the trackers' rate);
- ``joint_pos``: either ``(T, n)`` joint angles (rad) — :attr:`WholeBodyLayout.JOINTS`, the root pose is then
  the root body of ``body_pos_w`` / ``body_quat_w`` — or ``(T, 7 + n)`` = root position, root quaternion wxyz,
  joints (MuJoCo's ``qpos``) — :attr:`WholeBodyLayout.ROOT_AND_JOINTS`;
- ``joint_vel``: ``(T, n)``, or ``(T, 6 + n)`` with the root's linear (world) and angular (root frame)
  velocity first (MuJoCo's ``qvel``); checked when present, not needed to read;
- ``body_pos_w (T, B, 3)``, ``body_quat_w (T, B, 4)``, ``body_lin_vel_w (T, B, 3)``, ``body_ang_vel_w (T, B, 3)``
  (world-frame angular velocity): the robot's links; needed only for the ``JOINTS`` layout;
- ``joint_names (n,)``, ``body_names (B,)`` when present: the joint columns are put in the robot's order by
  name (a name the robot lacks is an :class:`~genhoi.errors.UnknownJointNameError`); the root body is the one
  named like the robot's root link (else body 0);
- ``object_pos_w (T, 3)``, ``object_quat_w (T, 4)`` when present: the manipulated object's pose.

Files without ``joint_names`` are read with their joints in the robot's own order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FileFormatError, InvalidInputError, ShapeError
from ...robot import G1_JOINT_NAMES, Robot
from ...io import atomic_write
from ...trajectory import Trajectory
from .arrays import frame_rate, names, numeric, read_npz, table
from .joint_order import joint_columns
from .records import MotionFormat, MotionRecord, ObjectTrajectory, WholeBodyLayout

#: frame rate of a file without ``fps`` (the trackers' control rate)
WHOLE_BODY_FPS = 50.0
#: the key that marks a whole-body-tracking archive
WHOLE_BODY_KEY = "joint_pos"
#: the robot's root link (floating base) that a ``JOINTS`` file's root pose is read from
ROOT_LINK = "pelvis"


def is_whole_body_npz(arrays: dict[str, np.ndarray]) -> bool:
    """True if an archive's arrays are a whole-body-tracking motion (it has ``joint_pos``)."""
    return WHOLE_BODY_KEY in arrays


def read_whole_body_npz(
    path: str | Path,
    arrays: dict[str, np.ndarray] | None = None,
    joint_names: tuple[str, ...] = G1_JOINT_NAMES,
    root_link: str = ROOT_LINK,
) -> MotionRecord:
    """Reads a whole-body-tracking ``.npz`` into the robot's joint order (``joint_names``), at the file's frame
    rate, with the object's trajectory when the file has one (``arrays``: its content, if already read).

    Raises:
        UnknownJointNameError: ``joint_names`` in the file names a joint the robot lacks.
        FileFormatError / ShapeError: a missing or malformed array (the message names it).
    """
    path = Path(path)
    arrays = read_npz(path) if arrays is None else arrays
    where = str(path)
    if not is_whole_body_npz(arrays):
        raise FileFormatError(f"path: {path} is not a whole-body-tracking motion (no 'joint_pos')")
    file_names = names(arrays["joint_names"], f"joint_names (in {where})") if "joint_names" in arrays else None
    count = len(joint_names) if file_names is None else len(file_names)
    joint_pos = table(arrays["joint_pos"], f"joint_pos (in {where})", (count, 7 + count))
    frames = len(joint_pos)
    if frames == 0:
        raise ShapeError(f"joint_pos (in {where}): no frames")
    layout = WholeBodyLayout.JOINTS if joint_pos.shape[1] == count else WholeBodyLayout.ROOT_AND_JOINTS
    if "joint_vel" in arrays:
        width = count if layout is WholeBodyLayout.JOINTS else 6 + count
        velocity = table(arrays["joint_vel"], f"joint_vel (in {where})", width)
        if len(velocity) != frames:
            raise ShapeError(f"joint_vel (in {where}): {len(velocity)} frames, joint_pos has {frames}")
    bodies = _bodies(arrays, frames, where)
    joints = joint_pos[:, -count:]
    if file_names is not None:
        joints = joints[:, joint_columns(file_names, tuple(joint_names), where)]
    if layout is WholeBodyLayout.ROOT_AND_JOINTS:
        root = joint_pos[:, :7]
    else:
        if bodies is None:
            raise FileFormatError(f"path: {path}: joint_pos is (T, {count}) (joints only), so the root pose must "
                                  "come from body_pos_w / body_quat_w, which the file lacks")  # fmt: skip
        body_pos, body_quat = bodies
        root_index = 0
        if "body_names" in arrays:
            body_names = names(arrays["body_names"], f"body_names (in {where})")
            if len(body_names) != body_pos.shape[1]:
                raise ShapeError(f"body_names (in {where}): {len(body_names)} names for {body_pos.shape[1]} bodies")
            if root_link not in body_names:
                raise FileFormatError(f"body_names (in {where}): no root body '{root_link}' among {body_names}")
            root_index = body_names.index(root_link)
        root = np.concatenate([body_pos[:, root_index], body_quat[:, root_index]], axis=1)
    fps = frame_rate(arrays["fps"], f"fps (in {where})") if "fps" in arrays else WHOLE_BODY_FPS
    trajectory = Trajectory(np.concatenate([root, joints], axis=1), fps, tuple(joint_names))
    return MotionRecord(trajectory, MotionFormat.WHOLE_BODY_NPZ, _object(arrays, frames, fps, where), layout)


def _bodies(arrays: dict[str, np.ndarray], frames: int, where: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The checked ``body_pos_w``, ``body_quat_w`` (and shape checks of the body velocities), or ``None``."""
    present = [key for key in ("body_pos_w", "body_quat_w") if key in arrays]
    if not present:
        return None
    if len(present) == 1:
        raise FileFormatError(f"body_pos_w/body_quat_w (in {where}): only {present[0]} is present")
    body_pos = numeric(arrays["body_pos_w"], f"body_pos_w (in {where})")
    body_quat = numeric(arrays["body_quat_w"], f"body_quat_w (in {where})")
    if body_pos.ndim != 3 or body_pos.shape[2] != 3 or body_quat.ndim != 3 or body_quat.shape[2] != 4:
        raise ShapeError(f"body_pos_w/body_quat_w (in {where}): expected (T, B, 3)/(T, B, 4), got "
                         f"{body_pos.shape}/{body_quat.shape}")  # fmt: skip
    if body_pos.shape[:2] != body_quat.shape[:2] or body_pos.shape[0] != frames or body_pos.shape[1] == 0:
        raise ShapeError(f"body_pos_w/body_quat_w (in {where}): {body_pos.shape}/{body_quat.shape} do not match "
                         f"each other and the {frames} frames of joint_pos")  # fmt: skip
    for key in ("body_lin_vel_w", "body_ang_vel_w"):
        if key in arrays:
            velocity = numeric(arrays[key], f"{key} (in {where})")
            if velocity.shape != body_pos.shape:
                raise ShapeError(f"{key} (in {where}): expected {body_pos.shape}, got {velocity.shape}")
    return body_pos, body_quat


def _object(arrays: dict[str, np.ndarray], frames: int, fps: float, where: str) -> ObjectTrajectory | None:
    present = [key for key in ("object_pos_w", "object_quat_w") if key in arrays]
    if not present:
        return None
    if len(present) == 1:
        raise FileFormatError(f"object_pos_w/object_quat_w (in {where}): only {present[0]} is present")
    positions = table(arrays["object_pos_w"], f"object_pos_w (in {where})", 3)
    quaternions = table(arrays["object_quat_w"], f"object_quat_w (in {where})", 4)
    if len(positions) != frames or len(quaternions) != frames:
        raise ShapeError(f"object_pos_w/object_quat_w (in {where}): {len(positions)}/{len(quaternions)} frames, "
                         f"joint_pos has {frames}")  # fmt: skip
    return ObjectTrajectory(positions, quaternions, fps)


def write_whole_body_npz(
    trajectory: Trajectory,
    path: str | Path,
    *,
    layout: WholeBodyLayout = WholeBodyLayout.JOINTS,
    object_trajectory: ObjectTrajectory | None = None,
    robot: Robot | None = None,
) -> Path:
    """Writes the whole-body-tracking layout (float64, atomically): ``fps (1,)``, ``joint_pos`` /
    ``joint_vel`` in ``layout``, the robot's links (``robot``, default the G1; forward kinematics) as
    ``body_pos_w`` / ``body_quat_w`` / ``body_lin_vel_w`` / ``body_ang_vel_w`` (velocities by central
    differences), ``joint_names``, ``body_names`` and, with ``object_trajectory`` (same frames), the object's
    ``object_pos_w`` / ``object_quat_w``."""
    from scipy.spatial.transform import Rotation

    robot = robot or Robot.g1()
    layout = WholeBodyLayout(layout)
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError("trajectory: its joint_names must be the robot's (in its order) to compute the bodies")
    frames, step = len(trajectory), 1.0 / trajectory.fps
    links = robot.forward_kinematics(trajectory.qpos).reshape(frames, -1, 4, 4)
    rotations = Rotation.from_matrix(links[:, :, :3, :3].reshape(-1, 3, 3))
    body_quat = rotations.as_quat(scalar_first=True).reshape(frames, -1, 4)
    body_quat *= np.where(body_quat[..., :1] < 0, -1.0, 1.0)  # w ≥ 0: one of the two equal quaternions
    body_pos = links[:, :, :3, 3]
    body_ang_vel = _angular_velocity(links[:, :, :3, :3], step)
    joint_vel = _derivative(trajectory.joints, step)
    if layout is WholeBodyLayout.ROOT_AND_JOINTS:
        root_linear = _derivative(trajectory.root_pos, step)
        root_rotation = Rotation.from_quat(trajectory.root_quat_wxyz, scalar_first=True).as_matrix()
        world_angular = _angular_velocity(root_rotation[:, None], step)[:, 0]
        root_angular = np.einsum("tji,tj->ti", root_rotation, world_angular)  # into the root frame (MuJoCo qvel)
        joint_pos = trajectory.qpos.copy()
        joint_vel = np.concatenate([root_linear, root_angular, joint_vel], axis=1)
    else:
        joint_pos = trajectory.joints.copy()
    arrays = {
        "fps": np.array([trajectory.fps], dtype=np.float64),
        "joint_pos": joint_pos,
        "joint_vel": joint_vel,
        "body_pos_w": body_pos,
        "body_quat_w": body_quat,
        "body_lin_vel_w": _derivative(body_pos, step),
        "body_ang_vel_w": body_ang_vel,
        "joint_names": np.array(trajectory.joint_names),
        "body_names": np.array(robot.link_names),
    }
    if object_trajectory is not None:
        if len(object_trajectory) != frames:
            raise ShapeError(f"object_trajectory: {len(object_trajectory)} frames, the motion has {frames}")
        arrays["object_pos_w"] = np.array(object_trajectory.positions, dtype=np.float64)
        arrays["object_quat_w"] = np.array(object_trajectory.quaternions_wxyz, dtype=np.float64)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez(handle, **arrays)

    return atomic_write(path, write)


def _derivative(values: np.ndarray, step: float) -> np.ndarray:
    """Time derivative along axis 0 by central differences (one-sided at the ends; zero for one frame)."""
    if len(values) < 2:
        return np.zeros_like(values)
    return np.gradient(values, step, axis=0)


def _angular_velocity(rotations: np.ndarray, step: float) -> np.ndarray:
    """``(T, B, 3)`` world-frame angular velocities of ``(T, B, 3, 3)`` rotation matrices: the rotation vector
    of ``R(t+1) R(t-1)ᵀ`` over ``2·step`` (one-sided at the ends; zero for one frame)."""
    from scipy.spatial.transform import Rotation

    frames = len(rotations)
    if frames < 2:
        return np.zeros(rotations.shape[:2] + (3,))
    after = np.concatenate([rotations[1:], rotations[-1:]])
    before = np.concatenate([rotations[:1], rotations[:-1]])
    spans = np.full(frames, 2.0 * step)
    spans[0] = spans[-1] = step
    relative = after @ np.swapaxes(before, -1, -2)
    rotvec = Rotation.from_matrix(relative.reshape(-1, 3, 3)).as_rotvec().reshape(relative.shape[:-1])
    return rotvec / spans[:, None, None]


__all__ = ["read_whole_body_npz", "write_whole_body_npz", "is_whole_body_npz", "WHOLE_BODY_FPS", "ROOT_LINK"]
