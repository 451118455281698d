"""Hand keypoint backends: the ViTPose top-down ONNX adapter (tiny graph), DARK decoding, the sim emulator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from genhoi.errors import HandDetectionError, InvalidInputError, UnknownNameError
from genhoi.perception.hands import (
    HAND_OFFSET,
    LEFT_HAND_LABEL,
    OnnxHandDetector,
    dark_refine,
    get_hand_detector,
)
from genhoi.sim.hands import SimHandDetector, project_points
from genhoi.sim.truth import FrameTruth, StaticTruth


def tiny_vitpose(path):
    """ViTPose's signature ``input (1, 3, 256, 192)`` → ``heatmaps (1, 133, 64, 48)``: a 4×4 average pool,
    then a 1×1 convolution: the left-hand keypoints (and the left wrist) see the red channel, the right ones
    the green channel, the rest nothing. Weights/biases undo the ImageNet normalisation so a black pixel
    gives 0 and a saturated one 1."""
    weight = np.zeros((133, 3, 1, 1), np.float32)
    bias = np.zeros(133, np.float32)
    left = [9] + list(range(HAND_OFFSET["left"], HAND_OFFSET["left"] + 21))
    right = [10] + list(range(HAND_OFFSET["right"], HAND_OFFSET["right"] + 21))
    weight[left, 0], bias[left] = 0.229, 0.485
    weight[right, 1], bias[right] = 0.224, 0.456
    nodes = [
        helper.make_node("AveragePool", ["input"], ["pooled"], kernel_shape=[4, 4], strides=[4, 4]),
        helper.make_node("Conv", ["pooled", "w", "b"], ["heatmaps"]),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny_vitpose_wholebody",
        [helper.make_tensor_value_info("input", TensorProto.FLOAT, [1, 3, 256, 192])],
        [helper.make_tensor_value_info("heatmaps", TensorProto.FLOAT, [1, 133, 64, 48])],
        initializer=[
            helper.make_tensor("w", TensorProto.FLOAT, weight.shape, weight.ravel().tolist()),
            helper.make_tensor("b", TensorProto.FLOAT, bias.shape, bias.tolist()),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def blob_image(centres, channels, shape=(480, 640), sigma=9.0):
    image = np.zeros(shape + (3,), np.float64)
    rows, columns = np.mgrid[: shape[0], : shape[1]]
    for (u, v), channel in zip(centres, channels):
        image[..., channel] += np.exp(-((columns - u) ** 2 + (rows - v) ** 2) / (2 * sigma**2))
    return np.clip(np.rint(image * 255), 0, 255).astype(np.uint8)


def test_dark_refine_recovers_sub_pixel_peaks():
    rng = np.random.default_rng(3)
    rows, columns = np.mgrid[:64, :48]
    for _ in range(20):
        centre = rng.uniform([8, 8], [40, 56])
        sigma = rng.uniform(1.5, 3.0)
        heatmap = np.exp(-((columns - centre[0]) ** 2 + (rows - centre[1]) ** 2) / (2 * sigma**2))
        location, peak = dark_refine(heatmap)
        argmax = np.array(np.unravel_index(np.argmax(heatmap), heatmap.shape)[::-1], float)
        assert np.linalg.norm(location - centre) < 0.05
        assert np.linalg.norm(location - centre) <= np.linalg.norm(argmax - centre) + 1e-9
        assert 0.8 < peak <= 1.0


@pytest.mark.parametrize("box", [None, np.array([180.0, 90.0, 420.0, 400.0])])
def test_onnx_hand_detector_decodes_both_hands(tmp_path, box):
    detector = OnnxHandDetector(tiny_vitpose(tmp_path / "vitpose.onnx"))
    assert (detector.input_height, detector.input_width) == (256, 192)
    left, right = np.array([261.3, 250.7]), np.array([340.6, 220.2])
    image = blob_image([left, right], [0, 1])
    detections = detector.detect(image, person_box=box)
    assert np.linalg.norm(detections.left.point - left) < 1.0
    assert np.linalg.norm(detections.right.point - right) < 1.0
    assert detections.left.confidence > 0.6 and detections.right.confidence > 0.6
    for hand, centre in ((detections.left, left), (detections.right, right)):
        assert hand.mask.shape == (480, 640) and hand.mask[int(round(centre[1])), int(round(centre[0]))]
        assert hand.mask_pixels >= np.pi * 6.0**2 * 0.8
    keypoints = detector.keypoints(image, box)
    assert keypoints.shape == (133, 3)
    assert np.all(keypoints[:9, 2] < 1e-6)  # body keypoints see nothing in this graph


def test_onnx_hand_detector_errors(tmp_path):
    path = tiny_vitpose(tmp_path / "vitpose.onnx")
    detector = get_hand_detector("onnx", model_path=path)
    with pytest.raises(HandDetectionError, match="left hand"):
        detector.detect(np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="person_box"):
        detector.detect(blob_image([(100, 100)], [0]), person_box=np.array([10.0, 10.0, 5.0, 50.0]))
    with pytest.raises(InvalidInputError, match="model_path"):
        OnnxHandDetector(tmp_path / "missing.onnx")
    with pytest.raises(UnknownNameError):
        get_hand_detector("mediapipe")


@dataclass
class PinholeCamera:
    K: np.ndarray
    world_from_camera: np.ndarray


def _camera():
    K = np.array([[400.0, 0, 319.5], [0, 400.0, 239.5], [0, 0, 1]])
    world_from_camera = np.eye(4)
    world_from_camera[:3, 3] = [0.0, 0.0, -3.0]
    return PinholeCamera(K, world_from_camera)


def test_sim_hand_detector_projects_with_seeded_noise():
    camera = _camera()
    palms = np.array([[0.2, 0.1, 0.0], [-0.25, 0.05, 0.1]])
    segmentation = np.zeros((480, 640), np.uint8)
    segmentation[240:260, 340:360] = LEFT_HAND_LABEL  # right hand hidden
    truths = {i: FrameTruth(np.ones((480, 640)), segmentation, palms) for i in range(400)}
    detector = SimHandDetector(StaticTruth(truths), camera, pixel_noise_px=4.0, seed=5)
    image = np.zeros((480, 640, 3), np.uint8)
    expected = project_points(camera, palms)
    np.testing.assert_allclose(expected[0], [400 * 0.2 / 3 + 319.5, 400 * 0.1 / 3 + 239.5])
    errors = []
    for i in range(400):
        detections = detector.detect(image, frame_index=i)
        errors.append([detections.left.point - expected[0], detections.right.point - expected[1]])
        assert detections.left.mask_pixels == 400 and detections.right.mask_pixels == 0
        assert detections.left.confidence == 1.0 and detections.right.confidence < 0.5
    errors = np.array(errors)
    assert abs(errors.std() - 4.0) < 0.25 and np.abs(errors.mean(axis=0)).max() < 0.6
    again = SimHandDetector(StaticTruth(truths), camera, pixel_noise_px=4.0, seed=5).detect(image, frame_index=7)
    np.testing.assert_array_equal(again.left.point, expected[0] + errors[7, 0])
    exact = SimHandDetector(StaticTruth(truths), camera, pixel_noise_px=0.0).detect(image, frame_index=0)
    np.testing.assert_allclose(exact.right.point, expected[1])
    with pytest.raises(InvalidInputError, match="frame_index"):
        detector.detect(image)
