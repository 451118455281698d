"""``genhoi retarget --timing``: the sim demonstrator's lift of the box at 1.5 m (a periodic walk at ~0.6 m/s), as a
whole-body-tracking file with the box's trajectory, re-targeted to the box moved 1 m farther. ``retimed`` walks the
extra metre with added gait cycles at the recorded speed; ``blend`` (the paper's) keeps the recorded frames, so its
walk is faster by the ratio of the path lengths (the root path scaled, ``RootPath.SIMILARITY``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.cli import main
from genhoi.config import RunConfig, SceneConfig
from genhoi.errors import InvalidInputError
from genhoi.motion_retarget import RetargetConfig, retarget_motion
from genhoi.planar_pose import PlanarPose
from genhoi.sources.formats import ObjectTrajectory, read_motion_record

FARTHER_M = 1.0
#: a frame counts as walking when the root moves faster than this (m/s, horizontal)
MOVING_M_S = 0.05


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    from genhoi.pipeline import build_scene
    from genhoi.scene import build_model
    from genhoi.sim.demonstration import demonstrate

    scene = build_scene(RunConfig(scene=SceneConfig(distance=1.5)))
    demo = demonstrate(scene, 5.0, 30.0, 0, genhoi.Robot.g1(), model=build_model(scene))
    poses = demo.object_poses
    obj = ObjectTrajectory(poses[:, :3, 3], Rotation.from_matrix(poses[:, :3, :3]).as_quat(scalar_first=True), 30.0)
    path = demo.trajectory.to_whole_body_npz(tmp_path_factory.mktemp("walk") / "walk.npz", layout="root_and_joints",
                                             object_trajectory=obj)  # fmt: skip
    x, y, z = scene.object_pose[:3, 3]
    return {"path": path, "to_pose": PlanarPose(float(x) + FARTHER_M, float(y), float(z), 0.0)}


def _walk_speed(qpos: np.ndarray, key_frame: int, fps: float) -> float:
    """Median horizontal root speed (m/s) over the frames before ``key_frame`` in which the root moves."""
    speeds = np.linalg.norm(np.diff(qpos[: key_frame + 1, :2], axis=0), axis=1) * fps
    return float(np.median(speeds[speeds > MOVING_M_S]))


def _travel(qpos: np.ndarray, key_frame: int) -> float:
    return float(np.linalg.norm(qpos[key_frame, :2] - qpos[0, :2]))


def test_the_retimed_walk_keeps_the_recorded_speed_and_the_blend_speeds_up(walk, tmp_path):
    to_pose = walk["to_pose"]
    pose = [str(value) for value in (to_pose.x, to_pose.y, to_pose.z, to_pose.yaw_deg)]
    reports, written = {}, {}
    for timing in ("retimed", "blend"):
        out = tmp_path / timing
        code = main(["retarget", "--motion", str(walk["path"]), "--object", "box", "--to-pose", *pose, "--timing",
                     timing, "--out", str(out)])  # fmt: skip
        assert code == 0
        reports[timing] = json.loads((out / "report.json").read_text())
        written[timing] = read_motion_record(out / "motion_retargeted_whole_body.npz")
    recorded = read_motion_record(walk["path"])
    fps, key = recorded.trajectory.fps, reports["blend"]["key_frame"]["frame"]
    speed = _walk_speed(recorded.trajectory.qpos, key, fps)
    assert 0.4 < speed < 0.8  # the demonstrator's walk

    blend, retimed = reports["blend"]["timing"], reports["retimed"]["timing"]
    assert reports["retimed"]["config"]["timing"] == "retimed" and reports["blend"]["config"]["timing"] == "blend"
    assert blend == {"timing": "blend", "cycles": 0, "recorded_key_frame": key, "key_frame": key,
                     "recorded_frames": len(recorded.trajectory), "frames": len(recorded.trajectory)}  # fmt: skip
    assert retimed["cycles"] >= 1 and retimed["recorded_key_frame"] == key
    inserted = retimed["key_frame"] - key  # whole cycles, all before the key frame: the rest shifts with them
    assert inserted > 0 and retimed["frames"] == len(recorded.trajectory) + inserted
    assert len(written["retimed"].trajectory) == retimed["frames"]

    blend_qpos, retimed_qpos = written["blend"].trajectory.qpos, written["retimed"].trajectory.qpos
    # both reach the same terminal root (the same terminal solve), ~1 m farther than the recorded walk
    np.testing.assert_allclose(retimed_qpos[retimed["key_frame"], :3], blend_qpos[key, :3], atol=0.01)
    ratio = _travel(blend_qpos, key) / _travel(recorded.trajectory.qpos, key)
    assert ratio > 1.5
    # the blend covers it in the recorded frames: every speed scales by the path ratio (the root path scaled)
    assert _walk_speed(blend_qpos, key, fps) == pytest.approx(ratio * speed, rel=0.05)
    # the re-timed walk keeps the recorded speed (the remainder, a fraction of a cycle, stretches it ≤ 10 %)
    assert _walk_speed(retimed_qpos, retimed["key_frame"], fps) == pytest.approx(speed, rel=0.1)
    # the object written with it rests until the shifted key frame, then leaves with the hands
    rests = recorded.object_trajectory.first_motion_frame()
    assert written["retimed"].object_trajectory.first_motion_frame() == rests + inserted
    assert len(written["retimed"].object_trajectory) == len(recorded.object_trajectory) + inserted


def test_bad_timing_is_a_typed_error(walk):
    with pytest.raises(InvalidInputError, match="timing"):
        RetargetConfig(str(walk["path"]), walk["to_pose"], timing="faster")
    raw = retarget_motion(RetargetConfig(str(walk["path"]), walk["to_pose"], method="raw"), None).report
    assert raw["timing"]["cycles"] == 0 and raw["timing"]["frames"] == raw["input"]["frames"]
