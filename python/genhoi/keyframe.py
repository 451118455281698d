"""Key-frame selection: the earliest frame in which both hands hold the object (paper Sec. III-B, App. B).

Frames are sampled every ``interval_s`` (0.5 s) from the last ``window_s`` (3 s) of the video and tiled,
in temporal order, into one labelled composite image (:func:`make_composite`). A
:class:`KeyframeSelector` backend picks one tile; :class:`KeyframeChoice` maps it back to the video frame
and to the recovered trajectory's frame (30 fps).

Backends (chosen by name with :func:`get_keyframe_selector`):

- ``vlm`` (:class:`VlmKeyframeSelector`): sends the composite to a vision-language model over the
  OpenAI chat-completions protocol (the official ``openai`` SDK, optional extra ``vlm``). Doubao-Seed on
  Volcengine Ark and GPT both serve it; endpoint, model and key come from the constructor or the
  environment (``GENHOI_VLM_BASE_URL``, ``GENHOI_VLM_MODEL``, ``GENHOI_VLM_API_KEY`` or ``OPENAI_API_KEY``).
- ``offline`` (:class:`OfflineKeyframeSelector`): no network and no ground truth: it runs a
  :class:`~genhoi.hands.HandDetector` on every sampled tile and compares the detected hands with the
  object's silhouette projected from the digital twin (the object has not moved before contact).

Tile indices are 0-based, in temporal order, and drawn in each tile's top-left corner.
"""

from __future__ import annotations

import base64
import os
import re
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib import import_module
from typing import TYPE_CHECKING, Protocol

import cv2
import numpy as np

from .backends import build_backend
from .errors import InvalidInputError, KeyframeSelectionError, ShapeError

if TYPE_CHECKING:  # pragma: no cover
    from .hands import HandDetector

#: Frame rate of recovered trajectories (GVHMR/GMR work at 30 fps).
TRAJECTORY_FPS = 30.0

#: The paper's instruction (App. B, Fig. AP2) with the tile labelling spelled out.
VLM_INSTRUCTION = (
    "The image is a grid of {count} frames sampled in temporal order from a video of a humanoid robot "
    "approaching and grasping an object. Each frame is labelled with its index (0 to {last}) in its top-left "
    "corner, read left to right, top to bottom. Identify the earliest frame in which both hands of the robot "
    "are fully in contact with the object. Return only the index of that frame, as a single integer."
)


class VideoLike(Protocol):
    """What key-frame selection reads from a video: ``frames (N, H, W, 3)`` uint8 RGB and ``fps``."""

    frames: np.ndarray
    fps: float


@dataclass(frozen=True)
class KeyframeSampling:
    """Which frames are candidates.

    Attributes:
        window_s: length of the search window at the end of the video (s); the paper's N = 3.
        interval_s: sampling interval (s); the paper's 0.5.
    """

    window_s: float = 3.0
    interval_s: float = 0.5

    def __post_init__(self) -> None:
        if not (np.isfinite(self.window_s) and self.window_s > 0):
            raise InvalidInputError(f"window_s: must be a positive number of seconds, got {self.window_s}")
        if not (np.isfinite(self.interval_s) and self.interval_s > 0):
            raise InvalidInputError(f"interval_s: must be a positive number of seconds, got {self.interval_s}")

    def frame_indices(self, frame_count: int, fps: float) -> np.ndarray:
        """Video frame indices of the tiles, ascending.

        Times ``t_k = max(0, D - window_s) + k · interval_s`` for ``t_k < D`` with ``D = frame_count / fps``
        the video duration; frame ``round(t_k · fps)`` clamped to the last frame, duplicates dropped.
        A 5 s, 30 fps video gives frames 60, 75, …, 135 (2.0 s … 4.5 s).
        """
        if frame_count < 1:
            raise InvalidInputError(f"video: has no frames (frame_count = {frame_count})")
        if not (np.isfinite(fps) and fps > 0):
            raise InvalidInputError(f"fps: must be positive, got {fps}")
        duration = frame_count / fps
        start = max(0.0, duration - self.window_s)
        count = int(np.floor((duration - start) / self.interval_s - 1e-9)) + 1
        times = start + self.interval_s * np.arange(count)
        frames = np.clip(np.rint(times * fps).astype(np.int64), 0, frame_count - 1)
        return np.unique(frames)


