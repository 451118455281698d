"""The typed run configuration, its JSON form, the presets, the registries and the backend factory."""

from __future__ import annotations

import json

import numpy as np
import pytest

import genhoi
from genhoi.config import (
    ControllerName,
    DepthBackend,
    HandsBackend,
    KeyframeBackend,
    PerceptionConfig,
    RunConfig,
    SceneConfig,
    TrackingConfig,
    VideoBackend,
)
from genhoi.errors import FileFormatError, InvalidInputError, UnknownNameError
from genhoi.extraction.config import ExtractionConfig, RefinementMode
from genhoi.optimize import RootPath, TerminalParams
from genhoi.presets import PAPER_EXTRACTION, PRESETS, get_preset
from genhoi.registry import Registry
from genhoi.tracking.task import ResolvePolicy


def test_every_field_survives_the_json_round_trip():
    config = RunConfig(
        scene=SceneConfig(
            object_name="chair", object_position=(1.5, 0.1, 0.3), azimuth_deg=60.0, width=320, height=240
        ),
        perception=PerceptionConfig(hand_noise_px=2.5, truth_quality="fast"),
        extraction=ExtractionConfig(
            refinement=RefinementMode.PAPER, span_sigma_m=None, palm_axes=((0, 0, 1.0), (0, 0, -1.0))
        ),
        optimization=TerminalParams(inward_bias=0.03, max_iterations=7),
        tracking=TrackingConfig(controller=ControllerName.POLICY, resolve=ResolvePolicy.OFF, root_noise_m=0.01),
        method="no-smoothing",
        root_path="offset",
        seed=11,
        render_rollout=False,
    )
    record = json.loads(json.dumps(config.to_dict()))  # what report.json holds
    assert record["extraction"]["refinement"] == "paper" and record["optimization"]["inward_bias"] == 0.03
    assert record["tracking"]["controller"] == "policy" and record["tracking"]["resolve"] == "off"
    again = RunConfig.from_dict(record)
    assert again == config
    assert again.extraction.palm_axes == ((0, 0, 1.0), (0, 0, -1.0)) and again.root_path is RootPath.OFFSET


def test_defaults_and_the_offline_preset_agree():
    config = RunConfig()
    assert config == get_preset("offline")
    assert config.video.backend is VideoBackend.SIM and config.perception.keyframe is KeyframeBackend.OFFLINE
    assert config.perception.depth is DepthBackend.SIM and config.perception.hands is HandsBackend.SIM
    assert config.tracking.controller is ControllerName.WHOLE_BODY and config.tracking.resolve is ResolvePolicy.ON
    assert config.optimization is None and config.extraction == ExtractionConfig()  # None: the task's problem
    assert {c.value for c in ControllerName} == {"whole_body", "policy", "assisted"}
    paper = get_preset("paper")
    assert paper.extraction == PAPER_EXTRACTION and paper.root_path is RootPath.OFFSET
    assert paper.optimization == TerminalParams()  # the paper's terminal problem: no balance term
    assert set(PRESETS.names()) >= {"offline", "paper"}


def test_config_sections_are_frozen_and_checked():
    config = RunConfig()
    with pytest.raises(AttributeError):
        config.seed = 3  # type: ignore[misc]
    with pytest.raises(InvalidInputError, match="perception.depth"):
        PerceptionConfig(depth="zoe")
    with pytest.raises(InvalidInputError, match="depth_model"):
        PerceptionConfig(depth="onnx")
    with pytest.raises(InvalidInputError, match="tracking.controller"):
        TrackingConfig(controller="puppet")
    with pytest.raises(FileFormatError, match="format_version"):
        RunConfig.from_dict({"seed": 1})
    with pytest.raises(FileFormatError, match="unknown fields"):
        RunConfig.from_dict({"format_version": 1, "scene": {"colour": "red"}})


def test_load_reads_a_config_or_a_report(tmp_path):
    config = RunConfig(seed=5)
    (tmp_path / "config.json").write_text(json.dumps(config.to_dict()))
    (tmp_path / "report.json").write_text(json.dumps({"success": True, "config": config.to_dict()}))
    assert RunConfig.load(tmp_path / "config.json") == config == RunConfig.load(tmp_path / "report.json")
    with pytest.raises(FileFormatError):
        RunConfig.load(tmp_path / "missing.json")


def test_every_registry_answers_an_unknown_name_with_the_same_error():
    from genhoi.perception.depth import get_depth_estimator
    from genhoi.perception.hands import get_hand_detector
    from genhoi.perception.keyframe import get_keyframe_selector
    from genhoi.sources import get_motion_source, get_video_source
    from genhoi.tracking import get_controller

    for build in (
        get_depth_estimator,
        get_hand_detector,
        get_keyframe_selector,
        get_motion_source,
        get_video_source,
        get_controller,
        get_preset,
    ):
        with pytest.raises(UnknownNameError, match="unknown name 'nope'") as caught:
            build("nope")
        assert isinstance(caught.value, KeyError) and isinstance(caught.value, ValueError)


def test_registry_imports_builtins_on_first_use_and_takes_registrations():
    registry: Registry[object] = Registry("thing", {"path": "pathlib:PurePosixPath", "joined": "os.path:join"})
    assert registry.names() == ("joined", "path") and "path" in registry and "other" not in registry
    assert str(registry.create("path")) == "."
    registry.register("pair", lambda a, b: (a, b))
    assert registry.create("pair", a=1, b=2) == (1, 2) and list(registry) == ["joined", "pair", "path"]


def test_the_factory_seeds_both_emulators_with_the_run_seed():
    """One factory for run, extract and bench: the depth emulator gets the run's seed (``genhoi extract`` used to
    give it ``seed + 1``)."""
    from genhoi.extraction.twin import DigitalTwin
    from genhoi.factory import build_extractor
    from genhoi.perception.keyframe_offline import OfflineKeyframeSelector
    from genhoi.sim.truth import FrameTruth, StaticTruth

    import trimesh

    from genhoi.camera import Camera

    camera = Camera("c", 64, 48, np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]]), np.eye(4))
    box = genhoi.Mesh.from_trimesh(trimesh.creation.box((0.2, 0.2, 0.2)))
    pose = np.eye(4)
    pose[2, 3] = 1.5
    twin = DigitalTwin(camera, box, pose, np.array([0.8, 0.2, 0.2]))
    truth = StaticTruth({0: FrameTruth(np.full((48, 64), 2.0), np.zeros((48, 64), np.uint8), np.zeros((2, 3)) + 1.5)})
    extractor = build_extractor(
        twin, genhoi.Robot.g1(), PerceptionConfig(hand_noise_px=1.5), ExtractionConfig(), 7, truth
    )
    assert extractor.depth_estimator.seed == 7 and extractor.hand_detector.seed == 7
    assert extractor.hand_detector.pixel_noise_px == 1.5
    assert isinstance(extractor.keyframe_selector, OfflineKeyframeSelector)
    with pytest.raises(InvalidInputError, match="truth"):
        build_extractor(twin, genhoi.Robot.g1(), PerceptionConfig(), ExtractionConfig(), 7, None)
