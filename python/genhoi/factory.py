"""The one place that builds the stage-III-B backends and the extractor from a :class:`~genhoi.config.RunConfig`'s
sections; used by the pipeline (``genhoi run``), ``genhoi extract`` and the bench.

The offline emulators (``sim`` depth and hands) read the demonstrator's truth (a
:class:`~genhoi.sim.truth.FrameTruthSource`); the real backends only the video. Both emulators are seeded with
the run's ``seed``.
"""

from __future__ import annotations

from .config import DepthBackend, HandsBackend, KeyframeBackend, PerceptionConfig
from .extraction.config import ExtractionConfig
from .extraction.extractor import ConstraintExtractor
from .extraction.twin import DigitalTwin
from .perception.depth import DEPTH_ESTIMATORS, DepthEstimator
from .perception.hands import HAND_DETECTORS, HandDetector
from .perception.keyframe import KEYFRAME_SELECTORS, KeyframeSelector
from .robot import Robot
from .sim.truth import FrameTruthSource


def hand_detector(
    perception: PerceptionConfig, twin: DigitalTwin, seed: int, truth: FrameTruthSource | None = None
) -> HandDetector:
    """The configured hand detector (``sim``: from ``truth``, noise ``perception.hand_noise_px``)."""
    if perception.hands is HandsBackend.SIM:
        return HAND_DETECTORS.create(
            "sim", truth=truth, camera=twin.camera, seed=seed, pixel_noise_px=perception.hand_noise_px
        )
    return HAND_DETECTORS.create(perception.hands.value, model_path=perception.hands_model)


def depth_estimator(perception: PerceptionConfig, seed: int, truth: FrameTruthSource | None = None) -> DepthEstimator:
    """The configured depth estimator (``sim``: from ``truth``)."""
    if perception.depth is DepthBackend.SIM:
        return DEPTH_ESTIMATORS.create("sim", truth=truth, seed=seed)
    return DEPTH_ESTIMATORS.create(perception.depth.value, model_path=perception.depth_model)


def keyframe_selector(perception: PerceptionConfig, twin: DigitalTwin, hands: HandDetector) -> KeyframeSelector:
    """The configured key-frame selector (``offline``: on ``hands`` and the twin's silhouette)."""
    if perception.keyframe is KeyframeBackend.OFFLINE:
        return KEYFRAME_SELECTORS.create("offline", twin=twin, hand_detector=hands)
    return KEYFRAME_SELECTORS.create(
        perception.keyframe.value, model=perception.vlm_model, base_url=perception.vlm_base_url
    )


def build_extractor(
    twin: DigitalTwin,
    robot: Robot,
    perception: PerceptionConfig,
    extraction: ExtractionConfig,
    seed: int,
    truth: FrameTruthSource | None = None,
) -> ConstraintExtractor:
    """The stage-III-B extractor with the configured backends. ``truth`` is required when an emulator is
    configured (:attr:`PerceptionConfig.emulated`)."""
    from .errors import InvalidInputError

    if perception.emulated and truth is None:
        raise InvalidInputError("truth: the sim depth/hand emulators need the demonstrator's rendered truth")
    hands = hand_detector(perception, twin, seed, truth)
    depth = depth_estimator(perception, seed, truth)
    selector = keyframe_selector(perception, twin, hands)
    return ConstraintExtractor(twin, robot, selector, depth, hands, extraction)


__all__ = ["hand_detector", "depth_estimator", "keyframe_selector", "build_extractor"]
