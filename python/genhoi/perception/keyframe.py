"""Key-frame selection: the earliest frame in which both hands hold the object (paper Sec. III-B, App. B).

Frames are sampled every ``interval_s`` (0.5 s) from the last ``window_s`` (3 s) of the video and tiled,
in temporal order, into one labelled composite image (:func:`make_composite`). A
:class:`KeyframeSelector` backend picks one tile; :class:`KeyframeChoice` maps it back to the video frame
and to the recovered trajectory's frame (30 fps).

Contact early in the video (the paper's window assumes ≥ 3 s before contact; a floor pick-up may touch the
object after 1 s): when the backend picks the *first* tile of a window that does not start the video, the
contact may lie before the window, so (with :attr:`EarlyContact.SEARCH_EARLIER`, the default) the selector
looks at the window of the same length that *ends* at that tile, and again, until the chosen tile is not
the first or the window reaches the video's first frame. :attr:`EarlyContact.LAST_WINDOW` is the paper's
single composite.

Backends (chosen by name with :func:`get_keyframe_selector`):

- ``vlm`` (:class:`VlmKeyframeSelector`): sends the composite to a vision-language model over the
  OpenAI chat-completions protocol (the official ``openai`` SDK, optional extra ``vlm``). Doubao-Seed on
  Volcengine Ark and GPT both serve it; endpoint, model and key come from the constructor or the
  environment (``GENHOI_VLM_BASE_URL``, ``GENHOI_VLM_MODEL``, ``GENHOI_VLM_API_KEY`` or ``OPENAI_API_KEY``).
- ``offline`` (:class:`OfflineKeyframeSelector`): no network and no ground truth: it runs a
  :class:`~genhoi.perception.hands.HandDetector` on every sampled tile and compares the detected hands with the
  object's silhouette projected from the digital twin (the object has not moved before contact).

Tile indices are 0-based, in temporal order, and drawn in each tile's top-left corner.
"""

from __future__ import annotations

import base64
import enum
import os
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib import import_module
from typing import TYPE_CHECKING, Protocol

import cv2
import numpy as np

from ..errors import InvalidInputError, KeyframeSelectionError, ShapeError
from ..registry import Registry
from ..secrets import redact
from ..trajectory import MOTION_FPS
from ..validation import require_positive

if TYPE_CHECKING:  # pragma: no cover
    pass

#: Frame rate of recovered trajectories (:data:`genhoi.trajectory.MOTION_FPS`).
TRAJECTORY_FPS = MOTION_FPS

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


class EarlyContact(str, enum.Enum):
    """What the selector does when the chosen tile is the first of its window (module docstring)."""

    SEARCH_EARLIER = "search_earlier"  #: look at the window ending at that tile, and so on back to frame 0
    LAST_WINDOW = "last_window"  #: the paper: one composite of the last ``window_s``


