"""The object library: the paper's four real-world objects and user meshes.

Every :class:`ObjectModel` lives in its own **object frame**: origin at the volume centroid of its
(watertight) mesh, axes aligned with the world when the object pose has no rotation. The
default placements follow the paper (Sec. IV-C, real-world experiments) with the robot at the
origin facing +x, so "in front" is +x, the robot's left is +y, up is +z.

Orientation choices (what the G1 can physically do):

- **box** 0.23 × 0.26 × 0.42 m stands upright: 0.23 m deep along x (towards the robot), 0.26 m wide
  along y, 0.42 m tall. The two hands squeeze the ±y faces (0.26 m apart; the G1's palms are
  ≈0.30 m apart at shoulder width, so a slight inward squeeze closes the grasp). Centroid 0.3 m
  above the ground (the paper's "single-knee" grasp height) on a 0.09 m stand, 1.8 m in front.
  2.0 kg.
- **chair** 0.37 × 0.37 × 0.85 m (seat 0.45 m high, four legs, backrest) sits on the ground 1.6 m in
  front, turned so that its backrest is on the robot's **left** (+y): the left hand presses the
  backrest's outer face high up, the right hand hooks under the seat's lower -y edge (contact normal
  diagonal, down and out), the asymmetric grasp of the paper: the squeeze between them runs up and
  in, so it presses the right palm into the edge's underside instead of rolling it over the thin
  (3 cm) seat. 3.0 kg.
- **table** 0.80 × 0.36 × 0.60 m, its long side across the robot (0.80 m along y, 0.36 m deep), on
  the ground 1.5 m in front; both hands reach **under** the top from its near edge, palms up, 0.32 m
  apart and just past its centroid (0.245 m in), forearms horizontal under it: the whole table rests
  on the palms and forearms and comes up level. 4.0 kg.
- **cylinder** Ø 0.40 × 0.70 m, axis vertical, centroid 0.9 m above the ground on a 0.55 m stand,
  1.5 m in front; the arms **envelope** it, palms on its sides slightly behind its vertical
  midplane. 2.5 kg.

Shapes: ``point``/``normal`` arrays are ``(3,)`` in the object frame (m); quaternions are
**wxyz**.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .errors import FileFormatError, InvalidInputError, NonFiniteError, UnknownNameError
from .validation import require_non_negative, require_positive


class SupportKind(enum.Enum):
    """What the object rests on."""

    GROUND = "ground"
    STAND = "stand"


@dataclass(frozen=True)
class Support:
    """The object's support.

    Attributes:
        kind: on the ground, or on a static box stand.
        height: top surface of the stand above the ground (m); 0 for the ground.
        size: ``(x, y)`` extent of the stand's top (m); ``(0, 0)`` for the ground. The stand is
            centred under the object's centroid and turns with the object's yaw.
    """

    kind: SupportKind
    height: float = 0.0
    size: tuple[float, float] = (0.0, 0.0)

    @staticmethod
    def ground() -> Support:
        return Support(SupportKind.GROUND, 0.0, (0.0, 0.0))

    @staticmethod
    def stand(height: float, size: tuple[float, float]) -> Support:
        if not (height > 0 and size[0] > 0 and size[1] > 0):
            raise InvalidInputError(f"stand: height and size must be positive, got {height}, {size}")
        return Support(SupportKind.STAND, float(height), (float(size[0]), float(size[1])))


class Hand(enum.Enum):
    """Which hand a contact region is for."""

    LEFT = "left"
    RIGHT = "right"


class Approach(enum.Enum):
    """How the hand comes to its contact region."""

    SIDE = "side"  #: palm pressed on a side face, squeezing towards the other hand
    BELOW = "below"  #: palm up under a surface, lifting
    ENVELOPE = "envelope"  #: arm wrapped around, palm on the far side of a round body
    TOP = "top"  #: palm on an upper edge (e.g. a backrest), steadying
    HOOK = "hook"  #: palm under a lower edge (normal diagonal, down and out), pressed up and in by the squeeze


@dataclass(frozen=True)
class ContactRegion:
    """Where one hand touches the object in a bimanual grasp.

    Attributes:
        name: e.g. ``"left_face"``.
        hand: which hand.
        point: ``(3,)`` nominal contact point on the surface, object frame (m).
        normal: ``(3,)`` unit outward surface normal there, object frame.
        approach: how the hand gets there.
    """

    name: str
    hand: Hand
    point: np.ndarray
    normal: np.ndarray
    approach: Approach

    def __post_init__(self) -> None:
        point = np.asarray(self.point, dtype=float).reshape(3)
        normal = np.asarray(self.normal, dtype=float).reshape(3)
        norm = np.linalg.norm(normal)
        if not np.all(np.isfinite(point)) or not np.isfinite(norm) or norm == 0:
            raise InvalidInputError(f"contact region '{self.name}': point/normal must be finite, normal non-zero")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal / norm)


class MeshRepair(enum.Enum):
    """What :meth:`ObjectModel.from_mesh_file` does with a mesh that is not watertight."""

    FILL_HOLES = "fill_holes"  #: fill simple holes; still open → error
    CONVEX_HULL = "convex_hull"  #: fill simple holes; still open → use the convex hull (e.g. open scans)


class ShapeKind(enum.Enum):
    """MuJoCo collision shape kinds used for objects."""

    BOX = "box"
    CYLINDER = "cylinder"
    CONVEX_HULL = "convex_hull"  #: the convex hull of :attr:`ObjectModel.mesh` (user meshes)


@dataclass(frozen=True)
class CollisionShape:
    """One MuJoCo collision geom, in the object frame.

    Attributes:
        kind: box, cylinder (axis = the shape's local z) or the convex hull of the object mesh.
        size: MuJoCo ``size``: box half-extents ``(hx, hy, hz)``; cylinder ``(radius, half_height, 0)``;
            unused ``(0, 0, 0)`` for the convex hull (m).
        position: ``(3,)`` centre in the object frame (m).
        quaternion: ``(4,)`` **wxyz** orientation in the object frame.
    """

    kind: ShapeKind
    size: np.ndarray
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", np.asarray(self.size, dtype=float).reshape(3))
        object.__setattr__(self, "position", np.asarray(self.position, dtype=float).reshape(3))
        object.__setattr__(self, "quaternion", np.asarray(self.quaternion, dtype=float).reshape(4))

    @staticmethod
    def box(center, extents) -> CollisionShape:
        """An axis-aligned box of full ``extents`` (m) at ``center``."""
        return CollisionShape(ShapeKind.BOX, np.asarray(extents, dtype=float) / 2.0, center)

    @staticmethod
    def cylinder(center, radius: float, height: float) -> CollisionShape:
        """A vertical cylinder (axis z)."""
        return CollisionShape(ShapeKind.CYLINDER, np.array([radius, height / 2.0, 0.0]), center)

    def to_mesh(self, object_mesh: trimesh.Trimesh | None = None) -> trimesh.Trimesh:
        """This shape as a closed triangle mesh in the object frame."""
        transform = np.eye(4)
        transform[:3, :3] = trimesh.transformations.quaternion_matrix(self.quaternion)[:3, :3]
        transform[:3, 3] = self.position
        if self.kind is ShapeKind.BOX:
            return trimesh.creation.box(extents=2.0 * self.size, transform=transform)
        if self.kind is ShapeKind.CYLINDER:
            return trimesh.creation.cylinder(
                radius=self.size[0], height=2.0 * self.size[1], sections=64, transform=transform
            )
        if object_mesh is None:
            raise InvalidInputError("convex hull shape: the object mesh is required")
        return object_mesh.convex_hull


#: Accepted size of a graspable object (m): its largest extent within [2 cm, 3 m] and its
#: smallest at least 2 mm (thinner meshes have no usable volume for MuJoCo's inertia).
OBJECT_SIZE_RANGE_M = (0.02, 3.0)
MIN_OBJECT_THICKNESS_M = 0.002


def check_object_size(extents: np.ndarray, name: str) -> None:
    """Raises :class:`InvalidInputError` naming ``name`` unless the ``(3,)`` axis-aligned
    ``extents`` (m) fit :data:`OBJECT_SIZE_RANGE_M` and :data:`MIN_OBJECT_THICKNESS_M` (a mesh in
    millimetres read as metres, or the reverse, is refused here rather than simulated)."""
    low, high = OBJECT_SIZE_RANGE_M
    if not np.all(np.isfinite(extents)):
        raise InvalidInputError(f"{name}: non-finite size {extents}")
    largest, smallest = float(np.max(extents)), float(np.min(extents))
    if not low <= largest <= high:
        raise InvalidInputError(
            f"{name}: largest extent {largest:.4g} m is outside the supported object size {low:g}–{high:g} m "
            "(wrong unit? use the mesh scale: mm → 0.001)"
        )
    if smallest < MIN_OBJECT_THICKNESS_M:
        raise InvalidInputError(f"{name}: smallest extent {smallest:.3g} m is under {MIN_OBJECT_THICKNESS_M:g} m "
                                "(a flat mesh has no volume)")  # fmt: skip


@dataclass
class ObjectModel:
    """A graspable rigid object.

    Attributes:
        name: object name.
        mesh: watertight triangle mesh, object frame (origin at its volume centroid), m.
        mass: kg.
        friction: sliding friction coefficient (MuJoCo geom ``friction[0]``).
        rgba: ``(4,)`` colour in [0, 1].
        support: what it rests on in its default placement.
        default_position: ``(3,)`` world position of the centroid in the paper placement (m).
        prompt: default text prompt for video generation (paper-appendix style).
        contact_regions: where the two hands go.
        collision: MuJoCo collision shapes, object frame.
        min_stance_clearance: how far (m) the robot's final stance stays at least behind the object's near
            extent (0: no limit; the demonstrator tries nearer stances first). Objects on legs set it: in
            simulation the tracked feet overshoot the last step and the walking hands swing ~0.15 m ahead of
            the pelvis at table-top height, so a closer stance kicks a leg or hits the top's edge.
    """

    name: str
    mesh: trimesh.Trimesh
    mass: float
    friction: float
    rgba: tuple[float, float, float, float]
    support: Support
    default_position: np.ndarray
    prompt: str
    contact_regions: list[ContactRegion]
    collision: list[CollisionShape]
    min_stance_clearance: float = 0.0

    def __post_init__(self) -> None:
        require_non_negative("min_stance_clearance", self.min_stance_clearance)
        self.default_position = np.asarray(self.default_position, dtype=float).reshape(3)
        require_positive("mass", self.mass)
        require_positive("friction", self.friction)
        if not self.mesh.is_watertight:
            raise InvalidInputError(f"mesh of '{self.name}': must be watertight")
        check_object_size(np.asarray(self.mesh.extents, dtype=float), f"mesh of '{self.name}'")

    # -- geometry facts ------------------------------------------------------------------
    @property
    def extents(self) -> np.ndarray:
        """``(3,)`` axis-aligned size of the mesh in the object frame (m)."""
        return self.mesh.extents.copy()

    @property
    def bottom_offset(self) -> float:
        """Distance from the centroid down to the lowest mesh point (m, positive)."""
        return float(-self.mesh.bounds[0, 2])

    def resting_height(self, support: Support | None = None) -> float:
        """Centroid height (m) when resting on ``support`` (default: its own)."""
        support = support or self.support
        return support.height + self.bottom_offset

    def on_the_ground(self) -> ObjectModel:
        """The same object resting on the ground (no stand): the ``floor-pickup`` task. The default centroid
        height becomes the mesh's height above its lowest point."""
        import dataclasses

        position = np.array(self.default_position, dtype=float)
        position[2] = float(-self.mesh.bounds[0, 2])
        return dataclasses.replace(self, support=Support.ground(), default_position=position)

    def default_pose(self, distance: float | None = None) -> np.ndarray:
        """4×4 ``world_from_object`` of the paper placement; ``distance`` (m) moves the centroid
        along +x to that distance from the robot, keeping its height."""
        pose = np.eye(4)
        pose[:3, 3] = self.default_position
        if distance is not None:
            require_positive("distance", distance)
            pose[0, 3] = distance
            pose[1, 3] = 0.0
        return pose

    def contact_region(self, hand: Hand) -> ContactRegion:
        """The (first) contact region of ``hand``."""
        for region in self.contact_regions:
            if region.hand is hand:
                return region
        raise UnknownNameError(f"object '{self.name}' has no contact region for the {hand.value} hand")

    def inertia(self) -> np.ndarray:
        """3×3 inertia tensor about the centroid, object frame (kg m²), uniform density."""
        return np.asarray(self.mesh.moment_inertia) * (self.mass / self.mesh.volume)

    # -- constructors --------------------------------------------------------------------
    @classmethod
    def from_mesh_file(
        cls,
        path: str | Path,
        *,
        mass: float = 2.0,
        position=None,
        name: str | None = None,
        scale: float = 1.0,
        friction: float = 1.0,
        rgba: tuple[float, float, float, float] = (0.75, 0.55, 0.35, 1.0),
        prompt: str | None = None,
        repair: MeshRepair = MeshRepair.FILL_HOLES,
    ) -> ObjectModel:
        """An object from a mesh file (any format trimesh reads: STL, OBJ, PLY, GLB...).

        The mesh is scaled by ``scale``, re-centred at its volume centroid and must be
        watertight (small holes are filled; ``repair`` says what happens otherwise). Collision is
        its convex hull. Contact regions are a generic side grasp: the mesh's ±y surface points
        at the centroid's height and depth.

        Args:
            position: ``(3,)`` world centroid (m). Default: 1.5 m in front, resting on the ground.
                If the object's bottom is then above the ground (> 1 cm), it gets a box stand
                of that height under it.
        """
        path = Path(path)
        require_positive("scale", scale)
        if not path.is_file():
            raise FileFormatError(f"object mesh {path}: not found")
        try:  # unprocessed: trimesh's processing would silently drop non-finite vertices
            loaded = trimesh.load(str(path), force="mesh", process=False)
        except Exception as error:  # trimesh raises many kinds
            raise FileFormatError(f"object mesh {path}: cannot read ({error})") from error
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise FileFormatError(f"object mesh {path}: no triangles")
        vertices = np.asarray(loaded.vertices, dtype=float)
        if not np.all(np.isfinite(vertices)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(vertices), axis=1))[0])
            raise NonFiniteError(f"object mesh {path}: vertex {bad} is not finite ({vertices[bad]})")
        mesh = trimesh.Trimesh(vertices, np.asarray(loaded.faces), process=True)
        mesh.apply_scale(scale)
        check_object_size(np.asarray(mesh.extents, dtype=float), f"object mesh {path} (scale {scale:g})")
        mesh.merge_vertices()
        if not mesh.is_watertight:
            trimesh.repair.fill_holes(mesh)
        if not mesh.is_watertight and repair is MeshRepair.CONVEX_HULL:
            mesh = mesh.convex_hull
        if not mesh.is_watertight:
            raise InvalidInputError(
                f"object mesh {path}: not watertight (and holes could not be filled; repair=MeshRepair.CONVEX_HULL "
                "uses its convex hull)"
            )
        trimesh.repair.fix_normals(mesh)
        mesh.apply_translation(-mesh.center_mass)
        name = name or path.stem
        bottom = float(-mesh.bounds[0, 2])
        if position is None:
            position = np.array([1.5, 0.0, bottom])
        position = np.asarray(position, dtype=float).reshape(3)
        lift = position[2] - bottom
        if lift < -1e-3:
            raise InvalidInputError(f"position: the object would sink {-lift:.3f} m into the ground")
        if lift > 0.01:
            footprint = mesh.extents[:2] * 0.8
            support = Support.stand(lift, (float(footprint[0]), float(footprint[1])))
        else:
            support = Support.ground()
        return cls(
            name=name,
            mesh=mesh,
            mass=mass,
            friction=friction,
            rgba=rgba,
            support=support,
            default_position=position,
            prompt=prompt
            or default_prompt(f"the {name.replace('_', ' ')}", "grasps it firmly with both hands on its sides"),
            contact_regions=side_grasp_regions(mesh),
            collision=[CollisionShape(ShapeKind.CONVEX_HULL, np.zeros(3))],
        )


