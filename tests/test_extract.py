"""Constraint extraction: lifting, the digital twin's object depth, the constraints record, and the whole
stage on simulated demonstrations of the four objects with the offline backends."""

from __future__ import annotations

import json

import numpy as np
import pytest
from extract_scenarios import CONTACT_FRAME, build_scenario

from genhoi.camera import Camera
from genhoi.perception.depth import FitMethod
from genhoi.sim.depth import SimDepthEstimator
from genhoi.errors import DepthFitError, FileFormatError, HandDetectionError
from genhoi.extraction import (
    ConstraintExtractor,
    Constraints,
    DigitalTwin,
    EmptyMaskPolicy,
    ExtractionConfig,
    fit_keypoint_track,
    lift_keypoint,
    render_object_depth,
    write_outputs,
)
from genhoi.perception.hands import HandDetections, HandDetector, HandKeypoint
from genhoi.sim.hands import SimHandDetector
from genhoi.perception.keyframe_offline import OfflineKeyframeSelector
from genhoi.mesh import Mesh
from genhoi.robot import Robot
from genhoi.scene import Scene, SceneRenderer, build_model, export_scene
from genhoi.trajectory import Trajectory

TILE_FRAMES = 15  # 0.5 s at 30 fps


def _camera(width=64, height=48):
    K = np.array([[50.0, 0, (width - 1) / 2], [0, 50.0, (height - 1) / 2], [0, 0, 1]])
    world_from_camera = np.eye(4)
    world_from_camera[:3, 3] = [0.1, -0.2, -2.0]
    return Camera("test", width, height, K, world_from_camera)


def test_lift_keypoint_uses_a_robust_median_and_prefers_the_hand_mask():
    camera = _camera()
    depth = np.full((48, 64), 2.5)
    depth[20:30, 30:40] = 1.8  # the hand
    depth[24, 34] = 50.0  # an outlier pixel
    mask = np.zeros((48, 64), bool)
    mask[20:30, 30:40] = True
    point, used = lift_keypoint(camera, depth, np.array([34.2, 24.6]), window_px=3, mask=mask)
    assert used == pytest.approx(1.8)
    expected = camera.unproject(np.array([[34.2, 24.6]]), np.array([1.8]))[0]
    np.testing.assert_allclose(point, expected)
    assert camera.depth(point[None])[0] == pytest.approx(1.8)
    np.testing.assert_allclose(camera.project(point[None])[0], [34.2, 24.6], atol=1e-9)
    # the keypoint just beside the mask: the mask's own depth is found by widening the window
    _, used = lift_keypoint(camera, depth, np.array([42.0, 24.0]), window_px=3, mask=mask)
    assert used == pytest.approx(1.8)
    _, used = lift_keypoint(camera, depth, np.array([42.0, 24.0]), window_px=1)
    assert used == pytest.approx(2.5)
    background = np.full((48, 64), np.inf)
    with pytest.raises(HandDetectionError, match="no finite depth"):
        lift_keypoint(camera, background, np.array([10.0, 10.0]))
    with pytest.raises(HandDetectionError, match="outside"):
        lift_keypoint(camera, depth, np.array([70.0, 10.0]))


def test_keypoint_track_fit_averages_noise_without_lag():
    rng = np.random.default_rng(0)
    frames = np.arange(20, 27)
    truth = np.array([100.0, 50.0]) + np.outer(frames - 23, [2.0, -1.0])
    noisy = truth + rng.normal(0, 4.0, truth.shape)
    estimates = []
    for trial in range(300):
        noisy = truth + rng.normal(0, 4.0, truth.shape)
        estimates.append(fit_keypoint_track(frames, noisy, np.ones(7), 23))
    estimates = np.array(estimates)
    np.testing.assert_allclose(estimates.mean(axis=0), truth[3], atol=0.5)  # unbiased on a moving hand
    assert estimates.std(axis=0).max() < 4.0 / np.sqrt(7) * 1.2
    np.testing.assert_allclose(fit_keypoint_track(frames[:1], truth[:1], np.ones(1), 23), truth[0])


