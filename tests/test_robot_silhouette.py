"""The robot hiding the object in the key frame (issue 15, item 2): the robot's silhouette rendered in the
twin from a pose, the floor plane's depth, and the depth fit that leaves the robot out and falls back on the
floor when the robot hides most of the object."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from genhoi.errors import DepthFitError
from genhoi.extraction import ConstraintExtractor, DigitalTwin, ExtractionConfig
from genhoi.perception.depth import DepthEstimator
from genhoi.robot import Robot
from genhoi.scene import Scene, SceneRenderer, SegmentLabel, build_model

WIDTH, HEIGHT = 320, 240


@pytest.fixture(scope="module")
def behind():
    """The box seen from behind the robot (azimuth 180°), and MuJoCo's own render of that scene."""
    scene = Scene.default("box", azimuth_deg=180.0, width=WIDTH, height=HEIGHT)
    with SceneRenderer(build_model(scene), WIDTH, HEIGHT, scene.camera.name, scene.robot) as renderer:
        data = renderer.set_state(robot_qpos=scene.robot_qpos)
        rendered = renderer.render(data)
        camera = renderer.camera(data)
    yield scene, rendered, camera


def test_silhouette_is_mujocos_robot_segmentation(behind):
    scene, rendered, camera = behind
    twin = DigitalTwin.from_scene(scene, camera=camera)
    robot = np.isin(rendered.segmentation, (SegmentLabel.ROBOT, SegmentLabel.LEFT_HAND, SegmentLabel.RIGHT_HAND))
    mask = twin.robot_silhouette.mask(scene.robot_qpos)
    assert robot.sum() > 300
    # the scene render shows the robot where the object does not hide it: all of it lies in the silhouette
    assert (robot & ~mask).sum() <= 0.01 * robot.sum()
    assert (mask & ~robot).sum() <= 0.05 * mask.sum()
    # the pelvis projects inside; a margin grows the mask by about the perimeter times the margin
    model = build_model(scene)
    data = mujoco.MjData(model)
    data.qpos[: len(scene.robot_qpos)] = scene.robot_qpos
    mujoco.mj_kinematics(model, data)
    pelvis = data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, scene.robot.root_link)]
    column, row = np.round(camera.project(pelvis[None])[0]).astype(int)
    assert mask[row, column]
    grown = twin.robot_silhouette.mask(scene.robot_qpos, 3)
    assert grown[mask].all() and grown.sum() > mask.sum() + 2 * np.sqrt(mask.sum())
    twin.robot_silhouette.close()


def test_floor_depth_is_mujocos_floor_depth(behind):
    scene, rendered, camera = behind
    twin = DigitalTwin(
        camera, DigitalTwin.from_scene(scene, camera=camera).object_mesh, scene.object_pose, np.array([1.0, 0.0, 0.0])
    )
    floor = (rendered.segmentation == SegmentLabel.BACKGROUND) & np.isfinite(rendered.depth)
    assert floor.sum() > 1000
    np.testing.assert_allclose(twin.floor_depth[floor], rendered.depth[floor], rtol=2e-3, atol=2e-3)
    assert np.isinf(twin.floor_depth[0]).all()  # the top row looks above the horizon


class _RenderedDepth(DepthEstimator):
    """An affine transform of the rendered inverse depth, with a fixed seed's multiplicative noise."""

    def __init__(self, depth: np.ndarray, scale: float, shift: float, noise: float = 0.01) -> None:
        inverse = np.where(np.isfinite(depth), 1.0 / np.maximum(depth, 1e-9), 0.0)
        rng = np.random.default_rng(3)
        self.prediction = scale * inverse * np.exp(rng.normal(0.0, noise, depth.shape)) + shift
        self.noiseless = scale * inverse + shift

    def predict(self, image, *, frame_index=None):
        return self.prediction


def test_the_depth_fit_leaves_the_robot_out_and_falls_back_on_the_floor(behind):
    """With the robot in front of the object, the object-only fit on the full silhouette is pulled by the
    robot's pixels; leaving out the robot's silhouette (and, when it hides most of the object, adding the
    floor) recovers the true metric depth of the object's visible pixels."""
    scene, rendered, camera = behind
    twin = DigitalTwin.from_scene(scene, camera=camera)
    estimator = _RenderedDepth(rendered.depth, 4.0, 0.2)
    prediction = estimator.prediction
    visible = rendered.segmentation == SegmentLabel.OBJECT
    hidden = np.isfinite(twin.object_depth) & ~visible
    assert hidden.sum() > 0.3 * np.isfinite(twin.object_depth).sum()  # the robot hides the object

    def error(config: ExtractionConfig) -> tuple[float, tuple[str, ...]]:
        extractor = ConstraintExtractor(twin, Robot.g1(), None, estimator, None, config)
        notes: list[str] = []
        fit = extractor._fit_depth(prediction, scene.robot_qpos, notes)
        metric = fit.metric_depth(estimator.noiseless)  # the fit's error, not the per-pixel noise
        return float(np.median(np.abs(metric[visible] - rendered.depth[visible]))), tuple(notes)

    ours, notes = error(ExtractionConfig())
    assert ours < 0.01, notes
    assert any("robot's silhouette" in note for note in notes) and any("floor" in note for note in notes)
    try:  # the fit of the whole object silhouette, robot pixels and all, as before
        before, _ = error(ExtractionConfig(robot_margin_px=None, floor_ring_px=None))
    except DepthFitError:
        before = np.inf
    assert before > 3 * ours
    twin.robot_silhouette.close()


