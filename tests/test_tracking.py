"""Closed-loop tracking in MuJoCo: short rollouts of both controllers on a minimal scene
(tests/tracking_scene.py: G1 + floor + a 2 kg box on a support)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import genhoi
from genhoi import metrics
from genhoi.errors import InvalidInputError
from genhoi.tracking import (
    Rollout,
    RootNoise,
    SampledReference,
    SceneBindings,
    get_controller,
    hand_object_collision_enabled,
    prepare_model,
)
from genhoi.tracking.policy import G1_POLICY_DEFAULT_ANGLES, PolicyModel
from genhoi.tracking.reference import quat_conjugate, quat_multiply, quat_to_rotvec, yaw_quat

from tracking_scene import SUPPORT_TOP, build_scene, grasp_trajectory, squat_trajectory, squeeze_lift_trajectory


@pytest.fixture(scope="module")
def robot():
    return genhoi.Robot.g1()


@pytest.fixture(scope="module")
def scene():
    return build_scene()


@pytest.fixture(scope="module")
def empty_scene():
    return build_scene(with_object=False)


def standing(robot, seconds=1.0, fps=30.0, joints=None):
    q = robot.default_qpos()
    if joints is not None:
        q[7:] = joints
    return genhoi.Trajectory(np.tile(q, (int(seconds * fps) + 1, 1)), fps=fps)


def test_scene_hands_collide_with_object(robot, scene):
    bindings = SceneBindings.of(scene, robot.spec)
    assert bindings.has_object and len(bindings.object_geoms) == 1
    assert hand_object_collision_enabled(scene, bindings)
    sim = prepare_model(scene, 0.005)
    assert sim.opt.timestep == 0.005 and scene.opt.timestep == 0.002  # the input is not modified
    hand_geoms = np.flatnonzero(np.isin(sim.geom_bodyid, bindings.hand_bodies) & (sim.geom_contype > 0))
    assert len(hand_geoms) == 2 and np.all(sim.geom_condim[hand_geoms] >= 4)


def test_contact_model_is_built_in_and_simulation_copy_changes_only_the_timestep(robot, scene):
    """The hand contact model comes with the robot's MJCF (read back from MuJoCo's compiled model);
    ``prepare_model`` leaves every contact parameter as it is."""
    bindings = SceneBindings.of(scene, robot.spec)
    hand_geoms = np.flatnonzero(np.isin(scene.geom_bodyid, bindings.hand_bodies) & (scene.geom_contype > 0))
    assert scene.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and scene.opt.impratio == 10.0
    np.testing.assert_array_equal(scene.geom_condim[hand_geoms], [4, 4])
    np.testing.assert_array_equal(scene.geom_friction[hand_geoms], [[1.0, 0.05, 0.0001]] * 2)
    sim = prepare_model(scene, 0.005)
    assert (sim.opt.cone, sim.opt.impratio, sim.opt.noslip_iterations) == (
        scene.opt.cone,
        scene.opt.impratio,
        scene.opt.noslip_iterations,
    )
    for field in ("geom_condim", "geom_friction", "geom_solref", "geom_solimp", "geom_priority", "geom_margin"):
        np.testing.assert_array_equal(getattr(sim, field), getattr(scene, field), err_msg=field)


def test_sampled_reference_velocities_match_closed_form():
    fps, speed, yaw_rate = 30.0, 0.4, 0.5
    times = np.arange(31) / fps
    q = np.zeros((31, 36))
    q[:, 0] = speed * times
    q[:, 3:7] = yaw_quat(yaw_rate * times)
    reference = SampledReference.of(genhoi.Trajectory(q, fps=fps), 0.002, 400)
    np.testing.assert_allclose(reference.root_velocity[1:-1, 0], speed, atol=1e-9)
    np.testing.assert_allclose(reference.root_angular_velocity[:-1, 2], yaw_rate, atol=1e-6)
    np.testing.assert_allclose(reference.qpos[250, 0], speed * 0.5, atol=1e-12)
    rotation = quat_to_rotvec(quat_multiply(reference.qpos[250, 3:7], quat_conjugate(yaw_quat(yaw_rate * 0.5))))
    assert np.linalg.norm(rotation) < 1e-9


def test_root_noise_is_seeded_with_the_stationary_spread():
    noise = RootNoise(position_std_m=0.05, yaw_std_rad=0.1, correlation_time_s=0.2)
    a = noise.sample(np.random.default_rng(3), 0.01, 20000)
    b = noise.sample(np.random.default_rng(3), 0.01, 20000)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a.std(axis=0), [0.05, 0.05, 0.1], rtol=0.15)
    assert np.all(RootNoise().sample(np.random.default_rng(0), 0.01, 10) == 0.0)


def test_assisted_stands_still_and_follows_a_shifted_root(robot, empty_scene):
    controller = get_controller("assisted")
    rollout = controller.run(empty_scene, standing(robot), 0.0, duration_s=1.0)
    assert not rollout.fell
    assert np.linalg.norm(rollout.root_error, axis=1).max() < 0.02
    trajectory = standing(robot, seconds=1.0)
    trajectory.qpos[:, 1] = np.linspace(0.0, 0.3, len(trajectory))  # 0.3 m sideways in 1 s
    rollout = controller.run(empty_scene, trajectory, 0.0, duration_s=1.5)
    assert not rollout.fell
    assert abs(rollout.qpos[-1, 1] - 0.3) < 0.02
    assert np.linalg.norm(rollout.root_error, axis=1).max() < 0.03
    assert np.abs(rollout.qpos[:, 7:] - rollout.reference_qpos[:, 7:]).max() < 0.05


def test_assisted_follows_a_squat(robot, empty_scene):
    trajectory = squat_trajectory(robot, drop=0.2, seconds=1.0)
    rollout = get_controller("assisted").run(empty_scene, trajectory, 0.0, duration_s=1.5)
    assert not rollout.fell
    assert np.linalg.norm(rollout.root_error, axis=1).max() < 0.015
    assert abs(rollout.qpos[-1, 2] - (robot.spec.standing_height - 0.2)) < 0.01
    assert np.abs(rollout.qpos[:, 7:] - rollout.reference_qpos[:, 7:]).max() < 0.03


@pytest.fixture(scope="module")
def lift_rollouts(robot, scene):
    controller = get_controller("assisted")
    lift, _ = grasp_trajectory(robot)
    drop, _ = grasp_trajectory(robot, release_at_s=2.2)
    return controller.run(scene, lift, SUPPORT_TOP), controller.run(scene, drop, SUPPORT_TOP)


def test_scripted_squeeze_lifts_the_box(lift_rollouts):
    rollout, _ = lift_rollouts
    evaluation = metrics.evaluate(rollout)
    assert not rollout.fell
    assert rollout.hand_object_contact[-1].all() and rollout.hand_object_force[-1].min() > 5.0
    assert evaluation.success and evaluation.lift_duration_s > 2.0
    assert evaluation.max_lift_height_m > 0.03 and evaluation.object_drops == 0


def test_scripted_release_drops_the_box(lift_rollouts):
    _, rollout = lift_rollouts
    evaluation = metrics.evaluate(rollout)
    assert not evaluation.success and evaluation.lift_duration_s < 1.0
    assert not rollout.hand_object_contact[-1].any()
    assert rollout.object_lift_height[-1] < 0.03


def test_same_seed_same_rollout(robot, empty_scene):
    controller = get_controller("assisted", root_noise={"position_std_m": 0.03, "yaw_std_rad": 0.05})
    trajectory = standing(robot, seconds=0.5)
    a = controller.run(empty_scene, trajectory, 0.0, seed=7, duration_s=0.5)
    b = controller.run(empty_scene, trajectory, 0.0, seed=7, duration_s=0.5)
    c = controller.run(empty_scene, trajectory, 0.0, seed=8, duration_s=0.5)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.hand_positions, b.hand_positions)
    assert not np.array_equal(a.qpos, c.qpos)


def test_rollout_round_trips_through_npz(lift_rollouts, tmp_path):
    rollout, _ = lift_rollouts
    loaded = Rollout.load(rollout.save(tmp_path / "rollout.npz"))
    np.testing.assert_array_equal(loaded.qpos, rollout.qpos)
    np.testing.assert_array_equal(loaded.hand_object_contact, rollout.hand_object_contact)
    assert loaded.controller == "assisted" and loaded.fell == rollout.fell
    assert loaded.config == rollout.config and "joint_kp" in loaded.config


def test_policy_metadata_and_standing(robot, empty_scene):
    policy = PolicyModel.load()
    assert policy.joint_names == robot.joint_names and policy.kp.shape == (29,)
    assert policy.command_ranges["lin_vel_x"] == [-1.0, 1.0]
    controller = get_controller("policy")
    trajectory = standing(robot, seconds=1.0, joints=G1_POLICY_DEFAULT_ANGLES)
    rollout = controller.run(empty_scene, trajectory, 0.0, seed=0, duration_s=2.0)
    assert rollout.timestep == 0.005 and not rollout.fell
    assert np.linalg.norm(rollout.root_error[:, :2], axis=1).max() < 0.1
    again = controller.run(empty_scene, trajectory, 0.0, seed=0, duration_s=2.0)
    np.testing.assert_array_equal(rollout.qpos, again.qpos)


def test_policy_walks_toward_a_moved_root(robot, empty_scene):
    trajectory = standing(robot, seconds=3.0, joints=G1_POLICY_DEFAULT_ANGLES)
    trajectory.qpos[:, 0] = np.clip(np.linspace(-0.5, 1.0, len(trajectory)), 0.0, None)  # 0.5 m at 0.5 m/s
    rollout = get_controller("policy").run(empty_scene, trajectory, 0.0, seed=1, duration_s=4.0)
    assert not rollout.fell
    assert rollout.qpos[-1, 0] > 0.3  # it walked forward
    assert np.linalg.norm(rollout.root_error[-1, :2]) < 0.2


def test_unknown_controller_is_rejected():
    with pytest.raises(InvalidInputError, match="controller"):
        get_controller("teleport")


def test_lowest_point_of_tilted_primitives_and_meshes():
    import mujoco

    from genhoi.tracking.bindings import lowest_point_height

    angle = 0.4
    quat = " ".join(map(str, [np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0]))  # pitch about y
    xml = f"""<mujoco><asset><mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.3"/></asset><worldbody>
      <geom name="box" type="box" size="0.1 0.2 0.3" pos="0 0 1" quat="{quat}"/>
      <geom name="cyl" type="cylinder" size="0.1 0.3" pos="2 0 1" quat="{quat}"/>
      <geom name="mesh" type="mesh" mesh="tet" pos="4 0 1"/></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    expected_box = 1.0 - (0.3 * np.cos(angle) + 0.1 * np.sin(angle))
    expected_cylinder = 1.0 - (0.3 * np.cos(angle) + 0.1 * np.sin(angle))
    assert lowest_point_height(model, data, np.array([0])) == pytest.approx(expected_box)
    assert lowest_point_height(model, data, np.array([1])) == pytest.approx(expected_cylinder)
    assert lowest_point_height(model, data, np.array([2])) == pytest.approx(1.0)  # tetrahedron base at its origin


