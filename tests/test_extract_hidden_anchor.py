"""The hidden hands' depth anchor (issue 11/15): the recovered robot's depth error is measured only where the
recovered silhouette shows the robot, and a silhouette that mostly misses it gives no anchor."""

from __future__ import annotations

import numpy as np
import pytest

from genhoi.errors import InvalidInputError
from genhoi.extraction import ConstraintExtractor, DigitalTwin, ExtractionConfig
from genhoi.extraction.extractor import robot_depth_error
from genhoi.perception.keyframe_offline import OfflineKeyframeSelector
from genhoi.robot import Robot
from genhoi.scene import Scene
from genhoi.sim.depth import SimDepthEstimator
from genhoi.sim.hands import SimHandDetector


def test_robot_depth_error_is_the_robot_pixels_cluster_not_the_background():
    rng = np.random.default_rng(0)
    robot = 0.2 + rng.normal(0.0, 0.02, 100)  # the pixels that show the robot: its true depth error, 0.2 m
    background = rng.uniform(0.8, 2.2, 300)  # the floor and object seen through a drifted silhouette
    offsets = rng.permutation(np.concatenate([robot, background]))
    shift, fraction = robot_depth_error(offsets, band_m=0.1, max_shift_m=0.5)
    assert shift == pytest.approx(0.2, abs=0.01)
    assert fraction == pytest.approx(0.25, abs=0.01)  # the robot's 100 of 400 pixels
    assert float(np.median(offsets)) > 1.0  # what the median of all offsets would have said
    assert robot_depth_error(background, band_m=0.1, max_shift_m=0.5) == (None, 0.0)
    shift, fraction = robot_depth_error(-0.3 + rng.normal(0.0, 0.01, 50), band_m=0.1, max_shift_m=0.5)
    assert shift == pytest.approx(-0.3, abs=0.01) and fraction == 1.0


def test_hidden_anchor_parameters_are_checked():
    with pytest.raises(InvalidInputError, match="hidden_anchor_min_fraction"):
        ExtractionConfig(hidden_anchor_min_fraction=1.5)
    with pytest.raises(InvalidInputError, match="hidden_anchor_band_m"):
        ExtractionConfig(hidden_anchor_band_m=0.0)


def test_table_contacts_when_the_recovered_robot_drifts_off_its_silhouette(tmp_path):
    """The sim demonstrator's table at 1.75 m (seed 2003, 320×240): both hands under the top are hidden and the
    recovered root is 16 cm short of the true one, so most of the recovered robot's silhouette falls on the
    floor behind the robot (its offsets scatter over 1–2 m; their median gave the anchor +1.44 m and the
    contacts 17 and 33 cm off). Each hand must land within 5 cm of the demonstrator's true contact."""
    from genhoi.sim.demonstrator import SimDemonstratorSource
    from genhoi.sim.motion import SimMotionSource
    from genhoi.sim.truth import RenderedTruth, TruthQuality
    from genhoi.video import read_video

    seed = 2003
    scene = Scene.default("table", distance=1.75, azimuth_deg=30.0, width=320, height=240)
    source = SimDemonstratorSource(scene, seed=seed, out_dir=tmp_path)
    source.generate(np.zeros((scene.camera.height, scene.camera.width, 3), np.uint8), "grasp and lift", 5.0)
    ground_truth = source.last_ground_truth
    video = read_video(tmp_path / "video.mp4")
    truth = RenderedTruth.from_ground_truth(scene, ground_truth, quality=TruthQuality.FAST)
    twin = DigitalTwin.from_scene(scene)
    hands = SimHandDetector(truth, twin.camera, seed=seed + 1)
    extractor = ConstraintExtractor(
        twin,
        Robot.g1(),
        OfflineKeyframeSelector.from_twin(twin, hands),
        SimDepthEstimator(truth, seed=seed + 2),
        hands,
    )
    motion = SimMotionSource(ground_truth, seed=seed).recover()
    constraints = extractor.extract(video, motion).constraints
    truth.close()
    assert not any(hand.visible for hand in constraints.hands)  # the case the anchor serves
    errors = [
        float(np.linalg.norm(hand.target - ground_truth.contact_points_world[index]))
        for index, hand in enumerate(constraints.hands)
    ]
    assert max(errors) <= 0.05, (errors, constraints.notes)
