"""The ``carry`` task (issue 14 item 1): the demonstrator's carry motion and the carry metrics."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import genhoi
from genhoi.carry_metrics import evaluate_carry
from genhoi.config import RunConfig, SceneConfig, TaskName
from genhoi.errors import InvalidInputError, ShapeError
from genhoi.pipeline import build_scene
from genhoi.scene import build_model
from genhoi.sim.carry import CarryTarget, demonstrate_carry
from genhoi.tracking.rollout import Rollout


@pytest.fixture(scope="module")
def carried():
    robot = genhoi.Robot.g1()
    scene = build_scene(RunConfig(scene=SceneConfig(task=TaskName.FLOOR_PICKUP)))
    return robot, scene, demonstrate_carry(scene, seed=0, robot=robot, model=build_model(scene))


def _forward_at(scene, qpos):
    """The scene's MuJoCo model and data with the robot at ``qpos (36,)``, kinematics and forces computed
    (``mj_forward``), and its bindings."""
    import mujoco

    from genhoi.tracking.bindings import SceneBindings

    model = build_model(scene)
    data = mujoco.MjData(model)
    bindings = SceneBindings.of(model, scene.robot)
    data.qpos[bindings.robot_qpos] = qpos
    mujoco.mj_forward(model, data)
    return model, data, bindings


def _true_carry_task(carried):
    """(task, schedule) of the demonstrator's true carry: the contacts at its contact frame, its carry times."""
    from genhoi.config import Method
    from genhoi.pipeline import task_for_targets
    from genhoi.tracking.whole_body.carry_schedule import CarrySchedule

    robot, scene, carry = carried
    demo = carry.demonstration
    targets = np.array(robot.hand_poses(demo.trajectory.qpos[demo.contact_frame]))
    targets[:, :3, 3] = demo.contact_points
    task = task_for_targets(scene, demo.contact_frame, targets, Method.FULL, robot)
    schedule = CarrySchedule(carry.carry_start_frame / carry.fps, carry.put_contact_frame / carry.fps,
                             carry.release_frame / carry.fps)  # fmt: skip
    return task, schedule


def test_default_target_is_1_5_m_to_the_left_turned_90_degrees(carried):
    _, scene, carry = carried
    start = scene.object_pose
    np.testing.assert_allclose(carry.target_pose[:3, 3], start[:3, 3] + [0.0, 1.5, 0.0], atol=1e-12)
    expected = Rotation.from_euler("z", 90.0, degrees=True).as_matrix() @ start[:3, :3]
    np.testing.assert_allclose(carry.target_pose[:3, :3], expected, atol=1e-12)
    with pytest.raises(InvalidInputError, match="carry_to"):
        CarryTarget(1.0, float("nan"), 0.0)


def test_the_object_travels_in_the_hands_and_ends_upright_on_the_floor_at_the_target(carried):
    robot, scene, carry = carried
    demo = carry.demonstration
    mesh = scene.object.mesh
    final = demo.object_poses[-1]
    np.testing.assert_allclose(final, carry.target_pose, atol=1e-6)
    assert abs((mesh.vertices @ final[:3, :3].T + final[:3, 3])[:, 2].min()) < 1e-6  # resting on z = 0
    # while carried (from the walk's start to the touch-down) both palms stay on the box's surface
    for frame in range(carry.carry_start_frame, carry.put_contact_frame, 10):
        placed = mesh.copy()
        placed.apply_transform(demo.object_poses[frame])
        palms = robot.hand_poses(demo.trajectory.qpos[frame])[:, :3, 3]
        _, distance, _ = trimesh.proximity.closest_point(placed, palms)
        assert distance.max() < 0.02, frame
        lowest = placed.vertices[:, 2].min()
        assert lowest > 0.1 or frame > carry.put_contact_frame - 30  # up in the air until it is lowered
    # after the release the palms are off the box and the robot ends behind it, feet planted
    placed = mesh.copy()
    placed.apply_transform(carry.target_pose)
    palms = robot.hand_poses(demo.trajectory.qpos[-1])[:, :3, 3]
    _, distance, _ = trimesh.proximity.closest_point(placed, palms)
    assert distance.min() > 0.1
    assert demo.planted[-1].all()
    soles = robot.forward_kinematics(demo.trajectory.qpos[-1], ["left_foot_contact_point", "right_foot_contact_point"])
    assert np.abs(soles[:, 2, 3]).max() < 0.01


