"""Robot trajectories: ``qpos (T, 36)`` at a frame rate.

Internal layout is MuJoCo's (root position, root quaternion **wxyz**, joints). The file formats
(genhoi ``.npz``, whole-body-tracking ``.npz``, GMR pickle, LAFAN1/GMR CSV) live in
:mod:`genhoi.sources.formats`, which converts xyzw quaternions and joint orders at the file
boundary and nowhere else; :meth:`Trajectory.load` reads any of them (detected by content) and
the ``from_*`` / ``to_*`` methods delegate there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InvalidInputError, NonFiniteError, ShapeError
from .io import atomic_write
from .robot import G1_JOINT_NAMES

QUATERNION_TOLERANCE = 1e-3
#: Upper bound on the frames :meth:`Trajectory.resample` makes (a day at 100 fps): beyond it an fps is absurd.
MAX_RESAMPLED_FRAMES = 1e7
#: File suffixes read as GMR motion pickles (by :meth:`Trajectory.from_file` and the ``gmr`` source).
GMR_PICKLE_SUFFIXES = (".pkl", ".pickle")


#: Frame rate of every recovered motion and trajectory (GVHMR/GMR output; the paper's 30 fps).
MOTION_FPS = 30.0
#: Frames over which the terminal correction is blended into the motion before the key frame (paper
#: Sec. III-C: ``K`` = 90, 3 s at :data:`MOTION_FPS`).
TAIL_WINDOW_FRAMES = 90


@dataclass
class Trajectory:
    """A robot motion.

    Attributes:
        qpos: ``(T, 7 + n)``: root position (m), root quaternion wxyz, joints (rad).
        fps: frames per second.
        joint_names: the ``n`` joint names in column order.
    """

    qpos: np.ndarray
    fps: float = MOTION_FPS
    joint_names: tuple[str, ...] = G1_JOINT_NAMES

    def __post_init__(self) -> None:
        self.joint_names = tuple(self.joint_names)
        self.fps = _fps_value(self.fps)
        try:
            if np.asarray(self.qpos).dtype.kind not in "biuf":  # strings, objects, complex: refused, never cast
                raise TypeError(f"dtype {np.asarray(self.qpos).dtype}")
            self.qpos = np.array(self.qpos, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as error:
            raise InvalidInputError(
                f"qpos: expected a numeric (T, {7 + len(self.joint_names)}) array ({error})"
            ) from None
        self.validate()

    # -- checks --------------------------------------------------------------------------
    def validate(self) -> None:
        """Raises a typed error unless shapes, finiteness and quaternions are right.
        Quaternions within 1e-3 of unit norm are renormalised; others are rejected."""
        qpos = self.qpos
        width = 7 + len(self.joint_names)
        if qpos.ndim != 2 or qpos.shape[1] != width or qpos.shape[0] == 0:
            raise ShapeError(f"qpos: expected (T, {width}) with T >= 1, got {qpos.shape}")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InvalidInputError(f"fps: must be positive and finite, got {self.fps}")
        bad = np.argwhere(~np.isfinite(qpos))
        if len(bad):
            t, c = bad[0]
            raise NonFiniteError(f"qpos: non-finite value at frame {t}, column {c}")
        norms = np.linalg.norm(qpos[:, 3:7], axis=1)
        off = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_TOLERANCE)
        if len(off):
            raise InvalidInputError(
                f"qpos: root quaternion (wxyz, columns 3:7) of frame {off[0]} has norm {norms[off[0]]:.6f}, expected 1"
            )
        qpos[:, 3:7] /= norms[:, None]

    # -- views ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.qpos.shape[0]

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (len(self) - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        """``(T,)`` frame times in seconds."""
        return np.arange(len(self)) / self.fps

    @property
    def root_pos(self) -> np.ndarray:
        """``(T, 3)`` root positions."""
        return self.qpos[:, :3]

    @property
    def root_quat_wxyz(self) -> np.ndarray:
        """``(T, 4)`` root quaternions, wxyz."""
        return self.qpos[:, 3:7]

    @property
    def joints(self) -> np.ndarray:
        """``(T, n)`` joint angles."""
        return self.qpos[:, 7:]

    def copy(self) -> Trajectory:
        return Trajectory(self.qpos.copy(), self.fps, self.joint_names)

    # -- resampling ----------------------------------------------------------------------
    def resample(self, fps: float) -> Trajectory:
        """Same motion at another frame rate: linear interpolation of positions and joints,
        slerp of the root quaternion. The duration is kept (last frame at or before the end)."""
        if not np.isfinite(fps) or fps <= 0:
            raise InvalidInputError(f"fps: must be positive and finite, got {fps}")
        if len(self) == 1:
            return Trajectory(self.qpos.copy(), fps, self.joint_names)
        frames = self.duration * fps
        if not np.isfinite(frames) or frames > MAX_RESAMPLED_FRAMES:
            raise InvalidInputError(
                f"fps: resampling {self.duration:g} s at {fps:g} fps gives {frames:g} frames "
                f"(at most {MAX_RESAMPLED_FRAMES:g}); check the trajectory's fps ({self.fps:g})"
            )
        count = int(np.floor(frames + 1e-9)) + 1
        new_times = np.arange(count) / fps
        source = new_times * self.fps
        i0 = np.clip(np.floor(source).astype(int), 0, len(self) - 2)
        w = (source - i0)[:, None]
        a, b = self.qpos[i0], self.qpos[i0 + 1]
        out = (1 - w) * a + w * b
        out[:, 3:7] = _slerp(a[:, 3:7], b[:, 3:7], w[:, 0])
        return Trajectory(out, fps, self.joint_names)

    # -- files (the formats live in genhoi.sources.formats; these delegate) ------------------
    def save(self, path: str | Path) -> Path:
        """Writes genhoi's ``.npz``: ``qpos``, ``fps`` and ``joint_names`` (atomically)."""
        from .sources.formats import write_genhoi_npz

        return write_genhoi_npz(self, path)

    @classmethod
    def load(cls, path: str | Path, csv_fps: float = MOTION_FPS) -> Trajectory:
        """Reads a motion file in any supported format, detected by its content
        (:func:`genhoi.sources.formats.detect_format`): genhoi ``.npz``, whole-body-tracking ``.npz``
        (``joint_pos (T, 29)`` or ``(T, 36)``), GMR pickle (restricted unpickler) or LAFAN1/GMR CSV
        (``csv_fps``, which the file lacks). The file's frame rate is kept. For the object's recorded
        trajectory too, see :func:`genhoi.sources.formats.read_motion_record`.

        Raises:
            FileFormatError: a missing file, or content unreadable as any of the formats.
        """
        from .sources.formats import read_motion

        return read_motion(path, csv_fps=csv_fps)

    @classmethod
    def from_file(cls, path: str | Path, csv_fps: float = MOTION_FPS) -> Trajectory:
        """:meth:`load` (kept for callers of the suffix-based reader it replaced)."""
        return cls.load(path, csv_fps)

    # -- GMR pickle ----------------------------------------------------------------------
    @classmethod
    def from_gmr_pickle(cls, path: str | Path, joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> Trajectory:
        """Reads GMR's pickle (``root_rot`` is **xyzw**) with a restricted unpickler
        (:mod:`genhoi.safe_pickle`): only numpy arrays, dtypes and plain Python values are
        admitted, so a hostile file cannot run code.

        Raises:
            UnsafePickleError: the pickle names anything else (refused before it is called).
            FileFormatError: not a readable GMR motion pickle (the message names the field).
        """
        from .sources.formats import read_gmr_pickle

        return read_gmr_pickle(path, joint_names).trajectory

    def to_gmr_pickle(self, path: str | Path) -> Path:
        """Writes GMR's pickle layout (``root_rot`` **xyzw**)."""
        from .sources.formats import write_gmr_pickle

        return write_gmr_pickle(self, path)

    # -- LAFAN1 / GMR CSV ----------------------------------------------------------------
    @classmethod
    def from_csv(
        cls, path: str | Path, fps: float = MOTION_FPS, joint_names: tuple[str, ...] = G1_JOINT_NAMES
    ) -> Trajectory:
        """Reads a headerless CSV, rows ``x, y, z, qx, qy, qz, qw, joints…`` (xyzw)."""
        from .sources.formats import read_gmr_csv

        return read_gmr_csv(path, fps, joint_names).trajectory

    def to_csv(self, path: str | Path) -> Path:
        """Writes the headerless LAFAN1/GMR CSV (quaternion xyzw), full float precision."""
        from .sources.formats import write_gmr_csv

        return write_gmr_csv(self, path)

    # -- whole-body tracking (BeyondMimic-style, HDMI) -------------------------------------
    @classmethod
    def from_hdmi_npz(cls, path: str | Path, joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> Trajectory:
        """Reads a whole-body-tracking ``.npz`` (HDMI's ``motion.npz``, BeyondMimic's layout): ``joint_pos``
        ``(T, 29)`` with the root from body 0 / the ``pelvis`` body, or ``(T, 36)`` with the root first;
        joints put in ``joint_names`` order by the file's ``joint_names``; wxyz; 50 fps unless the file says
        otherwise. See :mod:`genhoi.sources.formats.whole_body_npz`."""
        from .sources.formats import read_whole_body_npz

        return read_whole_body_npz(path, joint_names=joint_names).trajectory

    def to_whole_body_npz(self, path: str | Path, layout="joints", object_trajectory=None, robot=None) -> Path:
        """Writes the whole-body-tracking ``.npz`` (``layout``: ``"joints"`` = ``joint_pos (T, 29)``,
        ``"root_and_joints"`` = ``(T, 36)``; bodies by forward kinematics of ``robot``, default the G1;
        ``object_trajectory``: a :class:`genhoi.sources.formats.ObjectTrajectory` of the same frames)."""
        from .sources.formats import write_whole_body_npz

        return write_whole_body_npz(self, path, layout=layout, object_trajectory=object_trajectory, robot=robot)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` xyzw → wxyz."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` wxyz → xyzw."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def _slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Row-wise slerp of unit quaternions ``(N, 4)`` with weights ``(N,)`` (shortest arc)."""
    dot = np.sum(a * b, axis=1)
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.abs(dot).clip(-1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-8
    sin = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1 - w, np.sin((1 - w) * theta) / sin)
    wb = np.where(small, w, np.sin(w * theta) / sin)
    out = wa[:, None] * a + wb[:, None] * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _fps_value(value, name: str = "fps") -> float:
    """``value`` as a positive finite frame rate, or a typed error naming ``name`` (a bool or a
    string is not a frame rate)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
            value = value.item()
        else:
            shown = repr(value)[:80]
            raise InvalidInputError(
                f"{name}: must be a real number of frames per second, got {type(value).__name__} {shown}"
            )
    fps = float(value)
    if not np.isfinite(fps) or fps <= 0:
        raise InvalidInputError(f"{name}: must be positive and finite, got {fps}")
    return fps


__all__ = ["Trajectory", "MOTION_FPS", "TAIL_WINDOW_FRAMES", "xyzw_to_wxyz", "wxyz_to_xyzw", "atomic_write"]
