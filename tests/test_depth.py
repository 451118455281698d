"""Relative depth backends and the digital-twin scale fit."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper

from genhoi.perception.depth import (
    FitMethod,
    OnnxDepthEstimator,
    fit_depth_scale,
    get_depth_estimator,
    network_input_size,
)
from genhoi.errors import DepthFitError, InvalidInputError, UnknownNameError
from genhoi.sim.depth import SimDepthEstimator
from genhoi.sim.truth import FrameTruth, StaticTruth

WEIGHTS = np.array([0.5, -0.25, 1.0], dtype=np.float32)


def tiny_depth_model(path, fixed=None, four_d_output=False):
    """Depth Anything's signature: ``image (1, 3, H, W)`` → ``depth (1, H, W)``; here a 1×1 convolution
    (a fixed linear combination of the normalised channels) + 0.5."""
    height, width = fixed if fixed else ("height", "width")
    weight = helper.make_tensor("w", TensorProto.FLOAT, [1, 3, 1, 1], WEIGHTS.tolist())
    bias = helper.make_tensor("b", TensorProto.FLOAT, [1], [0.5])
    axes = helper.make_tensor("axes", TensorProto.INT64, [1], [1])
    nodes = [helper.make_node("Conv", ["image", "w", "b"], ["conv"])]
    if four_d_output:
        nodes.append(helper.make_node("Identity", ["conv"], ["depth"]))
        output_shape = [1, 1, height, width]
    else:
        nodes.append(helper.make_node("Squeeze", ["conv", "axes"], ["depth"]))
        output_shape = [1, height, width]
    graph = helper.make_graph(
        nodes,
        "tiny_depth_anything",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, height, width])],
        [helper.make_tensor_value_info("depth", TensorProto.FLOAT, output_shape)],
        initializer=[weight, bias, axes],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def expected_value(rgb):
    normalised = (np.asarray(rgb, np.float64) / 255 - [0.485, 0.456, 0.406]) / [0.229, 0.224, 0.225]
    return float(normalised @ WEIGHTS + 0.5)


def test_network_input_size_is_a_multiple_of_14():
    assert network_input_size(480, 640) == (518, 686)
    assert network_input_size(518, 518) == (518, 518)
    for height, width in [(240, 320), (720, 1280), (100, 37), (481, 641)]:
        size = network_input_size(height, width)
        assert all(side % 14 == 0 for side in size) and min(size) >= 518
        assert abs(size[1] / size[0] - width / height) < 0.05 * width / height


@pytest.mark.parametrize("fixed, four_d", [(None, False), ((518, 518), False), (None, True)])
def test_onnx_depth_estimator_runs_a_depth_anything_signature(tmp_path, fixed, four_d):
    estimator = OnnxDepthEstimator(tiny_depth_model(tmp_path / "depth.onnx", fixed, four_d))
    image = np.zeros((60, 80, 3), np.uint8)
    image[:, :40] = (200, 30, 90)
    image[:, 40:] = (10, 250, 40)
    tensor = estimator.preprocess(image)
    assert tensor.dtype == np.float32 and tensor.shape[:2] == (1, 3)
    assert tensor.shape[2:] == (fixed or network_input_size(60, 80))
    np.testing.assert_allclose(
        tensor[0, :, 5, 5], (np.array([200, 30, 90]) / 255 - [0.485, 0.456, 0.406]) / [0.229, 0.224, 0.225], atol=1e-5
    )
    prediction = estimator.predict(image)
    assert prediction.shape == (60, 80) and prediction.dtype == np.float32
    np.testing.assert_allclose(prediction[:, :30], expected_value((200, 30, 90)), atol=1e-4)
    np.testing.assert_allclose(prediction[:, 50:], expected_value((10, 250, 40)), atol=1e-4)
    with pytest.raises(InvalidInputError, match="image"):
        estimator.predict(np.zeros((60, 80), np.uint8))


def test_onnx_depth_estimator_rejects_missing_model(tmp_path):
    with pytest.raises(InvalidInputError, match="model_path"):
        get_depth_estimator("onnx", model_path=tmp_path / "nope.onnx")
    with pytest.raises(UnknownNameError):
        get_depth_estimator("zoe")


def plane_depth(shape=(120, 160), seed=0):
    """A tilted plane with a box-shaped occluder in front of part of it, and background."""
    height, width = shape
    rows, columns = np.mgrid[:height, :width]
    depth = 2.0 + 0.004 * columns + 0.002 * rows
    depth[:10] = np.inf
    return depth


def test_scale_recovery_is_exact_on_noise_free_emulated_depth():
    depth = plane_depth()
    truth = StaticTruth({7: FrameTruth(depth, np.zeros(depth.shape, np.uint8), np.zeros((2, 3)))})
    mask = np.isfinite(depth)
    for seed in range(5):
        estimator = SimDepthEstimator(truth, noise=0.0, edge_blur_px=0.0, seed=seed)
        prediction = estimator.predict(np.zeros(depth.shape + (3,), np.uint8), frame_index=7)
        scale, shift = estimator.last_scale_shift
        assert prediction.dtype == np.float32
        for method in FitMethod:
            fit = fit_depth_scale(prediction, depth, mask, method=method)
            metric = fit.metric_depth(prediction)
            assert np.max(np.abs(metric[mask] - depth[mask])) < 1e-6
            assert fit.residual_depth_median_m < 1e-6 and fit.inlier_fraction == 1.0
            assert fit.scale == pytest.approx(1 / scale, rel=1e-5)


def test_emulator_is_seeded_and_noisy():
    depth = plane_depth()
    truth = StaticTruth(
        {
            0: FrameTruth(depth, np.zeros(depth.shape, np.uint8), np.zeros((2, 3))),
            1: FrameTruth(depth, np.zeros(depth.shape, np.uint8), np.zeros((2, 3))),
        }
    )
    image = np.zeros(depth.shape + (3,), np.uint8)
    first = SimDepthEstimator(truth, noise=0.02, seed=3).predict(image, frame_index=0)
    again = SimDepthEstimator(truth, noise=0.02, seed=3).predict(image, frame_index=0)
    other = SimDepthEstimator(truth, noise=0.02, seed=3).predict(image, frame_index=1)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    estimator = SimDepthEstimator(truth, noise=0.02, edge_blur_px=0.0, seed=4)
    prediction = estimator.predict(image, frame_index=0)
    scale, shift = estimator.last_scale_shift
    inverse = (prediction[10:] - shift) / scale
    ratio = np.log(inverse * depth[10:])
    assert abs(ratio.std() - 0.02) < 0.002 and abs(ratio.mean()) < 0.002
    with pytest.raises(InvalidInputError, match="frame_index"):
        estimator.predict(image)


@pytest.mark.parametrize("method", list(FitMethod))
def test_fit_is_robust_to_occluders_and_noise(method):
    rng = np.random.default_rng(11)
    depth = plane_depth()
    truth = StaticTruth({0: FrameTruth(depth, np.zeros(depth.shape, np.uint8), np.zeros((2, 3)))})
    image = np.zeros(depth.shape + (3,), np.uint8)
    seen = depth.copy()
    seen[40:80, 30:70] = 1.2  # the robot's arm in front of the object in the video
    estimator = SimDepthEstimator(
        StaticTruth({0: FrameTruth(seen, truth.frame(0).segmentation, np.zeros((2, 3)))}),
        noise=0.01,
        seed=int(rng.integers(9)),
    )
    prediction = estimator.predict(image, frame_index=0)
    fit = fit_depth_scale(prediction, depth, np.isfinite(depth), method=method)
    metric = fit.metric_depth(prediction)
    unoccluded = np.isfinite(depth)
    unoccluded[40:80, 30:70] = False
    unoccluded[8:13] = False  # edge blur at the background border
    error = np.abs(metric[unoccluded] - depth[unoccluded])
    assert np.median(error) < 0.02
    assert abs(np.median(metric[unoccluded] / depth[unoccluded]) - 1) < 0.005
    if method is FitMethod.RANSAC:
        assert 0.7 < fit.inlier_fraction < 0.95  # the occluder (~11 % of the pixels) is rejected
    plain = fit_depth_scale(prediction, depth, unoccluded, method=method)
    assert plain.residual_inverse_rms < 0.02


def test_fit_refuses_too_few_or_degenerate_pixels():
    depth = plane_depth()
    prediction = 1 / depth
    mask = np.zeros(depth.shape, bool)
    mask[50:55, 50:55] = True
    with pytest.raises(DepthFitError, match="only 25 object pixels"):
        fit_depth_scale(prediction, depth, mask)
    with pytest.raises(DepthFitError, match="only 0"):
        fit_depth_scale(prediction, np.full(depth.shape, np.inf), np.ones(depth.shape, bool))
    with pytest.raises(DepthFitError, match="constant"):
        fit_depth_scale(np.ones(depth.shape), depth, np.isfinite(depth))
    with pytest.raises(DepthFitError, match="not positive"):
        fit_depth_scale(-prediction, depth, np.isfinite(depth), method=FitMethod.HUBER)


def test_fit_keeps_the_scale_of_an_object_spanning_a_short_depth_range():
    """An object 3.70–3.95 m away (the box seen from the bench's 120° camera) spans ±3 % of inverse depth
    against the network's 1 % per pixel: regressing the twin's inverse depth on the noisy prediction shrinks the
    scale by var(signal) / (var(signal) + var(noise)) ≈ 0.78 and reads a hand 6 cm in front of the object 4 cm
    too far. The fit undoes the dilution: the emulator's own scale comes back."""
    rows, columns = np.mgrid[:60, :80]
    depth = 3.70 + 0.25 * columns / 79.0 + 0.0 * rows
    truth = StaticTruth({0: FrameTruth(depth, np.zeros(depth.shape, np.uint8), np.zeros((2, 3)))})
    estimator = SimDepthEstimator(truth, noise=0.01, edge_blur_px=0.0, seed=5)
    prediction = estimator.predict(np.zeros(depth.shape + (3,), np.uint8), frame_index=0)
    scale, shift = estimator.last_scale_shift  # prediction = scale · (1 / depth) · exp(ε) + shift
    mask = np.ones(depth.shape, bool)
    forward = np.polyfit(prediction[mask], 1.0 / depth[mask], 1)[0]  # the attenuated direction (oracle: numpy)
    assert forward * scale < 0.9
    fit = fit_depth_scale(prediction, depth, mask)
    assert fit.scale * scale == pytest.approx(1.0, abs=0.03)
    hand = np.full((1, 1), scale / 3.64 + shift, np.float32)  # a noise-free pixel 6 cm in front of the object
    assert fit.metric_depth(hand)[0, 0] == pytest.approx(3.64, abs=0.01)


def test_fit_deattenuates_only_where_the_pixels_determine_the_slope():
    """Closed form: with x = y + noise the forward slope is r² and the unbiased one 1. Over 10000 pixels with
    σ_noise = 2.5 σ_signal (r² ≈ 0.14, the box seen from 120°) the reverse slope is known to ±2.5 %: the fit's
    scale is 1. Over 256 pixels with σ_noise = 8 σ_signal (r² ≈ 0.015, t ≈ 2: like the chair seen from behind) the
    slope is undetermined and the fit keeps numpy's forward line. Either line passes through the pixels' means."""
    rng = np.random.default_rng(3)
    for side, noise, full in ((100, 0.0025, True), (16, 0.008, False)):
        inverse = 0.25 + 0.001 * rng.standard_normal((side, side))
        prediction = inverse + noise * rng.standard_normal(inverse.shape)
        fit = fit_depth_scale(
            prediction, 1.0 / inverse, np.ones(inverse.shape, bool), inlier_threshold=1.0, min_pixels=200
        )  # every pixel an inlier
        forward, _ = np.polyfit(prediction.ravel(), inverse.ravel(), 1)
        r2 = np.corrcoef(prediction.ravel(), inverse.ravel())[0, 1] ** 2
        if full:
            assert 0.1 < r2 < 0.2
            assert fit.scale == pytest.approx(1.0, abs=0.08)
        else:
            assert r2 * (side * side - 2) / (1 - r2) < 16.0
            assert fit.scale == pytest.approx(forward, rel=1e-9)
        assert fit.scale * prediction.mean() + fit.shift == pytest.approx(inverse.mean(), rel=1e-9)
