"""Videos: RGB frames at a frame rate, read and written as MP4 with OpenCV.

Frames are ``(N, H, W, 3) uint8`` **RGB** (OpenCV's BGR is converted at the file boundary).
MP4s are written with OpenCV's ``VideoWriter`` and the ``mp4v`` codec (lossy: a round trip
changes pixel values by a few grey levels, never the frame count, size or fps).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import FileFormatError, InvalidInputError, ShapeError
from .io import atomic_write


@dataclass
class Video:
    """A video.

    Attributes:
        frames: ``(N, H, W, 3) uint8`` RGB, N ≥ 1.
        fps: frames per second.
    """

    frames: np.ndarray
    fps: float = 30.0

    def __post_init__(self) -> None:
        frames = np.asarray(self.frames)
        if frames.ndim != 4 or frames.shape[3] != 3 or frames.shape[0] == 0:
            raise ShapeError(f"frames: expected (N, H, W, 3) with N >= 1, got {frames.shape}")
        if frames.dtype != np.uint8:
            raise ShapeError(f"frames: expected uint8, got {frames.dtype}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InvalidInputError(f"fps: must be positive and finite, got {self.fps}")
        self.frames = frames
        self.fps = float(self.fps)

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def height(self) -> int:
        return int(self.frames.shape[1])

    @property
    def width(self) -> int:
        return int(self.frames.shape[2])

    @property
    def duration(self) -> float:
        """Seconds."""
        return self.num_frames / self.fps

    def frame_at(self, time_s: float) -> np.ndarray:
        """The frame shown at ``time_s`` seconds (clamped to the video)."""
        index = int(np.clip(np.floor(time_s * self.fps + 1e-9), 0, self.num_frames - 1))
        return self.frames[index]


def read_video(path: str | Path) -> Video:
    """Decodes a video file (any format OpenCV's FFmpeg backend reads) into RGB frames."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"video {path}: no such file")
    capture = cv2.VideoCapture(str(path))
    try:
        if not capture.isOpened():
            raise FileFormatError(f"video {path}: cannot open")
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        frames = []
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    finally:
        capture.release()
    if not frames:
        raise FileFormatError(f"video {path}: no decodable frames")
    if not (np.isfinite(fps) and fps > 0):
        raise FileFormatError(f"video {path}: no frame rate in the file")
    return Video(np.stack(frames), fps)


def write_video(path: str | Path, video: Video) -> Path:
    """Writes ``video`` as an MP4 (``mp4v``) atomically (temporary file + rename)."""
    import cv2

    if not isinstance(video, Video):
        raise InvalidInputError(f"video: expected a Video, got {type(video).__name__}")

    def write(tmp: Path) -> None:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*"mp4v"), video.fps, (video.width, video.height))
        if not writer.isOpened():
            raise OSError(f"cannot open a video writer for {tmp}")
        try:
            for frame in video.frames:
                writer.write(cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR))
        finally:
            writer.release()

    return atomic_write(path, write)


__all__ = ["Video", "read_video", "write_video"]
