"""Triangle meshes and their contact-geometry queries (computed by the Rust core on parry).

:class:`Mesh` is built from ``vertices (n, 3)`` (m) and ``faces (m, 3)`` (vertex indices), or read
from an OBJ / STL / PLY file through trimesh. It validates its input (non-empty, finite, indices
in range — else :class:`~genhoi.errors.MeshError` / :class:`~genhoi.errors.NonFiniteError`) and
reports zero-area faces in :attr:`Mesh.degenerate_faces` (they are left out of the queries).

Queries (all in metres):

- :meth:`Mesh.closest_points` — closest surface points and distances; :meth:`Mesh.closest` adds
  the face index and the inside flag (:class:`ClosestPoints`).
- :meth:`Mesh.ray_first_hits` / :meth:`Mesh.ray_last_hits` — the nearest / farthest intersection
  of each ray within ``max_distance``; :meth:`Mesh.cast` adds distances and faces
  (:class:`RayHits`); :meth:`Mesh.ray_all_hits` lists every intersection of one ray (:class:`RayIntersections`).
- :meth:`Mesh.contains` / :meth:`Mesh.signed_distance` — for closed meshes only; the signed
  distance is **negative inside**. Inside is decided with angle-weighted pseudo-normals at the
  closest point (exact for closed, consistently wound, non-self-intersecting meshes; points on
  the surface count as inside). A closed mesh is one whose every edge is shared by exactly two
  faces of opposite winding (after merging bit-identical vertices); inward winding is detected
  and corrected.

Every query accepts one point ``(3,)`` — answering with scalars and ``(3,)`` arrays — or a batch
``(N, 3)``, answered with arrays and computed in parallel with the GIL released. ``pose`` is an
optional 4×4 rigid ``world_from_mesh`` (the object pose): with it, inputs and outputs are
world-frame; a scale, shear, reflection or non-``[0, 0, 0, 1]`` last row is refused
(:class:`~genhoi.errors.InvalidInputError`). Each query is one core call with that optional pose
(``genhoi._core.Mesh``, which this class wraps).
Ray directions need not be unit length; distances along rays are metric. Rays that miss give NaN
points (and distances), ``hit = False`` and face ``-1``.
"""

from __future__ import annotations

import enum
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import _core
from .errors import FileFormatError, InvalidInputError

if TYPE_CHECKING:
    import trimesh

__all__ = ["Mesh", "ClosestPoints", "RayHits", "RayIntersections", "RaySelection"]


class RaySelection(enum.Enum):
    """Which intersection of a ray :meth:`Mesh.cast` keeps."""

    FIRST = "first"
    """The nearest intersection."""
    LAST = "last"
    """The farthest intersection within ``max_distance`` (where a ray leaves the object)."""


@dataclass(frozen=True)
class ClosestPoints:
    """Closest surface points of query points.

    For one query point ``(3,)`` the fields are a ``(3,)`` point, a float, an int and a bool;
    for ``(N, 3)`` they are arrays ``(N, 3)``, ``(N,)``, ``(N,)`` int64 and ``(N,)`` bool.

    Attributes:
        points: closest surface points (m; world frame when a pose was given).
        distances: unsigned distances to them (m).
        triangles: indices of the faces that hold them.
        inside: the query point is inside the closed mesh (or on it); always False when open.
    """

    points: np.ndarray
    distances: np.ndarray | float
    triangles: np.ndarray | int
    inside: np.ndarray | bool

    @property
    def signed_distances(self) -> np.ndarray | float:
        """Distances signed negative inside (m)."""
        if np.ndim(self.distances) == 0:
            return -self.distances if self.inside else self.distances
        return np.where(self.inside, -np.asarray(self.distances), self.distances)