@pytest.mark.parametrize("keypoint_error_px", [(-1.6, 0.3), (2.3, -0.4), (0.5, 1.7)])
def test_a_face_seen_edge_on_is_settled_by_depth_not_by_the_keypoint(keypoint_error_px):
    """A visible hand on a box's side face seen 2° from grazing (the 30 cm face spans 1.5 px): the pixel rays
    cross it at one or two points, so a 2 px keypoint error moves the contact centimetres along it; with the
    surface samples the hand's measured depth places it along the face within 1 cm of the truth (the true
    point; across the face, in the image plane, the keypoint's error stays: 2 px ≈ 1.4 cm here)."""
    import trimesh

    from genhoi.camera import Camera, look_at
    from genhoi.mesh import Mesh

    size = np.array([0.3, 0.4, 0.3])
    mesh = Mesh.from_trimesh(trimesh.creation.box(extents=size))
    pose = np.eye(4)
    pose[:3, 3] = [3.0, 0.0, 0.4]
    contact = np.array([3.05, 0.2, 0.45])  # on the +y face (normal +y)
    grazing = np.deg2rad(2.0)  # the camera looks along the face, 2° off it
    eye = contact + 3.5 * np.array([-np.cos(grazing), np.sin(grazing), 0.0])
    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    camera = Camera("grazing", 640, 480, K, look_at(eye, contact))
    twin = DigitalTwin(camera, mesh, pose, np.array([0.8, 0.2, 0.1]))
    config = ExtractionConfig()
    keypoint = camera.project(contact[None])[0] + np.asarray(keypoint_error_px)
    measured = float(camera.depth(contact[None])[0]) - config.visible_depth_offset_m  # what the mask shows
    palm = np.array([0.0, -1.0, 0.0])  # pressed onto the +y face
    metric_depth = np.full((480, 640), np.inf)

    def chosen(configuration: ExtractionConfig) -> np.ndarray:
        from genhoi.extraction import ContactRefiner

        points, cost = ContactRefiner(twin, configuration).surface_candidates(
            keypoint, palm, True, measured, metric_depth
        )
        return points[int(np.argmin(cost))]

    ours = chosen(config)
    assert abs(ours[0] - contact[0]) < 0.01 and np.linalg.norm(ours - contact) < 0.02, ours
    rays_only = chosen(ExtractionConfig(surface_spacing_m=None))
    assert abs(rays_only[0] - contact[0]) > 0.02, rays_only  # the crossings are where the rays put them


def test_hidden_hands_anchor_corrects_the_recovered_robots_depth(behind):
    """A recovered pose 0.2 m too far along the optical axis (a monocular recovery's scale error): the anchors
    are the recovered palms moved back by the depth the image shows the robot at (MuJoCo's render of the
    true pose)."""
    scene, rendered, camera = behind
    twin = DigitalTwin.from_scene(scene, camera=camera)
    axis = camera.world_from_camera[:3, 2]
    recovered = scene.robot_qpos.copy()
    recovered[:3] += 0.2 * axis
    hands = np.array([[1.0, 0.2, 0.8], [1.0, -0.2, 0.8]])
    extractor = ConstraintExtractor(twin, Robot.g1(), None, None, None, ExtractionConfig())
    notes: list[str] = []
    anchors = extractor._hidden_hand_anchors(recovered, hands, rendered.depth.astype(float), notes)
    assert anchors is not None and "both hands hidden" in notes[0]
    shift = (anchors - hands) @ axis
    np.testing.assert_allclose(shift, -0.2, atol=0.03)
    np.testing.assert_allclose(anchors - hands - shift[:, None] * axis, 0.0, atol=1e-12)  # along the axis only
    assert (
        ConstraintExtractor(
            twin, Robot.g1(), None, None, None, ExtractionConfig(hidden_anchor_sigma_m=None)
        )._hidden_hand_anchors(recovered, hands, rendered.depth, [])
        is None
    )
    twin.robot_silhouette.close()
