"""``seedance``: image-to-video generation with ByteDance Seedance on Volcengine Ark (paper Sec. III-A).

The task flow, through the official SDK (PyPI ``volcengine-ark-runtime``, module
``volcenginesdkarkruntime``; install with ``pip install genhoi[seedance]``):

1. ``client.content_generation.tasks.create(model, content=[text prompt, first frame as a
   base64 PNG data URL with role "first_frame"], duration, ratio, resolution, ...)``
   → ``POST {base_url}/contents/generations/tasks`` → task id;
2. ``client.content_generation.tasks.get(task_id=...)`` → ``GET
   {base_url}/contents/generations/tasks/{id}``, polled every ``poll_interval_s`` until the
   status is ``succeeded`` (or ``failed`` / ``cancelled`` / ``expired``), at most
   ``generation_timeout_s``;
3. the MP4 at ``content.video_url`` is downloaded at once (the URL expires, about 24 h) and
   decoded; frames are resized to the first frame's size unless ``output_size`` says otherwise
   (the camera intrinsics of ``camera.json`` are for that size).

The API key comes from the ``ARK_API_KEY`` environment variable only. Every request has a
timeout (``request_timeout_s``); transient failures (connection errors, timeouts, HTTP 408,
409, 429 and 5xx) are retried up to ``max_retries`` times with exponential backoff
(``backoff_s · 2^k``, capped at ``max_backoff_s``); everything else raises at once. Errors are
typed: :class:`SeedanceConfigError`, :class:`SeedanceRequestError`,
:class:`SeedanceTaskFailedError`, :class:`SeedanceTimeoutError`, :class:`SeedanceProtocolError`.
"""

from __future__ import annotations

import base64
import enum
import logging
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from ..errors import GenhoiError, InvalidInputError
from ..secrets import redact
from ..video import Video, read_video
from .video_source import VideoSource, register_video_source

log = logging.getLogger(__name__)

DEFAULT_BASE_URL = "https://ark.cn-beijing.volces.com/api/v3"
DEFAULT_MODEL = "doubao-seedance-2-0-260128"
API_KEY_ENV = "ARK_API_KEY"

T = TypeVar("T")


# -- errors ----------------------------------------------------------------------------------


class SeedanceError(GenhoiError):
    """Base of the Seedance client's errors."""


class SeedanceConfigError(SeedanceError, InvalidInputError):
    """The client cannot be set up (no API key, SDK not installed, bad setting)."""


class SeedanceRequestError(SeedanceError):
    """An HTTP request failed (non-retryable status, or retries exhausted)."""

    def __init__(self, message: str, status_code: int | None = None):
        super().__init__(message)
        self.status_code = status_code


class SeedanceTaskFailedError(SeedanceError):
    """The generation task ended without a video (``failed``, ``cancelled`` or ``expired``)."""

    def __init__(self, task_id: str, status: str, code: str | None, message: str | None):
        super().__init__(f"Seedance task {task_id} {status}: [{code or 'no code'}] {message or 'no message'}")
        self.task_id, self.status, self.code, self.reason = task_id, status, code, message


class SeedanceTimeoutError(SeedanceError):
    """The task did not finish within ``generation_timeout_s``."""

    def __init__(self, task_id: str, waited_s: float, last_status: str):
        super().__init__(f"Seedance task {task_id} still '{last_status}' after {waited_s:.1f} s")
        self.task_id, self.waited_s, self.last_status = task_id, waited_s, last_status


class SeedanceProtocolError(SeedanceError):
    """The service answered something that is not the documented task record, or an undecodable video."""


# -- config ----------------------------------------------------------------------------------


class OutputSize(enum.Enum):
    """Size of the returned frames."""

    FIRST_FRAME = "first_frame"  #: resized (area / bicubic) to the first frame's width × height
    NATIVE = "native"  #: as generated


TERMINAL_FAILURES = ("failed", "cancelled", "expired")
PENDING = ("queued", "running")


