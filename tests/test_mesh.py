"""genhoi.Mesh against trimesh as the oracle, on a box, a 1024-face cylinder and a non-convex chair."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import genhoi
from genhoi import Mesh
from genhoi.errors import InvalidInputError, MeshError, NonFiniteError, ShapeError

TOLERANCE = 1e-9


def chair_trimesh() -> trimesh.Trimesh:
    """A 0.37 × 0.37 × 0.85 m chair (seat, backrest, four legs): one watertight, non-convex solid."""
    parts = [trimesh.creation.box((0.37, 0.37, 0.05), trimesh.transformations.translation_matrix((0, 0, 0.45)))]
    for x in (-0.165, 0.165):
        for y in (-0.165, 0.165):
            leg = trimesh.transformations.translation_matrix((x, y, 0.225))
            parts.append(trimesh.creation.box((0.04, 0.04, 0.45), leg))
    parts.append(trimesh.creation.box((0.37, 0.04, 0.40), trimesh.transformations.translation_matrix((0, 0.165, 0.65))))
    try:
        chair = trimesh.boolean.union(parts, engine="manifold")
    except (ImportError, ValueError):  # no manifold3d: separate the parts so their union is disjoint
        parts[1:5] = [p.apply_translation((0, 0, -0.001)) for p in parts[1:5]]
        parts[5].apply_translation((0, 0.001, 0.001))
        chair = trimesh.util.concatenate(parts)
    assert chair.is_watertight and chair.is_winding_consistent and chair.volume > 0
    return chair


MESHES = {
    "box": trimesh.creation.box((0.23, 0.26, 0.42)),
    "cylinder": trimesh.creation.cylinder(radius=0.2, height=0.7, sections=256),
    "chair": chair_trimesh(),
}


@pytest.fixture(scope="module", params=sorted(MESHES))
def pair(request) -> tuple[trimesh.Trimesh, Mesh]:
    tm = MESHES[request.param]
    return tm, Mesh.from_trimesh(tm)


def sample_box(tm: trimesh.Trimesh, count: int, seed: int, margin: float = 0.15) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lower, upper = tm.bounds
    return rng.uniform(lower - margin, upper + margin, size=(count, 3))


def random_rays(tm: trimesh.Trimesh, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Rays from a sphere around the mesh towards random points of its bounding box."""
    rng = np.random.default_rng(seed)
    centre = tm.bounds.mean(axis=0)
    radius = 2.0 * np.linalg.norm(tm.extents)
    origins = rng.normal(size=(count, 3))
    origins = centre + radius * origins / np.linalg.norm(origins, axis=1, keepdims=True)
    targets = sample_box(tm, count, seed + 1, margin=0.0)
    return origins, targets - origins