@dataclass
class Composite:
    """The tiled candidate frames.

    Attributes:
        image: ``(H, W, 3)`` uint8 RGB grid image.
        video_frames: ``(n,)`` video frame index of each tile (tile ``i`` ↔ ``video_frames[i]``).
        tile_boxes: ``(n, 4)`` pixel box ``[x0, y0, x1, y1]`` (exclusive end) of each tile in ``image``.
        fps: the video's frame rate.
    """

    image: np.ndarray
    video_frames: np.ndarray
    tile_boxes: np.ndarray
    fps: float

    @property
    def tile_count(self) -> int:
        return len(self.video_frames)

    def png_base64(self) -> str:
        """The composite as a base64 PNG (RGB)."""
        ok, buffer = cv2.imencode(".png", cv2.cvtColor(self.image, cv2.COLOR_RGB2BGR))
        if not ok:  # pragma: no cover - OpenCV always encodes uint8 RGB
            raise KeyframeSelectionError("composite: PNG encoding failed")
        return base64.b64encode(buffer.tobytes()).decode("ascii")

    def marked(self, tile_index: int, color: tuple[int, int, int] = (255, 40, 40)) -> np.ndarray:
        """A copy of :attr:`image` with a thick frame around ``tile_index`` (the diagnostic image)."""
        image = self.image.copy()
        x0, y0, x1, y1 = (int(v) for v in self.tile_boxes[tile_index])
        thickness = max(3, (x1 - x0) // 60)
        tile = image[y0:y1, x0:x1]  # a view: the frame stays inside the tile
        tile[:thickness], tile[-thickness:], tile[:, :thickness], tile[:, -thickness:] = color, color, color, color
        cv2.putText(tile, "key", (thickness * 2, tile.shape[0] - thickness * 3), cv2.FONT_HERSHEY_SIMPLEX,
                    max(0.4, (x1 - x0) / 400), color, max(1, thickness // 2), cv2.LINE_AA)
        return image


def make_composite(
    frames: np.ndarray,
    video_frames: np.ndarray,
    fps: float,
    *,
    columns: int | None = None,
    tile_width: int | None = 480,
) -> Composite:
    """Tiles ``frames[video_frames]`` row-major into one grid, each tile labelled with its 0-based index.

    Args:
        frames: ``(N, H, W, 3)`` uint8 RGB video frames (an array, or anything with ``shape`` and integer
            indexing, e.g. :class:`genhoi.sim_truth.RenderedFrames`).
        video_frames: ascending indices into ``frames``.
        fps: the video's frame rate (kept in the record).
        columns: tiles per row (default ``ceil(sqrt(n))``); missing tiles in the last row stay black.
        tile_width: each tile is resized to this width (px) keeping the aspect ratio; ``None`` keeps the size.
    """
    if not hasattr(frames, "shape"):
        frames = np.asarray(frames)
    if len(frames.shape) != 4 or frames.shape[-1] != 3:
        raise ShapeError(f"frames: expected (N, H, W, 3) RGB, got {frames.shape}")
    video_frames = np.asarray(video_frames, dtype=np.int64)
    if video_frames.ndim != 1 or len(video_frames) == 0:
        raise ShapeError(f"video_frames: expected a non-empty 1-D index array, got shape {video_frames.shape}")
    if video_frames.min() < 0 or video_frames.max() >= len(frames):
        raise InvalidInputError(f"video_frames: indices must lie in [0, {len(frames) - 1}], got {video_frames}")
    count = len(video_frames)
    columns = int(np.ceil(np.sqrt(count))) if columns is None else int(columns)
    if columns < 1:
        raise InvalidInputError(f"columns: must be ≥ 1, got {columns}")
    rows = int(np.ceil(count / columns))
    height, width = frames.shape[1:3]
    if tile_width is not None:
        tile_height = max(1, int(round(height * tile_width / width)))
        tile_w = int(tile_width)
    else:
        tile_height, tile_w = height, width
    image = np.zeros((rows * tile_height, columns * tile_w, 3), dtype=np.uint8)
    boxes = np.zeros((count, 4), dtype=np.int64)
    scale = max(0.6, tile_w / 320)
    thickness = max(2, int(round(scale * 2)))
    for tile, frame_index in enumerate(video_frames):
        frame = np.ascontiguousarray(frames[frame_index], dtype=np.uint8)
        if (tile_height, tile_w) != (height, width):
            frame = cv2.resize(frame, (tile_w, tile_height), interpolation=cv2.INTER_AREA)
        else:
            frame = frame.copy()
        label = str(tile)
        (text_w, text_h), baseline = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
        pad = max(3, text_h // 3)
        cv2.rectangle(frame, (0, 0), (text_w + 2 * pad, text_h + baseline + 2 * pad), (0, 0, 0), -1)
        cv2.putText(frame, label, (pad, text_h + pad), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255),
                    thickness, cv2.LINE_AA)
        row, column = divmod(tile, columns)
        x0, y0 = column * tile_w, row * tile_height
        image[y0:y0 + tile_height, x0:x0 + tile_w] = frame
        boxes[tile] = (x0, y0, x0 + tile_w, y0 + tile_height)
    return Composite(image=image, video_frames=video_frames, tile_boxes=boxes, fps=float(fps))


@dataclass(frozen=True)
class KeyframeChoice:
    """The chosen key frame ("terminal interaction frame").

    Attributes:
        tile_index: 0-based index of the chosen tile in the composite.
        video_frame: index of that frame in the video.
        trajectory_frame: the matching frame of the recovered trajectory (``round(time_s · 30)``, or the
            trajectory fps given to :meth:`from_tile`).
        time_s: time of the frame in the video (s), ``video_frame / video_fps``.
        tile_video_frames: video frame index of every tile (the candidates).
    """

    tile_index: int
    video_frame: int
    trajectory_frame: int
    time_s: float
    tile_video_frames: tuple[int, ...] = field(default=())

    @classmethod
    def from_tile(
        cls,
        tile_index: int,
        composite: Composite,
        trajectory_fps: float = TRAJECTORY_FPS,
        trajectory_length: int | None = None,
    ) -> KeyframeChoice:
        """Maps a tile of ``composite`` to the video frame and the trajectory frame (clamped to
        ``trajectory_length - 1`` when given)."""
        if not 0 <= tile_index < composite.tile_count:
            raise InvalidInputError(f"tile_index: must lie in [0, {composite.tile_count - 1}], got {tile_index}")
        video_frame = int(composite.video_frames[tile_index])
        time_s = video_frame / composite.fps
        trajectory_frame = int(round(time_s * trajectory_fps))
        if trajectory_length is not None:
            trajectory_frame = min(trajectory_frame, trajectory_length - 1)
        return cls(
            tile_index=int(tile_index),
            video_frame=video_frame,
            trajectory_frame=trajectory_frame,
            time_s=float(time_s),
            tile_video_frames=tuple(int(v) for v in composite.video_frames),
        )


class KeyframeSelector(ABC):
    """Chooses the terminal interaction frame of a video.

    Subclasses implement :meth:`choose_tile`; :meth:`select` builds the composite and maps the tile back.
    """

    def __init__(self, sampling: KeyframeSampling | None = None, tile_width: int | None = 480,
                 trajectory_fps: float = TRAJECTORY_FPS) -> None:
        self.sampling = sampling or KeyframeSampling()
        self.tile_width = tile_width
        self.trajectory_fps = float(trajectory_fps)
        self.last_composite: Composite | None = None

    def composite(self, video: VideoLike) -> Composite:
        """The labelled grid of the candidate frames of ``video``."""
        frames = video.frames
        indices = self.sampling.frame_indices(len(frames), float(video.fps))
        return make_composite(frames, indices, float(video.fps), tile_width=self.tile_width)

    def select(self, video: VideoLike) -> KeyframeChoice:
        """The key frame of ``video`` (frames ``(N, H, W, 3)`` uint8 RGB, ``fps``). The composite used
        stays in :attr:`last_composite` for diagnostics."""
        composite = self.composite(video)
        self.last_composite = composite
        tile = self.choose_tile(composite, video)
        return KeyframeChoice.from_tile(tile, composite, self.trajectory_fps)

    @abstractmethod
    def choose_tile(self, composite: Composite, video: VideoLike) -> int:
        """The 0-based index of the key tile of ``composite``."""


# --------------------------------------------------------------------------------------------- vlm

_NUMBER_WORDS = {
    "zero": 0, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8,
    "nine": 9, "ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13, "fourteen": 14, "fifteen": 15,
}


def parse_tile_index(answer: str, tile_count: int) -> int | None:
    """The tile index in a VLM answer, or ``None`` when the answer names no valid index.

    Accepts a bare integer or an integer inside extra words ("Frame 3.", "The answer is **3**",
    "index: 3 (0-based)"), and English number words ("three"). Reasoning-model ``<think>…</think>``
    blocks are ignored. When several distinct in-range integers appear the answer is ambiguous, except
    that one introduced by "frame"/"index"/"answer" wins; otherwise ``None``. Out-of-range integers
    give ``None``.
    """
    if not isinstance(answer, str):
        return None
    text = re.sub(r"<think>.*?</think>", " ", answer, flags=re.DOTALL | re.IGNORECASE).strip().lower()
    if not text:
        return None
    for word, value in _NUMBER_WORDS.items():
        text = re.sub(rf"\b{word}\b", str(value), text)
    introduced = re.findall(r"(?:frame|index|answer|tile)\D{0,12}?(-?\d+)", text)
    if introduced:
        value = int(introduced[0])
        return value if 0 <= value < tile_count else None
    numbers = [int(n) for n in re.findall(r"(?<![\d.])-?\d+(?![\d.]*\d)", text)]
    numbers = list(dict.fromkeys(numbers))
    if len(numbers) != 1:
        return None
    return numbers[0] if 0 <= numbers[0] < tile_count else None


class VlmKeyframeSelector(KeyframeSelector):
    """Asks a vision-language model over the OpenAI chat-completions protocol (the paper uses Doubao-Seed-2.0).

    Args:
        model: model or endpoint id (default env ``GENHOI_VLM_MODEL``; required).
        base_url: API root, e.g. ``https://ark.cn-beijing.volces.com/api/v3`` for Volcengine Ark
            (default env ``GENHOI_VLM_BASE_URL``, else the OpenAI default).
        api_key: default env ``GENHOI_VLM_API_KEY``, else ``OPENAI_API_KEY``.
        attempts: how many times to ask when the answer is unusable (no index, out of range, ambiguous).
        timeout_s: per-request timeout (s); ``sdk_retries``: the SDK's own retries on transport errors.
        instruction: prompt template with ``{count}`` and ``{last}`` placeholders.
    """

    def __init__(
        self,
        model: str | None = None,
        base_url: str | None = None,
        api_key: str | None = None,
        *,
        attempts: int = 3,
        timeout_s: float = 60.0,
        sdk_retries: int = 2,
        temperature: float = 0.0,
        instruction: str = VLM_INSTRUCTION,
        sampling: KeyframeSampling | None = None,
        tile_width: int | None = 480,
        trajectory_fps: float = TRAJECTORY_FPS,
    ) -> None:
        super().__init__(sampling, tile_width, trajectory_fps)
        self.model = model or os.environ.get("GENHOI_VLM_MODEL")
        if not self.model:
            raise InvalidInputError(
                "model: no VLM model configured; pass model= or set GENHOI_VLM_MODEL (a GPT model name, or a "
                "Doubao-Seed endpoint/model id on Volcengine Ark)"
            )
        self.base_url = base_url or os.environ.get("GENHOI_VLM_BASE_URL") or None
        self._api_key = api_key or os.environ.get("GENHOI_VLM_API_KEY") or os.environ.get("OPENAI_API_KEY")
        if not self._api_key:
            raise InvalidInputError("api_key: no VLM API key; set GENHOI_VLM_API_KEY (or OPENAI_API_KEY)")
        if attempts < 1:
            raise InvalidInputError(f"attempts: must be ≥ 1, got {attempts}")
        self.attempts = int(attempts)
        self.timeout_s = float(timeout_s)
        self.sdk_retries = int(sdk_retries)
        self.temperature = float(temperature)
        self.instruction = instruction
        self.answers: list[str] = []
        self._client = None

    def _openai_client(self):
        if self._client is None:
            try:
                openai = import_module("openai")
            except ImportError as error:  # pragma: no cover - depends on the install
                raise KeyframeSelectionError(
                    "the vlm key-frame backend needs the openai SDK: pip install 'genhoi[vlm]'") from error
            self._client = openai.OpenAI(api_key=self._api_key, base_url=self.base_url, timeout=self.timeout_s,
                                         max_retries=self.sdk_retries)
        return self._client

    def messages(self, composite: Composite) -> list[dict]:
        """The chat messages sent for ``composite`` (one user turn: instruction + base64 PNG)."""
        text = self.instruction.format(count=composite.tile_count, last=composite.tile_count - 1)
        return [{
            "role": "user",
            "content": [
                {"type": "text", "text": text},
                {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{composite.png_base64()}"}},
            ],
        }]

    def choose_tile(self, composite: Composite, video: VideoLike) -> int:
        openai = import_module("openai")
        client = self._openai_client()
        messages = self.messages(composite)
        self.answers = []
        for _ in range(self.attempts):
            try:
                response = client.chat.completions.create(model=self.model, messages=messages,
                                                          temperature=self.temperature)
            except openai.OpenAIError as error:
                raise KeyframeSelectionError(f"vlm: request to {self.base_url or 'the OpenAI API'} failed: "
                                             f"{error}") from error
            try:
                answer = response.choices[0].message.content or ""
            except (AttributeError, IndexError, TypeError):
                answer = ""
            self.answers.append(answer)
            tile = parse_tile_index(answer, composite.tile_count)
            if tile is not None:
                return tile
        raise KeyframeSelectionError(
            f"vlm: no usable frame index in [0, {composite.tile_count - 1}] after {self.attempts} attempts; "
            f"answers: {self.answers!r}"
        )


# ----------------------------------------------------------------------------------------- offline


class OfflineKeyframeSelector(KeyframeSelector):
    """Key frame from hand detections and the digital twin's object silhouette (no VLM, no ground truth).

    Emulates what the VLM is asked: "the earliest frame in which both hands are fully in contact with the
    object". For each sampled tile it runs ``hand_detector`` and measures, for each hand, the pixel
    distance from the detected hand point to the object's silhouette (``object_mask``: the object rendered
    alone at its known pose through the known camera; valid until contact since the object has not moved).
    Each tile's hand points are the mean of the detections on the tile's frame and its ``tile_neighbours``
    neighbours on each side (averaging detector jitter). A hand *reaches* the object when that distance ≤
    ``reach_px``. The hands *have stopped* at tile k when each hand moves, between tile k and tile k+1, at most
    ``max(still_fraction × its largest step between tiles, still_px)`` — the pause of a grasp after the
    approach, with a floor for the remaining jitter — or k is the last tile. The candidate is the earliest tile
    where both hands reach and have stopped; if none has stopped, the earliest where both reach; if no tile has
    both hands at the object, :class:`~genhoi.errors.KeyframeSelectionError`.

    With ``object_rgb`` (the twin's object colour) the selector also watches the object: a tile shows it
    *moved* when more than ``motion_pixels`` object-coloured pixels (beyond those of the first video frame)
    lie outside the silhouette dilated by ``motion_margin_px`` (and within ``motion_band_px`` of it) — a lifted
    object; the robot occluding it only
    removes object pixels inside the silhouette. The hands hold the object just before it moves, so when a
    tile shows it moved, the chosen tile is the last one where both hands reach before the motion began
    (the 2D reach-and-stop test alone is fooled when the robot approaches along the camera axis). The motion's
    onset is found frame by frame back from the first tile that shows it: the frame after the last one with at
    most ``motion_floor_pixels`` such pixels (a tile sampled just after the lift began, before the motion
    shows ``motion_pixels``, is not the key frame).

    Args:
        object_mask: ``(H, W)`` bool silhouette of the object at the video's resolution.
        hand_detector: any :class:`~genhoi.hands.HandDetector` (``sim`` emulator or ``onnx`` ViTPose).
        reach_px: reach distance (px); default 1 % of the image diagonal, at least 4 px (8 px at 640×480).
        still_fraction, still_px: see above; ``still_px`` defaults to 1.25 % of the image diagonal (10 px at
            640×480).
        tile_neighbours: detections averaged per tile on each side (1: three frames per tile).
        object_rgb: the object's colour (RGB in [0, 1]) to detect when it moves; None: hands only.
        motion_pixels: default 1 % of the silhouette's area, at least 20 pixels (on the demonstrator's videos:
            0–1 such pixels before the lift, 40–450 once the object is 8 cm up).
        motion_floor_pixels: default 0.1 % of the silhouette's area, at least 3 pixels (on the demonstrator's
            videos: at most 6 such pixels before the lift, 0.1 % of that silhouette being 6.5).
    """

    def __init__(
        self,
        object_mask: np.ndarray,
        hand_detector: HandDetector,
        *,
        reach_px: float | None = None,
        still_fraction: float = 0.35,
        still_px: float | None = None,
        tile_neighbours: int = 1,
        object_rgb: tuple[float, float, float] | np.ndarray | None = None,
        motion_margin_px: int = 3,
        motion_band_px: int = 40,
        motion_pixels: int | None = None,
        motion_floor_pixels: int | None = None,
        sampling: KeyframeSampling | None = None,
        tile_width: int | None = 480,
        trajectory_fps: float = TRAJECTORY_FPS,
    ) -> None:
        super().__init__(sampling, tile_width, trajectory_fps)
        mask = np.asarray(object_mask, dtype=bool)
        if mask.ndim != 2:
            raise ShapeError(f"object_mask: expected (H, W), got {mask.shape}")
        if not mask.any():
            raise KeyframeSelectionError("object_mask: the object's silhouette is empty (object out of view?)")
        self.object_mask = mask
        self.hand_detector = hand_detector
        diagonal = float(np.hypot(*mask.shape))
        self.reach_px = max(4.0, 0.01 * diagonal) if reach_px is None else float(reach_px)
        self.still_fraction = float(still_fraction)
        self.still_px = 0.0125 * diagonal if still_px is None else float(still_px)
        if tile_neighbours < 0:
            raise InvalidInputError(f"tile_neighbours: must be ≥ 0, got {tile_neighbours}")
        self.tile_neighbours = int(tile_neighbours)
        self.object_rgb = None if object_rgb is None else np.asarray(object_rgb, dtype=float).reshape(-1)[:3]
        margin = 2 * int(motion_margin_px) + 1
        band = 2 * int(motion_band_px) + 1
        near = cv2.dilate(mask.astype(np.uint8), np.ones((band, band), np.uint8)).astype(bool)
        self._outside = near & ~cv2.dilate(mask.astype(np.uint8), np.ones((margin, margin), np.uint8)).astype(bool)
        self.motion_pixels = max(20, int(0.01 * mask.sum())) if motion_pixels is None else int(motion_pixels)
        self.motion_floor_pixels = (max(3, int(0.001 * mask.sum())) if motion_floor_pixels is None
                                    else int(motion_floor_pixels))
        self.moved: np.ndarray | None = None  # (n,) whether each tile shows the object moved
        self.motion_onset: int | None = None  # video frame where the detected motion began
        # distance (px) from every pixel to the silhouette (0 inside it)
        self._distance = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
        self.detector_time_s = 0.0  # seconds spent in hand_detector.detect during the last selection
        self.hand_points: np.ndarray | None = None  # (n, 2, 2) detected [left, right] points per tile
        self.hand_distances: np.ndarray | None = None  # (n, 2) px

    @classmethod
    def from_twin(cls, twin, hand_detector: HandDetector, **config) -> OfflineKeyframeSelector:
        """With the silhouette and colour of a :class:`genhoi.extract.DigitalTwin`'s object."""
        return cls(twin.object_mask, hand_detector, object_rgb=twin.object_rgb, **config)

    def _distance_at(self, point: np.ndarray) -> float:
        height, width = self._distance.shape
        u, v = float(point[0]), float(point[1])
        if not (np.isfinite(u) and np.isfinite(v)):
            return float("inf")
        column, row = int(round(u)), int(round(v))
        outside = max(0.0, -column, column - (width - 1), -row, row - (height - 1))
        column, row = min(max(column, 0), width - 1), min(max(row, 0), height - 1)
        return float(self._distance[row, column]) + float(outside)

    def choose_tile(self, composite: Composite, video: VideoLike) -> int:
        frames = video.frames
        if tuple(frames.shape[1:3]) != self.object_mask.shape:
            raise ShapeError(f"object_mask: shape {self.object_mask.shape} does not match the video frames "
                             f"{frames.shape[1:3]}")
        count = composite.tile_count
        self.detector_time_s = 0.0
        points = np.zeros((count, 2, 2))
        distances = np.zeros((count, 2))
        for tile, frame_index in enumerate(composite.video_frames):
            around = [f for f in range(frame_index - self.tile_neighbours, frame_index + self.tile_neighbours + 1)
                      if 0 <= f < len(frames)]
            for neighbour in around:
                start = time.perf_counter()
                detections = self.hand_detector.detect(frames[neighbour], frame_index=int(neighbour))
                self.detector_time_s += time.perf_counter() - start
                points[tile, 0] += detections.left.point / len(around)
                points[tile, 1] += detections.right.point / len(around)
            for hand_index in range(2):
                distances[tile, hand_index] = self._distance_at(points[tile, hand_index])
        self.hand_points, self.hand_distances = points, distances
        reached = np.all(distances <= self.reach_px, axis=1)
        if not reached.any():
            raise KeyframeSelectionError(
                f"offline: no sampled frame shows both hands within {self.reach_px:.1f} px of the object "
                f"(closest per tile: {np.round(distances.max(axis=1), 1).tolist()} px)"
            )
        steps = np.linalg.norm(np.diff(points, axis=0), axis=2)  # (n-1, 2) px per tile
        largest = steps.max(axis=0) if len(steps) else np.zeros(2)
        candidate = int(np.flatnonzero(reached)[0])
        for tile in np.flatnonzero(reached):
            if tile == count - 1 or np.all(steps[tile] <= np.maximum(self.still_fraction * largest, self.still_px)):
                candidate = int(tile)
                break
        if self.object_rgb is None:
            return candidate
        baseline = self._outside_object_pixels(frames[0])
        self.moved = np.array([self._outside_object_pixels(frames[f]) - baseline > self.motion_pixels
                               for f in composite.video_frames])
        if not self.moved.any():
            return candidate
        first_moved = int(np.argmax(self.moved))
        self.motion_onset = self._motion_onset(frames, int(composite.video_frames[first_moved]), baseline,
                                               int(composite.video_frames[0]))
        before = np.flatnonzero(reached[:first_moved] & (composite.video_frames[:first_moved] < self.motion_onset))
        return int(before[-1]) if len(before) else candidate

    def _motion_onset(self, frames, moved_frame: int, baseline: int, earliest: int) -> int:
        """The first frame of the object's motion that shows at ``moved_frame``: scanning back frame by frame,
        the frame after the last one with at most ``motion_floor_pixels`` object pixels outside the silhouette
        (a tile can fall after the lift began but before the motion shows ``motion_pixels``)."""
        onset = moved_frame
        for frame in range(moved_frame - 1, max(earliest, 0) - 1, -1):
            if self._outside_object_pixels(frames[frame]) - baseline <= self.motion_floor_pixels:
                break
            onset = frame
        return onset

    def _outside_object_pixels(self, frame: np.ndarray) -> int:
        from .visibility import colour_matches

        pixels = np.asarray(frame)[self._outside]
        return int(np.count_nonzero(colour_matches(pixels, self.object_rgb)))


#: name → "module:class" of the backends.
KEYFRAME_SELECTORS: dict[str, str] = {
    "vlm": "genhoi.keyframe:VlmKeyframeSelector",
    "offline": "genhoi.keyframe:OfflineKeyframeSelector",
}


def get_keyframe_selector(name: str, **config) -> KeyframeSelector:
    """The key-frame backend called ``name`` (one of :data:`KEYFRAME_SELECTORS`) built with ``config``."""
    return build_backend(KEYFRAME_SELECTORS, name, "key-frame selector", **config)


__all__ = [
    "TRAJECTORY_FPS",
    "VLM_INSTRUCTION",
    "KeyframeSampling",
    "Composite",
    "make_composite",
    "KeyframeChoice",
    "KeyframeSelector",
    "parse_tile_index",
    "VlmKeyframeSelector",
    "OfflineKeyframeSelector",
    "KEYFRAME_SELECTORS",
    "get_keyframe_selector",
]