@dataclass(frozen=True)
class KeyframeSampling:
    """Which frames are candidates.

    Attributes:
        window_s: length of the search window at the end of the video (s); the paper's N = 3.
        interval_s: sampling interval (s); the paper's 0.5.
        early_contact: :class:`EarlyContact` — search earlier windows when the contact precedes the last one.
    """

    window_s: float = 3.0
    interval_s: float = 0.5
    early_contact: EarlyContact = EarlyContact.SEARCH_EARLIER

    def __post_init__(self) -> None:
        if not (np.isfinite(self.window_s) and self.window_s > 0):
            raise InvalidInputError(f"window_s: must be a positive number of seconds, got {self.window_s}")
        if not (np.isfinite(self.interval_s) and self.interval_s > 0):
            raise InvalidInputError(f"interval_s: must be a positive number of seconds, got {self.interval_s}")
        try:
            object.__setattr__(self, "early_contact", EarlyContact(self.early_contact))
        except ValueError:
            raise InvalidInputError(f"early_contact: one of {[e.value for e in EarlyContact]}, got "
                                    f"{self.early_contact!r}") from None  # fmt: skip

    def frame_indices(self, frame_count: int, fps: float) -> np.ndarray:
        """Video frame indices of the tiles, ascending.

        Times ``t_k = max(0, D - window_s) + k · interval_s`` for ``t_k < D`` with ``D = frame_count / fps``
        the video duration; frame ``round(t_k · fps)`` clamped to the last frame, duplicates dropped.
        A 5 s, 30 fps video gives frames 60, 75, …, 135 (2.0 s … 4.5 s).
        """
        if frame_count < 1:
            raise InvalidInputError(f"video: has no frames (frame_count = {frame_count})")
        require_positive("fps", fps)
        duration = frame_count / fps
        start = max(0.0, duration - self.window_s)
        count = int(np.floor((duration - start) / self.interval_s - 1e-9)) + 1
        times = start + self.interval_s * np.arange(count)
        frames = np.clip(np.rint(times * fps).astype(np.int64), 0, frame_count - 1)
        return np.unique(frames)

    def frame_indices_ending_at(self, end_frame: int, frame_count: int, fps: float) -> np.ndarray:
        """Video frame indices of the window of ``window_s`` that **ends** at ``end_frame`` (included): times
        ``t_e − k · interval_s ≥ max(0, t_e − window_s)`` with ``t_e = end_frame / fps`` (plus frame 0 when the
        window reaches the start), ascending, duplicates dropped (the earlier windows of
        :attr:`EarlyContact.SEARCH_EARLIER`)."""
        self.frame_indices(frame_count, fps)  # the same argument checks
        if not 0 <= int(end_frame) < frame_count:
            raise InvalidInputError(f"end_frame: must lie in [0, {frame_count - 1}], got {end_frame}")
        end = int(end_frame) / fps
        start = max(0.0, end - self.window_s)
        count = int(np.floor((end - start) / self.interval_s + 1e-9)) + 1
        times = end - self.interval_s * np.arange(count)[::-1]
        if start == 0.0 and times[0] > 0.0:
            times = np.concatenate([[0.0], times])  # a window reaching the video's start also shows its first frame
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
        cv2.putText(
            tile,
            "key",
            (thickness * 2, tile.shape[0] - thickness * 3),
            cv2.FONT_HERSHEY_SIMPLEX,
            max(0.4, (x1 - x0) / 400),
            color,
            max(1, thickness // 2),
            cv2.LINE_AA,
        )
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
            indexing, e.g. :class:`genhoi.sim.truth.RenderedFrames`).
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
        frame: np.ndarray = np.ascontiguousarray(frames[frame_index], dtype=np.uint8)
        if (tile_height, tile_w) != (height, width):
            frame = cv2.resize(frame, (tile_w, tile_height), interpolation=cv2.INTER_AREA)
        else:
            frame = frame.copy()
        label = str(tile)
        (text_w, text_h), baseline = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
        pad = max(3, text_h // 3)
        cv2.rectangle(frame, (0, 0), (text_w + 2 * pad, text_h + baseline + 2 * pad), (0, 0, 0), -1)
        cv2.putText(
            frame, label, (pad, text_h + pad), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thickness, cv2.LINE_AA
        )
        row, column = divmod(tile, columns)
        x0, y0 = column * tile_w, row * tile_height
        image[y0 : y0 + tile_height, x0 : x0 + tile_w] = frame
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

    def __init__(
        self,
        sampling: KeyframeSampling | None = None,
        tile_width: int | None = 480,
        trajectory_fps: float = TRAJECTORY_FPS,
    ) -> None:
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
        """The key frame of ``video`` (frames ``(N, H, W, 3)`` uint8 RGB, ``fps``); with
        :attr:`EarlyContact.SEARCH_EARLIER`, earlier windows while the first tile is chosen (module docstring).
        The composite of the final choice stays in :attr:`last_composite` for diagnostics."""
        composite = self.composite(video)
        self.last_composite = composite
        tile = self.choose_tile(composite, video)
        if self.sampling.early_contact is EarlyContact.SEARCH_EARLIER:
            frame_count, fps = len(video.frames), float(video.fps)
            while tile == 0 and int(composite.video_frames[0]) > 0:  # the contact may precede this window
                indices = self.sampling.frame_indices_ending_at(int(composite.video_frames[0]), frame_count, fps)
                if len(indices) < 2:
                    break
                composite = make_composite(video.frames, indices, fps, tile_width=self.tile_width)
                self.last_composite = composite
                tile = self.choose_tile(composite, video)
        return KeyframeChoice.from_tile(tile, composite, self.trajectory_fps)

    @abstractmethod
    def choose_tile(self, composite: Composite, video: VideoLike) -> int:
        """The 0-based index of the key tile of ``composite``."""


# --------------------------------------------------------------------------------------------- vlm

_NUMBER_WORDS = {
    "zero": 0,
    "one": 1,
    "two": 2,
    "three": 3,
    "four": 4,
    "five": 5,
    "six": 6,
    "seven": 7,
    "eight": 8,
    "nine": 9,
    "ten": 10,
    "eleven": 11,
    "twelve": 12,
    "thirteen": 13,
    "fourteen": 14,
    "fifteen": 15,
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
                    "the vlm key-frame backend needs the openai SDK: pip install 'genhoi[vlm]'"
                ) from error
            self._client = openai.OpenAI(
                api_key=self._api_key, base_url=self.base_url, timeout=self.timeout_s, max_retries=self.sdk_retries
            )
        return self._client

    def messages(self, composite: Composite) -> list[dict]:
        """The chat messages sent for ``composite`` (one user turn: instruction + base64 PNG)."""
        text = self.instruction.format(count=composite.tile_count, last=composite.tile_count - 1)
        return [
            {
                "role": "user",
                "content": [
                    {"type": "text", "text": text},
                    {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{composite.png_base64()}"}},
                ],
            }
        ]

    def choose_tile(self, composite: Composite, video: VideoLike) -> int:
        openai = import_module("openai")
        client = self._openai_client()
        messages = self.messages(composite)
        self.answers = []
        for _ in range(self.attempts):
            try:
                response = client.chat.completions.create(
                    model=self.model, messages=messages, temperature=self.temperature
                )
            except openai.OpenAIError as error:
                message = f"vlm: request to {self.base_url or 'the OpenAI API'} failed: {error}"
                masked = redact(message, [self._api_key])  # a service may echo the Authorization header
                if masked != message:  # the SDK error holds the key too: not chained
                    raise KeyframeSelectionError(masked) from None
                raise KeyframeSelectionError(message) from error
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


#: the key-frame selectors by name; ``get_keyframe_selector(name, **config)`` builds one
KEYFRAME_SELECTORS: Registry[KeyframeSelector] = Registry(
    "key-frame selector",
    {
        "vlm": "genhoi.perception.keyframe:VlmKeyframeSelector",
        "offline": "genhoi.perception.keyframe_offline:OfflineKeyframeSelector.from_twin",
    },
)
get_keyframe_selector = KEYFRAME_SELECTORS.create


__all__ = [
    "TRAJECTORY_FPS",
    "VLM_INSTRUCTION",
    "KeyframeSampling",
    "EarlyContact",
    "Composite",
    "make_composite",
    "KeyframeChoice",
    "KeyframeSelector",
    "parse_tile_index",
    "VlmKeyframeSelector",
    "KEYFRAME_SELECTORS",
    "get_keyframe_selector",
]