def test_object_depth_matches_mujocos_object_only_render():
    scene = Scene.default("chair", azimuth_deg=60.0, width=320, height=240)
    with SceneRenderer(build_model(scene), 320, 240) as renderer:
        rendered = renderer.render_object_only()
        camera = renderer.camera()
    depth = render_object_depth(camera, Mesh.from_trimesh(scene.object.mesh), scene.object_pose)
    ours, theirs = np.isfinite(depth), np.isfinite(rendered.depth)
    assert ours.sum() > 500
    assert (ours & theirs).sum() / (ours | theirs).sum() > 0.93  # silhouettes agree up to edge pixels
    both = ours & theirs
    assert np.median(np.abs(depth[both] - rendered.depth[both])) < 2e-3


def _constraints() -> Constraints:
    from genhoi.perception.depth import DepthFit
    from genhoi.extraction import HandConstraint

    rng = np.random.default_rng(2)
    hands = []
    for _ in range(2):
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rotation *= np.sign(np.linalg.det(rotation))
        hands.append(
            HandConstraint(
                rng.normal(size=3),
                True,
                0.8,
                rng.normal(size=3),
                rng.normal(size=3),
                rotation,
                rng.normal(size=2),
                "nearest_surface",
            )
        )
    pose = np.eye(4)
    pose[:3, 3] = [1.8, 0.1, 0.3]
    fit = DepthFit(0.5, 0.1, 1e-3, 2e-2, 0.9, 1234, FitMethod.RANSAC)
    return Constraints(42, 1.4, 42, hands[0], hands[1], pose, fit)


