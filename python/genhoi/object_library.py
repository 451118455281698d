"""The paper's four objects (box, chair, table, cylinder) built from collision primitives: :func:`get_object`
gives a fresh :class:`~genhoi.objects.ObjectModel` by name (:data:`OBJECT_NAMES`)."""

from __future__ import annotations

import numpy as np
import trimesh

from .errors import InvalidInputError, UnknownNameError
from .objects import (
    Approach,
    CollisionShape,
    ContactRegion,
    Hand,
    ObjectModel,
    Support,
    SupportKind,
    default_prompt,
)


def _union(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    if len(parts) == 1:
        return parts[0]
    mesh = trimesh.boolean.union(parts, engine="manifold")
    mesh.merge_vertices()
    return mesh


def _from_parts(
    name: str,
    parts: list[CollisionShape],
    *,
    mass: float,
    rgba,
    position_xy: tuple[float, float],
    friction: float = 1.0,
    support_kind: SupportKind = SupportKind.GROUND,
    centroid_height: float | None = None,
    stand_size: tuple[float, float] = (0.0, 0.0),
    prompt: str,
    regions,
    min_stance_clearance: float = 0.0,
) -> ObjectModel:
    """Builds an object from collision primitives given in a frame with z = 0 at the object's
    bottom: the visual mesh is their union, everything is re-centred at its volume centroid."""
    mesh = _union([part.to_mesh() for part in parts])
    centroid = np.asarray(mesh.center_mass)
    mesh.apply_translation(-centroid)
    shapes = [CollisionShape(p.kind, p.size, p.position - centroid, p.quaternion) for p in parts]
    bottom = float(-mesh.bounds[0, 2])
    if support_kind is SupportKind.GROUND:
        support = Support.ground()
        height = bottom
    else:
        if centroid_height is None:
            raise InvalidInputError("a stand object needs its centroid height")
        support = Support.stand(centroid_height - bottom, stand_size)
        height = centroid_height
    contact_regions = [
        ContactRegion(region_name, hand, np.asarray(point) - centroid, normal, approach)
        for region_name, hand, point, normal, approach in regions
    ]
    return ObjectModel(
        name=name,
        mesh=mesh,
        mass=mass,
        friction=friction,
        rgba=rgba,
        support=support,
        default_position=np.array([position_xy[0], position_xy[1], height]),
        prompt=prompt,
        contact_regions=contact_regions,
        collision=shapes,
        min_stance_clearance=min_stance_clearance,
    )


def _top_on_legs(depth: float, width: float, top: float, thickness: float, leg: float) -> list[CollisionShape]:
    """A ``depth`` (x) × ``width`` (y) × ``thickness`` slab whose upper face is ``top`` above the ground, on four
    square legs ``leg`` wide at its corners (the chair's seat, the table's top), in the bottom frame (m)."""
    parts = [CollisionShape.box((0.0, 0.0, top - thickness / 2), (depth, width, thickness))]
    leg_height = top - thickness
    for sx in (-1, 1):
        for sy in (-1, 1):
            center = (sx * (depth / 2 - leg / 2), sy * (width / 2 - leg / 2), leg_height / 2)
            parts.append(CollisionShape.box(center, (leg, leg, leg_height)))
    return parts


def _box() -> ObjectModel:
    depth, width, height = 0.23, 0.26, 0.42
    return _from_parts(
        "box",
        [CollisionShape.box((0.0, 0.0, height / 2), (depth, width, height))],
        mass=2.0,
        rgba=(0.72, 0.52, 0.32, 1.0),
        support_kind=SupportKind.STAND,
        position_xy=(1.8, 0.0),
        centroid_height=0.3,
        stand_size=(0.30, 0.34),
        prompt=default_prompt(
            "the cardboard box on the low platform",
            "places its two hands flat on the left and right sides of the box and squeezes it",
        ),
        regions=[
            ("left_face", Hand.LEFT, (0.0, width / 2, height / 2), (0, 1, 0), Approach.SIDE),
            ("right_face", Hand.RIGHT, (0.0, -width / 2, height / 2), (0, -1, 0), Approach.SIDE),
        ],
    )


def _chair() -> ObjectModel:
    size, height = 0.37, 0.85
    seat_top, seat_thickness, leg = 0.45, 0.03, 0.035
    back_thickness = 0.03
    half = size / 2
    parts = _top_on_legs(size, size, seat_top, seat_thickness, leg)
    back_height = height - seat_top
    # backrest along the +y edge (robot's left), overlapping the seat so the union is one solid
    parts.append(
        CollisionShape.box(
            (0.0, half - back_thickness / 2, seat_top + back_height / 2), (size, back_thickness, back_height)
        )
    )
    return _from_parts(
        "chair",
        parts,
        mass=3.0,
        rgba=(0.55, 0.33, 0.18, 1.0),
        position_xy=(1.6, 0.0),
        prompt=default_prompt(
            "the wooden chair whose backrest is on its left",
            "presses its left hand on the side of the backrest and hooks its right hand under the edge of the seat",
        ),
        regions=[
            ("backrest", Hand.LEFT, (0.0, half, seat_top + 0.75 * back_height), (0, 1, 0), Approach.SIDE),
            # the seat's lower -y edge, normal diagonal: the squeeze (towards the higher left hand) pushes the palm
            # up and in under the edge, a hook that cannot roll over the 3 cm seat edge as a flat press does
            ("seat_edge", Hand.RIGHT, (0.0, -half, seat_top - seat_thickness), (0, -1, -1), Approach.HOOK),
        ],
        min_stance_clearance=0.27,
    )


def _table() -> ObjectModel:
    depth, width, height = 0.36, 0.80, 0.60
    top_thickness, leg = 0.03, 0.04
    parts = _top_on_legs(depth, width, height, top_thickness, leg)
    under = height - top_thickness
    # palms 0.245 m in from the near edge, i.e. 0.065 m *past* the centroid (the top is 0.36 deep): the table
    # then rests on the palms and, nearer the robot, on the forearms under it, so it does not tip either
    # way (palms nearer than the centroid only raise the near edge: the far legs stay on the ground)
    reach_in = 0.245
    return _from_parts(
        "table",
        parts,
        mass=4.0,
        rgba=(0.80, 0.66, 0.46, 1.0),
        position_xy=(1.5, 0.0),
        prompt=default_prompt(
            "the small wooden table",
            "reaches with both forearms under the table top, palms up under its middle",
        ),
        regions=[
            ("left_under_edge", Hand.LEFT, (-depth / 2 + reach_in, 0.16, under), (0, 0, -1), Approach.BELOW),
            ("right_under_edge", Hand.RIGHT, (-depth / 2 + reach_in, -0.16, under), (0, 0, -1), Approach.BELOW),
        ],
        min_stance_clearance=0.27,
    )


def _cylinder() -> ObjectModel:
    radius, height = 0.20, 0.70
    behind = 0.04  # palms slightly behind the vertical midplane: the arms wrap around
    side = np.sqrt(radius**2 - behind**2)
    return _from_parts(
        "cylinder",
        [CollisionShape.cylinder((0.0, 0.0, height / 2), radius, height)],
        support_kind=SupportKind.STAND,
        stand_size=(0.32, 0.32),
        centroid_height=0.9,
        position_xy=(1.5, 0.0),
        mass=2.5,
        rgba=(0.22, 0.42, 0.78, 1.0),
        prompt=default_prompt(
            "the blue cylinder standing on the stand",
            "wraps both arms around the cylinder, hugging it with its hands on the far sides",
        ),
        regions=[
            ("left_envelope", Hand.LEFT, (behind, side, height / 2), (behind, side, 0), Approach.ENVELOPE),
            ("right_envelope", Hand.RIGHT, (behind, -side, height / 2), (behind, -side, 0), Approach.ENVELOPE),
        ],
    )


BUILDERS = {"box": _box, "chair": _chair, "table": _table, "cylinder": _cylinder}

#: The library's object names.
OBJECT_NAMES: tuple[str, ...] = tuple(BUILDERS)


def get_object(name: str) -> ObjectModel:
    """A fresh :class:`ObjectModel` of the library (``OBJECT_NAMES``)."""
    try:
        builder = BUILDERS[name]
    except KeyError:
        raise UnknownNameError(f"object '{name}': unknown (known: {', '.join(OBJECT_NAMES)})") from None
    return builder()


__all__ = ["OBJECT_NAMES", "get_object", "BUILDERS"]
