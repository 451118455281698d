"""Motion file formats: read any supported file into a :class:`~genhoi.trajectory.Trajectory` (and the object's
recorded trajectory when the file has one), write a trajectory in any of them.

=======================  ===========================================================  ===================
format                   content                                                      module
=======================  ===========================================================  ===================
genhoi ``.npz``          ``qpos (T, 7+n)`` wxyz, ``fps``, ``joint_names``             :mod:`.genhoi_npz`
whole-body-tracking      ``joint_pos (T, n | 7+n)``, ``body_*_w``, ``object_*_w``     :mod:`.whole_body_npz`
GMR pickle               ``root_pos``, ``root_rot`` **xyzw**, ``dof_pos``, ``fps``       :mod:`.gmr_pickle`
LAFAN1/GMR CSV           rows ``x y z qx qy qz qw`` + joints, no frame rate          :mod:`.gmr_csv`
=======================  ===========================================================  ===================

:func:`read_motion_record` detects the format by content (:func:`detect_format`) and keeps the file's frame rate;
quaternions are wxyz inside genhoi whatever the file stores.
"""

from __future__ import annotations

from pathlib import Path

from ...robot import G1_JOINT_NAMES, Robot
from ...trajectory import Trajectory
from .detect import GMR_PICKLE_SUFFIXES, detect_format
from .genhoi_npz import read_genhoi_npz, write_genhoi_npz
from .gmr_csv import CSV_FPS, read_gmr_csv, write_gmr_csv
from .gmr_pickle import read_gmr_pickle, write_gmr_pickle
from .records import MotionFormat, MotionRecord, ObjectTrajectory, WholeBodyLayout
from .whole_body_npz import WHOLE_BODY_FPS, read_whole_body_npz, write_whole_body_npz


def read_motion_record(
    path: str | Path, *, csv_fps: float = CSV_FPS, joint_names: tuple[str, ...] = G1_JOINT_NAMES
) -> MotionRecord:
    """Everything genhoi uses from a motion file in any supported format (detected by content): the robot's
    trajectory at the file's frame rate (``csv_fps`` for a CSV, which has none), joints in the order
    ``joint_names`` (the robot's), and the object's trajectory when the file has one.

    Raises:
        FileFormatError: not a supported motion file, or malformed (the message names the field);
            :class:`~genhoi.errors.UnsafePickleError` for a pickle that names code,
            :class:`~genhoi.errors.UnknownJointNameError` for a joint name the robot lacks.
    """
    path = Path(path)
    found = detect_format(path)
    if found is MotionFormat.GENHOI_NPZ:
        return read_genhoi_npz(path)
    if found is MotionFormat.WHOLE_BODY_NPZ:
        return read_whole_body_npz(path, joint_names=joint_names)
    if found is MotionFormat.GMR_PICKLE:
        return read_gmr_pickle(path, joint_names)
    return read_gmr_csv(path, csv_fps, joint_names)


def read_motion(path: str | Path, *, csv_fps: float = CSV_FPS) -> Trajectory:
    """The robot trajectory of a motion file in any supported format (see :func:`read_motion_record`)."""
    return read_motion_record(path, csv_fps=csv_fps).trajectory


def write_motion(
    trajectory: Trajectory,
    path: str | Path,
    motion_format: MotionFormat,
    *,
    layout: WholeBodyLayout = WholeBodyLayout.JOINTS,
    object_trajectory: ObjectTrajectory | None = None,
    robot: Robot | None = None,
) -> Path:
    """Writes ``trajectory`` to ``path`` in ``motion_format`` (whole-body tracking: in ``layout``, with the object's
    trajectory when given and the bodies of ``robot``; genhoi ``.npz``: with the object's poses when given; the
    other formats hold no object)."""
    motion_format = MotionFormat(motion_format)
    if motion_format is MotionFormat.GENHOI_NPZ:
        return write_genhoi_npz(trajectory, path, object_trajectory)
    if motion_format is MotionFormat.WHOLE_BODY_NPZ:
        return write_whole_body_npz(trajectory, path, layout=layout, object_trajectory=object_trajectory,
                                    robot=robot)  # fmt: skip
    if motion_format is MotionFormat.GMR_PICKLE:
        return write_gmr_pickle(trajectory, path)
    return write_gmr_csv(trajectory, path)


def write_motion_record(record: MotionRecord, path: str | Path, robot: Robot | None = None) -> Path:
    """Writes ``record`` back in its own format (and whole-body layout, with its object trajectory)."""
    return write_motion(record.trajectory, path, record.format, layout=record.layout or WholeBodyLayout.JOINTS,
                        object_trajectory=record.object_trajectory, robot=robot)  # fmt: skip


__all__ = [
    "MotionFormat",
    "MotionRecord",
    "ObjectTrajectory",
    "WholeBodyLayout",
    "detect_format",
    "read_motion",
    "read_motion_record",
    "write_motion",
    "write_motion_record",
    "read_genhoi_npz",
    "write_genhoi_npz",
    "read_whole_body_npz",
    "write_whole_body_npz",
    "read_gmr_pickle",
    "write_gmr_pickle",
    "read_gmr_csv",
    "write_gmr_csv",
    "CSV_FPS",
    "WHOLE_BODY_FPS",
    "GMR_PICKLE_SUFFIXES",
]