def test_constraints_round_trip_and_object_frame(tmp_path):
    constraints = _constraints()
    path = constraints.save(tmp_path)
    assert path.name == "constraints.json"
    record = json.loads(path.read_text())
    for key in ("key_frame", "key_time_s", "object_pose", "depth_fit_residual"):
        assert key in record
    for key in ("coarse", "visible", "visibility_confidence", "target", "target_in_object", "rotation"):
        assert key in record["hands"]["left"] and key in record["hands"]["right"]
    loaded = Constraints.load(tmp_path)
    np.testing.assert_array_equal(loaded.target_poses(), constraints.target_poses())
    assert loaded.depth_fit == constraints.depth_fit and loaded.key_frame == 42
    in_object = constraints.target_poses_in_object()
    np.testing.assert_allclose(constraints.object_pose[None] @ in_object, constraints.target_poses(), atol=1e-12)
    moved = np.eye(4)
    moved[:3, 3] = [2.5, -0.3, 0.3]
    moved[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    targets = constraints.target_poses_for(moved)
    original = constraints.target_poses()
    # re-targeting keeps the hands' pose relative to the object
    np.testing.assert_allclose(
        np.linalg.inv(moved) @ targets, np.linalg.inv(constraints.object_pose) @ original, atol=1e-12
    )
    terminal = constraints.to_terminal_constraints()
    assert terminal.key_frame == 42
    np.testing.assert_allclose(terminal.world_targets(constraints.object_pose), original, atol=1e-12)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(FileFormatError):
        Constraints.load(tmp_path / "bad.json")


def _extractor(scenario, config=None, seed=1):
    twin = DigitalTwin.from_scene(scenario.scene, camera=scenario.truth.camera)
    hands = SimHandDetector(scenario.truth, twin.camera, seed=seed)
    selector = OfflineKeyframeSelector.from_twin(twin, hands)
    depth = SimDepthEstimator(scenario.truth, seed=seed + 1)
    return ConstraintExtractor(twin, Robot.g1(), selector, depth, hands, config)


@pytest.fixture(scope="module")
def scenarios():
    cache = {}

    def get(name, azimuth):
        if (name, azimuth) not in cache:
            cache[(name, azimuth)] = build_scenario(name, azimuth)
        return cache[(name, azimuth)]

    yield get
    for scenario in cache.values():
        scenario.truth.close()


ACCEPTANCE = [
    ("box", 30.0),
    ("cylinder", 30.0),
    ("cylinder", 90.0),
    ("box", 90.0),
    ("table", 150.0),
    ("table", 30.0),
    ("chair", 30.0),
    ("chair", 90.0),
    ("chair", 150.0),
    ("cylinder", 150.0),
    ("table", 90.0),
    ("box", 150.0),  # the visible left hand on a side face seen at a grazing angle (issue 15 item 3)
]


def _recovered(qpos):
    """The motion as the offline GVHMR + GMR emulator recovers it (root scale and drift, joint bias): ``R*`` and
    the palms' span come from it, not from the truth."""
    from genhoi.sim.motion import SimMotionSource

    return SimMotionSource(trajectory=Trajectory(qpos, 30.0), seed=0).recover()


@pytest.mark.parametrize("name, azimuth", ACCEPTANCE)
def test_extraction_meets_the_acceptance_tolerances(scenarios, name, azimuth):
    scenario = scenarios(name, azimuth)
    trajectory = _recovered(scenario.qpos)
    extraction = _extractor(scenario).extract(scenario.video, trajectory)
    constraints = extraction.constraints
    assert abs(constraints.video_frame - scenario.contact_frame) <= TILE_FRAMES
    assert constraints.key_frame == constraints.video_frame  # 30 fps video and motion
    assert constraints.depth_fit.inlier_fraction > 0.5  # at 150° the robot hides part of the object
    for index, hand in enumerate(constraints.hands):
        true_visible = scenario.hand_visible[index]
        error = np.linalg.norm(hand.target - scenario.contact_points[index])
        if scenario.hand_pixels[index] >= 60 or scenario.hand_pixels[index] <= 5:  # clear cases only
            assert hand.visible == true_visible, (index, hand.visibility_confidence, scenario.hand_pixels)
        # the tolerance follows the ground truth: a visible hand wrongly judged hidden keeps the 3 cm bound
        assert error < (0.03 if true_visible else 0.05), (index, hand.rule, error)
        np.testing.assert_allclose(
            hand.target_in_object, np.linalg.inv(constraints.object_pose)[:3] @ np.append(hand.target, 1)
        )
        rotation = Robot.g1().hand_poses(trajectory.qpos[constraints.key_frame])[index, :3, :3]
        np.testing.assert_allclose(hand.rotation, rotation)
    assert extraction.timings_s["total_excluding_neural"] < extraction.timings_s["total"]


def test_the_papers_rules_stay_available(scenarios):
    """``RefinementMode.PAPER``: nearest surface point of the coarse point (visible), the ray's first exit
    (occluded); on the box at 30° both rules agree with the default to a few cm."""
    from genhoi.extraction import RefinementMode

    scenario = scenarios("box", 30.0)
    trajectory = _recovered(scenario.qpos)
    paper = _extractor(scenario, ExtractionConfig(refinement=RefinementMode.PAPER)).extract(scenario.video, trajectory)
    rules = [hand.rule for hand in paper.constraints.hands]
    assert rules == ["nearest_surface", "first_exit"]
    for index, hand in enumerate(paper.constraints.hands):
        tolerance = 0.03 if scenario.hand_visible[index] else 0.05  # from the ground truth, not the verdict
        assert np.linalg.norm(hand.target - scenario.contact_points[index]) < tolerance


def test_without_contact_detection_the_coarse_points_are_the_targets(scenarios, tmp_path):
    scenario = scenarios("box", 30.0)
    extractor = _extractor(scenario)
    trajectory = _recovered(scenario.qpos)
    full = extractor.extract(scenario.video, trajectory)
    ablation = extractor.extract(scenario.video, trajectory, contact_detection=False)
    assert not ablation.constraints.contact_detection
    full_error = ablation_error = 0.0
    for index, (hand, refined) in enumerate(zip(ablation.constraints.hands, full.constraints.hands)):
        np.testing.assert_allclose(hand.target, hand.coarse)
        assert hand.rule == "coarse"
        np.testing.assert_allclose(hand.coarse, refined.coarse)
        full_error += np.linalg.norm(refined.target - scenario.contact_points[index])
        ablation_error += np.linalg.norm(hand.target - scenario.contact_points[index])
    assert ablation_error > full_error + 0.05  # the occluded hand's coarse point is on the near face
    paths = write_outputs(full, extractor.twin.camera, tmp_path)
    assert set(paths) == {"constraints", "keyframe_composite", "contacts"}
    import cv2

    composite = cv2.imread(str(paths["keyframe_composite"]))
    contacts = cv2.imread(str(paths["contacts"]))
    assert composite.shape[:2] == full.composite.image.shape[:2]
    assert contacts.shape[:2] == (480, 640)
    assert not np.array_equal(contacts[..., ::-1], full.key_image)
    assert Constraints.load(tmp_path).video_frame == full.constraints.video_frame


class _EmptyHands(HandDetector):
    def __init__(self, inner):
        self.inner = inner

    def detect(self, image, *, frame_index=None, person_box=None):
        found = self.inner.detect(image, frame_index=frame_index)
        empty = np.zeros(image.shape[:2], bool)
        return HandDetections(HandKeypoint(found.left.point, 1.0, empty), HandKeypoint(found.right.point, 1.0, empty))


def test_clear_errors_for_empty_masks_and_missing_object_pixels(scenarios):
    scenario = scenarios("box", 30.0)
    extractor = _extractor(scenario, ExtractionConfig(empty_mask=EmptyMaskPolicy.ERROR))
    extractor.hand_detector = _EmptyHands(extractor.hand_detector)
    with pytest.raises(HandDetectionError, match="left hand mask: 0 pixels"):
        extractor.extract(scenario.video, Trajectory(scenario.qpos, 30.0))
    # the twin says the object is behind the camera: no object pixels to fit the depth scale on
    twin = extractor.twin
    away = twin.object_pose.copy()
    away[:3, 3] = twin.camera.center - 2.0 * twin.camera.world_from_camera[:3, 2]
    hidden = DigitalTwin(twin.camera, twin.object_mesh, away, twin.object_rgb)
    assert not hidden.object_mask.any()
    extractor = _extractor(scenario)
    extractor.twin = hidden
    with pytest.raises(DepthFitError, match="only 0 object pixels"):
        extractor.extract(scenario.video, Trajectory(scenario.qpos, 30.0))


def test_digital_twin_from_an_exported_scene_folder(tmp_path):
    scene = Scene.default("cylinder", azimuth_deg=45.0, width=160, height=120)
    export_scene(scene, tmp_path)
    twin = DigitalTwin.from_scene_dir(tmp_path)
    direct = DigitalTwin.from_scene(scene)
    np.testing.assert_allclose(twin.object_pose, direct.object_pose, atol=1e-9)
    np.testing.assert_allclose(twin.object_rgb, direct.object_rgb, atol=1e-6)
    np.testing.assert_allclose(twin.camera.K, direct.camera.K, atol=1e-9)
    points = np.random.default_rng(0).normal(0, 0.5, (50, 3)) + scene.object_pose[:3, 3]
    np.testing.assert_allclose(
        twin.object_mesh.signed_distance(points, twin.object_pose),
        direct.object_mesh.signed_distance(points, direct.object_pose),
        atol=1e-6,
    )
    with pytest.raises(FileFormatError):
        DigitalTwin.from_scene_dir(tmp_path / "missing")


def test_occluded_hit_rules_on_a_two_part_object():
    import trimesh

    from genhoi.extraction import OccludedHit

    near = trimesh.creation.box((0.2, 0.2, 0.2))
    far = trimesh.creation.box((0.2, 0.2, 0.2))
    far.apply_translation([0.0, 0.0, 0.6])
    mesh = Mesh.from_trimesh(trimesh.util.concatenate([near, far]))
    camera = _camera(64, 48)
    camera = Camera("c", 64, 48, camera.K, np.eye(4))
    camera.world_from_camera[:3, 3] = [0.0, 0.0, -2.0]
    twin = DigitalTwin(camera, mesh, np.eye(4), (0.8, 0.5, 0.3))
    centre = camera.project(np.zeros((1, 3)))[0]
    for rule, expected_z in ((OccludedHit.LAST_HIT, 0.7), (OccludedHit.FIRST_EXIT, 0.1)):
        extractor = ConstraintExtractor(twin, Robot.g1(), None, None, None, ExtractionConfig(occluded_hit=rule))
        point, name = extractor.refiner.paper(centre, np.array([0.0, 0.0, -0.1]), visible=False)
        np.testing.assert_allclose(point, [0.0, 0.0, expected_z], atol=1e-9)
        assert name == ("last_ray_hit" if rule is OccludedHit.LAST_HIT else "first_exit")
    extractor = ConstraintExtractor(twin, Robot.g1(), None, None, None, ExtractionConfig())
    point, name = extractor.refiner.paper(centre, np.array([0.02, 0.01, -0.15]), visible=True)
    np.testing.assert_allclose(point, [0.02, 0.01, -0.1], atol=1e-9)
    assert name == "nearest_surface"
    # visible, but the depth put the coarse point far in front: the ray's closest approach near that depth
    point, name = extractor.refiner.paper(centre + [3.0, 0.0], np.array([0.0, 0.0, -0.5]), visible=True)
    assert name == "nearest_to_ray"
    assert abs(point[2] + 0.1) < 1e-9 or np.max(np.abs(point[:2])) == pytest.approx(0.1)


def _two_box_twin():
    """Two 20 cm cubes on the optical axis (near one centred at z = 0, far one at z = 0.6) seen from z = −2."""
    import trimesh

    near = trimesh.creation.box((0.2, 0.2, 0.2))
    far = trimesh.creation.box((0.2, 0.2, 0.2))
    far.apply_translation([0.0, 0.0, 0.6])
    mesh = Mesh.from_trimesh(trimesh.util.concatenate([near, far]))
    K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    world_from_camera = np.eye(4)
    world_from_camera[:3, 3] = [0.0, 0.0, -2.0]
    return DigitalTwin(Camera("c", 640, 480, K, world_from_camera), mesh, np.eye(4), (0.8, 0.5, 0.3))


def test_surface_search_takes_the_palm_facing_crossing_and_the_hand_span():
    from genhoi.extraction import HandLift as _HandLift
    from genhoi.perception.visibility import Visibility

    twin = _two_box_twin()
    camera = twin.camera
    extractor = ConstraintExtractor(twin, Robot.g1(), None, None, None, ExtractionConfig())
    metric_depth = np.where(np.isfinite(twin.object_depth), twin.object_depth, 50.0)  # the object seen bare
    left_contact = np.array([-0.05, 0.0, -0.1])  # on the near cube's front face (normal −z), visible
    right_contact = np.array([0.05, 0.0, 0.1])  # on its back face (normal +z), hidden
    left_pixel, right_pixel = camera.project(np.stack([left_contact, right_contact]))
    offset = extractor.config.visible_depth_offset_m
    left = _HandLift(left_pixel, left_contact, Visibility(True, 1.0, 0.0, 100), 1.9 - offset, 1.9 - offset)
    right = _HandLift(right_pixel, right_contact, Visibility(False, 0.0, 1.0, 0), 1.9, 1.9)
    palms = [np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])]  # each pressed against its face's normal
    # the right hand's ray leaves the near cube at z = 0.1 and the far cube at z = 0.7, both facing +z: the
    # span of the palms in the recovered motion settles which
    for span, expected_z in (([0.1, 0.0, 0.2], 0.1), ([0.1, 0.0, 0.8], 0.7)):
        (left_point, left_rule), (right_point, _) = extractor.refiner.search_pair(
            [left, right], palms, np.array(span), metric_depth
        )
        np.testing.assert_allclose(left_point, left_contact, atol=0.005)
        assert left_rule == "surface_search"
        assert right_point[2] == pytest.approx(expected_z, abs=1e-6)
        assert np.linalg.norm(camera.project(right_point[None])[0] - right_pixel) < 1.5
    # one hand alone: the entries (normal −z) cost the palm term, the bare front face also the bare-surface term
    points, costs = extractor.surface_candidates(right_pixel, palms[1], False, 1.9, metric_depth)
    best = points[np.argmin(costs)]
    assert best[2] in (pytest.approx(0.1, abs=1e-6), pytest.approx(0.7, abs=1e-6))
    entries = np.isclose(points[:, 2], -0.1) | np.isclose(points[:, 2], 0.5)
    assert costs[entries].min() > costs.min() + extractor.config.palm_weight * 0.9
    # nothing in front of the cubes there (the image shows the far background): no hidden hand can be there
    background = np.full_like(metric_depth, 50.0)
    _, far_costs = extractor.surface_candidates(right_pixel, palms[1], False, 1.9, background)
    assert far_costs.min() > ((50.0 - 2.7 - 0.02) / extractor.config.depth_sigma_m) ** 2
    # the ray misses: the object point closest to it
    (_, rule), _ = extractor.refiner.search_pair(
        [_HandLift(np.array([10.0, 10.0]), left_contact, left.visibility, 1.9, 1.9), right],
        palms,
        np.array([0.1, 0.0, 0.2]),
        metric_depth,
    )
    assert rule == "nearest_to_ray"


