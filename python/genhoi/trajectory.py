"""Robot trajectories: ``qpos (T, 36)`` at a frame rate, with the ecosystem's file formats.

Internal layout is MuJoCo's (root position, root quaternion **wxyz**, joints). Formats that
store xyzw quaternions are converted here, at the file boundary, and nowhere else:

- GMR pickle: dict with ``fps``, ``root_pos (T, 3)``, ``root_rot (T, 4)`` **xyzw**, ``dof_pos (T, n)``.
- LAFAN1/GMR CSV: headerless, one row per frame, ``x, y, z, qx, qy, qz, qw`` + n joints, 30 fps.
- HDMI ``motion.npz`` (read only): ``joint_pos (T, n)``, ``body_pos_w (T, B, 3)``,
  ``body_quat_w (T, B, 4)`` wxyz (body 0 = root), 50 fps unless the file says otherwise.
- genhoi npz: ``qpos``, ``fps``, ``joint_names``.
"""

from __future__ import annotations

import pickle
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FileFormatError, InvalidInputError, NonFiniteError, ShapeError, UnsafePickleError
from .io import atomic_write
from .robot import G1_JOINT_NAMES
from .safe_pickle import load_restricted

QUATERNION_TOLERANCE = 1e-3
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
            raise InvalidInputError(f"qpos: expected a numeric (T, {7 + len(self.joint_names)}) array "
                                    f"({error})") from None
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
        count = int(np.floor(self.duration * fps + 1e-9)) + 1
        new_times = np.arange(count) / fps
        source = new_times * self.fps
        i0 = np.clip(np.floor(source).astype(int), 0, len(self) - 2)
        w = (source - i0)[:, None]
        a, b = self.qpos[i0], self.qpos[i0 + 1]
        out = (1 - w) * a + w * b
        out[:, 3:7] = _slerp(a[:, 3:7], b[:, 3:7], w[:, 0])
        return Trajectory(out, fps, self.joint_names)

    # -- genhoi npz ----------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Writes ``qpos``, ``fps`` and ``joint_names`` to an ``.npz`` (atomically)."""

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                np.savez(handle, qpos=self.qpos, fps=np.float64(self.fps), joint_names=np.array(self.joint_names))

        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Reads a file written by :meth:`save`; also accepts HDMI ``motion.npz``."""
        path = Path(path)
        data = _read_npz(path)
        if "qpos" in data:
            names = tuple(str(n) for n in np.ravel(data["joint_names"])) if "joint_names" in data else G1_JOINT_NAMES
            fps = _fps_value(data["fps"], f"fps (in {path})") if "fps" in data else 30.0
            return cls(data["qpos"], fps, names)
        if "joint_pos" in data and "body_pos_w" in data:
            return cls._from_hdmi(data, path)
        raise FileFormatError(f"path: {path} has neither 'qpos' (genhoi) nor 'joint_pos'/'body_pos_w' (HDMI)")

    # -- any supported file ----------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path, csv_fps: float = 30.0) -> Trajectory:
        """Reads a motion file by its suffix: GMR pickle (``.pkl``/``.pickle``, restricted
        unpickler), LAFAN1/GMR CSV (``.csv``, ``csv_fps``), genhoi or HDMI ``.npz``.

        Raises:
            FileFormatError: a missing file, another suffix, or content unreadable as its format.
        """
        path = Path(path)
        if not path.is_file():
            raise FileFormatError(f"path: motion file {path} not found")
        suffix = path.suffix.lower()
        if suffix in GMR_PICKLE_SUFFIXES:
            return cls.from_gmr_pickle(path)
        if suffix == ".csv":
            return cls.from_csv(path, csv_fps)
        if suffix == ".npz":
            return cls.load(path)
        raise FileFormatError(
            f"path: {path}: unknown motion format '{suffix}' (GMR .pkl/.pickle, GMR/LAFAN1 .csv, genhoi/HDMI .npz)"
        )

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
        path = Path(path)
        try:
            with open(path, "rb") as handle:
                data = load_restricted(handle)
        except UnsafePickleError as error:
            raise UnsafePickleError(f"path: {path}: {error}") from None
        except OSError as error:
            raise FileFormatError(f"path: cannot read {path}: {error}") from error
        except Exception as error:  # a malformed stream raises many types (struct, Unicode, Type, Index, ...)
            raise FileFormatError(f"path: cannot read {path} as a pickle: {type(error).__name__}: {error}") from None
        missing = [k for k in ("fps", "root_pos", "root_rot", "dof_pos") if not isinstance(data, dict) or k not in data]
        if missing:
            raise FileFormatError(f"path: {path} is not a GMR motion pickle (missing {missing})")
        root_pos = _array(data["root_pos"], "root_pos", 3)
        root_rot = _array(data["root_rot"], "root_rot", 4)
        dof_pos = _array(data["dof_pos"], "dof_pos", len(joint_names))
        if not (len(root_pos) == len(root_rot) == len(dof_pos)):
            raise ShapeError(
                f"root_pos/root_rot/dof_pos: frame counts differ ({len(root_pos)}, {len(root_rot)}, {len(dof_pos)})"
            )
        qpos = np.concatenate([root_pos, xyzw_to_wxyz(root_rot), dof_pos], axis=1)
        return cls(qpos, _fps_value(data["fps"], f"fps (in {path})"), joint_names)

    def to_gmr_pickle(self, path: str | Path) -> Path:
        """Writes GMR's pickle layout (``root_rot`` **xyzw**)."""
        data = {
            "fps": self.fps,
            "root_pos": self.root_pos.copy(),
            "root_rot": wxyz_to_xyzw(self.root_quat_wxyz),
            "dof_pos": self.joints.copy(),
            "local_body_pos": None,
            "link_body_list": None,
        }

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:
                pickle.dump(data, handle)

        return atomic_write(path, write)

    # -- LAFAN1 / GMR CSV ----------------------------------------------------------------
    @classmethod
    def from_csv(cls, path: str | Path, fps: float = MOTION_FPS,
                 joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> Trajectory:
        """Reads a headerless CSV, rows ``x, y, z, qx, qy, qz, qw, joints…`` (xyzw)."""
        path = Path(path)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # an empty file: refused below, by its shape
                data = np.loadtxt(path, delimiter=",", ndmin=2)
        except (OSError, ValueError) as error:
            raise FileFormatError(f"path: cannot read {path} as a numeric CSV: {error}") from error
        width = 7 + len(joint_names)
        if data.shape[1] != width:
            raise ShapeError(f"path: {path} has {data.shape[1]} columns, expected {width} "
                             f"(7 root + {len(joint_names)} joints)")
        qpos = data.copy()
        qpos[:, 3:7] = xyzw_to_wxyz(data[:, 3:7])
        return cls(qpos, fps, joint_names)

    def to_csv(self, path: str | Path) -> Path:
        """Writes the headerless LAFAN1/GMR CSV (quaternion xyzw), full float precision."""
        data = self.qpos.copy()
        data[:, 3:7] = wxyz_to_xyzw(self.root_quat_wxyz)
        return atomic_write(path, lambda tmp: np.savetxt(tmp, data, delimiter=",", fmt="%.17g"))

    # -- HDMI ----------------------------------------------------------------------------
    @classmethod
    def from_hdmi_npz(cls, path: str | Path, joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> Trajectory:
        """Reads HDMI's ``motion.npz`` (body 0 is the root; quaternions wxyz; 50 fps default)."""
        path = Path(path)
        return cls._from_hdmi(_read_npz(path), path, joint_names)

    @classmethod
    def _from_hdmi(cls, data: dict, path: Path, joint_names: tuple[str, ...] = G1_JOINT_NAMES) -> Trajectory:
        for key in ("joint_pos", "body_pos_w", "body_quat_w"):
            if key not in data:
                raise FileFormatError(f"path: {path} is not an HDMI motion (missing '{key}')")
        joint_pos = _array(data["joint_pos"], "joint_pos", len(joint_names))
        body_pos = _numeric(data["body_pos_w"], "body_pos_w")
        body_quat = _numeric(data["body_quat_w"], "body_quat_w")
        if body_pos.ndim != 3 or body_quat.ndim != 3 or body_pos.shape[0] != len(joint_pos):
            raise ShapeError(f"body_pos_w/body_quat_w: expected (T, B, 3)/(T, B, 4), "
                             f"got {body_pos.shape}/{body_quat.shape}")
        fps = _fps_value(data["fps"], f"fps (in {path})") if "fps" in data else 50.0
        qpos = np.concatenate([body_pos[:, 0], body_quat[:, 0], joint_pos], axis=1)
        return cls(qpos, fps, joint_names)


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


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` archive, read without pickle (object arrays are refused with
    genhoi's own message, never numpy's advice to load them unsafely)."""
    try:
        archive = np.load(path, allow_pickle=False)
    except OSError as error:
        raise FileFormatError(f"path: cannot read {path}: {error.strerror or error}") from None
    except Exception:  # numpy's ValueError for text / pickled content, zipfile errors, ...
        raise FileFormatError(f"path: {path} is not an .npz archive of numeric arrays") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise FileFormatError(f"path: {path} holds a single array (.npy), not an .npz archive of named arrays")
    with archive:
        arrays = {}
        for name in archive.files:
            try:
                arrays[name] = archive[name]
            except ValueError:
                raise FileFormatError(f"{name} (in {path}): holds Python objects; only numeric and string arrays "
                                      "are read") from None  # fmt: skip
            except Exception as error:
                raise FileFormatError(f"{name} (in {path}): unreadable ({type(error).__name__})") from None
    return arrays


def _numeric(value, name: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(f"{name}: expected a numeric array, got dtype {np.asarray(value).dtype}") from None


def _fps_value(value, name: str = "fps") -> float:
    """``value`` as a positive finite frame rate, or a typed error naming ``name`` (a bool or a
    string is not a frame rate)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
            value = value.item()
        else:
            shown = repr(value)[:80]
            raise InvalidInputError(f"{name}: must be a real number of frames per second, got "
                                    f"{type(value).__name__} {shown}")
    fps = float(value)
    if not np.isfinite(fps) or fps <= 0:
        raise InvalidInputError(f"{name}: must be positive and finite, got {fps}")
    return fps


def _array(value, name: str, width: int) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise FileFormatError(f"{name}: expected a numeric (T, {width}) array, got {type(value).__name__}") from error
    if array.ndim != 2 or array.shape[1] != width:
        raise ShapeError(f"{name}: expected (T, {width}), got {array.shape}")
    return array


__all__ = ["Trajectory", "MOTION_FPS", "TAIL_WINDOW_FRAMES", "xyzw_to_wxyz", "wxyz_to_xyzw", "atomic_write"]
