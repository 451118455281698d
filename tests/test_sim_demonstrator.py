"""The offline ``sim`` video source: the demonstrator's kinematics (hands on the contact regions,
planted feet, rigid lift, timing) for the four library objects, a user mesh and the distance
range, plus one short low-resolution rendered video with its ground truth."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from genhoi import Robot
from genhoi.objects import Approach, Hand, ObjectModel
from genhoi.scene import Scene
from genhoi.sim.gait import LEFT, GaitParameters, plan_gait
from genhoi.sim.ground_truth import GroundTruth
from genhoi.sim.demonstration import demonstrate
from genhoi.sim.posture import HOOK_PRESS, HOOK_PRESS_TIME, SOLE_LINKS

ROBOT = Robot.g1()
OBJECTS = ("box", "chair", "table", "cylinder")
DURATION = 5.0


@pytest.fixture(scope="module")
def demonstrations():
    return {name: demonstrate(Scene.default(name), DURATION, 30.0, seed=index) for index, name in enumerate(OBJECTS)}


def expected_contacts(scene: Scene) -> np.ndarray:
    """[left, right] contact points from the object's regions, independently of the planner."""
    pose = scene.object_pose
    return np.array([pose[:3, :3] @ scene.object.contact_region(hand).point + pose[:3, 3] for hand in Hand])


@pytest.mark.parametrize("name", OBJECTS)
def test_palms_touch_the_contact_regions(demonstrations, name):
    scene = Scene.default(name)
    demo = demonstrations[name]
    palms = ROBOT.hand_poses(demo.trajectory.qpos[demo.contact_frame])
    contacts = expected_contacts(scene)
    np.testing.assert_allclose(demo.contact_points, contacts, atol=1e-9)
    assert np.all(np.linalg.norm(palms[:, :3, 3] - contacts, axis=1) < 0.01)
    for index, hand in enumerate(Hand):
        normal = scene.object_pose[:3, :3] @ scene.object.contact_region(hand).normal
        # the palm faces −y of the left wrist frame and +y of the right one: it must face into the surface
        palm_direction = -palms[index, :3, 1] if hand is Hand.LEFT else palms[index, :3, 1]
        assert palm_direction @ -normal > 0.95


@pytest.mark.parametrize("name", OBJECTS)
def test_timing_hold_and_rigid_lift(demonstrations, name):
    demo = demonstrations[name]
    count = len(demo.trajectory)
    assert count == int(round(DURATION * 30))
    assert DURATION - 3.0 <= demo.contact_time <= DURATION - 1.0
    assert demo.contact_time == pytest.approx(demo.contact_frame / 30.0)
    palms = ROBOT.hand_poses(demo.trajectory.qpos)
    contact = demo.contact_frame
    normals = demo.contact_normals_object  # (2, 3) outward, object frame (= world before the lift)
    hooked = [hand.approach is Approach.HOOK for hand in demo.grasp.hands]
    pressed = contact + int(np.ceil(HOOK_PRESS_TIME * 30.0))  # the hooked palm is fully pressed in from here on
    # still for a few frames at contact (a palm hooked under an edge only pulls up into it, along the normal)
    hold = palms[contact : contact + 6, :, :3, 3] - palms[contact, :, :3, 3]
    for hand in range(2):
        depth = hold[:, hand] @ -normals[hand]
        if hooked[hand]:
            assert np.all(depth > -1e-3) and np.all(depth < HOOK_PRESS + 1e-3)
            hold[:, hand] -= depth[:, None] * -normals[hand]
    assert np.max(np.linalg.norm(hold, axis=-1)) < 1e-3
    # before contact the palms are off the contact points
    assert np.min(np.linalg.norm(palms[contact - 6, :, :3, 3] - demo.contact_points, axis=-1)) > 0.01
    # after contact the object follows the hands rigidly (but for the hooked palm's press)
    for frame in range(contact, count):
        for hand in range(2):
            relative = np.linalg.inv(demo.object_poses[frame]) @ palms[frame, hand]
            initial = np.linalg.inv(demo.object_poses[contact]) @ palms[contact, hand]
            offset = relative[:3, 3] - initial[:3, 3]
            if hooked[hand]:
                depth = offset @ -normals[hand]
                if frame >= pressed:
                    assert depth == pytest.approx(HOOK_PRESS, abs=2e-3)
                offset = offset - depth * -normals[hand]
            assert np.linalg.norm(offset) < 0.01
    lifted = demo.object_poses[-1, 2, 3] - demo.object_poses[0, 2, 3]
    assert 0.15 - 1e-9 <= lifted <= 0.20 + 1e-9
    np.testing.assert_allclose(demo.object_poses[: contact + 1], demo.object_poses[0][None].repeat(contact + 1, 0))