def _rollout(object_positions: np.ndarray, final_quaternion: np.ndarray, fell: bool = False) -> Rollout:
    count = len(object_positions)
    poses = np.zeros((count, 7))
    poses[:, :3] = object_positions
    poses[:, 3] = 1.0
    poses[-1, 3:] = final_quaternion
    half_height = 0.21
    return Rollout(
        times=np.arange(count) * 0.1, qpos=np.zeros((count, 36)), reference_qpos=np.zeros((count, 36)),
        object_pose=poses, object_lowest_height=object_positions[:, 2] - half_height,
        hand_positions=np.zeros((count, 2, 3)), hand_object_contact=np.zeros((count, 2), dtype=bool),
        hand_object_force=np.zeros((count, 2)), object_support_height=0.0, fell=fell,
    )  # fmt: skip


def test_carry_metrics_against_hand_built_rollouts():
    box = trimesh.creation.box((0.23, 0.26, 0.42))
    target = np.eye(4)
    target[:3, 3] = (1.0, 2.0, 0.21)
    target[:3, :3] = Rotation.from_euler("z", 90.0, degrees=True).as_matrix()
    # lifted for 2 s while carried, put down 0.1 m short in x, turned 80° about z (10° short), upright
    heights = np.r_[np.full(5, 0.21), np.full(21, 0.6), np.full(10, 0.21)]
    positions = np.column_stack([np.linspace(0.0, 0.9, 36), np.linspace(0.0, 2.0, 36), heights])
    quaternion = Rotation.from_euler("z", 80.0, degrees=True).as_quat()[[3, 0, 1, 2]]  # scipy xyzw → wxyz
    result = evaluate_carry(_rollout(positions, quaternion), box.vertices, target, put_down_time_s=2.6)
    assert result.position_error_m == pytest.approx(0.1, abs=1e-9)
    assert result.yaw_error_deg == pytest.approx(10.0, abs=1e-6)
    assert result.tilt_deg == pytest.approx(0.0, abs=1e-6) and result.upright_on_ground
    assert result.drops_during_carry == 0 and result.lift_duration_s == pytest.approx(2.0)
    assert result.success
    # the same, but it slipped out of the hands halfway (a drop before the put-down) and ends on its side
    heights[15:18] = 0.21
    on_side = Rotation.from_euler("x", 90.0, degrees=True).as_quat()[[3, 0, 1, 2]]
    positions[-1, 2] = 0.13  # lying on a 0.26 m face
    result = evaluate_carry(_rollout(np.column_stack([positions[:, :2], heights]), on_side), box.vertices, target,
                            put_down_time_s=2.6)  # fmt: skip
    assert result.drops_during_carry == 1
    assert result.tilt_deg == pytest.approx(90.0, abs=1e-6) and not result.upright_on_ground
    assert not result.success
    with pytest.raises(ShapeError, match="target_pose"):
        evaluate_carry(_rollout(positions, quaternion), box.vertices, np.eye(3), 2.6)


