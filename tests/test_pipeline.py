"""`genhoi run` and `genhoi bench` end to end on small settings."""

from __future__ import annotations

import json

import numpy as np
import pytest

import genhoi
from genhoi import bench
from genhoi.config import MotionConfig, SceneConfig, VideoConfig
from genhoi.pipeline import Method, RunConfig, coarse_poses, optimize_motion, run

SMALL = dict(render_rollout=False)  # default 640×480: the emulators add 4 px noise, the selector needs the pixels


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    first = run(RunConfig(seed=3, **SMALL), tmp_path_factory.mktemp("a"))
    second = run(RunConfig(seed=3, **SMALL), tmp_path_factory.mktemp("b"))
    return first, second


def test_run_writes_the_run_folder(two_runs):
    result, _ = two_runs
    names = {p.name for p in result.out_dir.iterdir()}
    for name in ("scene", "video.mp4", "ground_truth.json", "motion_raw.npz", "keyframe_composite.png",
                 "constraints.json", "contacts.png", "motion_optimized.npz", "trajectory.png",
                 "report.json"):  # fmt: skip
        assert name in names, name
    report = json.loads((result.out_dir / "report.json").read_text())
    assert set(report["timings_s"]) >= {"scene", "video", "motion", "constraints", "optimization", "tracking"}
    assert report["config"]["seed"] == 3 and report["config"]["method"] == "full"
    assert isinstance(report["success"], bool) and report["hand_contact_error_m"] >= 0.0
    # the default execution is the torque-only whole_body controller, and the report says so
    assert (
        report["controller"]
        == "whole_body"
        == report["config"]["tracking"]["controller"]
        == report["execution"]["controller"]
    )
    execution = report["execution"]
    assert isinstance(execution["fell"], bool) and (execution["fall_time_s"] is None) == (not execution["fell"])
    assert execution["resolve_ran"] is (execution["handover_time_s"] is not None)
    # the key frame is a sampled tile within one tile (15 frames) of the true contact
    assert abs(report["key_frame"] - report["true_contact_frame"]) <= 15 and report["key_frame"] % 15 == 0
    optimized = genhoi.Trajectory.load(result.out_dir / "motion_optimized.npz")
    raw = genhoi.Trajectory.load(result.out_dir / "motion_raw.npz")
    assert optimized.qpos.shape == raw.qpos.shape
    # frames before the smoothing window are untouched but for the re-scaled walk (RootPath.SIMILARITY, the
    # default): the horizontal root path is the raw one through the complex ratio (end − start)/(raw end − start)
    key = report["key_frame"]
    early = slice(0, max(key - 89, 0))
    np.testing.assert_array_equal(optimized.qpos[early, 2:], raw.qpos[early, 2:])
    plane = lambda q: q[..., 0] + 1j * q[..., 1]  # noqa: E731
    ratio = (plane(optimized.qpos[key]) - plane(raw.qpos[0])) / (plane(raw.qpos[key]) - plane(raw.qpos[0]))
    expected = plane(raw.qpos[0]) + ratio * (plane(raw.qpos[early]) - plane(raw.qpos[0]))
    np.testing.assert_allclose(plane(optimized.qpos[early]), expected, atol=1e-9)
    assert report["config"]["root_path"] == "similarity"


def test_the_seeded_run_lifts_with_a_bounded_error(tmp_path):
    """Seed 3 on the assisted controller (the evaluation aid that isolates the trajectory's geometry):
    the box is lifted — judged from the rollout, not from the report's verdict — and the report's
    hand–contact error (sum over both hands, vs the demonstrator's true contact points) stays under 10 cm."""
    from genhoi.config import TrackingConfig

    result = run(RunConfig(seed=3, tracking=TrackingConfig(controller="assisted"), **SMALL), tmp_path)
    assert result.report["success"] is True
    assert 0.0 <= result.report["hand_contact_error_m"] < 0.10
    _assert_lifted_with_both_hands_on_the_object(result.out_dir)