def test_render_rollout_writes_a_video(robot, empty_scene, tmp_path):
    import cv2

    from genhoi.tracking import render_rollout

    rollout = get_controller("assisted").run(empty_scene, standing(robot, seconds=0.2), 0.0, duration_s=0.2)
    path = render_rollout(empty_scene, rollout, None, tmp_path / "rollout.mp4", fps=10, width=96, height=64)
    capture = cv2.VideoCapture(str(path))
    frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, frame = capture.read()
    assert ok and frame.shape == (64, 96, 3) and frames == 3 and frame.std() > 1.0


def test_root_tracking_law_works_in_the_pelvis_yaw_frame():
    from genhoi.tracking.policy import RootTrackingLaw

    law = RootTrackingLaw(position_gain=2.0, feedforward=1.0, max_speed=1.0, deadband_m=0.03)
    ranges = {"lin_vel_x": [-1.0, 1.0], "lin_vel_y": [-1.0, 1.0], "ang_vel_yaw": [-1.0, 1.0]}
    zero = np.zeros(3)
    # facing +y (yaw 90°), target 0.1 m ahead in world +x → to the robot's right (−y body)
    ahead = np.array([0.1, 0.0, 0.0])
    linear, angular = law.command(zero, np.pi / 2, ahead, np.pi / 2, zero, 0.0, ranges, np.zeros(3), 0.02)
    np.testing.assert_allclose(linear, [0.0, -0.2], atol=1e-12)
    assert angular == 0.0
    # inside the dead band with the reference at rest: stand
    linear, angular = law.command(zero, 0.0, np.array([0.02, 0.0, 0.0]), 0.0, zero, 0.0, ranges, np.zeros(3), 0.02)
    assert np.all(linear == 0.0) and angular == 0.0
    # far away: clipped to max_speed along the error direction
    linear, _ = law.command(zero, 0.0, np.array([3.0, 4.0, 0.0]), 0.0, zero, 0.0, ranges, np.zeros(3), 0.02)
    np.testing.assert_allclose(linear, [0.6, 0.8], atol=1e-12)