def planted_slides(demo) -> list[float]:
    """Largest horizontal drift (m) of each planted interval of each sole, and the largest height above
    the floor level while planted."""
    soles = ROBOT.forward_kinematics(demo.trajectory.qpos, list(SOLE_LINKS))[:, :, :3, 3]
    floor = soles[0, :, 2].mean()
    drifts = []
    for foot in range(2):
        planted = demo.planted[:, foot]
        start = None
        for frame in range(len(planted) + 1):
            down = frame < len(planted) and planted[frame]
            if down and start is None:
                start = frame
            elif not down and start is not None:
                segment = soles[start:frame, foot]
                drifts.append(float(np.max(np.linalg.norm(segment[:, :2] - segment[0, :2], axis=1))))
                drifts.append(float(np.max(np.abs(segment[:, 2] - floor))))
                start = None
    return drifts


@pytest.mark.parametrize("name", OBJECTS)
def test_feet_stay_planted(demonstrations, name):
    demo = demonstrations[name]
    assert len(demo.gait.steps) >= 2  # it walks
    assert max(planted_slides(demo)) < 0.02
    assert demo.planted[:, 0].any() and (~demo.planted[:, 0]).any()


def test_first_frame_is_the_scene_start_pose(demonstrations):
    demo = demonstrations["box"]
    np.testing.assert_allclose(demo.trajectory.qpos[0], Scene.default("box").robot_qpos, atol=1e-12)


@pytest.mark.parametrize("distance", [0.5, 3.0])
def test_distance_range(distance):
    scene = Scene.default("box", distance=distance)
    demo = demonstrate(scene, DURATION, 30.0, seed=3)
    palms = ROBOT.hand_poses(demo.trajectory.qpos[demo.contact_frame])
    assert np.all(np.linalg.norm(palms[:, :3, 3] - expected_contacts(scene), axis=1) < 0.01)
    assert max(planted_slides(demo)) < 0.02
    if distance == 3.0:
        assert len(demo.gait.steps) >= 6
    else:
        assert len(demo.gait.steps) <= 3


def test_user_mesh_gets_a_side_grasp(tmp_path):
    path = tmp_path / "crate.stl"
    trimesh.creation.box(extents=(0.25, 0.3, 0.3)).export(path)
    model = ObjectModel.from_mesh_file(path, position=(1.4, 0.2, 0.45))
    scene = Scene(model, model.default_pose())
    demo = demonstrate(scene, DURATION, 30.0, seed=0)
    palms = ROBOT.hand_poses(demo.trajectory.qpos[demo.contact_frame])
    # the side grasp: the mesh's ±y faces at the centroid's height
    np.testing.assert_allclose(demo.contact_points, [[1.4, 0.35, 0.45], [1.4, 0.05, 0.45]], atol=1e-6)
    assert np.all(np.linalg.norm(palms[:, :3, 3] - demo.contact_points, axis=1) < 0.01)


def test_gait_steps_adapt_and_alternate():
    parameters = GaitParameters()
    short = plan_gait(np.zeros(3), np.array([0.3, 0.0, 0.0]), 0.3, 2.5, parameters)
    long = plan_gait(np.zeros(3), np.array([2.6, 0.3, 0.2]), 0.3, 2.5, parameters)
    still = plan_gait(np.zeros(3), np.array([0.01, 0.0, 0.0]), 0.3, 2.5, parameters)
    assert len(still.steps) == 0 and len(short.steps) == 2 and len(long.steps) >= 7
    feet = [step.foot for step in long.steps]
    assert all(a != b for a, b in zip(feet, feet[1:]))
    lengths = [np.linalg.norm(s.end[:2] - s.start[:2]) for s in long.steps]
    assert max(lengths) <= 2 * parameters.step_length_max + 1e-9
    np.testing.assert_allclose(long.final_feet[:, :2].mean(axis=0), [2.6, 0.3], atol=1e-9)
    assert long.foot_pose(LEFT, 10.0)[2]  # planted at the end
    np.testing.assert_allclose(long.root_planar(2.5), [2.6, 0.3, 0.2], atol=1e-12)


