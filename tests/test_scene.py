"""The MuJoCo scene: every scene compiles and steps 1 s without MuJoCo warnings with the object
resting still; renders have the documented sizes, dtypes and labels; camera.json agrees with
MuJoCo's rendering (object centroid on the object's segmentation, depth unprojected onto the
object mesh and the floor); arbitrary states and the object alone render; export + CLI."""

from __future__ import annotations

import os
import shutil

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless rendering

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import trimesh  # noqa: E402

from genhoi.errors import InvalidInputError, ShapeError  # noqa: E402
from genhoi.camera import Camera, CameraSpec  # noqa: E402
from genhoi.cli import main  # noqa: E402
from genhoi.objects import OBJECT_NAMES, ObjectModel, SupportKind, get_object  # noqa: E402
from genhoi.scene import (  # noqa: E402
    FLOOR_GEOM,
    MeshAssets,
    RenderQuality,
    Scene,
    SceneRenderer,
    SegmentLabel,
    VisualDetail,
    build_model,
    camera_from_model,
    export_scene,
    get_object_pose,
    object_qpos_address,
)

WIDTH, HEIGHT = 320, 240  # small renders keep the tests fast


@pytest.fixture(scope="module")
def user_mesh(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "vase.obj"
    vase = trimesh.creation.cylinder(radius=0.12, height=0.5, sections=24)
    vase = trimesh.boolean.union([vase, trimesh.creation.icosphere(radius=0.16).apply_translation((0, 0, 0.2))])
    vase.export(path)
    return ObjectModel.from_mesh_file(path, mass=1.2, position=(1.4, 0.2, 0.7))


def scene_of(name: str, user_mesh, **camera) -> Scene:
    camera = {"width": WIDTH, "height": HEIGHT, **camera}
    if name == "user_mesh":
        return Scene.from_object(user_mesh, **camera)
    return Scene.default(name, **camera)


@pytest.mark.parametrize("name", [*OBJECT_NAMES, "user_mesh"])
def test_scene_compiles_and_steps_one_second_without_warnings(name, user_mesh):
    scene = scene_of(name, user_mesh)
    model = build_model(scene)
    data = mujoco.MjData(model)
    assert model.nq == 36 + 7 and object_qpos_address(model) == 36
    np.testing.assert_allclose(data.qpos, scene.qpos, atol=1e-12)  # qpos0 is the scene's start
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FLOOR_GEOM) >= 0
    has_support = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "support") >= 0
    assert has_support == (scene.object.support.kind is SupportKind.STAND)
    assert scene.support == scene.object.support  # the paper placement rests on the object's own support
    assert model.body("object").mass[0] == pytest.approx(scene.object.mass)
    start = get_object_pose(model, data)
    steps = int(round(1.0 / model.opt.timestep))
    for _ in range(steps):
        mujoco.mj_step(model, data)
    assert [int(w.number) for w in data.warning] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))
    end = get_object_pose(model, data)
    # the object rests on its stand / the ground: it neither sinks nor slides
    assert np.linalg.norm(end[:3, 3] - start[:3, 3]) < 3e-3
    assert np.linalg.norm(end[:3, :3] - start[:3, :3]) < 1e-2


@pytest.fixture(scope="module")
def box_render(user_mesh):
    scene = scene_of("box", user_mesh)
    model = build_model(scene)
    renderer = SceneRenderer(model, WIDTH, HEIGHT)
    frame = renderer.render()
    yield scene, model, renderer, frame
    renderer.close()