def test_visibility_uses_the_mask_the_depth_and_the_palm_fraction():
    from genhoi.perception.visibility import G1_HAND_RGB

    twin = _two_box_twin()
    camera = twin.camera
    image = np.full((480, 640, 3), 160, np.uint8)
    image[np.isfinite(twin.object_depth)] = (204, 128, 77)  # the object's colour
    hand_colour = np.array(G1_HAND_RGB) * 255
    keypoint = camera.project(np.array([[0.0, 0.0, -0.1]]))[0]
    column, row = (int(round(c)) for c in keypoint)
    image[row - 10 : row + 11, column - 10 : column + 11] = hand_colour  # a hand-coloured patch on the front face
    depth = np.where(np.isfinite(twin.object_depth), twin.object_depth, 50.0)
    patch = np.zeros((480, 640), bool)
    patch[row - 10 : row + 11, column - 10 : column + 11] = True
    extractor = ConstraintExtractor(twin, Robot.g1(), None, None, None, ExtractionConfig())
    touching = depth.copy()
    touching[patch] = 1.9 - 0.05  # the back of a hand pressed on the face
    lift = extractor._lift("left", HandKeypoint(keypoint, 1.0, patch), keypoint, image, touching)
    assert lift.visibility.visible and lift.visibility.confidence > 0.9
    # the same colour 30 cm in front of the object: the robot's body, not a hand touching it
    body = depth.copy()
    body[patch] = 1.6
    lift = extractor._lift("left", HandKeypoint(keypoint, 1.0, patch), keypoint, image, body)
    assert not lift.visibility.visible
    # a 3×4 px sliver of the hand: far below a quarter of the palm's expected area (0.008 m² at 1.9 m)
    sliver = np.zeros((480, 640), bool)
    sliver[row : row + 3, column : column + 4] = True
    config = ExtractionConfig(min_mask_pixels=5, min_mask_window_pixels=5)
    lift = ConstraintExtractor(twin, Robot.g1(), None, None, None, config)._lift(
        "left", HandKeypoint(keypoint, 1.0, sliver), keypoint, image, touching
    )
    assert lift.visibility.pixel_count == 12 and not lift.visibility.visible
    # an empty mask: hidden by default; judged on the keypoint disc on request
    empty = np.zeros((480, 640), bool)
    lift = extractor._lift("left", HandKeypoint(keypoint, 0.3, empty), keypoint, image, touching)
    assert not lift.visibility.visible and lift.visibility.confidence == 0.0
    disc = ConstraintExtractor(
        twin, Robot.g1(), None, None, None, ExtractionConfig(empty_mask=EmptyMaskPolicy.KEYPOINT_DISC)
    )
    assert disc._lift("left", HandKeypoint(keypoint, 0.3, empty), keypoint, image, touching).visibility.visible