def test_rendered_video_and_ground_truth(tmp_path):
    from genhoi.sources import get_video_source
    from genhoi.sim.motion import SimMotionSource
    from genhoi.video import read_video

    scene = Scene.default("box", width=160, height=120)
    first_frame = np.zeros((120, 160, 3), np.uint8)  # the sim source only uses its size
    source = get_video_source("sim", scene=scene, seed=2, out_dir=tmp_path)
    video = source.generate(first_frame, scene.object.prompt, duration_s=3.0)
    assert video.frames.shape == (90, 120, 160, 3)
    decoded = read_video(tmp_path / "video.mp4")
    assert decoded.num_frames == 90 and decoded.fps == pytest.approx(30.0)
    assert np.abs(decoded.frames[0].astype(int) - video.frames[0].astype(int)).mean() < 8
    assert np.abs(video.frames[-1].astype(int) - video.frames[0].astype(int)).mean() > 1  # something moved
    truth = GroundTruth.load(tmp_path / "ground_truth.json")
    demo = source.last_demonstration
    assert truth.contact_frame == demo.contact_frame and truth.frame_count == 90
    assert 0.0 <= truth.contact_time <= 3.0
    np.testing.assert_allclose(truth.trajectory.qpos, demo.trajectory.qpos)
    np.testing.assert_allclose(truth.object_poses, demo.object_poses)
    np.testing.assert_allclose(truth.contact_points_world, demo.contact_points)
    assert truth.prompt == scene.object.prompt and truth.seed == 2
    assert all(pixels >= 0 for pixels in truth.hand_pixels)
    assert truth.hand_visible == tuple(p >= 4 for p in truth.hand_pixels)
    recovered = SimMotionSource(tmp_path).recover(decoded)
    assert len(recovered) == 90


@pytest.mark.parametrize("name", OBJECTS)
def test_motion_is_continuous(demonstrations, name):
    qpos = demonstrations[name].trajectory.qpos
    contact = demonstrations[name].contact_frame
    joint_steps = np.abs(np.diff(qpos[:, 7:], axis=0)).max(axis=1)
    root_steps = np.linalg.norm(np.diff(qpos[:, :3], axis=0), axis=1)
    assert joint_steps.max() < 0.6  # rad per frame (18 rad/s at 30 fps)
    assert root_steps.max() < 0.06  # m per frame (1.8 m/s)
    assert joint_steps[contact - 2 : contact + 4].max() < 0.1  # the palms settle onto the object


def test_walk_to_the_side_turns_first():
    plan = plan_gait(np.zeros(3), np.array([0.0, 1.5, 1.2]), 0.3, 2.5)
    assert plan.travel_heading == pytest.approx(np.pi / 2)
    middle = 0.5 * (plan.walk_start + plan.walk_end)
    assert plan.root_planar(middle)[2] == pytest.approx(np.pi / 2, abs=1e-6)
    np.testing.assert_allclose(plan.root_planar(2.5), [0.0, 1.5, 1.2], atol=1e-12)


def test_object_to_the_side_and_turned():
    model = Scene.default("chair").object
    pose = model.default_pose()
    yaw = 1.2
    pose[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
    pose[:2, 3] = (0.3, 1.5)
    scene = Scene(model, pose)
    demo = demonstrate(scene, DURATION, 30.0, seed=1)
    palms = ROBOT.hand_poses(demo.trajectory.qpos[demo.contact_frame])
    assert np.all(np.linalg.norm(palms[:, :3, 3] - expected_contacts(scene), axis=1) < 0.01)
    assert max(planted_slides(demo)) < 0.02
    assert demo.grasp.heading == pytest.approx(yaw)


@pytest.mark.parametrize("name", OBJECTS)
def test_body_stays_out_of_the_object_at_contact(demonstrations, name):
    """MuJoCo's geom distances on the scene model: only the hands and forearms may touch."""
    import mujoco

    from genhoi.scene import build_model, set_object_pose, set_robot_qpos

    scene = Scene.default(name)
    demo = demonstrations[name]
    model = build_model(scene)
    data = mujoco.MjData(model)
    frame = demo.contact_frame
    set_robot_qpos(model, data, demo.trajectory.qpos[frame])
    set_object_pose(model, data, demo.object_poses[frame])
    mujoco.mj_kinematics(model, data)
    body_name = lambda geom: mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[geom])  # noqa: E731
    allowed = {"left_wrist_yaw_link", "right_wrist_yaw_link", "left_elbow_link", "right_elbow_link"}
    pelvis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
    robot_geoms = [
        g
        for g in range(model.ngeom)
        if model.body_rootid[model.geom_bodyid[g]] == pelvis and model.geom_contype[g] and body_name(g) not in allowed
    ]
    object_geoms = [g for g in range(model.ngeom) if body_name(g) in ("object", "support") and model.geom_contype[g]]
    assert robot_geoms and object_geoms
    distances = [mujoco.mj_geomDistance(model, data, a, b, 0.1, None) for a in robot_geoms for b in object_geoms]
    assert min(distances) > -1e-3