def test_render_sizes_dtypes_and_labels(box_render):
    scene, model, renderer, frame = box_render
    assert frame.rgb.shape == (HEIGHT, WIDTH, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (HEIGHT, WIDTH) and frame.depth.dtype == np.float32
    assert frame.segmentation.shape == (HEIGHT, WIDTH) and frame.segmentation.dtype == np.uint8
    assert set(np.unique(frame.segmentation)) == {label.value for label in SegmentLabel}
    sky = np.isinf(frame.depth)
    assert sky.any() and np.all(frame.segmentation[sky] == SegmentLabel.BACKGROUND)
    assert np.all(frame.depth[~sky] > 0)
    fine = renderer.render_rgb(quality=RenderQuality.FINE)  # shadows + multisampling
    assert fine.shape == frame.rgb.shape and np.abs(fine.astype(int) - frame.rgb.astype(int)).mean() > 0.5


def test_camera_agrees_with_mujoco_rendering(box_render, tmp_path):
    scene, model, renderer, frame = box_render
    camera = renderer.camera()
    camera.to_json(tmp_path / "camera.json")
    camera = Camera.from_json(tmp_path / "camera.json")
    expected = scene.camera_model()
    np.testing.assert_allclose(camera.world_from_camera, expected.world_from_camera, atol=1e-9)
    # 1. the object centroid lands on the object's segmentation
    u, v = np.round(camera.project(scene.object_pose[:3, 3])[0]).astype(int)
    assert frame.segmentation[v, u] == SegmentLabel.OBJECT
    # 2. object pixels unprojected with the rendered depth lie on the object's mesh
    rows, cols = np.nonzero(frame.segmentation == SegmentLabel.OBJECT)
    pixels = np.column_stack([cols, rows]).astype(float)
    points = camera.unproject(pixels, frame.depth[rows, cols])
    in_object = (points - scene.object_pose[:3, 3]) @ scene.object_pose[:3, :3]
    _, distance, _ = trimesh.proximity.closest_point(scene.object.mesh, in_object)
    assert np.median(distance) < 3e-3 and np.percentile(distance, 95) < 1.5e-2
    # 3. floor pixels unproject onto z = 0
    floor = (frame.segmentation == SegmentLabel.BACKGROUND) & np.isfinite(frame.depth)
    rows, cols = np.nonzero(floor)
    points = camera.unproject(np.column_stack([cols, rows]).astype(float), frame.depth[rows, cols])
    assert np.median(np.abs(points[:, 2])) < 5e-3


def test_hand_labels_are_at_the_palms(box_render):
    scene, model, renderer, frame = box_render
    camera = renderer.camera()
    for label, site in ((SegmentLabel.LEFT_HAND, "left_palm"), (SegmentLabel.RIGHT_HAND, "right_palm")):
        rows, cols = np.nonzero(frame.segmentation == label)
        assert len(rows) > 0
        palm = camera.project(renderer.data.site(site).xpos)[0]
        nearest = np.min(np.hypot(cols - palm[0], rows - palm[1]))
        assert nearest < 4.0, f"{label.name}: nearest mask pixel {nearest:.1f} px from the palm"


def test_render_arbitrary_state_and_the_object_alone(box_render):
    scene, model, renderer, frame = box_render
    pose = scene.object_pose.copy()
    pose[:3, 3] += (-0.4, 0.5, 0.2)
    yaw = np.radians(35.0)
    pose[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    qpos = scene.robot_qpos.copy()
    qpos[:2] += (0.3, -0.2)
    data = renderer.set_state(robot_qpos=qpos, object_pose=pose)
    np.testing.assert_allclose(get_object_pose(model, data), pose, atol=1e-9)
    moved = renderer.render()
    camera = renderer.camera()
    u, v = np.round(camera.project(pose[:3, 3])[0]).astype(int)
    assert moved.segmentation[v, u] == SegmentLabel.OBJECT
    alone = renderer.render_object_only()
    assert set(np.unique(alone.segmentation)) == {SegmentLabel.BACKGROUND, SegmentLabel.OBJECT}
    object_mask = moved.segmentation == SegmentLabel.OBJECT
    assert np.all(alone.segmentation[object_mask] == SegmentLabel.OBJECT)  # nothing hides it any more
    np.testing.assert_allclose(alone.depth[object_mask], moved.depth[object_mask], atol=1e-3)
    assert np.all(np.isinf(alone.depth[alone.segmentation == SegmentLabel.BACKGROUND]))
    # rendering another MjData works the same way
    other = mujoco.MjData(model)
    mujoco.mj_forward(model, other)
    np.testing.assert_array_equal(renderer.render_segmentation(other), frame.segmentation)
    renderer.set_state(robot_qpos=scene.robot_qpos, object_pose=scene.object_pose)


def test_camera_from_model_at_other_sizes(box_render):
    scene, model, renderer, frame = box_render
    small = camera_from_model(model, scene.camera.name, 160, 120)
    np.testing.assert_allclose(small.K[1, 1] * 2, CameraSpec(width=320, height=240).intrinsics()[1, 1])
    with pytest.raises(InvalidInputError, match="render size 4000x3000 exceeds the model's offscreen buffer"):
        SceneRenderer(model, 4000, 3000)


def test_export_scene_and_reload(tmp_path, user_mesh):
    scene = scene_of("chair", user_mesh, azimuth_deg=60.0)
    out = export_scene(scene, tmp_path / "run", MeshAssets.COPY)
    for path in (out.first_frame, out.camera_json, out.scene_xml):
        assert path.is_file()
    moved = tmp_path / "moved"
    shutil.move(str(tmp_path / "run"), moved)
    model = mujoco.MjModel.from_xml_path(str(moved / "scene.xml"))
    original = build_model(scene)
    assert (model.nq, model.ngeom, model.nbody, model.ncam) == (original.nq, original.ngeom, original.nbody, 1)
    # full precision: the exported robot has the same kinematics as the built one
    rng = np.random.default_rng(3)
    data, data_original = mujoco.MjData(model), mujoco.MjData(original)
    qpos = scene.qpos.copy()
    qpos[7:36] = rng.uniform(-0.5, 0.5, 29)
    data.qpos[:], data_original.qpos[:] = qpos, qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_kinematics(original, data_original)
    np.testing.assert_allclose(data.xpos, data_original.xpos, atol=1e-12)
    import cv2

    image = cv2.imread(str(moved / "first_frame.png"))
    assert image.shape == (HEIGHT, WIDTH, 3)
    camera = Camera.from_json(moved / "camera.json")
    reloaded = camera_from_model(model, scene.camera.name, WIDTH, HEIGHT)
    np.testing.assert_allclose(camera.world_from_camera, reloaded.world_from_camera, atol=1e-12)
    np.testing.assert_allclose(camera.K, reloaded.K)


def test_cli_scene(tmp_path, user_mesh):
    args = ["scene", "--object", "table", "--distance", "1.2", "--azimuth", "45", "--out", str(tmp_path / "t")]
    assert main(args) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "t" / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert get_object_pose(model, data)[0, 3] == pytest.approx(1.2)
    mesh_path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(200.0, 250.0, 300.0)).export(mesh_path)  # millimetres
    args = ["scene", "--object-mesh", str(mesh_path), "--mesh-scale", "0.001"]
    args += ["--object-position", "1.3", "0.1", "0.5"]
    args += ["--out", str(tmp_path / "m")]
    assert main(args) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "m" / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(get_object_pose(model, data)[:3, 3], (1.3, 0.1, 0.5), atol=1e-9)
    assert model.geom("support").size[2] == pytest.approx((0.5 - 0.15) / 2)
    assert main(["scene", "--object-mesh", str(tmp_path / "missing.stl"), "--out", str(tmp_path / "x")]) == 2


def test_cli_scene_turns_the_object_and_has_no_carry_target(tmp_path, capsys):
    """``--object-yaw`` turns the box about the vertical through its centroid (the stand turns with it);
    ``--carry-to`` belongs to ``genhoi run|demo --task carry`` (the start scene has no carry target): refused."""
    args = ["scene", "--object", "box", "--object-yaw", "30", "--out", str(tmp_path / "turned")]
    assert main(args) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "turned" / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pose = get_object_pose(model, data)
    box = get_object("box")
    np.testing.assert_allclose(pose[:3, 3], box.default_position, atol=1e-9)
    turn = np.deg2rad(30.0)
    np.testing.assert_allclose(pose[:3, :3], [[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0],
                                              [0, 0, 1]], atol=1e-9)  # fmt: skip
    support = data.xmat[model.body("support").id].reshape(3, 3)
    np.testing.assert_allclose(support, pose[:3, :3], atol=1e-9)
    with pytest.raises(SystemExit):
        main(["scene", "--object", "box", "--carry-to", "1", "1", "--out", str(tmp_path / "carry")])
    assert "--carry-to" in capsys.readouterr().err
    from genhoi.cli import build_parser  # the commands that carry keep it

    parser = build_parser()
    assert parser.parse_args(["run", "--task", "carry", "--carry-to", "1.8", "1.5", "90"]).carry_to == [1.8, 1.5, 90]
    demo = parser.parse_args(["demo", "--object", "box", "--task", "carry", "--carry-to", "1.8", "1.5", "--out", "d"])
    assert demo.carry_to == [1.8, 1.5]


def test_feet_touch_the_floor_through_the_mjcf_pairs_once():
    scene = Scene.default("box")
    model = build_model(scene)
    data = mujoco.MjData(model)
    data.qpos[2] -= 0.003  # press the feet 3 mm into the floor
    mujoco.mj_forward(model, data)
    floor = model.geom(FLOOR_GEOM).id
    counts: dict[int, int] = {}
    for contact in data.contact[: data.ncon]:
        other = contact.geom2 if contact.geom1 == floor else contact.geom1
        assert floor in (contact.geom1, contact.geom2)
        counts[other] = counts.get(other, 0) + 1
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in counts}
    assert names and all("foot" in name for name in names)
    assert max(counts.values()) <= 2  # a capsule on a plane: 2 points, not duplicated by default contacts
    assert model.npair == 14


