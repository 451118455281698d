"""The configuration of one run: :class:`RunConfig`, frozen and nested by stage, with every backend named by an
enum. ``report.json`` holds all of it (:meth:`RunConfig.to_dict`) and :meth:`RunConfig.from_dict` reads it
back, so ``genhoi run --config report.json`` reproduces a run.

Sections (each a frozen dataclass; config *types* here, named config *values* in :mod:`genhoi.presets`):

=================  ==================================================================================
``scene``          :class:`SceneConfig` — object, its placement, camera azimuth, image size
``video``          :class:`VideoConfig` — video source, length, prompt
``motion``         :class:`MotionConfig` — motion source and its file
``perception``     :class:`PerceptionConfig` — key-frame, depth and hand backends, their model files and
                   the offline emulators' settings
``extraction``     :class:`~genhoi.extraction.config.ExtractionConfig` — lift and refinement
``optimization``   :class:`~genhoi.optimize.TerminalParams` — the terminal problem; ``None`` = the task's
                   (:data:`genhoi.presets.TASK_TERMINAL_PARAMS`, :func:`genhoi.pipeline.terminal_params`)
``tracking``       :class:`TrackingConfig` — controller, online re-solve, root noise
=================  ==================================================================================

plus the run-wide ``method`` (:class:`Method`, the paper's comparison rows), ``root_path``
(:class:`~genhoi.optimize.RootPath` of the tail smoothing), ``seed`` and ``render_rollout``.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import FileFormatError, InvalidInputError
from .extraction.config import ExtractionConfig
from .optimize import RootPath, TerminalParams
from .sim.truth import TruthQuality
from .tracking.task import ResolvePolicy
from .validation import require_non_negative, require_positive

#: ``report.json``'s config layout (1: the nested sections of this module)
CONFIG_FORMAT_VERSION = 1


class Method(str, enum.Enum):
    """What is tracked (paper Table II rows)."""

    RAW = "raw"  #: the recovered trajectory itself (ExoActor-style baseline)
    NO_SMOOTHING = "no-smoothing"  #: terminal correction applied as a step at the key frame
    NO_CONTACT_DETECTION = "no-contact-detection"  #: coarse lifted hand points as targets
    NO_INWARD_BIAS = "no-inward-bias"  #: δ = 0
    FULL = "full"  #: GenHOI


class VideoBackend(str, enum.Enum):
    """Video sources (:data:`genhoi.sources.video_source.VIDEO_SOURCES`)."""

    SIM = "sim"  #: the offline demonstrator (:mod:`genhoi.sim.demonstrator`)
    SEEDANCE = "seedance"  #: Seedance image-to-video on Volcengine Ark


class MotionBackend(str, enum.Enum):
    """Motion sources (:data:`genhoi.sources.motion_source.MOTION_SOURCES`)."""

    SIM = "sim"  #: the monocular-recovery emulator (:mod:`genhoi.sim.motion`)
    GMR = "gmr"  #: a GVHMR + GMR output file


class KeyframeBackend(str, enum.Enum):
    """Key-frame selectors (:data:`genhoi.perception.keyframe.KEYFRAME_SELECTORS`)."""

    OFFLINE = "offline"  #: hand detections against the twin's silhouette
    VLM = "vlm"  #: a vision-language model (OpenAI-compatible chat API)


class DepthBackend(str, enum.Enum):
    """Depth estimators (:data:`genhoi.perception.depth.DEPTH_ESTIMATORS`)."""

    SIM = "sim"  #: the Depth Anything emulator (:mod:`genhoi.sim.depth`)
    ONNX = "onnx"  #: a Depth Anything V2 ONNX export


class HandsBackend(str, enum.Enum):
    """Hand detectors (:data:`genhoi.perception.hands.HAND_DETECTORS`)."""

    SIM = "sim"  #: the ViTPose emulator (:mod:`genhoi.sim.hands`)
    ONNX = "onnx"  #: a ViTPose COCO-WholeBody ONNX export


class ControllerName(str, enum.Enum):
    """Controllers of the tracking stage (:data:`genhoi.tracking.controller.CONTROLLERS`)."""

    WHOLE_BODY = "whole_body"  #: torque-only whole-body control (walk, squat, squeeze, lift)
    POLICY = "policy"  #: the pretrained G1 locomotion policy
    ASSISTED = "assisted"  #: evaluation aid: a pelvis spring carries the robot (not physically honest)


class TaskName(str, enum.Enum):
    """The manipulation task (issue 14): where the object starts and what the demonstrator does."""

    LIFT = "lift"  #: the paper's: the object on its support (a stand for the box), grasp, lift, hold
    FLOOR_PICKUP = "floor-pickup"  #: the object on the ground (no stand): squat, grasp, lift, hold
    CARRY = "carry"  #: floor-pickup, then walk with the object to ``carry_to``, put it down, step back


@dataclass(frozen=True)
class SceneConfig:
    """The digital twin (paper Sec. III-A).

    Attributes:
        object_name: library object (``box``, ``chair``, ``table``, ``cylinder``).
        object_mesh: a user mesh file instead (OBJ/STL/PLY); then ``object_position`` is its centroid.
        object_position: world position of the object centroid (m); default the paper placement.
        distance: object distance along +x (m); overrides the default placement's.
        azimuth_deg: camera azimuth (deg; see :class:`genhoi.camera.CameraSpec`).
        width, height: image size (px) of the first frame and the video.
        task: :class:`TaskName` — ``floor-pickup`` puts the object on the ground.
        object_yaw_deg: the object turned about the world +z axis through its centroid (deg, counter-clockwise
            seen from above; 0 = the library pose).
        carry_to: ``carry``: where the object is put down — ``(X, Y)`` (m, world centroid) or ``(X, Y, YAW)``
            (YAW deg, the object's heading); ``None`` = 1.5 m to the left of its start, turned 90°
            (:class:`genhoi.sim.carry.CarryTarget`).
    """

    object_name: str = "box"
    object_mesh: str | None = None
    object_position: tuple[float, float, float] | None = None
    distance: float | None = None
    azimuth_deg: float = 30.0
    width: int = 640
    height: int = 480
    task: TaskName = TaskName.LIFT
    object_yaw_deg: float = 0.0
    carry_to: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.carry_to is not None:
            values = tuple(float(v) for v in self.carry_to)
            if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
                raise InvalidInputError(f"carry_to: expected X Y [YAW] (finite), got {self.carry_to}")
            object.__setattr__(self, "carry_to", values)
        set_members(self, "", task=TaskName)
        if not math.isfinite(float(self.object_yaw_deg)):
            raise InvalidInputError(f"object_yaw_deg: must be finite, got {self.object_yaw_deg}")
        object.__setattr__(self, "object_yaw_deg", float(self.object_yaw_deg))
        if self.object_position is not None:
            position = tuple(float(v) for v in self.object_position)
            if len(position) != 3:
                raise InvalidInputError(f"object_position: expected X Y Z, got {position}")
            object.__setattr__(self, "object_position", position)
        if self.width < 16 or self.height < 16:
            raise InvalidInputError(f"width/height: must be ≥ 16 px, got {self.width}×{self.height}")


@dataclass(frozen=True)
class VideoConfig:
    """The generated video.

    Attributes:
        backend: :class:`VideoBackend`.
        duration_s: video length (s).
        prompt: override of the object's default video prompt.
    """

    backend: VideoBackend = VideoBackend.SIM
    duration_s: float = 5.0
    prompt: str | None = None

    def __post_init__(self) -> None:
        set_members(self, "video.", backend=VideoBackend)
        require_positive("duration_s", self.duration_s)


@dataclass(frozen=True)
class MotionConfig:
    """The motion recovered from the video.

    Attributes:
        backend: :class:`MotionBackend`.
        motion_file: the GVHMR + GMR output (pickle or CSV) for ``gmr``.
    """

    backend: MotionBackend = MotionBackend.SIM
    motion_file: str | None = None

    def __post_init__(self) -> None:
        set_members(self, "motion.", backend=MotionBackend)
        if self.backend is MotionBackend.GMR and not self.motion_file:
            raise InvalidInputError("motion_file: required for motion='gmr'")


@dataclass(frozen=True)
class PerceptionConfig:
    """The stage-III-B backends (key frame, depth, hands) and their settings.

    Attributes:
        keyframe, depth, hands: the backends (:class:`KeyframeBackend`, :class:`DepthBackend`,
            :class:`HandsBackend`).
        depth_model, hands_model: ONNX files of the ``onnx`` backends.
        vlm_model, vlm_base_url: the ``vlm`` selector's model and endpoint (None: from the environment).
        hand_noise_px: σ of the ``sim`` hand emulator's keypoint noise (px; its error model).
        truth_quality: :class:`TruthQuality` of the ``sim`` emulators' re-rendered truth.
    """

    keyframe: KeyframeBackend = KeyframeBackend.OFFLINE
    depth: DepthBackend = DepthBackend.SIM
    hands: HandsBackend = HandsBackend.SIM
    depth_model: str | None = None
    hands_model: str | None = None
    vlm_model: str | None = None
    vlm_base_url: str | None = None
    hand_noise_px: float = 4.0
    truth_quality: TruthQuality = TruthQuality.FULL

    def __post_init__(self) -> None:
        set_members(
            self,
            "perception.",
            keyframe=KeyframeBackend,
            depth=DepthBackend,
            hands=HandsBackend,
            truth_quality=TruthQuality,
        )
        if self.depth is DepthBackend.ONNX and not self.depth_model:
            raise InvalidInputError("depth_model: the onnx depth backend needs a Depth Anything ONNX file")
        if self.hands is HandsBackend.ONNX and not self.hands_model:
            raise InvalidInputError("hands_model: the onnx hand detector needs a ViTPose COCO-WholeBody ONNX file")
        require_non_negative("hand_noise_px", self.hand_noise_px)

    @property
    def emulated(self) -> bool:
        """Whether a backend reads the demonstrator's truth (the ``sim`` depth or hand emulator)."""
        return self.depth is DepthBackend.SIM or self.hands is HandsBackend.SIM


@dataclass(frozen=True)
class TrackingConfig:
    """Closed-loop execution (paper Sec. III-D).

    Attributes:
        controller: :class:`ControllerName` — ``whole_body`` (default: torque-only walk, handover, stance QP),
            ``policy`` (the locomotion policy alone) or ``assisted`` (evaluation aid: a pelvis spring carries the
            robot; never physically honest).
        resolve: :class:`genhoi.tracking.task.ResolvePolicy` — ``whole_body`` re-solves the terminal state at the
            handover with the measured pelvis pinned (``on``, default) or not.
        root_noise_m: σ of the ``assisted`` controller's root-tracking noise (m), 0 = exact.
    """

    controller: ControllerName = ControllerName.WHOLE_BODY
    resolve: ResolvePolicy = ResolvePolicy.ON
    root_noise_m: float = 0.0

    def __post_init__(self) -> None:
        set_members(self, "tracking.", controller=ControllerName, resolve=ResolvePolicy)
        require_non_negative("root_noise_m", self.root_noise_m)


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines one run (stored in ``report.json``; see the module docstring).

    Attributes:
        scene, video, motion, perception, extraction, optimization, tracking: the stages' sections;
            ``optimization`` ``None`` (default) = the terminal problem of ``scene.task``
            (:data:`genhoi.presets.TASK_TERMINAL_PARAMS`; ``report.json`` records the params the run resolved).
        method: :class:`Method`.
        root_path: :class:`~genhoi.optimize.RootPath` of the tail smoothing — ``similarity`` (default: the raw
            walk re-scaled to end at the optimum) or ``offset`` (the paper's blend).
        seed: seed of every random draw of the run.
        render_rollout: also write ``rollout.mp4``.
    """

    scene: SceneConfig = field(default_factory=SceneConfig)
    video: VideoConfig = field(default_factory=VideoConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    extraction: ExtractionConfig = field(default_factory=ExtractionConfig)
    optimization: TerminalParams | None = None
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    method: Method = Method.FULL
    root_path: RootPath = RootPath.SIMILARITY
    seed: int = 0
    render_rollout: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", Method(self.method))
        set_members(self, "", root_path=RootPath)
        simulated = self.video.backend is VideoBackend.SIM
        for stage in ("depth", "hands"):
            if getattr(self.perception, stage).value == "sim" and not simulated:
                raise InvalidInputError(
                    f"{stage}: the 'sim' emulator reads the simulated demonstrator's frames; with video="
                    f"'{self.video.backend.value}' use '{stage}=onnx' and give --{stage}-model"
                )
        if self.motion.backend is MotionBackend.SIM and not simulated:
            raise InvalidInputError(
                "motion: the 'sim' emulator needs the 'sim' video source; use 'gmr' with --motion-file"
            )

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with some fields (whole sections) changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The whole configuration as plain JSON types (enums by value), sections nested."""
        return {"format_version": CONFIG_FORMAT_VERSION, **_to_plain(self)}

    @classmethod
    def from_dict(cls, record: dict) -> RunConfig:
        """Reads :meth:`to_dict`'s record (missing fields take their defaults); :class:`FileFormatError` for a
        record of another layout."""
        if not isinstance(record, dict):
            raise FileFormatError(f"config: expected a JSON object, got {type(record).__name__}")
        record = dict(record)
        version = record.pop("format_version", None)
        if version != CONFIG_FORMAT_VERSION:
            raise FileFormatError(
                f"config: format_version {version!r} is not {CONFIG_FORMAT_VERSION} (a config "
                "written by another genhoi version)"
            )
        try:
            return _from_plain(cls, record)
        except (TypeError, KeyError) as error:
            raise FileFormatError(f"config: not a genhoi run config ({error})") from error

    @classmethod
    def load(cls, path: str | Path) -> RunConfig:
        """From a JSON file holding a config, or a run's ``report.json`` (its ``config``)."""
        path = Path(path)
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise FileFormatError(f"config: cannot read {path} as JSON ({error})") from error
        if isinstance(record, dict) and isinstance(record.get("config"), dict):
            record = record["config"]
        return cls.from_dict(record)


def as_member(kind: type[enum.Enum], value: Any, name: str) -> Any:
    """``kind(value)``, or :class:`InvalidInputError` naming ``name`` and the allowed values."""
    try:
        return kind(value)
    except ValueError:
        raise InvalidInputError(f"{name}: one of {[m.value for m in kind]}, got {value!r}") from None


def set_members(owner: object, prefix: str, **kinds: type[enum.Enum]) -> None:
    """Sets each field ``name=kind`` of the frozen dataclass ``owner`` (in ``__post_init__``) to
    :func:`as_member` of its value, an error naming ``prefix + name``."""
    for name, kind in kinds.items():
        object.__setattr__(owner, name, as_member(kind, getattr(owner, name), prefix + name))


def _to_plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, (tuple, list)):
        return [_to_plain(v) for v in value]
    return value


def _from_plain(cls: type, record: dict) -> Any:
    """``cls(**record)`` with nested dataclasses, enums and tuples rebuilt from their field types."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = set(record) - known
    if unknown:
        raise KeyError(f"unknown fields {sorted(unknown)} of {cls.__name__}")
    return cls(**{name: _coerce(hints[name], value) for name, value in record.items()})


def _coerce(hint: Any, value: Any) -> Any:
    if value is None:
        return None
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        return _coerce(options[0], value) if len(options) == 1 else value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, dict):
        return _from_plain(hint, value)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return hint(value)
    if origin is tuple and isinstance(value, list):
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v) for v in value)
        return tuple(_coerce(a, v) for a, v in zip(args, value)) if args else tuple(value)
    return value


__all__ = [
    "CONFIG_FORMAT_VERSION",
    "as_member",
    "set_members",
    "Method",
    "TaskName",
    "VideoBackend",
    "MotionBackend",
    "KeyframeBackend",
    "DepthBackend",
    "HandsBackend",
    "ControllerName",
    "ResolvePolicy",
    "TruthQuality",
    "SceneConfig",
    "VideoConfig",
    "MotionConfig",
    "PerceptionConfig",
    "TrackingConfig",
    "RunConfig",
]
