"""The ``offline`` key-frame selector: the key frame from hand detections and the digital twin's object
silhouette, with no network and no ground truth (:class:`OfflineKeyframeSelector`)."""

from __future__ import annotations

import time

import cv2
import numpy as np

from ..errors import InvalidInputError, KeyframeSelectionError, NoContactInWindowError, ShapeError
from .hands import HandDetector
from .keyframe import TRAJECTORY_FPS, Composite, KeyframeSampling, KeyframeSelector, VideoLike
from .visibility import colour_matches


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
    (the 2D reach-and-stop test alone is fooled when the robot approaches along the camera axis).

    The motion's onset is found frame by frame back from the first tile that shows it, with a finer measure
    than the tile test: the *appeared* pixels, object-coloured in the frame but not in the first video frame
    and changed from it by at least ``appeared_change`` colour levels, farther than ``onset_margin_px`` (1 px)
    from the silhouette and within ``motion_band_px`` of it. The onset is the frame after the last one with at most
    ``motion_floor_pixels`` appeared pixels; the chosen tile precedes it (a tile sampled just after the lift
    began, before the motion shows ``motion_pixels``, is not the key frame).

    Error model of the onset. A lift starts from rest (the hands accelerate the object), so its first frames
    move the object's edge by a fraction of a pixel. A count that ignores the ring of ``motion_margin_px``
    around the silhouette sees the motion only once the edge has left that ring (≈ 3.5 px for the 3 px square
    dilation): on the demonstrator's minimum-jerk lift (0.15–0.20 m over 1 s) ≈ 10 frames (0.33 s, the
    object ≈ 3–4 cm up at 1.5–2 m) after the lift began, so a tile up to 10 frames into the lift passed for
    "before the motion" (box at 120° and 150°, 1.5 m, seed 3: key 4.0 s for a lift from 3.7 s, the refined
    contact 4.1–4.4 cm off; Table IV's chair video: key 4.0 s, contact at 3.33 s). The appeared pixels need
    no such ring: the first frame's own object-coloured pixels outside the silhouette (antialiasing, a
    silhouette off by a pixel) are excluded pixel by pixel, pixels whose colour only drifts across the colour
    test's boundary (video compression, the robot's shading: changes of ≈ 10 levels) by ``appeared_change``,
    and the robot entering the band adds no object-coloured pixels. Only the ring of ``onset_margin_px``
    (1 px) is left out, where the antialiased edge flickers with any sub-pixel shift. The measure rises once
    the edge has moved ≈ 1–2 px along more than ``motion_floor_pixels`` of its length, so the onset found lags
    the true one by the time the edge takes to move that far: ≈ 5–6 frames on the demonstrator's lifts (the
    object ≈ 1 cm up), and the chosen tile shows the object moved by at most ≈ 1–2 px. The criterion is the
    object's displacement at the tile, not the time since the lift began: a tile a few frames into a slow
    start (the object moved a few millimetres) is a valid key frame, while a more sensitive onset — the 1 px
    ring included, or the onset extrapolated back in time — would drop it for a tile before the contact (the
    hold before a lift lasting ≈ 0.35 s, less than a tile's interval). Assumed: a static camera and background
    near the object (the first frame is the reference) and nothing else of the object's colour entering the
    band while the hands hold.

    Args:
        object_mask: ``(H, W)`` bool silhouette of the object at the video's resolution.
        hand_detector: any :class:`~genhoi.perception.hands.HandDetector` (``sim`` emulator or ``onnx`` ViTPose).
        reach_px: reach distance (px); default 1 % of the image diagonal, at least 4 px (8 px at 640×480).
        still_fraction, still_px: see above; ``still_px`` defaults to 1.25 % of the image diagonal (10 px at
            640×480).
        tile_neighbours: detections averaged per tile on each side (1: three frames per tile).
        object_rgb: the object's colour (RGB in [0, 1]) to detect when it moves; None: hands only.
        motion_pixels: default 1 % of the silhouette's area, at least 20 pixels (on the demonstrator's videos:
            0–1 such pixels before the lift, 40–450 once the object is 8 cm up).
        motion_floor_pixels: appeared pixels (see above) still counted as no motion; default 0.1 % of the
            silhouette's area, at least 3 pixels.
        onset_margin_px: appeared pixels are counted farther than this from the silhouette (px, Euclidean).
        appeared_change: the colour change (0–255 levels, largest channel) from the first frame a pixel needs to
            count as appeared (above video-compression noise: pixels near the colour test's boundary flip with
            changes of ≈ 10 levels; an edge pixel the object covers changes by its contrast with the background).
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
        onset_margin_px: float = 1.0,
        appeared_change: int = 16,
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
        if not (np.isfinite(onset_margin_px) and 0 <= onset_margin_px < motion_band_px):
            raise InvalidInputError(
                f"onset_margin_px: must lie in [0, motion_band_px = {motion_band_px}) px, got {onset_margin_px}"
            )
        self.onset_margin_px = float(onset_margin_px)
        if not 0 < appeared_change <= 255:
            raise InvalidInputError(f"appeared_change: must lie in [1, 255] colour levels, got {appeared_change}")
        self.appeared_change = int(appeared_change)
        self.motion_pixels = max(20, int(0.01 * mask.sum())) if motion_pixels is None else int(motion_pixels)
        self.motion_floor_pixels = (
            max(3, int(0.001 * mask.sum())) if motion_floor_pixels is None else int(motion_floor_pixels)
        )
        self.moved: np.ndarray | None = None  # (n,) whether each tile shows the object moved
        self.motion_onset: int | None = None  # video frame where the detected motion began
        # distance (px) from every pixel to the silhouette (0 inside it)
        self._distance = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
        # where the onset's appeared pixels are counted: farther than onset_margin_px from the silhouette
        self._band = near & (self._distance > self.onset_margin_px)
        self.detector_time_s = 0.0  # seconds spent in hand_detector.detect during the last selection
        self.hand_points: np.ndarray | None = None  # (n, 2, 2) detected [left, right] points per tile
        self.hand_distances: np.ndarray | None = None  # (n, 2) px

    @classmethod
    def from_twin(cls, twin, hand_detector: HandDetector, **config) -> OfflineKeyframeSelector:
        """With the silhouette and colour of a :class:`genhoi.extraction.DigitalTwin`'s object."""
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
            raise ShapeError(
                f"object_mask: shape {self.object_mask.shape} does not match the video frames {frames.shape[1:3]}"
            )
        count = composite.tile_count
        self.detector_time_s = 0.0
        points = np.zeros((count, 2, 2))
        distances = np.zeros((count, 2))
        for tile, frame_index in enumerate(composite.video_frames):
            around = [
                f
                for f in range(frame_index - self.tile_neighbours, frame_index + self.tile_neighbours + 1)
                if 0 <= f < len(frames)
            ]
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
            raise NoContactInWindowError(
                f"offline: no sampled frame shows both hands within {self.reach_px:.1f} px of the object "
                f"(closest per tile: {np.round(distances.max(axis=1), 1).tolist()} px)"
            )
        steps = np.linalg.norm(np.diff(points, axis=0), axis=2)  # (n-1, 2) px per tile
        largest = steps.max(axis=0) if len(steps) else np.zeros(2)
        candidate = int(np.flatnonzero(reached)[0])
        for tile in (int(t) for t in np.flatnonzero(reached)):
            if tile == count - 1 or np.all(steps[tile] <= np.maximum(self.still_fraction * largest, self.still_px)):
                candidate = int(tile)
                break
        if self.object_rgb is None:
            return candidate
        baseline = self._outside_object_pixels(frames[0])
        self.moved = np.array(
            [self._outside_object_pixels(frames[f]) - baseline > self.motion_pixels for f in composite.video_frames]
        )
        if not self.moved.any():
            return candidate
        first_moved = int(np.argmax(self.moved))
        self.motion_onset = self._motion_onset(
            frames, int(composite.video_frames[first_moved]), int(composite.video_frames[0])
        )
        before = np.flatnonzero(reached[:first_moved] & (composite.video_frames[:first_moved] < self.motion_onset))
        return int(before[-1]) if len(before) else candidate

    def _motion_onset(self, frames, moved_frame: int, earliest: int) -> int:
        """The first frame of the object's motion that shows at ``moved_frame``: scanning back frame by frame
        (not before ``earliest``), the frame after the last one with at most ``motion_floor_pixels`` appeared
        pixels (:meth:`_appeared_pixels`; a tile can fall after the lift began but before the motion shows
        ``motion_pixels``)."""
        first = np.asarray(frames[0])[self._band]
        reference = (first.astype(np.int16), colour_matches(first, self.object_rgb))
        onset = moved_frame
        for frame in range(moved_frame - 1, max(earliest, 0) - 1, -1):
            if self._appeared_pixels(frames[frame], reference) <= self.motion_floor_pixels:
                break
            onset = frame
        return onset

    def _appeared_pixels(self, frame: np.ndarray, reference: tuple[np.ndarray, np.ndarray]) -> int:
        """How many pixels farther than ``onset_margin_px`` from the silhouette (and within ``motion_band_px``)
        have the object's colour in ``frame`` but not in the first frame and differ from it by at least
        ``appeared_change`` levels (0–255, largest channel): the object's edge moving out of its silhouette.
        ``reference``: the first frame's band pixels ``(K, 3)`` int16 and which of them have
        the object's colour ``(K,)``."""
        pixels = np.asarray(frame)[self._band]
        first, first_coloured = reference
        changed = np.abs(pixels.astype(np.int16) - first).max(axis=1) >= self.appeared_change
        candidates = np.flatnonzero(changed & ~first_coloured)  # the colour test (HSV) only where it can count
        return int(np.count_nonzero(colour_matches(pixels[candidates], self.object_rgb)))

    def _outside_object_pixels(self, frame: np.ndarray) -> int:
        pixels = np.asarray(frame)[self._outside]
        return int(np.count_nonzero(colour_matches(pixels, self.object_rgb)))


__all__ = ["OfflineKeyframeSelector"]