@dataclass(frozen=True)
class SeedanceConfig:
    """Settings of :class:`SeedanceVideoSource`.

    Attributes:
        model: Ark model id (default Seedance 2.0).
        base_url: Ark API root.
        resolution: ``"480p"`` / ``"720p"`` / ``"1080p"`` (model dependent).
        ratio: aspect ratio, ``"adaptive"`` follows the first frame.
        camera_fixed: asks for a fixed camera (``None``: not sent).
        watermark: asks for a watermark.
        seed: generation seed (``None``: service chooses).
        request_timeout_s: per-HTTP-request timeout.
        generation_timeout_s: longest wait for the task to finish.
        poll_interval_s: time between status polls.
        max_retries: retries of a transient failure, per request.
        backoff_s, max_backoff_s: exponential backoff base and cap.
        output_size: resize policy of the returned frames.
        download_dir: if set, the downloaded MP4 is kept there as ``<task id>.mp4``.
    """

    model: str = DEFAULT_MODEL
    base_url: str = DEFAULT_BASE_URL
    resolution: str = "480p"
    ratio: str = "adaptive"
    camera_fixed: bool | None = True
    watermark: bool = False
    seed: int | None = None
    request_timeout_s: float = 60.0
    generation_timeout_s: float = 900.0
    poll_interval_s: float = 5.0
    max_retries: int = 3
    backoff_s: float = 1.0
    max_backoff_s: float = 30.0
    output_size: OutputSize = OutputSize.FIRST_FRAME
    download_dir: Path | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        positive = ("request_timeout_s", "generation_timeout_s", "poll_interval_s", "backoff_s", "max_backoff_s")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise SeedanceConfigError(f"{name}: must be positive, got {value!r}")
        if not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise SeedanceConfigError(f"max_retries: must be a non-negative integer, got {self.max_retries!r}")
        if not self.model or not self.base_url:
            raise SeedanceConfigError("model and base_url must be non-empty")
        if isinstance(self.output_size, str):
            object.__setattr__(self, "output_size", OutputSize(self.output_size))


# -- the client ------------------------------------------------------------------------------


def _sdk():
    try:
        import volcenginesdkarkruntime as ark
        from volcenginesdkarkruntime import _exceptions as ark_errors
    except ImportError as error:  # optional extra
        raise SeedanceConfigError(
            "the Seedance backend needs the Volcengine Ark SDK: pip install 'genhoi[seedance]'"
        ) from error
    return ark, ark_errors