def _assert_lifted_with_both_hands_on_the_object(run_folder) -> None:
    """The seeded default run lifts the box, judged from the rollout itself rather than from the
    report: the object's lowest point ≥ 1 cm above its support for ≥ 1 s, and meanwhile both palms
    touch it (MuJoCo's contacts) within 3 cm of its surface (genhoi.Mesh on the posed box)."""
    from genhoi.objects import get_object

    rollout = np.load(run_folder / "rollout.npz", allow_pickle=False)
    times, lowest = rollout["times"], rollout["object_lowest_height"]
    lifted = lowest - float(rollout["object_support_height"]) >= 0.01
    assert np.sum(np.diff(times, append=times[-1])[lifted]) >= 1.0, "no 1 s lift"
    assert not bool(rollout["fell"])
    assert np.all(rollout["hand_object_contact"][lifted]), "a palm left the object during the lift"
    mesh = genhoi.Mesh.from_trimesh(get_object("box").mesh)
    for pose, hands in zip(rollout["object_pose"][lifted], rollout["hand_positions"][lifted]):
        world_from_object = np.eye(4)
        world_from_object[:3, :3] = _quaternion_matrix(pose[3:7])
        world_from_object[:3, 3] = pose[:3]
        assert np.all(mesh.closest(hands, world_from_object).distances < 0.03)


def _quaternion_matrix(wxyz: np.ndarray) -> np.ndarray:
    import mujoco

    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(wxyz, dtype=float) / np.linalg.norm(wxyz))
    return matrix.reshape(3, 3)


def test_the_report_holds_the_whole_config(two_runs):
    """The config as given, with the terminal problem the run resolved (the lift's balanced problem with the box's
    mass): ``genhoi run --config report.json`` solves the same problem."""
    from genhoi.objects import get_object
    from genhoi.optimize import PIPELINE_TERMINAL_PARAMS

    result, _ = two_runs
    loaded = RunConfig.load(result.out_dir / "report.json")
    assert loaded.optimization == PIPELINE_TERMINAL_PARAMS.replace(object_mass=get_object("box").mass)
    assert loaded.replace(optimization=None) == RunConfig(seed=3, **SMALL)


def test_same_seed_gives_the_same_report(two_runs):
    """Bit-identical up to the stance phase. The stance QP's torques vary at ~1e-14 N·m between
    identical calls (memory-alignment-dependent SIMD reductions in its numeric libraries), which the
    contact dynamics of the lift amplify; so after the handover only the outcome is compared."""
    first, second = two_runs
    volatile = ("timings_s", "evaluation", "lift_duration_s", "hand_contact_error_m", "execution", "success")
    strip = lambda r: {k: v for k, v in r.items() if k not in volatile}  # noqa: E731
    assert strip(first.report) == strip(second.report)
    before_stance = ("controller", "handover_time_s", "arrival_root_error_m", "resolve_ran", "root_correction")
    for key in before_stance:
        assert first.report["execution"][key] == second.report["execution"][key], key
    a = genhoi.Trajectory.load(first.out_dir / "motion_optimized.npz").qpos
    b = genhoi.Trajectory.load(second.out_dir / "motion_optimized.npz").qpos
    np.testing.assert_array_equal(a, b)


def test_methods_differ_as_the_paper_defines_them(two_runs):
    from genhoi.extraction import Constraints

    result, _ = two_runs
    robot = genhoi.Robot.g1()
    motion = genhoi.Trajectory.load(result.out_dir / "motion_raw.npz")
    constraints = Constraints.load(result.out_dir / "constraints.json")
    raw, none = optimize_motion(robot, motion, constraints, Method.RAW)
    assert none is None and np.array_equal(raw.qpos, motion.qpos)
    full, result_full = optimize_motion(robot, motion, constraints, Method.FULL)
    step, _ = optimize_motion(robot, motion, constraints, Method.NO_SMOOTHING)
    key = constraints.key_frame
    # both reach the same terminal configuration; without smoothing the frame before jumps
    np.testing.assert_allclose(step.qpos[key], full.qpos[key], atol=1e-9)
    np.testing.assert_array_equal(step.qpos[key - 1], motion.qpos[key - 1])
    assert np.abs(full.qpos[key - 1] - motion.qpos[key - 1]).max() > 0
    unbiased, result_unbiased = optimize_motion(robot, motion, constraints, Method.NO_INWARD_BIAS)
    # the inward bias pulls the solved hands 2δ closer together (to the solver's tolerance)
    hands = lambda q: robot.hand_poses(q)[:, :3, 3]  # noqa: E731
    gap_full = np.linalg.norm(np.subtract(*hands(full.qpos[key])))
    gap_unbiased = np.linalg.norm(np.subtract(*hands(unbiased.qpos[key])))
    # Independent expectation: the full method's targets are the unbiased ones moved δ = 0.06 m toward each
    # other (computed here from constraints.json), so the solved gaps differ by 2δ = 0.12 m up to the two
    # solves' residuals, measured by forward kinematics against those targets.
    targets = constraints.target_poses()[:, :3, 3]
    inward = (targets[1] - targets[0]) / np.linalg.norm(targets[1] - targets[0])
    biased = np.array([targets[0] + 0.06 * inward, targets[1] - 0.06 * inward])
    residual_full = np.linalg.norm(hands(full.qpos[key]) - biased, axis=1)
    residual_unbiased = np.linalg.norm(hands(unbiased.qpos[key]) - targets, axis=1)
    assert residual_full.max() < 0.03 and residual_unbiased.max() < 0.03, (residual_full, residual_unbiased)
    assert abs((gap_unbiased - gap_full) - 0.12) <= residual_full.sum() + residual_unbiased.sum() + 1e-9
    assert gap_unbiased - gap_full > 0.12 - 0.06  # and at least half of it shows
    coarse = coarse_poses(constraints)
    np.testing.assert_array_equal(coarse[:, :3, 3], [constraints.left.coarse, constraints.right.coarse])