def test_contact_frame_constant():
    assert CONTACT_FRAME % TILE_FRAMES == 0


def test_cli_extract_on_a_small_demonstration(tmp_path):
    from genhoi.cli import main
    from genhoi.sim.ground_truth import GroundTruth
    from genhoi.video import Video, write_video

    scenario = build_scenario("box", 30.0, width=320, height=240)
    export_scene(scenario.scene, tmp_path / "scene")
    frames = np.stack([scenario.truth.rgb(i) for i in range(len(scenario.qpos))])
    write_video(tmp_path / "video.mp4", Video(frames, 30.0))
    trajectory = Trajectory(scenario.qpos, 30.0)
    trajectory.save(tmp_path / "motion.npz")
    pose = scenario.scene.object_pose
    in_object = (np.linalg.inv(pose)[:3, :3] @ scenario.contact_points.T).T + np.linalg.inv(pose)[:3, 3]
    GroundTruth(
        trajectory=trajectory,
        object_poses=scenario.truth.object_poses,
        fps=30.0,
        seed=0,
        contact_frame=CONTACT_FRAME,
        contact_time=CONTACT_FRAME / 30.0,
        contact_points_world=scenario.contact_points,
        contact_points_object=in_object,
        contact_normals_object=np.zeros((2, 3)),
        video_file="video.mp4",
    ).save(tmp_path)
    scenario.truth.close()
    code = main(
        [
            "extract",
            "--scene",
            str(tmp_path / "scene"),
            "--video",
            str(tmp_path / "video.mp4"),
            "--motion",
            str(tmp_path / "motion.npz"),
            "--out",
            str(tmp_path / "out"),
            "--truth-quality",
            "fast",
            "--hand-noise-px",
            "2",
        ]
    )
    assert code == 0
    for name in ("constraints.json", "keyframe_composite.png", "contacts.png"):
        assert (tmp_path / "out" / name).is_file()
    constraints = Constraints.load(tmp_path / "out")
    assert abs(constraints.key_frame - CONTACT_FRAME) <= TILE_FRAMES
    twin = DigitalTwin.from_scene_dir(tmp_path / "scene")
    targets = np.stack([hand.target for hand in constraints.hands])
    np.testing.assert_allclose(twin.object_mesh.closest(targets, twin.object_pose).distances, 0.0, atol=1e-6)
    assert np.linalg.norm(targets[1] - scenario.contact_points[1]) < 0.08  # 320×240: 2 cm per pixel
    assert (
        main(
            [
                "extract",
                "--scene",
                str(tmp_path / "scene"),
                "--video",
                str(tmp_path / "video.mp4"),
                "--motion",
                str(tmp_path / "motion.npz"),
                "--out",
                str(tmp_path / "out2"),
                "--hands",
                "onnx",
            ]
        )
        == 2
    )


