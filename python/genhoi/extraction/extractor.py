"""The constraint extractor (:class:`ConstraintExtractor`): one video and its recovered motion → :class:`Extraction`
(see :mod:`genhoi.extraction` for the stages)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import cv2
import numpy as np

from ..errors import DepthFitError, HandDetectionError, ShapeError
from ..perception.depth import DepthEstimator, fit_depth_scale
from ..perception.hands import HandDetections, HandDetector, HandKeypoint, disc_mask
from ..perception.image import pixel_window
from ..perception.keyframe import Composite, KeyframeChoice, KeyframeSelector
from ..perception.visibility import Visibility
from ..preflight import check_video_and_motion
from ..trajectory import Trajectory
from .config import EmptyMaskPolicy, ExtractionConfig, RefinementMode
from .lift import HandLift, hand_colour_visibility, lift_keypoint, fit_keypoint_track, sliver_depth
from .records import HANDS, Constraints, HandConstraint
from .refine import ContactRefiner
from .twin import DigitalTwin


@dataclass
class Extraction:
    """Everything one extraction produced (the constraints plus what the diagnostics draw).

    Attributes:
        constraints: the record written to ``constraints.json``.
        choice: the key-frame choice; ``composite``: the candidate grid it was chosen from.
        key_image: ``(H, W, 3)`` the key frame.
        detections: hand detections on the key frame (masks drawn in ``contacts.png``).
        keypoints: ``(2, 2)`` [left, right] fitted hand points at the key frame (px).
        metric_depth: ``(H, W)`` the key frame's metric depth (m).
        refined: ``(2, 3)`` refined contacts (world) whether or not they were used as targets.
        timings_s: seconds per step; ``"neural"`` sums the backends' (networks', emulators' or the VLM's)
            time, ``"total_excluding_neural"`` is the rest.
    """

    constraints: Constraints
    choice: KeyframeChoice
    composite: Composite
    key_image: np.ndarray
    detections: HandDetections
    keypoints: np.ndarray
    metric_depth: np.ndarray
    refined: np.ndarray
    timings_s: dict[str, float]


def robot_depth_error(offsets: np.ndarray, band_m: float, max_shift_m: float) -> tuple[float | None, float]:
    """The recovered robot's depth error from ``offsets (n,)`` = metric depth − its rendered depth over its
    silhouette (m): the median of the densest ``2·band_m`` wide cluster of the offsets within ±``max_shift_m``,
    and the fraction of all ``n`` offsets in it (``(None, 0.0)`` when none lies within the bound). Pixels that
    show the robot agree on one value; those where the silhouette falls on the floor or the object behind it do
    not, so neither the median of all offsets nor one around it measures the error when they are many."""
    values = np.asarray(offsets, dtype=float).reshape(-1)
    values = values[np.isfinite(values)]
    plausible = np.sort(values[np.abs(values) <= max_shift_m])
    if len(plausible) == 0:
        return None, 0.0
    ends = np.searchsorted(plausible, plausible + 2.0 * band_m, side="right")
    counts = ends - np.arange(len(plausible))
    best = int(np.argmax(counts))
    cluster = plausible[best : ends[best]]
    return float(np.median(cluster)), float(counts[best]) / len(values)


class ConstraintExtractor:
    """Runs the extraction for one video (see the module docstring).

    Args:
        twin: the digital twin (camera, object mesh, pose, colours).
        robot: the robot model (hand contact frames for ``R*``).
        keyframe_selector, depth_estimator, hand_detector: the stage backends.
        config: :class:`ExtractionConfig`.
        person_box: ``[x0, y0, x1, y1]`` box around the robot for a top-down hand detector (None: whole frame).
    """

    def __init__(
        self,
        twin: DigitalTwin,
        robot,
        keyframe_selector: KeyframeSelector,
        depth_estimator: DepthEstimator,
        hand_detector: HandDetector,
        config: ExtractionConfig | None = None,
        person_box: np.ndarray | None = None,
    ) -> None:
        self.twin = twin
        self.robot = robot
        self.keyframe_selector = keyframe_selector
        self.depth_estimator = depth_estimator
        self.hand_detector = hand_detector
        self.config = config or ExtractionConfig()
        self.person_box = person_box

    @property
    def refiner(self) -> ContactRefiner:
        """The mesh refinement of step 6 (:class:`~genhoi.extraction.refine.ContactRefiner`) with this
        extractor's twin and config."""
        return ContactRefiner(self.twin, self.config)

    def surface_candidates(
        self, keypoint: np.ndarray, palm: np.ndarray, visible: bool, measured_depth: float, metric_depth: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One hand's candidate contacts and costs: :meth:`ContactRefiner.surface_candidates`."""
        return self.refiner.surface_candidates(keypoint, palm, visible, measured_depth, metric_depth)

    def extract(self, video, trajectory: Trajectory, *, contact_detection: bool = True) -> Extraction:
        """Constraints from ``video`` (frames ``(N, H, W, 3)`` uint8 RGB, ``fps``) and the motion recovered
        from it (``trajectory``, 30 fps). ``contact_detection=False``: coarse points as targets."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        frames = video.frames  # an array, or lazily decoded/rendered frames with shape and integer indexing
        if len(frames.shape) != 4 or tuple(frames.shape[1:3]) != (camera.height, camera.width):
            raise ShapeError(f"video: frames {frames.shape} do not match the camera's {camera.height}×{camera.width}")
        check_video_and_motion(len(frames), video.fps, trajectory)  # the motion must cover the video
        timings: dict[str, float] = {"neural": 0.0}
        neural = _NeuralClock(timings)

        start = time.perf_counter()
        _ = twin.object_depth  # rendered once here (timed)
        timings["twin_render"] = time.perf_counter() - start

        start = time.perf_counter()
        choice = self.keyframe_selector.select(video)
        composite = self.keyframe_selector.last_composite
        assert composite is not None  # select() sets it
        timings["keyframe"] = time.perf_counter() - start
        # backend time inside the selection: its hand detector's (offline), or all of it (a VLM request)
        timings["neural"] += getattr(self.keyframe_selector, "detector_time_s", timings["keyframe"])
        key = choice.video_frame
        key_image = frames[key]
        trajectory_frame = min(choice.trajectory_frame, len(trajectory.qpos) - 1)

        start = time.perf_counter()
        with neural:
            prediction = self.depth_estimator.predict(key_image, frame_index=key)
        fit_start = time.perf_counter()
        notes: list[str] = []
        depth_fit = self._fit_depth(prediction, trajectory.qpos[trajectory_frame], notes)
        metric_depth = depth_fit.metric_depth(prediction)
        timings["depth_fit"] = time.perf_counter() - fit_start
        timings["depth"] = time.perf_counter() - start

        start = time.perf_counter()
        neighbours = [
            f for f in range(key - config.keypoint_frames, key + config.keypoint_frames + 1) if 0 <= f < len(frames)
        ]
        tracks: dict[int, HandDetections] = {}
        for frame_index in neighbours:
            with neural:
                tracks[frame_index] = self.hand_detector.detect(
                    frames[frame_index], frame_index=frame_index, person_box=self.person_box
                )
        detections = tracks[key]
        keypoints = np.zeros((2, 2))
        for hand_index in range(2):
            points = np.array([tracks[f].left.point if hand_index == 0 else tracks[f].right.point for f in neighbours])
            confidences = np.array(
                [(tracks[f].left if hand_index == 0 else tracks[f].right).confidence for f in neighbours]
            )
            keypoints[hand_index] = fit_keypoint_track(np.array(neighbours), points, confidences, key)
        timings["hands"] = time.perf_counter() - start

        start = time.perf_counter()
        hand_poses = np.asarray(self.robot.hand_poses(trajectory.qpos[trajectory_frame]))
        hand_rotations = hand_poses[:, :3, :3]
        object_from_world = np.linalg.inv(twin.object_pose)
        lifts = [
            self._lift(HANDS[hand_index], hand, keypoints[hand_index], key_image, metric_depth)
            for hand_index, hand in enumerate(detections)
        ]
        if config.refinement is RefinementMode.PAPER:
            refinements = [self.refiner.paper(lift.keypoint, lift.coarse, lift.visibility.visible) for lift in lifts]
        else:
            palms = [hand_rotations[index] @ np.asarray(config.palm_axes[index], dtype=float) for index in range(2)]
            span = hand_poses[1, :3, 3] - hand_poses[0, :3, 3]
            anchors = None
            if not any(lift.visibility.visible for lift in lifts):
                anchors = self._hidden_hand_anchors(
                    trajectory.qpos[trajectory_frame], hand_poses[:, :3, 3], metric_depth, notes
                )
            refinements = self.refiner.search_pair(lifts, palms, span, metric_depth, anchors)
        hands, refined_points = [], np.zeros((2, 3))
        for hand_index, (lift, (refined, refined_rule)) in enumerate(zip(lifts, refinements)):
            target = refined if contact_detection else lift.coarse
            target_in_object = object_from_world[:3, :3] @ target + object_from_world[:3, 3]
            hands.append(
                HandConstraint(
                    coarse=lift.coarse,
                    visible=lift.visibility.visible,
                    visibility_confidence=lift.visibility.confidence,
                    target=target,
                    target_in_object=target_in_object,
                    rotation=hand_rotations[hand_index],
                    keypoint=lift.keypoint,
                    rule=refined_rule if contact_detection else "coarse",
                )
            )
            refined_points[hand_index] = refined
        timings["lift_refine"] = time.perf_counter() - start

        constraints = Constraints(
            key_frame=trajectory_frame,
            key_time_s=choice.time_s,
            video_frame=key,
            left=hands[0],
            right=hands[1],
            object_pose=twin.object_pose,
            depth_fit=depth_fit,
            contact_detection=contact_detection,
            notes=tuple(notes),
        )
        timings["total"] = sum(
            v for k, v in timings.items() if k in ("twin_render", "keyframe", "depth", "hands", "lift_refine")
        )
        timings["total_excluding_neural"] = timings["total"] - timings["neural"]
        return Extraction(
            constraints, choice, composite, key_image, detections, keypoints, metric_depth, refined_points, timings
        )

    def _fit_depth(self, prediction: np.ndarray, robot_qpos: np.ndarray, notes: list[str]):
        """Step 2's scale fit on the object pixels the robot does not hide (:meth:`_depth_fit_mask`). When the
        fit is refused (too few pixels left, or a non-positive scale: a thin object over a short depth range),
        the floor plane (``z = 0``, known to the twin) seen in a ring of
        ``floor_ring_px`` around the object, minus the robot, is fitted with it (noted in ``notes``)."""
        config, twin = self.config, self.twin
        object_depth = twin.object_depth
        fit_mask, robot = self._depth_fit_mask(robot_qpos, notes)
        try:
            return fit_depth_scale(
                prediction, object_depth, fit_mask, method=config.fit_method, min_pixels=config.min_object_pixels
            )
        except DepthFitError as error:
            if config.floor_ring_px is None:
                raise
            reason = f"the object-only fit was refused ({error})"
        size = 2 * int(config.floor_ring_px) + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        object_mask = np.isfinite(object_depth)
        ring = cv2.dilate(object_mask.astype(np.uint8), kernel).astype(bool)
        border = cv2.dilate(object_mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)  # blurred edges
        floor = ring & ~border & np.isfinite(twin.floor_depth)
        if robot is not None:
            floor &= ~robot
        combined = np.where(fit_mask, object_depth, np.where(floor, twin.floor_depth, np.inf))
        notes.append(
            f"depth fit: {reason}; fitted on the {int(np.count_nonzero(fit_mask))} object and "
            f"{int(np.count_nonzero(floor))} floor pixels within {config.floor_ring_px} px of the object"
        )
        return fit_depth_scale(
            prediction, combined, fit_mask | floor, method=config.fit_method, min_pixels=config.min_object_pixels
        )

    def _hidden_hand_anchors(
        self, robot_qpos: np.ndarray, hands: np.ndarray, metric_depth: np.ndarray, notes: list[str]
    ) -> np.ndarray | None:
        """Both hands hidden: ``(2, 3)`` where the recovered motion puts the palms (``hands``, world), moved along
        the optical axis by the recovered robot's depth error — the median of the key frame's metric depth minus
        the robot's rendered depth (recovered pose) over the robot's silhouette — so the surface search can
        settle the contacts' depth along faces seen edge-on (None without a robot silhouette or a sigma)."""
        config, twin = self.config, self.twin
        if config.hidden_anchor_sigma_m is None or twin.robot_silhouette is None:
            return None
        rendered = twin.robot_silhouette.depth(robot_qpos)
        core = cv2.erode(np.isfinite(rendered).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        core &= np.isfinite(metric_depth)
        if np.count_nonzero(core) < config.min_object_pixels:
            return None
        offsets = metric_depth[core] - rendered[core]
        shift, fraction = robot_depth_error(offsets, config.hidden_anchor_band_m, config.hidden_anchor_max_shift_m)
        if shift is None or fraction < config.hidden_anchor_min_fraction:
            notes.append(
                f"both hands hidden: no depth anchor (only {100 * fraction:.0f} % of the recovered robot's "
                f"silhouette agrees on one depth error within ±{config.hidden_anchor_max_shift_m:g} m: the recovered "
                "pose does not cover the robot in the image)"
            )
            return None
        axis = twin.camera.world_from_camera[:3, 2]
        notes.append(
            f"both hands hidden: surface search with the palms' facing and the recovered hands' positions, "
            f"moved {shift:+.3f} m along the optical axis (the recovered robot's depth error, agreed by "
            f"{100 * fraction:.0f} % of its silhouette)"
        )
        return np.asarray(hands, dtype=float) + shift * axis

    def _depth_fit_mask(self, robot_qpos: np.ndarray, notes: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
        """The object pixels the depth scale is fitted on: ``(H, W)`` bool, the twin's object silhouette minus the
        robot's (rendered at the recovered key-frame pose ``robot_qpos``, dilated by ``robot_margin_px``), and
        that robot mask (None when it is not rendered)."""
        config, twin = self.config, self.twin
        object_mask = np.isfinite(twin.object_depth)
        if config.robot_margin_px is None or twin.robot_silhouette is None:
            return object_mask, None
        robot = twin.robot_silhouette.mask(robot_qpos, config.robot_margin_px)
        kept = object_mask & ~robot
        excluded = int(np.count_nonzero(object_mask & robot))
        if excluded:
            notes.append(
                f"depth fit: {excluded} object pixels under the robot's silhouette (+{config.robot_margin_px} "
                "px, recovered pose) left out"
            )
        return kept, robot

    def _lift(
        self, name: str, hand: HandKeypoint, keypoint: np.ndarray, image: np.ndarray, metric_depth: np.ndarray
    ) -> HandLift:
        """Steps 4–5 for one hand: visibility, coarse point, the depths the refinement uses."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        if hand.mask.shape != image.shape[:2]:
            raise ShapeError(f"{name} hand mask: shape {hand.mask.shape} differs from the frame's {image.shape[:2]}")
        has_mask = hand.mask_pixels >= config.min_mask_pixels
        if not has_mask and config.empty_mask is EmptyMaskPolicy.ERROR:
            raise HandDetectionError(f"{name} hand mask: {hand.mask_pixels} pixels (need ≥ {config.min_mask_pixels})")
        near = disc_mask(image.shape[:2], keypoint, config.visibility_radius_px)
        inner = cv2.erode(hand.mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & near
        # the mask's inner pixels: video codecs bleed a saturated neighbour's chroma into a thin hand's border
        region = inner if np.count_nonzero(inner) >= config.min_mask_window_pixels else hand.mask & near
        hand_colours = twin.hand_rgb
        guessed = False
        if np.count_nonzero(region) < config.min_mask_window_pixels:
            region = disc_mask(image.shape[:2], keypoint, config.disc_radius_px)
            hand_colours = twin.hand_rgb[:1]  # a guessed region: only the hand's own colour, not the robot's
            guessed = True
            if not region.any():
                raise HandDetectionError(
                    f"{name} hand: keypoint {keypoint.round(1).tolist()} is off the image and its mask is empty"
                )
        object_depth = self._object_depth_near(keypoint)
        depth_ok = None
        if config.contact_band_m is not None and object_depth is not None:
            with np.errstate(invalid="ignore"):
                depth_ok = metric_depth >= object_depth - config.contact_band_m
        visibility = hand_colour_visibility(image, region, hand_colours, twin.object_rgb, depth_ok=depth_ok)
        if not has_mask and config.empty_mask is EmptyMaskPolicy.OCCLUDED:
            visibility = Visibility(
                visible=False, confidence=0.0, object_fraction=visibility.object_fraction, pixel_count=hand.mask_pixels
            )
        if visibility.visible and not guessed and config.min_visible_fraction > 0 and object_depth is not None:
            expected = config.hand_area_m2 * camera.K[0, 0] * camera.K[1, 1] / object_depth**2
            if hand.mask_pixels < config.min_visible_fraction * expected:  # a sliver of a hidden hand
                visibility = replace(visibility, visible=False)
        coarse, depth = lift_keypoint(
            camera,
            metric_depth,
            keypoint,
            window_px=config.depth_window_px,
            mask=hand.mask if has_mask else None,
            min_mask_pixels=config.min_mask_window_pixels,
            mask_percentile=config.mask_depth_percentile,
        )
        if visibility.visible:
            coarse = camera.unproject(keypoint[None], np.array([depth + config.hand_depth_offset_m]))[0]
        _, seen_depth = lift_keypoint(camera, metric_depth, keypoint, window_px=config.depth_window_px)
        depth_sigma = None
        if config.smeared_depth_sigma_m is not None and visibility.visible and has_mask:
            depth, depth_sigma = sliver_depth(
                hand.mask,
                metric_depth,
                depth,
                min_pixels=config.min_mask_window_pixels,
                percentile=config.mask_depth_percentile,
                depth_sigma_m=config.depth_sigma_m,
                smeared_depth_sigma_m=config.smeared_depth_sigma_m,
            )
        return HandLift(
            keypoint=keypoint,
            coarse=coarse,
            visibility=visibility,
            hand_depth=depth,
            seen_depth=seen_depth,
            depth_sigma_m=depth_sigma,
        )

    def _object_depth_near(self, keypoint: np.ndarray) -> float | None:
        """The nearest twin object depth within ``object_radius_px`` of ``keypoint`` (m), None if none."""
        depth = self.twin.object_depth
        radius = int(np.ceil(self.config.object_radius_px))
        column, row = int(round(keypoint[0])), int(round(keypoint[1]))
        r0, r1, c0, c1 = pixel_window(column, row, radius, depth.shape)
        if r0 >= r1 or c0 >= c1:
            return None
        window = depth[r0:r1, c0:c1]
        finite = window[np.isfinite(window)]
        return float(finite.min()) if len(finite) else None


class _NeuralClock:
    """Accumulates time spent inside backends into ``timings["neural"]``."""

    def __init__(self, timings: dict[str, float]) -> None:
        self.timings = timings

    def __enter__(self):
        self.start = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.timings["neural"] += time.perf_counter() - self.start
        return False


__all__ = ["Extraction", "ConstraintExtractor"]