@pytest.mark.parametrize("object_name", ["box", "cylinder"])
def test_controllers_run_on_the_scene_module_models(robot, object_name):
    from genhoi.objects import get_object
    from genhoi.scene import Scene, build_model

    scene = Scene.default(object_name)
    model = build_model(scene)
    bindings = SceneBindings.of(model, robot.spec)
    assert hand_object_collision_enabled(model, bindings)
    support = get_object(object_name).support.height
    rollout = get_controller("assisted").run(model, standing(robot, seconds=0.5), support, duration_s=0.5)
    assert not rollout.fell
    assert np.abs(rollout.object_lift_height).max() < 0.005  # resting on its support
    np.testing.assert_allclose(rollout.object_pose[-1, :3], scene.object_pose[:3, 3], atol=0.005)


def test_assisted_lifts_the_scene_cylinder_at_its_contact_regions(robot):
    """The object library's cylinder (2.5 kg, Ø 0.4 m, on its stand) within arm's reach, hugged at
    its envelope contact regions and lifted 10 cm: the paper's success."""
    from genhoi.objects import Hand, get_object
    from genhoi.scene import Scene, build_model

    cylinder = get_object("cylinder")
    pose = cylinder.default_pose(0.34)
    regions = [cylinder.contact_region(hand) for hand in (Hand.LEFT, Hand.RIGHT)]
    points = np.array([pose[:3, :3] @ region.point + pose[:3, 3] for region in regions])
    normals = np.array([pose[:3, :3] @ region.normal for region in regions])
    trajectory, _ = squeeze_lift_trajectory(robot, points, normals, squeeze=0.03)
    model = build_model(Scene(cylinder, pose))
    rollout = get_controller("assisted").run(model, trajectory, cylinder.support.height)
    evaluation = metrics.evaluate(rollout, contact_points=points, contact_time_s=1.5)
    assert evaluation.success and not evaluation.fell and evaluation.object_drops == 0
    # the palm-surface contact frames sit on the surface points, less the 3 cm squeeze per hand
    assert evaluation.hand_contact_error_m < 0.08


def test_every_builtin_controller_is_registered_in_a_fresh_interpreter():
    """``get_controller`` knows ``whole_body_carry`` without the caller importing its module first (a fresh
    interpreter: in this one the tests may have imported it already)."""
    import subprocess
    import sys

    script = "from genhoi.tracking.controller import controller_names; print(','.join(controller_names()))"
    names = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert set(names.strip().split(",")) >= {"assisted", "policy", "whole_body", "whole_body_carry"}