@dataclass(frozen=True)
class RayHits:
    """One selected intersection per ray (see :class:`RaySelection`).

    Attributes:
        points: ``(N, 3)`` (or ``(3,)``) intersection points, NaN for misses (m).
        distances: ``(N,)`` distances along the rays from their origins, NaN for misses (m).
        triangles: ``(N,)`` indices of the faces hit, -1 for misses.
        hit: ``(N,)`` bool, whether each ray hit the mesh.
    """

    points: np.ndarray
    distances: np.ndarray | float
    triangles: np.ndarray | int
    hit: np.ndarray | bool


@dataclass(frozen=True)
class RayIntersections:
    """Every intersection of one ray, nearest first (a ray through an edge or vertex lists one
    intersection per face there).

    Attributes:
        points: ``(K, 3)`` intersection points (m).
        distances: ``(K,)`` distances from the ray origin (m), ascending.
        triangles: ``(K,)`` indices of the faces hit.
    """

    points: np.ndarray
    distances: np.ndarray
    triangles: np.ndarray

    def __len__(self) -> int:
        return len(self.distances)


class Mesh:
    """A validated triangle mesh with its BVH (see the module docstring for the conventions).

    Wraps the Rust core's mesh (``genhoi._core.Mesh``, one query per method with an optional
    ``pose``); this class gives the query results their names.

    Args:
        vertices: ``(n, 3)`` vertex positions (m, mesh frame).
        faces: ``(m, 3)`` vertex indices per face, counter-clockwise seen from outside for a
            closed mesh (the reverse is detected). Float arrays are accepted only with integral
            values.

    Raises:
        MeshError: no vertices or faces, an index out of range, or only zero-area faces.
        NonFiniteError: a vertex coordinate is NaN or infinite.
        ShapeError: an array is not ``(·, 3)``.
        InvalidInputError: a non-integral face index; a ``pose`` that is not rigid (scale, shear,
            reflection or a last row other than ``[0, 0, 0, 1]``).
    """

    __slots__ = ("_core",)

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self._core = _core.Mesh(vertices, faces)

    # -- construction and export ---------------------------------------------------------------
    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh) -> Mesh:
        """A mesh with the vertices and faces of a ``trimesh.Trimesh``."""
        return cls(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64))

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Mesh:
        """Reads an OBJ, STL or PLY file (through trimesh; a multi-body file is concatenated).

        Raises:
            FileNotFoundError: the file does not exist.
            FileFormatError: trimesh cannot read it as a triangle mesh.
            NonFiniteError: a vertex is NaN or infinite (refused, never dropped).
        """
        import trimesh

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"mesh file not found: {path}")
        try:  # unprocessed: trimesh's processing would silently drop non-finite vertices (the core refuses them)
            loaded = trimesh.load(path, force="mesh", process=False)
        except Exception as error:  # trimesh raises many unrelated types
            raise FileFormatError(f"{path}: cannot read a triangle mesh ({error})") from error
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise FileFormatError(f"{path}: no triangles found")
        return cls.from_trimesh(loaded)

    def __reduce__(self):
        """Pickles as its vertices and faces (the BVH is rebuilt on load)."""
        return (type(self), (self.vertices, self.faces))

    def to_trimesh(self) -> trimesh.Trimesh:
        """The mesh as a ``trimesh.Trimesh`` (vertices and faces as given, unprocessed)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def __repr__(self) -> str:
        return repr(self._core)

    # -- properties ----------------------------------------------------------------------------
    @property
    def vertices(self) -> np.ndarray:
        """``(n, 3)`` vertices as given (m, mesh frame)."""
        return self._core.vertices

    @property
    def faces(self) -> np.ndarray:
        """``(m, 3)`` int64 faces as given."""
        return self._core.faces

    @property
    def degenerate_faces(self) -> np.ndarray:
        """Indices of the zero-area faces, left out of the queries."""
        return self._core.degenerate_faces

    @property
    def topology(self) -> str:
        """``"closed"`` or ``"open"``."""
        return self._core.topology

    @property
    def winding(self) -> str:
        """``"outward"``, ``"inward"`` (re-wound internally) or ``"undefined"`` (open mesh)."""
        return self._core.winding

    @property
    def is_closed(self) -> bool:
        """Whether containment and signed distance are defined."""
        return self._core.is_closed

    @property
    def bounds(self) -> np.ndarray:
        """``(2, 3)`` axis-aligned bounds ``[min, max]`` (m, mesh frame)."""
        return self._core.bounds

    # -- queries -------------------------------------------------------------------------------
    def closest(self, points: np.ndarray, pose: np.ndarray | None = None) -> ClosestPoints:
        """Closest surface points with their faces and inside flags (see :class:`ClosestPoints`)."""
        return ClosestPoints(*self._core.closest(points, pose))

    def closest_points(
        self, points: np.ndarray, pose: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | float]:
        """Closest surface points and their distances: ``(3,)`` → ``((3,), float)``, ``(N, 3)`` →
        ``((N, 3), (N,))`` (m)."""
        found = self._core.closest(points, pose)
        return found[0], found[1]

    def cast(
        self,
        origins: np.ndarray,
        directions: np.ndarray,
        max_distance: float = math.inf,
        pose: np.ndarray | None = None,
        selection: RaySelection = RaySelection.FIRST,
    ) -> RayHits:
        """Casts rays ``(N, 3)`` / ``(3,)`` (an origin or a direction may be shared by all rays)
        and keeps the first or last intersection of each (see :class:`RayHits`)."""
        return RayHits(*self._core.cast(origins, directions, _distance(max_distance), pose, _selection(selection)))

    def ray_first_hits(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: float = math.inf,
        pose: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | bool]:  # fmt: skip
        """Nearest hit of each ray: ``(points, hit)``; misses give NaN points."""
        return self._points_and_hit(origins, directions, max_distance, pose, RaySelection.FIRST)

    def ray_last_hits(
        self, origins: np.ndarray, directions: np.ndarray, max_distance: float = math.inf,
        pose: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray | bool]:  # fmt: skip
        """Farthest hit of each ray within ``max_distance``: ``(points, hit)``; misses give NaN points."""
        return self._points_and_hit(origins, directions, max_distance, pose, RaySelection.LAST)

    def _points_and_hit(self, origins, directions, max_distance, pose, selection: RaySelection):
        hits = self.cast(origins, directions, max_distance, pose, selection)
        return hits.points, hits.hit

    def ray_all_hits(
        self,
        origin: np.ndarray,
        direction: np.ndarray,
        max_distance: float = math.inf,
        pose: np.ndarray | None = None,
    ) -> RayIntersections:
        """Every intersection of one ray within ``max_distance``, nearest first."""
        return RayIntersections(*self._core.ray_all_hits(origin, direction, _distance(max_distance), pose))

    def contains(self, points: np.ndarray, pose: np.ndarray | None = None) -> np.ndarray | bool:
        """Inside test of a closed mesh (surface points count as inside): ``(3,)`` → bool,
        ``(N, 3)`` → ``(N,)`` bool. Raises :class:`~genhoi.errors.MeshError` for an open mesh."""
        return self._core.contains(points, pose)

    def signed_distance(self, points: np.ndarray, pose: np.ndarray | None = None) -> np.ndarray | float:
        """Distance to a closed mesh, negative inside (m): ``(3,)`` → float, ``(N, 3)`` → ``(N,)``.
        Raises :class:`~genhoi.errors.MeshError` for an open mesh."""
        return self._core.signed_distance(points, pose)


def _selection(selection: RaySelection | str) -> str:
    try:
        return RaySelection(selection).value
    except ValueError:
        raise InvalidInputError(f"selection: 'first' or 'last', got {selection!r}") from None


def _distance(max_distance: float) -> float:
    real = isinstance(max_distance, (int, float, np.integer, np.floating))
    if isinstance(max_distance, (bool, np.bool_)) or not real:
        raise InvalidInputError(f"max_distance: expected a number (m), got {type(max_distance).__name__}")
    return float(max_distance)
