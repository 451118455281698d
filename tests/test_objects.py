"""The object library: the paper's dimensions and placements, watertight meshes, contact regions
on the surface (checked with trimesh proximity queries), collision primitives vs the mesh, and
user meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from genhoi.errors import FileFormatError, InvalidInputError, UnknownNameError
from genhoi.objects import (
    OBJECT_NAMES,
    Approach,
    Hand,
    MeshRepair,
    ObjectModel,
    ShapeKind,
    SupportKind,
    get_object,
)

PAPER = {  # sorted dimensions (m), centroid distance in front (m), centroid height (None: on the ground)
    "box": ((0.23, 0.26, 0.42), 1.8, 0.3),
    "chair": ((0.37, 0.37, 0.85), 1.6, None),
    "table": ((0.36, 0.60, 0.80), 1.5, None),
    "cylinder": ((0.40, 0.40, 0.70), 1.5, 0.9),
}


@pytest.fixture(scope="module", params=OBJECT_NAMES)
def model(request) -> ObjectModel:
    return get_object(request.param)


def test_names():
    assert set(OBJECT_NAMES) == set(PAPER)
    with pytest.raises(UnknownNameError, match="sofa"):
        get_object("sofa")


def test_paper_dimensions_and_placement(model):
    dims, distance, height = PAPER[model.name]
    np.testing.assert_allclose(np.sort(model.extents), dims, atol=1e-3)
    assert model.mesh.is_watertight and model.mesh.is_winding_consistent and model.mesh.volume > 0
    # the object frame's origin is the volume centroid
    np.testing.assert_allclose(model.mesh.center_mass, 0.0, atol=1e-9)
    np.testing.assert_allclose(model.default_position[:2], (distance, 0.0), atol=1e-12)
    if height is None:
        assert model.support.kind is SupportKind.GROUND and model.support.height == 0.0
        assert model.default_position[2] - model.bottom_offset == pytest.approx(0.0, abs=1e-9)
    else:
        assert model.support.kind is SupportKind.STAND
        assert model.default_position[2] == pytest.approx(height)
        # the stand's top is exactly under the object's bottom
        assert model.support.height == pytest.approx(height - model.bottom_offset)
    assert model.resting_height() == pytest.approx(model.default_position[2])
    assert 0.5 <= model.mass <= 5.0  # liftable by the G1's arms (25 N·m shoulder/elbow limits)


def test_contact_regions_lie_on_the_surface_with_outward_normals(model):
    hands = [region.hand for region in model.contact_regions]
    assert sorted(h.value for h in hands) == ["left", "right"]
    points = np.array([r.point for r in model.contact_regions])
    closest, distance, faces = trimesh.proximity.closest_point(model.mesh, points)
    np.testing.assert_array_less(distance, 2e-3)  # 64-gon cylinder vs the true circle: < 0.1 mm
    for region, face in zip(model.contact_regions, faces):
        assert np.linalg.norm(region.normal) == pytest.approx(1.0)
        if region.approach is Approach.HOOK:  # on an edge: the normal bisects the faces meeting there
            assert np.dot(region.normal, model.mesh.face_normals[face]) > 0.7
            assert not model.mesh.contains([region.point + 0.01 * region.normal])[0]  # outward ...
            assert model.mesh.contains([region.point - 0.01 * region.normal])[0]  # ... from the solid
        else:
            assert np.dot(region.normal, model.mesh.face_normals[face]) > 0.97
    left, right = model.contact_region(Hand.LEFT), model.contact_region(Hand.RIGHT)
    assert left.point[1] > right.point[1]  # the left hand is on the robot's left (+y)
    # reachable: the hands are 0.2–0.5 m apart and between knee and chest height
    assert 0.2 <= np.linalg.norm(left.point - right.point) <= 0.5
    for region in (left, right):
        height = region.point[2] + model.default_position[2]
        assert 0.25 <= height <= 1.1


def test_box_grasp_is_the_two_side_faces():
    box = get_object("box")
    np.testing.assert_allclose(box.extents, (0.23, 0.26, 0.42))  # deep x, wide y (between the hands), tall z
    left, right = box.contact_region(Hand.LEFT), box.contact_region(Hand.RIGHT)
    np.testing.assert_allclose(left.normal, (0, 1, 0))
    np.testing.assert_allclose(right.normal, (0, -1, 0))
    assert np.linalg.norm(left.point - right.point) == pytest.approx(0.26)


def test_grasp_styles():
    chair = get_object("chair")
    assert chair.contact_region(Hand.LEFT).approach != chair.contact_region(Hand.RIGHT).approach  # asymmetric
    assert abs(chair.contact_region(Hand.LEFT).point[2] - chair.contact_region(Hand.RIGHT).point[2]) > 0.15
    table = get_object("table")
    for hand in Hand:
        region = table.contact_region(hand)
        np.testing.assert_allclose(region.normal, (0, 0, -1))  # palms up, under the top
        assert region.point[2] < table.mesh.bounds[1, 2]
    cylinder = get_object("cylinder")
    for hand in Hand:
        assert cylinder.contact_region(hand).point[0] > 0  # beyond the midplane: enveloping


def test_collision_primitives_reproduce_the_mesh(model):
    assert all(shape.kind in (ShapeKind.BOX, ShapeKind.CYLINDER) for shape in model.collision)
    union = trimesh.boolean.union([shape.to_mesh() for shape in model.collision], engine="manifold")
    assert union.volume == pytest.approx(model.mesh.volume, rel=1e-3)
    np.testing.assert_allclose(union.bounds, model.mesh.bounds, atol=1e-6)


def test_inertia_of_the_box_matches_the_closed_form():
    box = get_object("box")
    a, b, c = box.extents
    expected = box.mass / 12.0 * np.array([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    np.testing.assert_allclose(np.diag(box.inertia()), expected, rtol=1e-9)


def test_default_pose_distance_override(model):
    pose = model.default_pose(distance=1.0)
    np.testing.assert_allclose(pose[:3, 3], (1.0, 0.0, model.default_position[2]))
    with pytest.raises(InvalidInputError):
        model.default_pose(distance=-1.0)


def test_user_mesh_file(tmp_path):
    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=3, radius=100.0).export(path)  # in millimetres
    ball = ObjectModel.from_mesh_file(path, mass=1.5, scale=1e-3)
    assert ball.name == "ball" and ball.mass == 1.5
    np.testing.assert_allclose(ball.extents, 0.2, atol=1e-3)
    assert ball.support.kind is SupportKind.GROUND
    assert ball.default_position[2] == pytest.approx(ball.bottom_offset)
    left, right = ball.contact_region(Hand.LEFT), ball.contact_region(Hand.RIGHT)
    assert left.point[1] == pytest.approx(0.1, abs=2e-3) and right.point[1] == pytest.approx(-0.1, abs=2e-3)
    assert left.normal[1] > 0.95 and right.normal[1] < -0.95
    assert [shape.kind for shape in ball.collision] == [ShapeKind.CONVEX_HULL]

    raised = ObjectModel.from_mesh_file(path, scale=1e-3, position=(1.2, 0.1, 0.6))
    assert raised.support.kind is SupportKind.STAND
    assert raised.support.height == pytest.approx(0.6 - raised.bottom_offset)
    with pytest.raises(InvalidInputError, match="sink"):
        ObjectModel.from_mesh_file(path, scale=1e-3, position=(1.2, 0.0, 0.0))


def test_user_mesh_errors(tmp_path):
    open_mesh = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) > 1)  # drop one face: a square hole
    assert not open_mesh.is_watertight
    path = tmp_path / "open.ply"
    open_mesh.export(path)
    repaired = ObjectModel.from_mesh_file(path)  # a simple hole is filled
    assert repaired.mesh.is_watertight
    torn = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    torn.update_faces(torn.triangles_center[:, 2] < 0.07)  # an open bowl: a big round hole, not fillable
    torn_path = tmp_path / "torn.ply"
    torn.export(torn_path)
    with pytest.raises(InvalidInputError, match="watertight"):
        ObjectModel.from_mesh_file(torn_path)
    hull = ObjectModel.from_mesh_file(torn_path, repair=MeshRepair.CONVEX_HULL)
    assert hull.mesh.is_watertight
    np.testing.assert_allclose(hull.extents, torn.extents, atol=1e-9)  # the bowl's hull: same bounding box
    bad = tmp_path / "bad.stl"
    bad.write_text("not a mesh at all")
    with pytest.raises(FileFormatError):
        ObjectModel.from_mesh_file(bad)
    with pytest.raises(InvalidInputError, match="mass"):
        ObjectModel.from_mesh_file(path, mass=0.0)


def test_min_stance_clearance_must_be_non_negative():
    box = get_object("box")
    assert box.min_stance_clearance == 0.0
    with pytest.raises(InvalidInputError, match="min_stance_clearance"):
        ObjectModel(
            box.name,
            box.mesh,
            box.mass,
            box.friction,
            box.rgba,
            box.support,
            box.default_position,
            box.prompt,
            box.contact_regions,
            box.collision,
            min_stance_clearance=-0.1,
        )