def encode_image_data_url(image: np.ndarray) -> str:
    """``(H, W, 3) uint8`` RGB → ``data:image/png;base64,...``."""
    import cv2

    ok, buffer = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
    if not ok:
        raise InvalidInputError("first_frame: cannot be encoded as PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.tobytes()).decode("ascii")


class SeedanceVideoSource(VideoSource):
    """Image-to-video with Seedance on Volcengine Ark (see the module docstring for the protocol).

    ``sleep`` is injectable so tests need not wait for real backoff/poll delays.
    """

    name = "seedance"

    def __init__(
        self,
        config: SeedanceConfig | None = None,
        *,
        api_key: str | None = None,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.monotonic,
        **overrides,
    ):
        config = config or SeedanceConfig()
        if overrides:
            import dataclasses

            unknown = set(overrides) - {f.name for f in dataclasses.fields(SeedanceConfig)}
            if unknown:
                raise SeedanceConfigError(f"unknown Seedance settings: {', '.join(sorted(unknown))}")
            config = dataclasses.replace(config, **overrides)
        self.config = config
        key = api_key if api_key is not None else os.environ.get(API_KEY_ENV)
        if not key:
            raise SeedanceConfigError(f"no API key: set the {API_KEY_ENV} environment variable")
        ark, self._errors = _sdk()
        import httpx

        self._httpx = httpx
        self._client = ark.Ark(
            base_url=config.base_url,
            api_key=key,
            timeout=httpx.Timeout(config.request_timeout_s),
            max_retries=0,  # retries are ours: bounded, with our backoff, visible in logs
        )
        self._sleep, self._clock = sleep, clock
        self._secret = key  # only to mask it in messages (see genhoi.secrets)

    # -- retries -------------------------------------------------------------------------
    def _transient(self, error: Exception) -> bool:
        errors = self._errors
        if isinstance(error, errors.ArkAPIConnectionError):  # includes ArkAPITimeoutError
            return True
        if isinstance(error, errors.ArkAPIStatusError):
            status = error.status_code
            return status in (408, 409, 429) or status >= 500
        if isinstance(error, (self._httpx.TransportError,)):
            return True
        if isinstance(error, self._httpx.HTTPStatusError):
            status = error.response.status_code
            return status in (408, 409, 429) or status >= 500
        return False

    def _with_retries(self, what: str, call: Callable[[], T]) -> T:
        try:
            return self._retrying(what, call)
        except SeedanceError as error:  # a service may echo the Authorization header: never pass the key on
            masked = redact(str(error), [self._secret])
            if masked != str(error):  # the SDK error it wraps holds the key too: drop it
                error.args = (masked, *error.args[1:])
                error.__cause__, error.__suppress_context__ = None, True
                raise error from None
            raise

    def _retrying(self, what: str, call: Callable[[], T]) -> T:
        attempt = 0
        while True:
            try:
                return call()
            except Exception as error:
                if isinstance(error, SeedanceError):
                    raise
                status = getattr(error, "status_code", None)
                if status is None and isinstance(error, self._httpx.HTTPStatusError):
                    status = error.response.status_code
                if not self._transient(error):
                    if isinstance(error, (self._errors.ArkError, self._httpx.HTTPError)):
                        raise SeedanceRequestError(f"{what}: {error}", status) from error
                    if isinstance(error, (ValueError, TypeError, KeyError, AttributeError)):
                        raise SeedanceProtocolError(f"{what}: malformed answer ({error})") from error
                    raise
                if attempt >= self.config.max_retries:
                    raise SeedanceRequestError(
                        f"{what}: failed after {attempt + 1} attempts ({type(error).__name__}: {error})", status
                    ) from error
                delay = min(self.config.backoff_s * 2.0**attempt, self.config.max_backoff_s)
                retries = self.config.max_retries
                log.warning("%s failed (%s); retry %d/%d in %.2f s", what, redact(str(error), [self._secret]),
                            attempt + 1, retries, delay)  # fmt: skip
                self._sleep(delay)
                attempt += 1

    # -- the flow ------------------------------------------------------------------------
    def create_task(self, first_frame: np.ndarray, prompt: str, duration_s: float) -> str:
        """Submits the generation task; returns its id."""
        config = self.config
        content = [
            {"type": "text", "text": prompt},
            {"type": "image_url", "image_url": {"url": encode_image_data_url(first_frame)}, "role": "first_frame"},
        ]
        arguments = dict(
            model=config.model, content=content, duration=int(round(duration_s)), ratio=config.ratio,
            resolution=config.resolution, watermark=config.watermark,
        )  # fmt: skip
        if config.camera_fixed is not None:
            arguments["camera_fixed"] = config.camera_fixed
        if config.seed is not None:
            arguments["seed"] = int(config.seed)
        if config.extra:
            arguments["extra_body"] = dict(config.extra)
        answer = self._with_retries("create task", lambda: self._client.content_generation.tasks.create(**arguments))
        task_id = getattr(answer, "id", None)
        if not isinstance(task_id, str) or not task_id:
            raise SeedanceProtocolError(f"create task: the answer has no task id ({answer!r})")
        return task_id

    def wait(self, task_id: str) -> str:
        """Polls the task until it succeeds; returns the video URL."""
        start = self._clock()
        status: str | None = "unknown"
        while True:
            task = self._with_retries(
                f"get task {task_id}", lambda: self._client.content_generation.tasks.get(task_id=task_id)
            )
            status = getattr(task, "status", None)
            if not isinstance(status, str):
                raise SeedanceProtocolError(f"task {task_id}: the answer has no status ({task!r})")
            if status == "succeeded":
                content = getattr(task, "content", None)
                url = getattr(content, "video_url", None) if content is not None else None
                if isinstance(content, dict):
                    url = content.get("video_url")
                if not isinstance(url, str) or not url.startswith(("http://", "https://")):
                    raise SeedanceProtocolError(f"task {task_id} succeeded without a video URL ({content!r})")
                return url
            if status in TERMINAL_FAILURES:
                error = getattr(task, "error", None)
                code = getattr(error, "code", None) if error is not None else None
                message = getattr(error, "message", None) if error is not None else None
                if isinstance(error, dict):
                    code, message = error.get("code"), error.get("message")
                raise SeedanceTaskFailedError(task_id, status, code, message)
            if status not in PENDING:
                raise SeedanceProtocolError(f"task {task_id}: unknown status '{status}'")
            waited = self._clock() - start
            if waited + self.config.poll_interval_s > self.config.generation_timeout_s:
                raise SeedanceTimeoutError(task_id, waited, status)
            self._sleep(self.config.poll_interval_s)

    def download(self, url: str, task_id: str) -> Video:
        """Downloads and decodes the generated MP4."""
        httpx = self._httpx

        def fetch() -> bytes:
            response = httpx.get(url, timeout=self.config.request_timeout_s, follow_redirects=True)
            response.raise_for_status()
            return response.content

        data = self._with_retries(f"download video of task {task_id}", fetch)
        if self.config.download_dir is not None:
            target = Path(self.config.download_dir) / f"{task_id}.mp4"
            target.parent.mkdir(parents=True, exist_ok=True)
            from ..io import atomic_write

            atomic_write(target, lambda tmp: Path(tmp).write_bytes(data))
        with tempfile.TemporaryDirectory(prefix="genhoi_seedance_") as folder:
            path = Path(folder) / "video.mp4"
            path.write_bytes(data)
            try:
                return read_video(path)
            except GenhoiError as error:
                raise SeedanceProtocolError(f"task {task_id}: the downloaded file is not a video ({error})") from error

    def generate(self, first_frame: np.ndarray, prompt: str, duration_s: float = 5.0) -> Video:
        frame = self.check_inputs(first_frame, prompt, duration_s)
        task_id = self.create_task(frame, prompt, duration_s)
        log.info("Seedance task %s created", task_id)
        url = self.wait(task_id)
        video = self.download(url, task_id)
        if self.config.output_size is OutputSize.FIRST_FRAME and (video.height, video.width) != frame.shape[:2]:
            video = resize_video(video, frame.shape[1], frame.shape[0])
        return video


def resize_video(video: Video, width: int, height: int) -> Video:
    """Every frame resized to ``width`` × ``height`` (area interpolation when shrinking, bicubic otherwise)."""
    import cv2

    shrink = width * height < video.width * video.height
    interpolation = cv2.INTER_AREA if shrink else cv2.INTER_CUBIC
    frames = np.stack([cv2.resize(frame, (width, height), interpolation=interpolation) for frame in video.frames])
    return Video(frames, video.fps)


register_video_source("seedance", SeedanceVideoSource)

__all__ = [
    "SeedanceVideoSource",
    "SeedanceConfig",
    "OutputSize",
    "SeedanceError",
    "SeedanceConfigError",
    "SeedanceRequestError",
    "SeedanceTaskFailedError",
    "SeedanceTimeoutError",
    "SeedanceProtocolError",
    "encode_image_data_url",
    "resize_video",
    "DEFAULT_MODEL",
    "DEFAULT_BASE_URL",
]
