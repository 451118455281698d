"""Video I/O (MP4 write/read round trip through OpenCV) and the video-source registry."""

from __future__ import annotations

import numpy as np
import pytest

from genhoi.errors import FileFormatError, InvalidInputError, ShapeError, UnknownNameError
from genhoi.sources import VideoSource, get_video_source, register_video_source, video_source_names
from genhoi.video import Video, read_video, write_video


def moving_square(frames: int = 20, height: int = 96, width: int = 128) -> np.ndarray:
    video = np.full((frames, height, width, 3), 40, dtype=np.uint8)
    for i in range(frames):
        video[i, 30:60, 5 * i : 5 * i + 30] = (220, 120, 30)  # RGB orange moving right
    return video


def test_round_trip(tmp_path):
    frames = moving_square()
    path = write_video(tmp_path / "clip.mp4", Video(frames, 30.0))
    assert not list(tmp_path.glob(".clip*"))  # atomic: no temporary left
    video = read_video(path)
    assert video.frames.shape == frames.shape and video.frames.dtype == np.uint8
    assert video.fps == pytest.approx(30.0)
    assert video.duration == pytest.approx(20 / 30)
    error = np.abs(video.frames.astype(int) - frames.astype(int))
    assert error.mean() < 3.0  # mp4v is lossy, but close
    # colours stay RGB (not swapped to BGR): the square's centre is orange
    np.testing.assert_allclose(video.frames[10, 45, 65], (220, 120, 30), atol=25)
    assert np.array_equal(video.frame_at(0.5), video.frames[15])
    assert np.array_equal(video.frame_at(99.0), video.frames[-1])


def test_other_frame_rate(tmp_path):
    path = write_video(tmp_path / "slow.mp4", Video(moving_square(8), 24.0))
    assert read_video(path).fps == pytest.approx(24.0)


def test_errors(tmp_path):
    with pytest.raises(ShapeError):
        Video(np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ShapeError):
        Video(np.zeros((2, 4, 4, 3), np.float32))
    with pytest.raises(InvalidInputError):
        Video(np.zeros((2, 4, 4, 3), np.uint8), fps=0.0)
    with pytest.raises(FileFormatError):
        read_video(tmp_path / "missing.mp4")
    (tmp_path / "junk.mp4").write_bytes(b"\x00" * 100)
    with pytest.raises(FileFormatError):
        read_video(tmp_path / "junk.mp4")


class ConstantSource(VideoSource):
    name = "constant"

    def __init__(self, frames: int = 3):
        self.frames = frames

    def generate(self, first_frame, prompt, duration_s=5.0):
        frame = self.check_inputs(first_frame, prompt, duration_s)
        return Video(np.repeat(frame[None], self.frames, axis=0), 30.0)


def test_registry():
    register_video_source("constant", ConstantSource)
    assert {"constant", "seedance", "sim"} <= set(video_source_names())
    source = get_video_source("constant", frames=4)
    video = source.generate(np.zeros((8, 8, 3), np.uint8), "hold still")
    assert video.num_frames == 4
    with pytest.raises(UnknownNameError, match="nope"):
        get_video_source("nope")
