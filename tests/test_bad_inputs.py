"""Bad input gives a typed genhoi error (CLI: ``genhoi: error: …`` or argparse's usage error, exit 2,
no traceback) before any expensive work (issue 13, defects 5–12)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import types
from pathlib import Path

import genhoi
import numpy as np
import pytest
import trimesh
from genhoi.errors import FileFormatError, GenhoiError, InvalidInputError, NonFiniteError, ShapeError
from genhoi.trajectory import Trajectory


def _cli(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run([sys.executable, "-m", "genhoi.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip


def _refused(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr
    assert "error:" in result.stderr
    for word in words:
        assert word in result.stderr, (word, result.stderr[-2000:])


def _box_file(path: Path, size: float) -> Path:
    trimesh.creation.box((size, size, size)).export(path)
    return path


def _motion(frames: int) -> Trajectory:
    qpos = np.zeros((frames, 36))
    qpos[:, 3] = 1.0
    return Trajectory(qpos, 30.0)


# -- defect 5: a motion shorter than the video; defect 10: a too-short video ----------------------


class _Untouchable:
    """A backend that fails the test when used: the checks must come first."""

    def __getattr__(self, name):
        pytest.fail(f"a backend was used ({name}) before the inputs were checked")


@pytest.fixture(scope="module")
def extractor():
    from genhoi.extraction import ConstraintExtractor, DigitalTwin
    from genhoi.scene import Scene

    twin = DigitalTwin.from_scene(Scene.default())
    return ConstraintExtractor(twin, genhoi.Robot.g1(), _Untouchable(), _Untouchable(), _Untouchable())


def _video(frames: int, extractor, fps: float = 30.0):
    camera = extractor.twin.camera
    return types.SimpleNamespace(frames=np.zeros((frames, camera.height, camera.width, 3), np.uint8), fps=fps)


@pytest.mark.parametrize("motion_frames", [1, 10, 100])
def test_a_motion_shorter_than_the_video_is_refused(extractor, motion_frames):
    with pytest.raises(InvalidInputError, match="trajectory: the motion does not cover the video"):
        extractor.extract(_video(150, extractor), _motion(motion_frames))


def test_a_motion_at_another_rate_covering_the_video_passes_the_check():
    from genhoi.preflight import check_video_and_motion

    # 5 s at 24 fps (121 frames) vs 5 s of motion at 30 fps (151 frames): covered
    check_video_and_motion(121, 24.0, _motion(151))
    check_video_and_motion(150, 30.0, _motion(150))
    with pytest.raises(InvalidInputError, match="trajectory"):
        check_video_and_motion(121, 24.0, _motion(120))  # 3.97 s of motion for a 5 s video


def test_a_too_short_video_is_reported_as_too_short(extractor):
    with pytest.raises(InvalidInputError, match="video: too short"):
        extractor.extract(_video(5, extractor), _motion(150))


# -- defect 6: absurd object sizes and placements -------------------------------------------------


@pytest.mark.parametrize("size", [1e6, 1e-6, 0.01, 4.0])
def test_absurd_mesh_sizes_are_refused(tmp_path, size):
    from genhoi.objects import ObjectModel

    path = _box_file(tmp_path / "box.obj", size)
    with pytest.raises(InvalidInputError, match="object size"):
        ObjectModel.from_mesh_file(path)
    good = _box_file(tmp_path / "ok.obj", 0.3)
    with pytest.raises(InvalidInputError, match="object size"):
        ObjectModel.from_mesh_file(good, scale=size / 0.3)
    ObjectModel.from_mesh_file(good)  # 30 cm: fine


def test_the_cli_refuses_absurd_sizes_before_rendering(tmp_path):
    path = _box_file(tmp_path / "huge.obj", 1e6)
    _refused(_cli("scene", "--object-mesh", str(path), "--out", str(tmp_path / "s"), cwd=tmp_path), "object size")
    assert not (tmp_path / "s" / "first_frame.png").exists()
    small = _box_file(tmp_path / "small.obj", 0.3)
    _refused(_cli("scene", "--object-mesh", str(small), "--mesh-scale", "1e6", "--out", str(tmp_path / "t"),
                  cwd=tmp_path), "object size")  # fmt: skip
    _refused(_cli("run", "--object-mesh", str(path), "--out", str(tmp_path / "r"), cwd=tmp_path), "object size")
    assert not (tmp_path / "r" / "scene").exists()


def test_placements_outside_the_view_or_under_the_ground_are_refused():
    from genhoi.camera import CameraSpec
    from genhoi.objects import get_object
    from genhoi.scene import Scene

    box = get_object("box")
    pose = box.default_pose()
    facing = CameraSpec(azimuth_deg=0.0)  # beyond the object, looking back at the robot
    # the camera looks at the robot–object midpoint from 3.5 m: an object 20 m ahead is behind it,
    # one 30 m up is out of its view
    for position, reason in (((20.0, 0.0, 0.3), "behind the camera"), ((1.5, 0.0, 30.0), "camera"),
                             ((1.5, 0.0, -1.0), "below the floor")):  # fmt: skip
        moved = pose.copy()
        moved[:3, 3] = position
        with pytest.raises(InvalidInputError, match=reason):
            Scene(box, moved, facing)
    Scene(box, pose, facing)


# -- defect 7: raw tracebacks instead of errors ---------------------------------------------------


@pytest.mark.parametrize(
    "flags, words",
    [
        (["bench", "--distances", "abc"], ["--distances"]),
        (["bench", "--distances", ""], ["--distances"]),
        (["bench", "--methods", "bogus"], ["--methods", "bogus"]),
        (["bench", "--objects", "banana"], ["--objects", "banana"]),
        (["bench", "--width", "0"], ["--width"]),
        (["bench", "--trials", "-1"], ["--trials"]),
        (["run", "--width", "0"], ["--width"]),
        (["run", "--duration", "nan"], ["--duration"]),
        (["scene", "--object", "box", "--mesh-scale", "-1", "--out", "x"], ["--mesh-scale"]),
    ],
)
def test_bad_flags_are_refused_by_the_parser(tmp_path, flags, words):
    _refused(_cli(*flags, cwd=tmp_path, timeout=120), *words)
    assert not any(tmp_path.iterdir())  # nothing was written


def test_unusable_output_folders_are_refused_up_front(tmp_path):
    existing = tmp_path / "a_file"
    existing.write_text("x")
    _refused(_cli("scene", "--object", "box", "--out", str(existing), cwd=tmp_path), "--out", "not a folder")
    # /sys refuses new entries even for root
    _refused(_cli("scene", "--object", "box", "--out", "/sys/genhoi_unwritable_out", cwd=tmp_path), "--out")
    _refused(_cli("bench", "--out", str(existing), cwd=tmp_path), "--out")


def test_a_degenerate_mesh_gives_a_typed_error(tmp_path):
    from genhoi.objects import ObjectModel

    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(InvalidInputError):
        ObjectModel.from_mesh_file(flat)
    _refused(_cli("scene", "--object-mesh", str(flat), "--out", str(tmp_path / "s"), cwd=tmp_path))


# -- defect 8: input silently changed ---------------------------------------------------------------


def test_a_nan_vertex_is_refused_not_dropped(tmp_path):
    from genhoi.objects import ObjectModel

    box = trimesh.creation.box((0.3, 0.3, 0.3))
    lines = [f"v {x} {y} {z}" for x, y, z in box.vertices]
    lines[3] = "v nan 0.15 0.15"
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces]
    path = tmp_path / "nan.obj"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(NonFiniteError, match="vertex 3"):
        ObjectModel.from_mesh_file(path)
    with pytest.raises(NonFiniteError):
        genhoi.Mesh.from_file(path)
    _refused(_cli("scene", "--object-mesh", str(path), "--out", str(tmp_path / "s"), cwd=tmp_path), "not finite")


# -- defect 9: API type gaps ------------------------------------------------------------------------


@pytest.mark.parametrize("fps", ["30", None, True, np.bool_(True), [30.0], float("nan"), 0.0, -30.0])
def test_trajectory_fps_must_be_a_positive_number(fps):
    with pytest.raises(InvalidInputError, match="fps"):
        Trajectory(_motion(3).qpos, fps)


def test_smooth_tail_arguments_are_typed(g1):
    qpos = np.tile(g1.default_qpos(), (40, 1))
    for key_frame in (float("nan"), 2.9, "3", True):
        with pytest.raises(InvalidInputError, match="key_frame"):
            genhoi.smooth_tail(qpos, key_frame, qpos[0], window=10, robot=g1)
    np.testing.assert_array_equal(genhoi.smooth_tail(qpos, 30.0, qpos[30], window=10, robot=g1),
                                  genhoi.smooth_tail(qpos, 30, qpos[30], window=10, robot=g1))  # fmt: skip
    with pytest.raises(ShapeError, match="qpos_traj"):
        genhoi.smooth_tail(qpos[0], 3, qpos[0], window=10, robot=g1)
    with pytest.raises(ShapeError, match="qpos_opt"):
        genhoi.smooth_tail(qpos, 3, qpos, window=10, robot=g1)
    with pytest.raises(InvalidInputError, match="window"):
        genhoi.smooth_tail(qpos, 3, qpos[0], window=2.5, robot=g1)


def test_float_face_indices_are_refused():
    box = trimesh.creation.box((0.3, 0.3, 0.3))
    with pytest.raises(InvalidInputError, match="faces"):
        genhoi.Mesh(box.vertices, box.faces + 0.5)
    genhoi.Mesh(box.vertices, box.faces.astype(float))  # integral floats are indices


def test_an_npz_with_an_object_array_gives_a_typed_error(tmp_path):
    path = tmp_path / "m.npz"
    np.savez(path, qpos=np.array([{"a": 1}], dtype=object), fps=30.0)
    with pytest.raises(FileFormatError, match="qpos") as raised:
        Trajectory.load(path)
    assert "allow_pickle" not in str(raised.value)


# -- defect 10: misleading behaviour and messages -------------------------------------------------


def test_a_json_motion_gets_no_advice_to_unpickle(tmp_path):
    for name in ("motion.json", "motion.npz"):
        path = tmp_path / name
        path.write_text('{"qpos": [[0, 0, 0, 1]]}')
        with pytest.raises(FileFormatError) as raised:
            Trajectory.from_file(path)
        assert "allow_pickle" not in str(raised.value) and "pickle" not in str(raised.value).replace(".pickle", "")


def test_pickle_suffixes_are_read_alike_by_run_and_extract(tmp_path):
    motion = _motion(20)
    for suffix in (".pkl", ".pickle", ".PKL"):
        path = motion.to_gmr_pickle(tmp_path / f"m{suffix}")
        np.testing.assert_array_equal(Trajectory.from_file(path).qpos, motion.qpos)
        from genhoi.sources.motion_gmr import GmrMotionSource

        np.testing.assert_array_equal(GmrMotionSource(path).load().qpos, motion.qpos)


def test_a_video_that_is_not_the_truth_is_refused():
    from genhoi.preflight import check_video_matches_truth

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, size=(6, 48, 64, 3), dtype=np.uint8)

    class Truth:
        def __len__(self):
            return len(frames)

        def rgb(self, index):
            return frames[index]

    noisy = np.clip(frames.astype(int) + rng.integers(-8, 9, size=frames.shape), 0, 255).astype(np.uint8)
    check_video_matches_truth(noisy, Truth())  # compression-like noise passes
    with pytest.raises(InvalidInputError, match="video: frame 0 differs"):
        check_video_matches_truth(np.zeros_like(frames), Truth())
    with pytest.raises(InvalidInputError, match="video: 5 frames"):
        check_video_matches_truth(frames[:5], Truth())
    with pytest.raises(InvalidInputError, match="frame size"):
        check_video_matches_truth(frames[:, :40], Truth())


# -- defect 11: late validation -----------------------------------------------------------------------


def test_run_checks_its_files_before_the_scene_stage(tmp_path):
    _refused(_cli("run", "--motion", "gmr", "--motion-file", str(tmp_path / "missing.pkl"), "--out",
                  str(tmp_path / "r"), cwd=tmp_path), "motion_file")  # fmt: skip
    assert not (tmp_path / "r" / "scene").exists()


def test_extract_checks_out_before_any_work(tmp_path):
    motion = _motion(20).save(tmp_path / "m.npz")
    existing = tmp_path / "a_file"
    existing.write_text("x")
    _refused(_cli("extract", "--scene", str(tmp_path), "--video", str(tmp_path / "v.mp4"), "--motion", str(motion),
                  "--out", str(existing), cwd=tmp_path), "--out")  # fmt: skip


def test_bench_config_validates_in_the_parent():
    from genhoi.bench import BenchConfig

    for changes, name in ((dict(objects=("banana",)), "objects"), (dict(width=0), "width"),
                          (dict(distances=()), "distances"), (dict(methods=("bogus",)), "methods"),
                          (dict(trials=1.5), "trials"), (dict(distances=(float("nan"),)), "distances")):  # fmt: skip
        with pytest.raises(InvalidInputError, match=name):
            BenchConfig(**changes)


# -- defect 12: file modes ---------------------------------------------------------------------------


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_atomic_write_honours_the_umask(tmp_path, umask):
    from genhoi.trajectory import atomic_write

    old = os.umask(umask)
    try:
        path = atomic_write(tmp_path / "x.txt", lambda tmp: tmp.write_text("x"))
        reference = tmp_path / "reference.txt"
        reference.write_text("x")  # how any file the user creates gets its mode
        saved = _motion(3).save(tmp_path / "m.npz")
    finally:
        os.umask(old)
    expected = 0o666 & ~umask
    assert stat.S_IMODE(path.stat().st_mode) == expected == stat.S_IMODE(reference.stat().st_mode)
    assert stat.S_IMODE(saved.stat().st_mode) == expected


def test_every_error_here_is_a_genhoi_error():
    for error in (InvalidInputError, FileFormatError, NonFiniteError, ShapeError):
        assert issubclass(error, GenhoiError)