def side_grasp_regions(mesh: trimesh.Trimesh, height: float = 0.0) -> list[ContactRegion]:
    """Generic bimanual side grasp: the outermost mesh points along ±y through the line
    ``(0, ·, height)`` (object frame), normals from the hit faces. Left hand on +y."""
    regions = []
    span = float(np.max(np.abs(mesh.bounds))) * 4.0 + 1.0
    for hand, sign in ((Hand.LEFT, 1.0), (Hand.RIGHT, -1.0)):
        origin = np.array([[0.0, sign * span, height]])
        direction = np.array([[0.0, -sign, 0.0]])
        locations, _, faces = mesh.ray.intersects_location(origin, direction, multiple_hits=False)
        if len(locations) == 0:  # the line misses (e.g. a ring): fall back to the closest point
            target = np.array([[0.0, sign * mesh.bounds[1 if sign > 0 else 0, 1], height]])
            locations, _, faces = trimesh.proximity.closest_point(mesh, target)
        point = np.asarray(locations[0])
        normal = np.asarray(mesh.face_normals[faces[0]])
        regions.append(ContactRegion(f"{hand.value}_side", hand, point, normal, Approach.SIDE))
    return regions


def default_prompt(subject: str, grasp: str) -> str:
    """The video prompt of the paper's appendix for ``subject`` grasped as ``grasp``."""
    return (
        f"Fixed camera, the camera does not move. A Unitree G1 humanoid robot stands on the floor facing {subject}. "
        f"The robot walks steadily towards {subject}, stops in front of it, bends its body, {grasp}, "
        f"and then lifts it up and holds it stably in front of its chest. The object keeps its shape and size; "
        "realistic physics, smooth natural motion, no other people or objects appear."
    )


def __getattr__(name: str):
    """``OBJECT_NAMES`` and ``get_object`` live with the library's builders (:mod:`genhoi.object_library`)."""
    if name in ("OBJECT_NAMES", "get_object"):
        from . import object_library

        return getattr(object_library, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "SupportKind",
    "Support",
    "Hand",
    "Approach",
    "ContactRegion",
    "MeshRepair",
    "ShapeKind",
    "CollisionShape",
    "ObjectModel",
    "side_grasp_regions",
    "default_prompt",
]