def test_bad_configs_are_rejected():
    with pytest.raises(genhoi.InvalidInputError, match="depth"):
        RunConfig(video=VideoConfig(backend="seedance"))
    with pytest.raises(genhoi.InvalidInputError, match="motion_file"):
        MotionConfig(backend="gmr")
    with pytest.raises(ValueError):
        RunConfig(method="nonsense")
    with pytest.raises(genhoi.InvalidInputError, match="object_position"):
        SceneConfig(object_position=(1.0, 2.0))


def test_bench_on_a_tiny_grid_writes_well_formed_tables(tmp_path, monkeypatch):
    config = bench.BenchConfig(objects=("cylinder",), distances=(1.5,), trials=1, methods=("raw", "full"),
                               table4_distances=(2.0,), table4_trials=1, workers=1, width=320, height=240)  # fmt: skip
    tables = bench.run_bench(config, tmp_path)
    records = json.loads((tmp_path / "results.json").read_text())
    assert len(records) == 2 + 2  # Table II: 2 methods × 1 trial; Table IV: 2 methods × 1 distance × 1 trial
    assert {r["method"] for r in records} == {"raw", "full"}
    assert {r["controller"] for r in records} == {"whole_body"} and all(isinstance(r["fell"], bool) for r in records)
    assert not any(r["resolve_ran"] for r in records if r["method"] == "raw")  # raw has no terminal solve to redo
    table2 = (tmp_path / "table2.md").read_text()
    assert "| raw |" in table2 and "| full |" in table2 and "cylinder_success" in table2
    assert "controller whole_body" in table2 and "| falls |" in table2
    rows = (tmp_path / "table2.csv").read_text().strip().splitlines()
    assert rows[0].startswith("method,cylinder_success") and len(rows) == 3
    assert [row["method"] for row in tables["table4"]] == ["raw", "retarget"]
    assert (tmp_path / "table2_success.png").stat().st_size > 0
    # the paper's claim on the grid: the full method does at least as well as raw tracking, per table
    for table in ("table2", "table4"):
        rows = [r for r in records if r["table"] == table]
        wins = {m: sum(r["success"] for r in rows if r["method"] == m) for m in ("raw", "full")}
        assert wins["full"] >= wins["raw"], (table, wins)
    # resumable: a second run reads every job from the cache
    monkeypatch.setattr(bench, "run_job", lambda job: pytest.fail("a cached job ran again"))
    again = bench.run_bench(config, tmp_path)
    assert again["table2"] == tables["table2"]


def test_bench_records_an_extraction_failure_and_still_runs_raw(monkeypatch):
    """A set-up whose constraints cannot be extracted (e.g. the object hidden from the camera) fails its
    constraint-based trials with the reason, while ``raw`` (which needs no constraints) is still executed."""
    from genhoi.errors import DepthFitError
    from genhoi.extraction import ConstraintExtractor

    def unobservable(self, video, trajectory, **_):
        raise DepthFitError("object depth: 12 object pixels visible (need ≥ 200)")

    monkeypatch.setattr(ConstraintExtractor, "extract", unobservable)
    job = bench.Job("table2", "cylinder", 1.5, 30.0, 7, ("raw", "full"), 1, width=160, height=120)
    records = bench.run_job(job)
    by_method = {r["method"]: r for r in records}
    assert by_method["full"]["success"] is False and by_method["full"]["hand_contact_error_m"] is None
    assert by_method["full"]["error"].startswith("DepthFitError: object depth")
    assert by_method["raw"]["error"] is None and by_method["raw"]["hand_contact_error_m"] > 0
    assert "tracking" in by_method["raw"]["timings_s"] and "tracking" not in by_method["full"]["timings_s"]
