"""Refinement of the coarse contacts on the object mesh (step 6 of :mod:`genhoi.extraction`):
:class:`ContactRefiner` holds both modes of :class:`~genhoi.extraction.config.RefinementMode` — the paper's
rules (:meth:`ContactRefiner.paper`) and the joint surface search (:meth:`ContactRefiner.search_pair`)."""

from __future__ import annotations

import cv2
import numpy as np

from ..mesh import RaySelection
from ..perception.contacts import RefinementRule, refine_contact
from ..perception.image import pixel_window
from .config import ExtractionConfig, OccludedHit
from .lift import HandLift
from .twin import DigitalTwin


class ContactRefiner:
    """Contacts on the twin's object mesh from lifted hands (world frame, m).

    Args:
        twin: the digital twin (camera, object mesh and pose).
        config: :class:`~genhoi.extraction.config.ExtractionConfig` (the refinement's parameters).
    """

    def __init__(self, twin: DigitalTwin, config: ExtractionConfig) -> None:
        self.twin = twin
        self.config = config

    def surface_candidates(
        self,
        keypoint: np.ndarray,
        palm: np.ndarray,
        visible: bool,
        measured_depth: float,
        metric_depth: np.ndarray,
        anchor: np.ndarray | None = None,
        depth_sigma_m: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Candidate contacts of one hand on the object surface and their costs
        (:attr:`~genhoi.extraction.config.RefinementMode.SURFACE_SEARCH`; the pair is chosen by :meth:`search_pair`).

        Candidates: every crossing (entry or exit) with the mesh of the camera rays through the pixels within
        ``search_radius_px`` of ``keypoint``. A crossing ``p`` on a face of outward normal ``n``, cast through a
        pixel ``e`` px from the keypoint, costs

        - ``(e / keypoint_sigma_px)²`` (the keypoint's error);
        - ``palm_weight · (1 + f·n) / 2`` with ``f`` = ``palm`` (the palm's facing direction from ``R*``): a palm
          pressed on a surface faces along −n, so this picks the right side of a part the ray crosses;
        - visible hand: ``((z(p) − o − measured_depth) / depth_sigma_m)²``, ``measured_depth`` the hand mask's
          depth and ``o`` = ``visible_depth_offset_m`` how far in front of the contact the seen hand surface lies;
          ``depth_sigma_m`` (default the config's) is this hand's (:attr:`HandLift.depth_sigma_m`: wider for a
          sliver, whose depth is smeared, and for a narrow hand's few inner pixels,
          :func:`~genhoi.extraction.lift.sliver_depth`);
        - occluded hand: ``(max(0, d − occluder_tolerance_m − (z(p) − o)) / depth_sigma_m)²``, ``d`` the depth
          the image shows at the ray's pixel (``metric_depth``, 3×3 median): the hidden hand lies behind what
          hides it; and ``bare_surface_weight`` if ``p`` is the first crossing of its ray and ``d`` shows nothing
          in front of it (within ``occluder_tolerance_m``): a hand pressed there would be seen.
          ``measured_depth`` is not used for a hidden hand;
        - ``anchor`` (both hands hidden, ``(3,)`` world): ``((z(p) − z(anchor)) / hidden_anchor_sigma_m)²``, the
          depth the recovered motion (its robot depth corrected) gives the palm.

        Returns ``(points (n, 3) world, costs (n,))``, empty when no ray hits the object.
        """
        config, twin, camera = self.config, self.twin, self.twin.camera
        depth_sigma = float(config.depth_sigma_m if depth_sigma_m is None else depth_sigma_m)
        radius = int(np.floor(config.search_radius_px))
        grid = np.arange(-radius, radius + 1, dtype=float)
        offsets = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
        offsets = offsets[np.einsum("ij,ij->i", offsets, offsets) <= config.search_radius_px**2 + 1e-9]
        directions = camera.ray(keypoint[None] + offsets)
        center = camera.center
        height, width = twin.object_depth.shape
        # what the image shows at each ray's pixel: the metric depth, 3×3-median filtered (per-pixel noise)
        margin = radius + 2
        column0, row0 = int(round(keypoint[0])) - margin, int(round(keypoint[1])) - margin
        crop: np.ndarray = np.full((2 * margin + 1, 2 * margin + 1), 1e3, dtype=np.float32)
        r0, r1 = max(row0, 0), min(row0 + 2 * margin + 1, height)
        c0, c1 = max(column0, 0), min(column0 + 2 * margin + 1, width)
        if r0 < r1 and c0 < c1:
            crop[r0 - row0 : r1 - row0, c0 - column0 : c1 - column0] = metric_depth[r0:r1, c0:c1]
        crop[~np.isfinite(crop)] = 1e3
        crop = cv2.medianBlur(crop, 3)
        per_ray: tuple[list[np.ndarray], ...] = ([], [], [], [], [])  # ray crossings, then surface samples
        points, triangles, offset_sq, first, seen = per_ray
        for direction, offset in zip(directions, offsets):
            hits = twin.object_mesh.ray_all_hits(center, direction, np.inf, twin.object_pose)
            if len(hits) == 0:
                continue
            distances = np.asarray(hits.distances)
            keep = np.concatenate([[True], np.diff(distances) > 1e-7])  # one hit per crossing
            count = int(keep.sum())
            points.append(np.asarray(hits.points)[keep])
            triangles.append(np.asarray(hits.triangles)[keep])
            offset_sq.append(np.full(count, float(offset @ offset)))
            first.append(np.arange(count) == 0)
            column, row = int(round(keypoint[0] + offset[0])), int(round(keypoint[1] + offset[1]))
            inside = 0 <= row < height and 0 <= column < width
            seen.append(np.full(count, float(crop[row - row0, column - column0]) if inside else np.nan))
        normal_list = [twin.face_normals[t] for t in triangles]
        if config.surface_spacing_m is not None:  # surface seen edge-on: the pixel grid samples it too sparsely
            samples, sample_normals = twin.surface_samples(config.surface_spacing_m)
            pixels = camera.project(samples)
            offset = pixels - keypoint
            with np.errstate(invalid="ignore"):
                near = np.einsum("ij,ij->i", offset, offset) <= config.search_radius_px**2
            if near.any():
                near_points, near_offset = samples[near], offset[near]
                rays = near_points - center
                distance = np.linalg.norm(rays, axis=1)
                sample_hits = twin.object_mesh.cast(
                    center, rays / distance[:, None], np.inf, twin.object_pose, RaySelection.FIRST
                )
                first_distance = np.nan_to_num(np.asarray(sample_hits.distances, dtype=float), nan=np.inf)
                points.append(near_points)
                normal_list.append(sample_normals[near])
                offset_sq.append(np.einsum("ij,ij->i", near_offset, near_offset))
                first.append(first_distance >= distance - 2e-3)
                columns = np.round(keypoint[0] + near_offset[:, 0]).astype(int)
                rows = np.round(keypoint[1] + near_offset[:, 1]).astype(int)
                inside = (rows >= 0) & (rows < height) & (columns >= 0) & (columns < width)
                values = np.full(len(near_points), np.nan)
                values[inside] = crop[rows[inside] - row0, columns[inside] - column0]
                seen.append(values)
        if not points:
            return np.zeros((0, 3)), np.zeros(0)
        hit_points, hit_offset_sq = np.concatenate(points), np.concatenate(offset_sq)
        is_first, seen_depth = np.concatenate(first), np.concatenate(seen)
        normals = np.concatenate(normal_list)
        palm = np.asarray(palm, dtype=float)
        palm = palm / max(np.linalg.norm(palm), 1e-12)
        cost = hit_offset_sq / config.keypoint_sigma_px**2 + config.palm_weight * (1.0 + normals @ palm) / 2.0
        surface_depth = camera.depth(hit_points) - config.visible_depth_offset_m  # where the hand's surface would be
        if visible:
            cost += ((surface_depth - measured_depth) / depth_sigma) ** 2
        else:  # a hidden hand's pixel shows something in front of it (NaN: off the image, no constraint)
            with np.errstate(invalid="ignore"):
                behind = np.nan_to_num(np.maximum(0.0, seen_depth - config.occluder_tolerance_m - surface_depth))
            cost += (behind / config.depth_sigma_m) ** 2
            # a hidden hand is not pressed on object surface that the image shows bare (nothing in front of it)
            with np.errstate(invalid="ignore"):
                bare = is_first & (seen_depth >= camera.depth(hit_points) - config.occluder_tolerance_m)
            cost += config.bare_surface_weight * bare
        if anchor is not None and config.hidden_anchor_sigma_m is not None:
            anchor_depth = float(camera.depth(np.asarray(anchor, dtype=float)[None])[0])
            cost += ((camera.depth(hit_points) - anchor_depth) / config.hidden_anchor_sigma_m) ** 2
        return hit_points, cost

    def search_pair(
        self,
        lifts: list[HandLift],
        palms: list[np.ndarray],
        span: np.ndarray,
        metric_depth: np.ndarray,
        anchors: np.ndarray | None = None,
    ) -> list[tuple[np.ndarray, str]]:
        """Both hands' contacts from their :meth:`surface_candidates`, chosen jointly: the pair minimising the
        sum of their costs plus ``(|p_right − p_left − span| / span_sigma_m)²``, ``span`` the right palm's offset
        from the left in the recovered trajectory at the key frame (world). The body-relative pose of a
        monocular recovery is reliable even when its root path is not (scale, drift), so this settles a hidden
        hand whose ray crosses two parts alike (a chair's leg and its seat) from the other hand. ``anchors``
        (``(2, 3)``, both hands hidden): the palms' expected positions (see :meth:`surface_candidates`)."""
        config = self.config
        candidates = [
            self.surface_candidates(
                lift.keypoint,
                palm,
                lift.visibility.visible,
                lift.hand_depth if lift.visibility.visible else lift.seen_depth,
                metric_depth,
                None if anchors is None else anchors[index],
                depth_sigma_m=lift.depth_sigma_m,
            )
            for index, (lift, palm) in enumerate(zip(lifts, palms))
        ]
        result: list[tuple[np.ndarray, str] | None] = [None, None]
        for index, (points, _) in enumerate(candidates):
            if len(points) == 0:  # no ray hits the object: the object point closest to the keypoint's ray
                result[index] = (self._closest_to_ray(lifts[index].keypoint), "nearest_to_ray")
        if result[0] is None and result[1] is None:
            (left, left_cost), (right, right_cost) = candidates
            total = left_cost[:, None] + right_cost[None, :]
            if config.span_sigma_m is not None:
                gap = right[None, :, :] - left[:, None, :] - np.asarray(span, dtype=float)
                total = total + np.einsum("ijk,ijk->ij", gap, gap) / config.span_sigma_m**2
            i, j = np.unravel_index(int(np.argmin(total)), total.shape)
            return [(left[i], "surface_search"), (right[j], "surface_search")]
        for index in range(2):
            if result[index] is None:
                points, cost = candidates[index]
                found = result[1 - index]
                assert found is not None  # the other hand was settled above
                other = found[0]
                if config.span_sigma_m is not None:
                    expected = other + (span if index == 1 else -span)
                    cost = cost + np.sum((points - expected) ** 2, axis=1) / config.span_sigma_m**2
                result[index] = (points[int(np.argmin(cost))], "surface_search")
        return result  # type: ignore[return-value]

    def paper(self, keypoint: np.ndarray, coarse: np.ndarray, visible: bool) -> tuple[np.ndarray, str]:
        """The paper's refinement (nearest surface point if visible, last ray hit if occluded) with the
        documented safeguards of :class:`ExtractionConfig` (silhouette snap, ray-closest point)."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        mesh, pose = twin.object_mesh, twin.object_pose
        if visible:
            gap = float(np.asarray(mesh.closest(coarse, pose).distances))
            if gap <= config.max_contact_gap_m:
                refinement = refine_contact(coarse, camera.center, mesh, pose, True)
                return np.asarray(refinement.point, float), refinement.rule.value
            return self._closest_to_ray(keypoint, float(np.linalg.norm(coarse - camera.center))), "nearest_to_ray"
        if config.occluded_hit is OccludedHit.FIRST_EXIT:
            exit_point = self._first_exit(camera.ray(keypoint[None])[0])
            if exit_point is not None:
                return exit_point, "first_exit"
        refinement = refine_contact(coarse, camera.center, mesh, pose, False)
        if refinement.rule is RefinementRule.NEAREST_FALLBACK_RAY_MISSED:
            snapped = self._snap_to_silhouette(keypoint)
            if snapped is not None:
                direction = camera.ray(snapped[None])[0]
                hit = mesh.cast(camera.center, direction, np.inf, pose, RaySelection.LAST)
                if bool(np.asarray(hit.hit)):
                    return np.asarray(hit.points, float).reshape(3), "last_ray_hit_snapped"
            return self._closest_to_ray(keypoint), "nearest_to_ray"
        return np.asarray(refinement.point, float), refinement.rule.value

    def _first_exit(self, direction: np.ndarray) -> np.ndarray | None:
        """Where the camera ray along ``direction`` leaves the first solid part it enters (None: a miss)."""
        twin = self.twin
        hits = twin.object_mesh.ray_all_hits(twin.camera.center, direction, np.inf, twin.object_pose)
        distances = np.asarray(hits.distances)
        if len(distances) == 0:
            return None
        keep = np.concatenate([[True], np.diff(distances) > 1e-7])  # one hit per crossing (edges list two faces)
        points = np.asarray(hits.points)[keep]
        return points[1] if len(points) >= 2 else points[0]

    def _snap_to_silhouette(self, keypoint: np.ndarray) -> np.ndarray | None:
        mask = self.twin.object_mask
        radius = int(np.ceil(self.config.snap_radius_px))
        column, row = int(round(keypoint[0])), int(round(keypoint[1]))
        r0, r1, c0, c1 = pixel_window(column, row, radius, mask.shape)
        rows, columns = np.nonzero(mask[r0:r1, c0:c1])
        if len(rows) == 0:
            return None
        pixels = np.column_stack([columns + c0, rows + r0]).astype(float)
        distances = np.linalg.norm(pixels - keypoint, axis=1)
        best = int(np.argmin(distances))
        return pixels[best] if distances[best] <= self.config.snap_radius_px else None

    def _closest_to_ray(self, keypoint: np.ndarray, around_m: float | None = None, samples: int = 256) -> np.ndarray:
        """The object surface point closest to the camera ray through ``keypoint``: the ray is sampled over the
        object's distance range, or within ±``ray_search_m`` of ``around_m`` (the measured distance, m) with a
        cost ``distance to the object + ray_depth_weight × |t − around_m|`` that prefers the measured depth."""
        config, twin, camera = self.config, self.twin, self.twin.camera
        direction = camera.ray(keypoint[None])[0]
        if around_m is None:
            vertices = np.asarray(twin.object_mesh.vertices) @ twin.object_pose[:3, :3].T + twin.object_pose[:3, 3]
            distances = np.linalg.norm(vertices - camera.center, axis=1)
            steps = np.linspace(max(1e-3, distances.min() - 0.2), distances.max() + 0.2, samples)
            penalty = np.zeros(samples)
        else:
            steps = np.linspace(max(1e-3, around_m - config.ray_search_m), around_m + config.ray_search_m, samples)
            penalty = config.ray_depth_weight * np.abs(steps - around_m)
        points = camera.center + steps[:, None] * direction
        closest = twin.object_mesh.closest(points, twin.object_pose)
        return np.asarray(closest.points)[int(np.argmin(np.asarray(closest.distances) + penalty))]


__all__ = ["ContactRefiner"]