def test_the_carry_controller_walks_off_with_the_box_held_between_the_palms(carried):
    """A short rollout of :class:`CarryingWholeBodyController` on the true carry trajectory (torques only): after
    the lift it switches to the locomotion policy at the schedule's reference time and walks toward the put-down
    stance without falling, the arm controller holding the box. Checked on MuJoCo's own state, not the controller's
    bookkeeping: 2.5 s into the walk the pelvis has moved 0.3 m toward the put-down stance, the box's centre is off
    the ground (its lowest point ≥ 0.25 m up), within 5 cm of the line between the palm contact sites and between
    them along it, and both hands' collision geoms touch the box (MuJoCo contacts)."""
    import mujoco

    from genhoi.tracking.whole_body.carry import CarryingWholeBodyController
    from genhoi.tracking.whole_body.carry_schedule import CarrySchedule

    robot, scene, carry = carried
    demo = carry.demonstration
    task, schedule = _true_carry_task(carried)
    with pytest.raises(InvalidInputError, match="carry_start_s"):
        CarrySchedule(3.0, 2.0, 4.0)
    walked_s = 2.5
    states: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, set]] = []

    class Probe(CarryingWholeBodyController):
        def control(self, context, step):
            super().control(context, step)
            data, b = context.data, context.bindings
            if self.carrying and not states and data.time >= self.carry_start_time + walked_s:
                model = context.model
                touching = set()
                for contact in data.contact[: data.ncon]:
                    bodies = {int(model.geom_bodyid[contact.geom1]), int(model.geom_bodyid[contact.geom2])}
                    if b.object_body in bodies:
                        touching |= bodies - {b.object_body}
                box = np.eye(4)
                box[:3, :3], box[:3, 3] = data.xmat[b.object_body].reshape(3, 3), data.xpos[b.object_body]
                states.append((float(data.time), data.qpos[b.root_qpos[:2]].copy(), box,
                               data.site_xpos[b.hand_sites].copy(), touching))  # fmt: skip

    controller = Probe(schedule=schedule)
    model = build_model(scene)
    switch_root: list[np.ndarray] = []
    rollout = controller.run(model, demo.trajectory, 0.0, seed=0, spec=scene.robot, task=task, duration_s=15.0)
    assert controller.carrying and not rollout.fell and states
    _, pelvis, box, palms, touching = states[0]
    switch = int(np.searchsorted(rollout.times, controller.carry_start_time))
    switch_root.append(rollout.qpos[switch, :2])
    goal = demo.trajectory.qpos[carry.put_contact_frame, :2]
    assert np.linalg.norm(switch_root[0] - goal) - np.linalg.norm(pelvis - goal) > 0.3
    vertices = scene.object.mesh.vertices
    assert (vertices @ box[:3, :3].T + box[:3, 3])[:, 2].min() >= 0.25  # carried: its lowest point well off the floor
    # between the palms: in the box's frame the palm sites sit on two opposite faces (within 3 cm of them, outside
    # or in), inside the box's extent (+2 cm) along the other two axes
    half = (vertices.max(axis=0) - vertices.min(axis=0)) / 2
    local = (palms - box[:3, 3]) @ box[:3, :3]
    squeeze_axis = int(np.argmax(np.abs(local[0] - local[1]) / half))
    assert local[0, squeeze_axis] * local[1, squeeze_axis] < 0
    assert np.all(np.abs(np.abs(local[:, squeeze_axis]) - half[squeeze_axis]) < 0.03), local
    others = [axis for axis in range(3) if axis != squeeze_axis]
    assert np.all(np.abs(local[:, others]) <= half[others] + 0.02), local
    hand_bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_wrist_yaw_link")
                   for side in ("left", "right")}  # fmt: skip
    assert hand_bodies <= touching


def test_the_carry_puts_the_box_down_upright_near_the_target(carried):
    """The whole carry on the true trajectory (pick up, walk 1.5 m with a 90° turn, put down, let go), torques
    only: by the recorded MuJoCo object poses the box was up ≥ 1 s, ends within 0.25 m of the target, its up
    axis within 15° of the world's and its lowest point on the floor, clear of the palms (let go), no fall."""
    from genhoi.tracking.whole_body.carry import CarryingWholeBodyController

    robot, scene, carry = carried
    demo = carry.demonstration
    task, schedule = _true_carry_task(carried)
    rollout = CarryingWholeBodyController(schedule=schedule).run(build_model(scene), demo.trajectory, 0.0, seed=0,
                                                                 spec=scene.robot, task=task)  # fmt: skip
    assert not rollout.fell
    final = rollout.object_pose[-1]
    rotation = Rotation.from_quat(final[[4, 5, 6, 3]]).as_matrix()  # wxyz → scipy's xyzw
    assert np.linalg.norm(final[:2] - carry.target_pose[:2, 3]) <= 0.25
    assert np.degrees(np.arccos(np.clip(rotation[2, 2], -1.0, 1.0))) <= 15.0
    vertices = scene.object.mesh.vertices @ rotation.T + final[:3]
    assert abs(vertices[:, 2].min()) < 0.02
    assert np.max(rollout.object_pose[:, 2] - rollout.object_pose[0, 2]) > 0.3  # it was carried up
    placed = trimesh.Trimesh(vertices, scene.object.mesh.faces)
    _, distance, _ = trimesh.proximity.closest_point(placed, rollout.hand_positions[-1])
    assert distance.min() > 0.03  # the palms let go