def exact_distances(tm: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distances to the surface by brute force: trimesh's exact point-triangle routine on every face.

    (``trimesh.proximity.closest_point`` breaks near-ties between faces with a loose tolerance and
    can be ~1e-6 m off, so it is only a loose cross-check.)"""
    triangles = tm.triangles
    out = np.empty(len(points))
    for k, point in enumerate(points):
        closest = trimesh.triangles.closest_point(triangles, np.broadcast_to(point, (len(triangles), 3)))
        out[k] = np.linalg.norm(closest - point, axis=1).min()
    return out


def trimesh_hits(tm: trimesh.Trimesh, origins: np.ndarray, directions: np.ndarray) -> list[np.ndarray]:
    """Per ray, the sorted distances of all of trimesh's intersections."""
    locations, rays, _ = tm.ray.intersects_location(origins, directions, multiple_hits=True)
    if len(rays) == 0:
        return [np.zeros(0) for _ in origins]
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    distances = np.einsum("ij,ij->i", locations - origins[rays], unit[rays])
    return [np.sort(distances[rays == k]) for k in range(len(origins))]


def test_meshes_are_closed(pair):
    tm, mesh = pair
    assert mesh.is_closed and mesh.topology == "closed" and mesh.winding == "outward"
    assert mesh.faces.shape == tm.faces.shape and len(mesh.degenerate_faces) == 0
    np.testing.assert_allclose(mesh.bounds, tm.bounds, atol=1e-12)
    assert len(MESHES["cylinder"].faces) == 1024


def test_closest_points_match_trimesh(pair):
    tm, mesh = pair
    points = sample_box(tm, 300, seed=1)
    expected_points, proximity_distances, _ = trimesh.proximity.closest_point(tm, points)
    found, distances = mesh.closest_points(points)
    np.testing.assert_allclose(distances, exact_distances(tm, points), atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(distances, proximity_distances, atol=1e-5, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(found - points, axis=1), distances, atol=1e-12)
    details = mesh.closest(points)
    # The returned point lies on the returned face.
    on_face = trimesh.triangles.closest_point(tm.triangles[details.triangles], found)
    np.testing.assert_allclose(on_face, found, atol=1e-12)
    # Where the closest point is unique (not a tie between faces) it agrees with trimesh's.
    unique = np.linalg.norm(expected_points - found, axis=1) < 1e-6
    assert unique.mean() > 0.9


def test_inside_and_signed_distance_match_trimesh(pair):
    tm, mesh = pair
    points = sample_box(tm, 400, seed=2, margin=0.05)
    _, distances, _ = trimesh.proximity.closest_point(tm, points)
    clear = distances > 1e-6  # trimesh's ray-based test is unreliable on the surface itself
    expected = tm.contains(points)
    inside = mesh.contains(points)
    assert inside.dtype == bool and inside.shape == (400,)
    np.testing.assert_array_equal(inside[clear], expected[clear])
    assert 0.05 < expected.mean() < 0.95  # both outcomes are exercised
    signed = mesh.signed_distance(points)
    expected_signed = np.where(expected, -1.0, 1.0) * exact_distances(tm, points)
    np.testing.assert_allclose(signed[clear], expected_signed[clear], atol=TOLERANCE)
    np.testing.assert_array_equal(mesh.closest(points).inside, inside)


def test_last_and_first_hits_match_trimesh(pair):
    tm, mesh = pair
    origins, directions = random_rays(tm, 300, seed=3)
    expected = trimesh_hits(tm, origins, directions)
    last = mesh.cast(origins, directions, selection=genhoi.RaySelection.LAST)
    first = mesh.cast(origins, directions)
    expected_hit = np.array([len(e) > 0 for e in expected])
    np.testing.assert_array_equal(last.hit, expected_hit)
    np.testing.assert_array_equal(first.hit, expected_hit)
    assert expected_hit.mean() > 0.5
    far = np.array([e[-1] for e in expected if len(e)])
    near = np.array([e[0] for e in expected if len(e)])
    np.testing.assert_allclose(last.distances[expected_hit], far, atol=TOLERANCE, rtol=0)
    np.testing.assert_allclose(first.distances[expected_hit], near, atol=TOLERANCE, rtol=0)
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    np.testing.assert_allclose(
        last.points[expected_hit], origins[expected_hit] + far[:, None] * unit[expected_hit], atol=TOLERANCE
    )
    assert np.isnan(last.points[~expected_hit]).all() and (last.triangles[~expected_hit] == -1).all()
    points, hit = mesh.ray_last_hits(origins, directions)
    np.testing.assert_array_equal(hit, expected_hit)
    np.testing.assert_array_equal(points, last.points)


def test_all_hits_match_trimesh(pair):
    tm, mesh = pair
    origins, directions = random_rays(tm, 60, seed=4)
    expected = trimesh_hits(tm, origins, directions)
    for origin, direction, distances in zip(origins, directions, expected):
        hits = mesh.ray_all_hits(origin, direction)
        assert len(hits) == len(distances)
        np.testing.assert_allclose(hits.distances, distances, atol=TOLERANCE)
        assert np.all(np.diff(hits.distances) >= 0)
        if len(hits):
            on_face = trimesh.triangles.closest_point(tm.triangles[hits.triangles], hits.points)
            np.testing.assert_allclose(on_face, hits.points, atol=1e-12)


def test_max_distance_limits_hits():
    mesh = Mesh.from_trimesh(MESHES["box"])  # x ∈ [-0.115, 0.115]
    origin, direction = np.array([-1.0, 0.01, 0.02]), np.array([1.0, 0.0, 0.0])
    assert mesh.ray_last_hits(origin, direction)[0][0] == pytest.approx(0.115, abs=1e-12)
    assert mesh.ray_last_hits(origin, direction, max_distance=1.0)[0][0] == pytest.approx(-0.115, abs=1e-12)
    point, hit = mesh.ray_first_hits(origin, direction, max_distance=0.8)
    assert not hit and np.isnan(point).all()
    assert len(mesh.ray_all_hits(origin, direction, max_distance=1.0)) == 1


def random_pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    pose = trimesh.transformations.rotation_matrix(rng.uniform(0, math.tau), axis)
    pose[:3, 3] = rng.uniform(-2, 2, size=3)
    return pose


def test_world_frame_queries_apply_the_pose(pair):
    tm, mesh = pair
    pose = random_pose(5)
    moved = tm.copy().apply_transform(pose)
    points = sample_box(moved, 200, seed=6)
    found, distances = mesh.closest_points(points, pose=pose)
    np.testing.assert_allclose(distances, exact_distances(moved, points), atol=TOLERANCE)
    np.testing.assert_allclose(np.linalg.norm(found - points, axis=1), distances, atol=1e-9)
    local = trimesh.transform_points(points, np.linalg.inv(pose))
    np.testing.assert_array_equal(mesh.contains(points, pose=pose), mesh.contains(local))
    origins, directions = random_rays(moved, 100, seed=7)
    last = mesh.cast(origins, directions, pose=pose, selection="last")
    expected = trimesh_hits(moved, origins, directions)
    hit = np.array([len(e) > 0 for e in expected])
    np.testing.assert_array_equal(last.hit, hit)
    np.testing.assert_allclose(last.distances[hit], [e[-1] for e in expected if len(e)], atol=TOLERANCE)


def test_single_queries_have_scalar_results(pair):
    tm, mesh = pair
    points = sample_box(tm, 5, seed=8)
    batch_points, batch_distances = mesh.closest_points(points)
    for k, p in enumerate(points):
        point, distance = mesh.closest_points(p)
        assert point.shape == (3,) and isinstance(distance, float)
        np.testing.assert_array_equal(point, batch_points[k])
        assert distance == batch_distances[k]
        assert isinstance(mesh.contains(p), bool) and isinstance(mesh.signed_distance(p), float)
        single = mesh.closest(list(p))  # lists are accepted
        assert isinstance(single.triangles, int) and isinstance(single.inside, bool)
    origin = np.array([0.0, 0.0, 3.0])
    point, hit = mesh.ray_last_hits(origin, [0.0, 0.0, -1.0])
    assert hit and point.shape == (3,)
    np.testing.assert_allclose(point, mesh.ray_all_hits(origin, [0.0, 0.0, -1.0]).points[-1], atol=1e-12)
    # Fortran-ordered and strided inputs are read in row-major order.
    np.testing.assert_array_equal(mesh.closest_points(np.asfortranarray(points))[1], batch_distances)
    strided = np.zeros((len(points), 6))
    strided[:, ::2] = points
    np.testing.assert_array_equal(mesh.closest_points(strided[:, ::2])[1], batch_distances)
    # One origin shared by many directions.
    directions = sample_box(tm, 10, seed=9) - origin
    shared = mesh.cast(origin, directions, selection=genhoi.RaySelection.LAST)
    separate = mesh.cast(np.tile(origin, (10, 1)), directions, selection=genhoi.RaySelection.LAST)
    np.testing.assert_array_equal(shared.points, separate.points)


coordinate = st.floats(-0.8, 0.8, allow_nan=False)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(x=coordinate, y=coordinate, z=st.floats(-0.2, 1.1, allow_nan=False))
def test_property_closest_point_on_chair(x, y, z):
    tm, mesh = MESHES["chair"], CHAIR
    point = np.array([x, y, z])
    found, distance = mesh.closest_points(point)
    expected = exact_distances(tm, point[None])[0]
    assert abs(distance - expected) <= TOLERANCE
    sign = mesh.signed_distance(point)
    assert abs(abs(sign) - distance) <= 1e-15
    if distance > 1e-6:
        assert (sign < 0) == bool(tm.contains(point[None])[0])


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    theta=st.floats(0.0, math.pi, allow_nan=False),
    phi=st.floats(0.0, math.tau, allow_nan=False),
    target=st.tuples(coordinate, coordinate, st.floats(0.0, 0.9, allow_nan=False)),
)
def test_property_last_hit_on_chair(theta, phi, target):
    tm, mesh = MESHES["chair"], CHAIR
    origin = 2.0 * np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
    origin[2] += 0.4
    direction = np.asarray(target) * 0.5 - origin
    expected = trimesh_hits(tm, origin[None], direction[None])[0]
    hits = mesh.ray_all_hits(origin, direction)
    point, hit = mesh.ray_last_hits(origin, direction)
    if len(expected) == 0:
        assert not hit and len(hits) == 0
        return
    assert hit
    distance = np.linalg.norm(point - origin)
    assert abs(distance - expected[-1]) <= TOLERANCE
    assert abs(hits.distances[-1] - expected[-1]) <= TOLERANCE
    assert abs(hits.distances[0] - expected[0]) <= TOLERANCE


CHAIR = Mesh.from_trimesh(MESHES["chair"])


def test_files_round_trip(tmp_path):
    tm = MESHES["chair"]
    points = sample_box(tm, 50, seed=10)
    expected = exact_distances(tm, points)
    for suffix in ("stl", "obj", "ply"):
        path = tmp_path / f"chair.{suffix}"
        tm.export(path)
        mesh = Mesh.from_file(path)
        assert mesh.is_closed, suffix
        np.testing.assert_allclose(mesh.closest_points(points)[1], expected, atol=1e-6)  # text formats round
    with pytest.raises(FileNotFoundError):
        Mesh.from_file(tmp_path / "missing.stl")
    (tmp_path / "broken.ply").write_text("not a mesh")
    with pytest.raises(genhoi.FileFormatError):
        Mesh.from_file(tmp_path / "broken.ply")


def test_pickle_and_trimesh_round_trip():
    import pickle

    mesh = CHAIR
    copy = pickle.loads(pickle.dumps(mesh))
    assert type(copy) is Mesh and copy.is_closed
    points = sample_box(MESHES["chair"], 20, seed=12)
    np.testing.assert_array_equal(copy.closest_points(points)[1], mesh.closest_points(points)[1])
    np.testing.assert_array_equal(mesh.to_trimesh().faces, mesh.faces)


def test_bad_meshes_raise_typed_errors():
    box = MESHES["box"]
    with pytest.raises(MeshError, match="no vertices"):
        Mesh(np.zeros((0, 3)), box.faces)
    with pytest.raises(MeshError, match="no faces"):
        Mesh(box.vertices, np.zeros((0, 3), dtype=int))
    nan = box.vertices.copy()
    nan[2, 1] = np.nan
    with pytest.raises(NonFiniteError):
        Mesh(nan, box.faces)
    with pytest.raises(MeshError, match="only 8 vertices"):
        Mesh(box.vertices, np.vstack([box.faces, [[0, 1, 8]]]))
    with pytest.raises(MeshError):
        Mesh(box.vertices, np.vstack([box.faces, [[0, -1, 2]]]))
    with pytest.raises(ShapeError):
        Mesh(box.vertices[:, :2], box.faces)
    with pytest.raises(MeshError, match="degenerate"):
        Mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]])
    assert issubclass(MeshError, InvalidInputError) and issubclass(MeshError, ValueError)
    mesh = Mesh.from_trimesh(box)
    with pytest.raises(NonFiniteError):
        mesh.closest_points([np.nan, 0, 0])
    with pytest.raises(ShapeError):
        mesh.closest_points(np.zeros((4, 2)))
    with pytest.raises(InvalidInputError):
        mesh.ray_first_hits([0, 0, 0], [0, 0, 0])
    with pytest.raises(InvalidInputError):
        mesh.ray_first_hits([0, 0, 0], [1, 0, 0], max_distance=-1.0)
    with pytest.raises(ShapeError):
        mesh.cast(np.zeros((3, 3)), np.ones((4, 3)))
    with pytest.raises(ShapeError):
        mesh.closest_points([0, 0, 0], pose=np.eye(3))