@pytest.mark.parametrize(
    "name, azimuth",
    [
        ("box", 30.0),
        ("box", 90.0),
        ("box", 150.0),
        ("chair", 30.0),
        ("chair", 90.0),
        ("chair", 150.0),
        ("cylinder", 30.0),
        ("cylinder", 150.0),
        ("table", 30.0),
        ("table", 150.0),
    ],
)
def test_extraction_on_the_offline_demonstrator(tmp_path, name, azimuth):
    """The whole stage on the ``sim`` video source's 5 s demonstration (the robot walks up, grasps, lifts), with
    the motion recovered by the offline GVHMR + GMR emulator."""
    from genhoi.sim.truth import RenderedTruth, TruthQuality
    from genhoi.sim.motion import SimMotionSource
    from genhoi.sim.demonstrator import SimDemonstratorSource
    from genhoi.video import read_video

    scene = Scene.default(name, azimuth_deg=azimuth)
    source = SimDemonstratorSource(scene, seed=0, out_dir=tmp_path)
    source.generate(np.zeros((scene.camera.height, scene.camera.width, 3), np.uint8), "grasp and lift", 5.0)
    ground_truth = source.last_ground_truth
    video = read_video(tmp_path / "video.mp4")  # decoded, as the pipeline sees it
    truth = RenderedTruth.from_ground_truth(scene, ground_truth, quality=TruthQuality.FAST)
    twin = DigitalTwin.from_scene(scene)
    hands = SimHandDetector(truth, twin.camera, seed=1)
    extractor = ConstraintExtractor(
        twin, Robot.g1(), OfflineKeyframeSelector.from_twin(twin, hands), SimDepthEstimator(truth, seed=2), hands
    )
    motion = SimMotionSource(ground_truth, seed=0).recover()
    constraints = extractor.extract(video, motion).constraints
    truth.close()
    assert abs(constraints.video_frame - ground_truth.contact_frame) <= TILE_FRAMES
    for index, hand in enumerate(constraints.hands):
        pixels = ground_truth.hand_pixels[index]
        if pixels >= 60 or pixels <= 5:  # clear cases (the table's hands show as ~30 px slivers)
            assert hand.visible == ground_truth.hand_visible[index], (index, pixels, hand.visibility_confidence)
        error = np.linalg.norm(hand.target - ground_truth.contact_points_world[index])
        assert error < (0.03 if ground_truth.hand_visible[index] else 0.05), (index, hand.rule, error)  # truth
