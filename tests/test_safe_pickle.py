"""GMR motion pickles are read with a restricted unpickler (issue 13, defect 1): a hostile file
runs no code through the Python API or the CLI, while every real GMR file still loads (written by
``to_gmr_pickle``, by hand in GMR's layout, by numpy 1.x and 2.x, at every pickle protocol)."""

from __future__ import annotations

import io
import os
import pickle
import subprocess
import sys
import types
from pathlib import Path
from unittest import mock

import genhoi
import numpy as np
import pytest
from genhoi.errors import FileFormatError, GenhoiError, InvalidInputError, UnsafePickleError
from genhoi.trajectory import Trajectory

PROTOCOLS = list(range(pickle.HIGHEST_PROTOCOL + 1))


def _motion(frames: int = 12, seed: int = 0) -> Trajectory:
    rng = np.random.default_rng(seed)
    qpos = np.zeros((frames, 36))
    qpos[:, :3] = rng.normal(size=(frames, 3))
    quaternion = rng.normal(size=(frames, 4))
    qpos[:, 3:7] = quaternion / np.linalg.norm(quaternion, axis=1, keepdims=True)
    qpos[:, 7:] = rng.uniform(-0.5, 0.5, size=(frames, 29))
    return Trajectory(qpos, 30.0)


def _gmr_dict(motion: Trajectory, dtype=np.float64) -> dict:
    """The dict GMR's ``save_motion`` writes (root_rot xyzw), built by hand."""
    root_rot = motion.root_quat_wxyz[:, [1, 2, 3, 0]]
    return {
        "fps": 30,
        "root_pos": motion.root_pos.astype(dtype),
        "root_rot": root_rot.astype(dtype),
        "dof_pos": motion.joints.astype(dtype),
        "local_body_pos": np.zeros((len(motion), 3, 3), dtype=dtype),
        "link_body_list": ["pelvis", "left_hip_pitch_link", "right_hip_pitch_link"],
    }


def numpy1_dumps(obj, protocol: int) -> bytes:
    """Pickles ``obj`` as numpy 1.x does: the same reduce tuples, but naming ``numpy.core.*``
    (numpy 2.x names ``numpy._core.*``). Only the names written change; the test then loads the
    bytes with the installed numpy."""
    fakes: dict[tuple[str, str], types.FunctionType] = {}

    def fake(module: str, name: str):
        if (module, name) not in fakes:

            def function(*args):  # pragma: no cover - only its name is pickled
                raise AssertionError("not called")

            function.__module__, function.__qualname__, function.__name__ = module, name, name
            fakes[module, name] = function
        return fakes[module, name]

    class Numpy1Pickler(pickle.Pickler):
        def reducer_override(self, value):
            if isinstance(value, (np.ndarray, np.generic)):
                reduced = value.__reduce_ex__(protocol)
                module = reduced[0].__module__.replace("numpy._core", "numpy.core")
                return (fake(module, reduced[0].__name__), *reduced[1:])
            return NotImplemented

    stubs = {name: types.ModuleType(name) for name in ("numpy.core.multiarray", "numpy.core.numeric")}
    for stub in stubs.values():
        stub.__getattr__ = lambda name, _module=stub.__name__: fake(_module, name)  # type: ignore[attr-defined]
    buffer = io.BytesIO()
    with mock.patch.dict(sys.modules, stubs):
        Numpy1Pickler(buffer, protocol=protocol).dump(obj)
    data = buffer.getvalue()
    assert b"numpy.core" in data and b"numpy._core" not in data
    return data