def test_degenerate_faces_are_reported_and_open_meshes_refuse_containment():
    box = MESHES["box"]
    faces = np.vstack([box.faces, [[0, 0, 1], [2, 3, 3]]])
    mesh = Mesh(box.vertices, faces)
    np.testing.assert_array_equal(mesh.degenerate_faces, [12, 13])
    assert mesh.is_closed
    open_mesh = Mesh(box.vertices, box.faces[:-1])
    assert open_mesh.topology == "open" and not open_mesh.is_closed
    with pytest.raises(MeshError, match="closed"):
        open_mesh.contains([0.0, 0.0, 0.0])
    with pytest.raises(MeshError, match="closed"):
        open_mesh.signed_distance(np.zeros((2, 3)))
    assert not open_mesh.closest([0.0, 0.0, 0.0]).inside
    inward = Mesh(box.vertices, box.faces[:, ::-1])
    assert inward.winding == "inward" and inward.contains([0.0, 0.0, 0.0])
    assert "12 faces" in repr(Mesh.from_trimesh(box))


@pytest.mark.parametrize("name", ["box", "chair", "table", "cylinder"])
def test_object_library_meshes_are_closed_for_genhoi(name):
    from genhoi.objects import get_object

    tm = get_object(name).mesh
    mesh = Mesh.from_trimesh(tm)
    assert mesh.is_closed and mesh.winding == "outward", mesh
    points = sample_box(tm, 100, seed=11, margin=0.05)
    clear = exact_distances(tm, points) > 1e-6
    np.testing.assert_array_equal(mesh.contains(points)[clear], tm.contains(points)[clear])