def test_support_follows_the_object_height():
    chair = get_object("chair")
    pose = chair.default_pose()
    pose[2, 3] += 0.3  # a chair placed on a 0.3 m platform gets a stand of that height
    support = Scene(chair, pose).support
    assert support.kind is SupportKind.STAND and support.height == pytest.approx(0.3)
    box = get_object("box")
    pose = box.default_pose()
    pose[2, 3] = box.bottom_offset  # the box put down on the floor
    assert Scene(box, pose).support.kind is SupportKind.GROUND
    pose[2, 3] = 0.1
    with pytest.raises(InvalidInputError, match="below the floor"):
        Scene(box, pose)


def test_scene_validation():
    box = get_object("box")
    with pytest.raises(ShapeError, match="object_pose"):
        Scene(box, np.eye(3))
    with pytest.raises(ShapeError, match="robot_qpos"):
        Scene(box, box.default_pose(), robot_qpos=np.zeros(5))


def test_reduced_visual_detail_renders_the_same_picture(box_render):
    scene, model, renderer, frame = box_render
    reduced = build_model(scene, VisualDetail.REDUCED)
    assert reduced.nq == model.nq and reduced.nmeshface < 0.3 * model.nmeshface
    assert reduced.ngeom < model.ngeom  # the MJCF's duplicated visual geoms are gone
    qpos = scene.robot_qpos.copy()
    qpos[7 + 15] = -0.8  # raise the left arm: the colour model follows the state
    with SceneRenderer(model, WIDTH, HEIGHT, colour_detail=VisualDetail.FULL) as exact:
        data = exact.set_state(robot_qpos=qpos)
        exact_rgb = exact.render_rgb(data)
        assert "colour_flat" not in exact._renderers
    for fast in (SceneRenderer(model, WIDTH, HEIGHT, colour_model=reduced), SceneRenderer(model, WIDTH, HEIGHT)):
        with fast:
            reduced_rgb = fast.render_rgb(data)
            assert fast._colour_model is not None and fast._colour_model.nmeshface == reduced.nmeshface
            assert np.abs(reduced_rgb.astype(int) - exact_rgb.astype(int)).mean() < 1.0
            assert np.abs(reduced_rgb.astype(int) - frame.rgb.astype(int)).mean() > 0.1  # the arm moved
    with pytest.raises(Exception, match="nq"):
        SceneRenderer(model, WIDTH, HEIGHT, colour_model=mujoco.MjModel.from_xml_string("<mujoco/>"))