def test_the_carry_schedule_is_read_off_the_motion(carried):
    """:meth:`CarrySchedule.from_reference` (root speed only) against the demonstrator's own carry frames."""
    from genhoi.tracking.whole_body.carry_schedule import CarrySchedule

    _, _, carry = carried
    demo = carry.demonstration
    schedule = CarrySchedule.from_reference(demo.trajectory.qpos, demo.fps, demo.contact_frame)
    assert schedule.carry_start_s == pytest.approx(carry.carry_start_frame / carry.fps, abs=0.3)
    assert schedule.put_down_s == pytest.approx(carry.put_contact_frame / carry.fps, abs=0.3)
    assert carry.release_frame / carry.fps <= schedule.release_s <= carry.release_frame / carry.fps + 1.2
    with pytest.raises(InvalidInputError, match="no walk"):
        CarrySchedule.from_reference(np.repeat(demo.trajectory.qpos[:1], 60, axis=0), demo.fps, 10)


def test_the_pick_up_palm_targets_integrate_the_error_along_the_faces_only(carried):
    """:meth:`CarryingWholeBodyController._pick_up_reach` on MuJoCo's state (the demonstrator's key-frame posture,
    ``mj_forward``): palm targets off the measured palm contact sites by a step along the face and one along the
    inward normal and one up move by ``gain · dt`` times the horizontal along-face part each step (the normal part is
    the squeeze's, the vertical the lift's), the
    offset bounded to the limit per palm, integrated only inside the window around the key frame and held after; an
    error within the deadband is left alone."""
    import dataclasses
    from types import SimpleNamespace

    from genhoi.tracking.whole_body.carry import CarryingWholeBodyController
    from genhoi.tracking.whole_body.stance import StanceTarget

    robot, scene, carry = carried
    demo = carry.demonstration
    task, schedule = _true_carry_task(carried)
    model, data, bindings = _forward_at(scene, demo.trajectory.qpos[demo.contact_frame])
    sites = data.site_xpos[bindings.hand_sites].copy()
    normals = np.stack([-task.contact_targets[0, :3, 1], task.contact_targets[1, :3, 1]])
    along = np.cross(normals, [0.0, 0.0, 1.0])
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    shift = 0.05 * along + 0.03 * normals + [0.0, 0.0, 0.02]  # 5 cm along the face, 3 cm into the object, 2 cm up
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[:, :3, 3] = sites + shift
    target = StanceTarget(qpos=demo.trajectory.qpos[demo.contact_frame], qvel=np.zeros(35), hand_poses=poses)

    controller = CarryingWholeBodyController(schedule=schedule, pick_up_reach_gain=2.0, pick_up_reach_limit_m=0.08,
                                             pick_up_reach_deadband_m=0.02)  # fmt: skip
    dt, key_s = 0.002, demo.contact_frame / demo.fps
    controller._task, controller.key_frame_s, controller.carrying = task, key_s, False
    controller._stance_dt, controller.pick_up_offset = dt, np.zeros((2, 3))
    controller._stance_s = np.array([key_s - 2.0, key_s])  # index 0 outside the window, index 1 inside
    context = SimpleNamespace(data=data, bindings=bindings)

    unchanged = controller._pick_up_reach(context, 0, target)
    np.testing.assert_allclose(unchanged.hand_poses, poses)  # before the window: no offset yet
    steps = 100
    for _ in range(steps):
        moved = controller._pick_up_reach(context, 1, target)
    # the measured sites do not move (no physics step): each step adds gain · dt · (along-face error − deadband)
    np.testing.assert_allclose(controller.pick_up_offset, steps * 2.0 * dt * (0.05 - 0.02) * along, atol=1e-9)
    np.testing.assert_allclose(moved.hand_poses[:, :3, 3], poses[:, :3, 3] + controller.pick_up_offset, atol=1e-12)
    np.testing.assert_allclose(np.sum(controller.pick_up_offset * normals, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(controller.pick_up_offset[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(moved.hand_poses[:, :3, :3], poses[:, :3, :3])
    for _ in range(2000):  # 4 s: the integral saturates at the limit
        controller._pick_up_reach(context, 1, target)
    np.testing.assert_allclose(np.linalg.norm(controller.pick_up_offset, axis=1), 0.08, atol=1e-9)
    held = controller.pick_up_offset.copy()
    controller._stance_s = np.array([key_s + 1.0])  # after the window: held, not integrated
    after = controller._pick_up_reach(context, 0, target)
    np.testing.assert_allclose(controller.pick_up_offset, held)
    np.testing.assert_allclose(after.hand_poses[:, :3, 3], poses[:, :3, 3] + held, atol=1e-12)
    near = dataclasses.replace(target, hand_poses=poses.copy())
    near.hand_poses[:, :3, 3] = sites + 0.015 * along + 0.03 * normals  # inside the deadband along the face
    controller._stance_s, controller.pick_up_offset = np.array([key_s]), np.zeros((2, 3))
    for _ in range(100):
        controller._pick_up_reach(context, 0, near)
    np.testing.assert_allclose(controller.pick_up_offset, 0.0)
    controller.carrying = True  # the carry's arms take over: the stance target is left as it is
    np.testing.assert_allclose(controller._pick_up_reach(context, 0, target).hand_poses, poses)
    with pytest.raises(InvalidInputError, match="pick_up_reach_gain"):
        CarryingWholeBodyController(schedule=schedule, pick_up_reach_gain=-1.0)


def test_the_put_down_stance_leaves_the_palms_to_the_carry_arms(carried):
    """:class:`StancePalms`: during the put-down with the carry's arm controller on the arms, a stance QP without
    palm tasks (``OFF``; ``AFTER_TOUCH_DOWN`` before the reference's touch-down) gives the same torques (MuJoCo
    state: the demonstrator's posture at the touch-down, ``mj_forward``) whatever the palm targets, while with them
    (``TRACK``; ``AFTER_TOUCH_DOWN`` from the touch-down on) palm targets moved 8 cm sideways change its waist
    torques."""
    from types import SimpleNamespace

    from genhoi.tracking.whole_body.carry import CarryingWholeBodyController
    from genhoi.tracking.whole_body.put_down_options import ArmControl, StancePalms
    from genhoi.tracking.whole_body.stance import StanceController

    robot, scene, carry = carried
    demo = carry.demonstration
    task, schedule = _true_carry_task(carried)
    qpos = demo.trajectory.qpos[carry.put_contact_frame]
    model, data, bindings = _forward_at(scene, qpos)
    hands = np.array(robot.hand_poses(qpos))
    moved = hands.copy()
    moved[:, :3, 3] += 0.08 * hands[0, :3, 1]  # both palm targets 8 cm along the left palm's y axis
    context = SimpleNamespace(model=model, data=data, bindings=bindings, spec=scene.robot)
    waist = slice(12, 15)  # waist yaw, roll, pitch (G1 joint order)
    with_palms = {(StancePalms.TRACK, -0.1), (StancePalms.TRACK, 0.1), (StancePalms.AFTER_TOUCH_DOWN, 0.1)}
    for palms in StancePalms:
        for since_touch_down in (-0.1, 0.1):
            controller = CarryingWholeBodyController(schedule=schedule, put_down_arms=ArmControl.CARRY_ARMS,
                                                     put_down_stance_palms=palms)  # fmt: skip
            controller._task, controller.put_down, controller.carrying = task, True, True
            controller.clock = SimpleNamespace(s=schedule.put_down_s + since_touch_down)
            controller._stance_qpos, controller._stance_qvel = qpos[None], np.zeros((1, 35))
            # the state _hand_over leaves: the pick-up's key frame, this step's reference time (after it)
            controller.key_frame_s = demo.contact_frame / demo.fps
            controller._stance_s = np.array([schedule.put_down_s + since_touch_down])
            torques = []
            for palm_targets in (hands, moved):
                controller._stance_hands = palm_targets[None]
                target = controller._stance_target(context, 0, 1.0)
                tracked = (palms, since_touch_down) in with_palms
                assert (target.hand_poses is not None) == tracked, (palms, since_touch_down)
                stance = StanceController(model, bindings, scene.robot, controller.stance)
                torques.append(stance.torques(data, target)[waist])
            if tracked:
                assert np.abs(torques[0] - torques[1]).max() > 0.1, (palms, since_touch_down)
            else:
                np.testing.assert_allclose(torques[0], torques[1], atol=1e-9)


def test_the_palm_contact_memory_holds_each_palm_for_its_window():
    """:class:`PalmContactMemory`: both palms count as holding while each touched within the window (closed form:
    the last touch times), a single step's flicker does not let go, a palm gone longer does; bad input raises."""
    from genhoi.errors import ShapeError as Shape
    from genhoi.tracking.whole_body.palm_contact_memory import PalmContactMemory

    memory = PalmContactMemory(0.1)
    assert not memory.holding(0.0)  # never touched
    for step in range(50):
        memory.update(0.002 * step, np.array([True, True]))
    memory.update(0.1, np.array([True, False]))  # the right palm's contact flickers off for one step
    assert memory.holding(0.1)
    np.testing.assert_allclose(memory.last_touch_s, [0.1, 0.098])
    assert memory.holding(0.198) and not memory.holding(0.199)  # the right palm's last touch at 0.098 s
    with pytest.raises(Shape, match="touching"):
        memory.update(0.2, np.array([True]))
    with pytest.raises(InvalidInputError, match="memory_s"):
        PalmContactMemory(-0.1)


def test_the_carry_arms_squeeze_after_a_one_step_contact_flicker_at_the_switch(carried):
    """:meth:`CarryingWholeBodyController._holding_at_switch` on MuJoCo's state: with the robot at its start pose
    (no palm touches the box, as a flickering contact reads for one step) the arms still squeeze when both palms
    touched within ``grasp_memory_s`` before, and let go when they did not (the switch's contacts alone: release)."""
    from types import SimpleNamespace

    from genhoi.tracking.whole_body.carry import CarryingWholeBodyController
    from genhoi.tracking.whole_body.grasp import read_hand_contacts

    robot, scene, carry = carried
    task, schedule = _true_carry_task(carried)
    model, data, bindings = _forward_at(scene, carry.demonstration.trajectory.qpos[0])
    assert not read_hand_contacts(model, data, bindings.hand_bodies, bindings.object_body).touching.any()
    context = SimpleNamespace(model=model, data=data, bindings=bindings)
    controller = CarryingWholeBodyController(schedule=schedule, grasp_memory_s=0.1)
    data.time = 5.0
    controller.contact_memory.update(4.95, np.array([True, True]))
    assert controller._holding_at_switch(context)
    controller.contact_memory.update(4.85, np.array([True, True]))  # older contacts do not move the last touch back
    assert controller._holding_at_switch(context)
    late = CarryingWholeBodyController(schedule=schedule, grasp_memory_s=0.1)
    late.contact_memory.update(4.85, np.array([True, True]))
    assert not late._holding_at_switch(context)
    with pytest.raises(InvalidInputError, match="grasp_memory_s"):
        CarryingWholeBodyController(schedule=schedule, grasp_memory_s=-1.0)