@pytest.mark.parametrize("name", ("chair", "table"))
def test_stance_keeps_the_objects_min_stance_clearance(demonstrations, name):
    demo = demonstrations[name]
    clearance = Scene.default(name).object.min_stance_clearance
    assert clearance > 0  # objects on legs keep the robot back (feet and swinging hands clear of legs and edges)
    stance = demo.gait.root_planar(demo.timing.walk_end)
    behind = (demo.grasp.midpoint[:2] - stance[:2]) @ demo.grasp.forward[:2]
    assert behind >= demo.grasp.near_extent + clearance - 1e-6


@pytest.mark.parametrize("distance", (1.0, 1.5, 2.0))
def test_chair_forearms_stay_clear_of_the_chair(distance):
    """The chair is held by the palms only (one hooked under the seat, one on the backrest): MuJoCo's distances
    from the forearm capsules (the MJCF geoms ``*_elbow_yaw_collision``) to the chair's collision geoms stay
    ≥ 5 mm in every frame of the walk and reach and at contact — no forearm over the backrest or into the seat —
    and no vertex of the wrist links' visual meshes (the forearm beyond the capsule, which has no collision geom)
    is inside one of the chair's boxes."""
    import mujoco

    from genhoi.scene import build_model, set_object_pose, set_robot_qpos

    model_object = Scene.default("chair").object
    scene = Scene(model_object, model_object.default_pose(distance))
    demo = demonstrate(scene, DURATION, 30.0, seed=1000 + int(round((distance - 1.0) / 0.25)))
    model = build_model(scene)
    data = mujoco.MjData(model)
    geom = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
    forearms = [geom("left_elbow_yaw_collision"), geom("right_elbow_yaw_collision")]
    chair_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    chair = [g for g in range(model.ngeom) if model.geom_bodyid[g] == chair_body and model.geom_contype[g]]
    assert min(forearms) >= 0 and len(chair) >= 6  # seat, four legs, backrest
    assert all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX for g in chair)
    wrist_bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_wrist_{part}_link")
                    for side in ("left", "right") for part in ("roll", "pitch")}  # fmt: skip
    is_mesh = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    wrist_meshes = [g for g in range(model.ngeom) if model.geom_bodyid[g] in wrist_bodies and is_mesh[g]]
    assert len(wrist_meshes) >= 4
    closest, deepest = np.inf, -np.inf
    for frame in range(demo.contact_frame + 1):
        set_robot_qpos(model, data, demo.trajectory.qpos[frame])
        set_object_pose(model, data, demo.object_poses[frame])
        mujoco.mj_kinematics(model, data)
        closest = min(closest, *(mujoco.mj_geomDistance(model, data, a, b, 0.1, None) for a in forearms for b in chair))
        for mesh_geom in wrist_meshes:
            mesh = model.geom_dataid[mesh_geom]
            start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            world = model.mesh_vert[start : start + count] @ data.geom_xmat[mesh_geom].reshape(3, 3).T
            world += data.geom_xpos[mesh_geom]
            for box in chair:
                local = (world - data.geom_xpos[box]) @ data.geom_xmat[box].reshape(3, 3)
                # > 0 for a vertex inside the box: how far inside its nearest face
                deepest = max(deepest, float(np.max(np.min(model.geom_size[box] - np.abs(local), axis=1))))
    assert closest >= 0.005
    assert deepest < 0.0