class _RunsCode:
    """A value whose unpickling runs a shell command (the attack of defect 1)."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _evil_file(tmp_path: Path, payload) -> Path:
    data = _gmr_dict(_motion())
    data["local_body_pos"] = payload  # a valid GMR dict with one hostile value
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps(data))
    return path


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_files_written_by_to_gmr_pickle_load(tmp_path, protocol):
    motion = _motion()
    path = motion.to_gmr_pickle(tmp_path / "m.pkl")
    # re-written at every protocol by the plain pickler (what GMR's own pickle.dump may produce)
    with open(path, "rb") as handle:
        data = pickle.load(handle)
    path.write_bytes(pickle.dumps(data, protocol=protocol))
    loaded = Trajectory.from_gmr_pickle(path)
    np.testing.assert_array_equal(loaded.qpos, motion.qpos)
    assert loaded.fps == 30.0


@pytest.mark.parametrize("numpy_major", ["1.x", "2.x"])
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_hand_written_gmr_layout_loads_from_numpy_1_and_2(tmp_path, numpy_major, protocol, dtype):
    motion = _motion()
    data = _gmr_dict(motion, dtype)
    data["fps"] = np.float64(30.0)  # GMR stores the rate as a numpy scalar or an int: both occur
    blob = numpy1_dumps(data, protocol) if numpy_major == "1.x" else pickle.dumps(data, protocol=protocol)
    if numpy_major == "2.x" and protocol >= 2:
        assert b"numpy._core" in blob
    path = tmp_path / "gmr.pkl"
    path.write_bytes(blob)
    loaded = Trajectory.from_gmr_pickle(path)
    expected = motion.qpos if dtype is np.float64 else motion.qpos.astype(np.float32).astype(np.float64)
    tolerance = 0.0 if dtype is np.float64 else 1e-6
    np.testing.assert_allclose(loaded.qpos[:, :3], expected[:, :3], atol=tolerance)
    np.testing.assert_allclose(loaded.qpos[:, 7:], expected[:, 7:], atol=tolerance)
    # the root quaternion is renormalised after the float32 round trip
    np.testing.assert_allclose(np.abs(np.sum(loaded.qpos[:, 3:7] * motion.qpos[:, 3:7], axis=1)), 1.0, atol=1e-6)
    assert loaded.fps == 30.0


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_pickle_that_runs_code_is_refused_unrun(tmp_path, protocol):
    marker = tmp_path / "marker"
    data = _gmr_dict(_motion())
    data["local_body_pos"] = _RunsCode(marker)
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps(data, protocol=protocol))
    with pytest.raises(UnsafePickleError, match="system"):
        Trajectory.from_gmr_pickle(path)
    assert not marker.exists()
    # the error is a file-format error (and so an InvalidInputError / ValueError) naming the file
    with pytest.raises(FileFormatError, match="evil.pkl"):
        Trajectory.from_gmr_pickle(path)


@pytest.mark.parametrize(
    "payload",
    [
        (eval, ("1",)),
        (getattr, ("abc", "upper")),
        (subprocess.Popen, (["true"],)),
        (np.load, ("x.npy",)),
        (types.SimpleNamespace, ()),
    ],
    ids=["eval", "getattr", "popen", "numpy.load", "other-class"],
)
def test_every_other_global_is_refused(tmp_path, payload):
    class Reduces:
        def __reduce__(self):
            return payload

    path = _evil_file(tmp_path, Reduces())
    with pytest.raises(UnsafePickleError):
        Trajectory.from_gmr_pickle(path)


def test_gmr_values_of_the_wrong_type_give_typed_errors(tmp_path):
    motion = _motion()
    for fps in ("thirty", None, True, [30]):
        data = _gmr_dict(motion)
        data["fps"] = fps
        path = tmp_path / "fps.pkl"
        path.write_bytes(pickle.dumps(data))
        with pytest.raises(InvalidInputError, match="fps"):
            Trajectory.from_gmr_pickle(path)
    data = _gmr_dict(motion)
    data["root_pos"] = "abc"
    path = tmp_path / "pos.pkl"
    path.write_bytes(pickle.dumps(data))
    with pytest.raises(InvalidInputError, match="root_pos"):
        Trajectory.from_gmr_pickle(path)
    for blob in (b"", b"\x80\x05garbage", pickle.dumps(_gmr_dict(motion))[:100], b"\x80\x04\x95"):
        path.write_bytes(blob)
        with pytest.raises(FileFormatError, match="pos.pkl"):
            Trajectory.from_gmr_pickle(path)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, "-m", "genhoi.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)  # fmt: skip


def test_the_cli_refuses_a_hostile_pickle_before_any_work(tmp_path):
    marker = tmp_path / "marker"
    path = _evil_file(tmp_path, _RunsCode(marker))
    run = _cli("run", "--motion", "gmr", "--motion-file", str(path), "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    assert "genhoi: error:" in run.stderr and "Traceback" not in run.stderr
    assert "os.system" in run.stderr or "posix.system" in run.stderr
    extract = _cli("extract", "--scene", str(tmp_path / "no_scene"), "--video", str(tmp_path / "v.mp4"),
                   "--motion", str(path), "--out", str(tmp_path / "extract"), cwd=tmp_path)  # fmt: skip
    assert extract.returncode == 2, extract.stderr
    assert "genhoi: error:" in extract.stderr and "Traceback" not in extract.stderr
    assert not marker.exists()
    assert not (tmp_path / "run" / "scene").exists()  # refused before the scene stage


def test_help_and_readme_say_pickles_are_restricted():
    from genhoi.cli import build_parser

    parser = build_parser()
    helps = {name: action for name, action in parser._subparsers._group_actions[0].choices.items()}
    for command in ("run", "extract"):
        text = " ".join(helps[command].format_help().split())
        assert "restricted" in text and "no code" in text, command
    readme = Path(genhoi.__file__).resolve().parents[2] / "README.md"
    if readme.is_file():
        text = " ".join(readme.read_text().split())
        assert "restricted unpickler" in text


def test_the_error_is_a_genhoi_error():
    assert issubclass(UnsafePickleError, GenhoiError) and issubclass(UnsafePickleError, ValueError)
