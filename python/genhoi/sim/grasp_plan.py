"""Where the demonstrator's palms go: the object's contact regions in the world, the palm
orientations that press each palm onto its region, and the heading the robot must face.

Palm frames are the robot's hand contact frames (``left_palm``/``right_palm`` sites, the wrist yaw
link's orientation): **x** points along the fingers; the palm faces **−y** on the left hand and
**+y** on the right hand (the G1's palms face each other in the zero pose). A palm pressed on a
surface with outward normal ``n`` therefore has ``y = n`` (left) or ``y = −n`` (right); its fingers
point along the robot's forward direction projected onto the surface (or downward when the surface
faces the robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError
from ..objects import Hand, ObjectModel, Support, SupportKind, side_grasp_regions

HANDS = (Hand.LEFT, Hand.RIGHT)


@dataclass(frozen=True)
class HandTarget:
    """One palm's contact.

    Attributes:
        hand: which hand.
        region: contact region name.
        approach: the region's :class:`~genhoi.objects.Approach`.
        point: ``(3,)`` contact point, world (m).
        normal: ``(3,)`` outward surface normal there, world.
        point_object, normal_object: the same in the object frame.
        rotation: ``(3, 3)`` world orientation of the palm frame at contact.
    """

    hand: Hand
    region: str
    approach: object
    point: np.ndarray
    normal: np.ndarray
    point_object: np.ndarray
    normal_object: np.ndarray
    rotation: np.ndarray

    def pose(self) -> np.ndarray:
        """4×4 world pose of the palm frame at contact."""
        pose = np.eye(4)
        pose[:3, :3] = self.rotation
        pose[:3, 3] = self.point
        return pose


@dataclass(frozen=True)
class GraspPlan:
    """Both palms' contacts and the robot heading that faces them.

    Attributes:
        hands: ``(left, right)`` targets.
        heading: yaw (rad) the robot faces at the grasp (its left points from the right contact
            to the left one).
        near_extent: how far the object (and its stand) reaches from the contacts' midpoint toward
            the robot, along the heading (m).
    """

    hands: tuple[HandTarget, HandTarget]
    heading: float
    near_extent: float

    @property
    def forward(self) -> np.ndarray:
        return np.array([np.cos(self.heading), np.sin(self.heading), 0.0])

    @property
    def midpoint(self) -> np.ndarray:
        return 0.5 * (self.hands[0].point + self.hands[1].point)

    def points(self) -> np.ndarray:
        """``(2, 3)`` [left, right] contact points, world."""
        return np.array([h.point for h in self.hands])


def palm_rotation(hand: Hand, normal: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """World rotation of a palm frame pressed on a surface with outward ``normal`` (module
    docstring), fingers along ``forward`` projected onto the surface."""
    normal = np.asarray(normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    y_axis = normal if hand is Hand.LEFT else -normal
    for candidate in (np.asarray(forward, dtype=float), np.array([0.0, 0.0, -1.0])):
        fingers = candidate - (candidate @ normal) * normal
        if np.linalg.norm(fingers) > 0.3:
            break
    x_axis = fingers / np.linalg.norm(fingers)
    z_axis = np.cross(x_axis, y_axis)
    return np.column_stack([x_axis, y_axis, z_axis])


def support_corners(support: Support, object_pose: np.ndarray, bottom_offset: float) -> np.ndarray:
    """``(8, 3)`` world corners of the object's stand (empty for the ground)."""
    if support.kind is not SupportKind.STAND:
        return np.zeros((0, 3))
    hx, hy = support.size[0] / 2, support.size[1] / 2
    yaw = np.arctan2(object_pose[1, 0], object_pose[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    center = object_pose[:3, 3]
    corners = []
    for x in (-hx, hx):
        for y in (-hy, hy):
            for z in (0.0, support.height):
                corners.append([center[0] + c * x - s * y, center[1] + s * x + c * y, z])
    return np.array(corners)


def plan_grasp(model: ObjectModel, object_pose: np.ndarray, robot_xy: np.ndarray = np.zeros(2)) -> GraspPlan:
    """The palms' contacts on ``model`` at ``object_pose`` (4×4 world). Uses the object's
    contact regions (first one per hand) or, when it has none, a generic side grasp
    (:func:`~genhoi.objects.side_grasp_regions`). ``robot_xy`` breaks the tie when both
    contacts are at the same horizontal place (the robot then faces the object from there)."""
    object_pose = np.asarray(object_pose, dtype=float)
    regions = {region.hand: region for region in reversed(model.contact_regions)}
    if not all(hand in regions for hand in HANDS):
        regions = {region.hand: region for region in side_grasp_regions(model.mesh)}
    rotation, translation = object_pose[:3, :3], object_pose[:3, 3]
    points = {hand: rotation @ regions[hand].point + translation for hand in HANDS}
    left_axis = (points[Hand.LEFT] - points[Hand.RIGHT])[:2]
    if np.linalg.norm(left_axis) > 0.05:
        heading = float(np.arctan2(-left_axis[0], left_axis[1]))
    else:
        toward = translation[:2] - np.asarray(robot_xy, dtype=float)
        if np.linalg.norm(toward) < 1e-6:
            raise InvalidInputError("object_pose: the object is at the robot's position")
        heading = float(np.arctan2(toward[1], toward[0]))
    forward = np.array([np.cos(heading), np.sin(heading), 0.0])
    targets = []
    for hand in HANDS:
        region = regions[hand]
        normal = rotation @ region.normal
        targets.append(
            HandTarget(
                hand=hand,
                region=region.name,
                approach=region.approach,
                point=points[hand],
                normal=normal,
                point_object=region.point.copy(),
                normal_object=region.normal.copy(),
                rotation=palm_rotation(hand, normal, forward),
            )
        )
    midpoint = 0.5 * (points[Hand.LEFT] + points[Hand.RIGHT])
    vertices = np.asarray(model.mesh.vertices) @ rotation.T + translation
    vertices = np.concatenate([vertices, support_corners(model.support, object_pose, model.bottom_offset)])
    vertices = vertices[vertices[:, 2] < 1.4]
    near = float(np.max(-(vertices - midpoint) @ forward)) if len(vertices) else 0.0
    return GraspPlan((targets[0], targets[1]), heading, max(near, 0.0))


__all__ = ["HandTarget", "GraspPlan", "plan_grasp", "palm_rotation", "support_corners"]
