//! Unit tests of [`super::Mesh`]: the kernels against parry, closed forms, frames, errors.

use super::*;
use crate::test_support::Lcg;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query::Ray;

/// Axis-aligned box `[-h, h]`, 12 outward-wound triangles.
fn cuboid(h: [f64; 3]) -> Mesh {
    let mut vertices = Vec::new();
    for i in 0..8 {
        vertices.push(Point3::new(
            if i & 1 == 0 { -h[0] } else { h[0] },
            if i & 2 == 0 { -h[1] } else { h[1] },
            if i & 4 == 0 { -h[2] } else { h[2] },
        ));
    }
    let faces = [
        [0, 2, 1],
        [1, 2, 3], // z−
        [4, 5, 6],
        [5, 7, 6], // z+
        [0, 1, 4],
        [1, 5, 4], // y−
        [2, 6, 3],
        [3, 6, 7], // y+
        [0, 4, 2],
        [2, 4, 6], // x−
        [1, 3, 5],
        [3, 7, 5], // x+
    ];
    Mesh::new(&vertices, &faces).unwrap()
}

/// Closed-form distance from `p` to the surface of the box `[-h, h]`, signed negative inside.
fn box_signed_distance(h: [f64; 3], p: &Point3<f64>) -> f64 {
    let q = Vector3::new(p.x.abs() - h[0], p.y.abs() - h[1], p.z.abs() - h[2]);
    let outside = Vector3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0)).norm();
    outside + q.x.max(q.y).max(q.z).min(0.0)
}

/// A point uniform in the box `[lower, upper)`.
fn point_in(rng: &mut Lcg, lower: [f64; 3], upper: [f64; 3]) -> Point3<f64> {
    Point3::new(
        rng.range(lower[0], upper[0]),
        rng.range(lower[1], upper[1]),
        rng.range(lower[2], upper[2]),
    )
}

#[test]
fn closest_point_kernel_agrees_with_parry() {
    // A closed, non-convex mesh: two boxes of different sizes, one rotated, side by side.
    let small = cuboid([0.1, 0.05, 0.2]);
    let large = cuboid([0.15, 0.2, 0.1]);
    let pose = Isometry3::from_parts(
        Translation3::new(0.4, 0.05, 0.0),
        UnitQuaternion::from_euler_angles(0.4, 0.2, -0.7),
    );
    let mut vertices = small.vertices().to_vec();
    vertices.extend(large.vertices().iter().map(|v| pose.transform_point(v)));
    let mut faces = small.faces().to_vec();
    faces.extend(large.faces().iter().map(|f| f.map(|i| i + 8)));
    let mesh = Mesh::new(&vertices, &faces).unwrap();
    let mut rng = Lcg(13);
    for _ in 0..2000 {
        let p = point_in(&mut rng, [-0.4, -0.5, -0.5], [0.6, 0.5, 0.5]);
        let ours = mesh.closest_point(&p, None).unwrap();
        let (point, inside) = mesh.closest_local_parry(&p).unwrap();
        assert!(
            (ours.distance - nalgebra::distance(&point, &p)).abs() < 1e-12,
            "{p:?}"
        );
        if ours.distance > 1e-9 {
            assert_eq!(ours.inside, inside, "{p:?}");
        }
    }
}

#[test]
fn axis_aligned_rays_through_vertices_and_edges_hit() {
    let mesh = cuboid([0.1, 0.2, 0.3]);
    for (origin, direction, distance) in [
        (Point3::new(0.1, 0.2, 1.0), -Vector3::z(), 0.7), // through a corner
        (Point3::new(0.0, 0.0, 1.0), -Vector3::z(), 0.7), // through the diagonal edge of a face
        (Point3::new(0.1, 0.0, 1.0), -Vector3::z(), 0.7), // along a side face's plane
        (Point3::new(-1.0, 0.2, 0.0), Vector3::x(), 0.9), // along an edge's line
    ] {
        let first = mesh
            .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::First, None)
            .unwrap();
        assert!(
            (first.unwrap().distance - distance).abs() < 1e-12,
            "{origin:?} {direction:?}"
        );
        let last = mesh
            .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::Last, None)
            .unwrap();
        assert!(
            last.unwrap().distance > distance,
            "{origin:?} {direction:?}"
        );
    }
}

#[test]
fn ray_kernel_agrees_with_parry() {
    let mesh = cuboid([0.1, 0.2, 0.3]);
    let mut rng = Lcg(17);
    for _ in 0..2000 {
        let origin = point_in(&mut rng, [-1.0; 3], [1.0; 3]);
        let target = point_in(&mut rng, [-0.15, -0.25, -0.35], [0.15, 0.25, 0.35]);
        let direction = (target - origin).normalize();
        let ours = mesh
            .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::First, None)
            .unwrap()
            .map(|h| h.distance);
        match (ours, mesh.first_hit_parry(&Ray::new(origin, direction))) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-12, "{origin:?} {direction:?}"),
            (None, None) => {}
            other => panic!("{origin:?} {direction:?}: {other:?}"),
        }
    }
}

#[test]
fn box_is_closed_and_outward() {
    let mesh = cuboid([0.1, 0.2, 0.3]);
    assert_eq!(mesh.topology(), Topology::Closed);
    assert_eq!(mesh.winding(), Winding::Outward);
    assert!(mesh.degenerate_faces().is_empty());
}

#[test]
fn closest_point_and_signed_distance_match_closed_form() {
    let h = [0.1, 0.2, 0.3];
    let mesh = cuboid(h);
    let mut rng = Lcg(7);
    for _ in 0..500 {
        let p = point_in(&mut rng, [-0.5; 3], [0.5; 3]);
        let expected = box_signed_distance(h, &p);
        let found = mesh.closest_point(&p, None).unwrap();
        assert!(
            (found.signed_distance() - expected).abs() < 1e-12,
            "{p:?}: {found:?} vs {expected}"
        );
        assert!((nalgebra::distance(&found.point, &p) - found.distance).abs() < 1e-12);
        assert_eq!(mesh.contains(&p, None).unwrap(), expected <= 0.0);
    }
}

#[test]
fn inward_winding_is_detected_and_corrected() {
    let reference = cuboid([0.1, 0.2, 0.3]);
    let flipped: Vec<[u32; 3]> = reference
        .faces()
        .iter()
        .map(|f| [f[0], f[2], f[1]])
        .collect();
    let mesh = Mesh::new(reference.vertices(), &flipped).unwrap();
    assert_eq!(mesh.winding(), Winding::Inward);
    assert!(mesh.contains(&Point3::origin(), None).unwrap());
    assert!(!mesh.contains(&Point3::new(0.0, 0.0, 0.5), None).unwrap());
}

#[test]
fn first_last_and_all_ray_hits_on_a_box() {
    let mesh = cuboid([0.1, 0.2, 0.3]);
    let origin = Point3::new(-1.0, 0.05, 0.02);
    let direction = Vector3::new(2.0, 0.0, 0.0); // not unit: distances are still metric
    let first = mesh
        .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::First, None)
        .unwrap()
        .unwrap();
    let last = mesh
        .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::Last, None)
        .unwrap()
        .unwrap();
    assert!((first.distance - 0.9).abs() < 1e-12 && (first.point.x + 0.1).abs() < 1e-12);
    assert!((last.distance - 1.1).abs() < 1e-12 && (last.point.x - 0.1).abs() < 1e-12);
    let all = mesh
        .ray_hits(&origin, &direction, f64::INFINITY, None)
        .unwrap();
    assert_eq!(all.len(), 2);
    assert!((all[0].distance - 0.9).abs() < 1e-12 && (all[1].distance - 1.1).abs() < 1e-12);
    // Within max_distance only the entry is reached.
    let short = mesh
        .cast_ray(&origin, &direction, 1.0, RayEnd::Last, None)
        .unwrap()
        .unwrap();
    assert!((short.distance - 0.9).abs() < 1e-12);
    assert!(mesh
        .cast_ray(&origin, &direction, 0.5, RayEnd::First, None)
        .unwrap()
        .is_none());
    // Pointing away: no hit.
    assert!(mesh
        .cast_ray(&origin, &(-direction), f64::INFINITY, RayEnd::Last, None)
        .unwrap()
        .is_none());
    // From inside: first and last hit coincide at the exit.
    let inside = mesh
        .cast_ray(
            &Point3::origin(),
            &Vector3::z(),
            f64::INFINITY,
            RayEnd::First,
            None,
        )
        .unwrap()
        .unwrap();
    assert!((inside.distance - 0.3).abs() < 1e-12);
}

#[test]
fn world_frame_queries_apply_the_pose() {
    let h = [0.1, 0.2, 0.3];
    let mesh = cuboid(h);
    let pose = Isometry3::from_parts(
        Translation3::new(1.5, -0.2, 0.9),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    );
    let mut rng = Lcg(11);
    for _ in 0..100 {
        let p = point_in(&mut rng, [0.0, -0.7, 0.4], [1.0, 0.3, 1.4]);
        let local = pose.inverse_transform_point(&p);
        let found = mesh.closest_point(&p, Some(&pose)).unwrap();
        assert!((found.signed_distance() - box_signed_distance(h, &local)).abs() < 1e-12);
        let expected_point = pose.transform_point(&mesh.closest_point(&local, None).unwrap().point);
        assert!((found.point - expected_point).norm() < 1e-12);
    }
    let origin = pose.transform_point(&Point3::new(0.0, 0.0, -2.0));
    let direction = pose.transform_vector(&Vector3::z());
    let last = mesh
        .cast_ray(
            &origin,
            &direction,
            f64::INFINITY,
            RayEnd::Last,
            Some(&pose),
        )
        .unwrap()
        .unwrap();
    assert!((last.distance - 2.3).abs() < 1e-12);
    assert!(
        (pose.inverse_transform_point(&last.point) - Point3::new(0.0, 0.0, 0.3)).norm() < 1e-12
    );
}

#[test]
fn batched_equals_single() {
    let mesh = cuboid([0.1, 0.2, 0.3]);
    let mut rng = Lcg(3);
    let points: Vec<f64> = (0..3 * 300).map(|_| rng.range(-0.5, 0.5)).collect();
    let directions: Vec<f64> = (0..3 * 300).map(|_| rng.range(-0.5, 0.5)).collect();
    let closest = mesh.closest_points(&points, None).unwrap();
    let last = mesh
        .cast_rays(&points, &directions, f64::INFINITY, RayEnd::Last, None)
        .unwrap();
    for k in 0..300 {
        let p = point_at(&points, k);
        let d = point_at(&directions, k).coords;
        assert_eq!(closest[k], mesh.closest_point(&p, None).unwrap());
        assert_eq!(
            last[k],
            mesh.cast_ray(&p, &d, f64::INFINITY, RayEnd::Last, None)
                .unwrap()
        );
    }
}

#[test]
fn last_hit_is_the_farthest_of_all_hits() {
    // Two disjoint boxes along x: the last hit is on the far box.
    let near = cuboid([0.1, 0.1, 0.1]);
    let mut vertices = near.vertices().to_vec();
    let mut faces = near.faces().to_vec();
    vertices.extend(
        near.vertices()
            .iter()
            .map(|v| v + Vector3::new(0.5, 0.0, 0.0)),
    );
    faces.extend(near.faces().iter().map(|f| f.map(|i| i + 8)));
    let mesh = Mesh::new(&vertices, &faces).unwrap();
    assert!(mesh.is_closed());
    let mut rng = Lcg(5);
    for _ in 0..200 {
        let origin = point_in(&mut rng, [-1.0, -0.1, -0.1], [-1.0, 0.1, 0.1]);
        let target = point_in(&mut rng, [0.5, -0.1, -0.1], [0.5, 0.1, 0.1]);
        let direction = target - origin;
        let all = mesh
            .ray_hits(&origin, &direction, f64::INFINITY, None)
            .unwrap();
        let last = mesh
            .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::Last, None)
            .unwrap();
        let first = mesh
            .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::First, None)
            .unwrap();
        match (all.first(), all.last(), first, last) {
            (Some(a), Some(z), Some(f), Some(l)) => {
                assert!((a.distance - f.distance).abs() < 1e-12);
                assert!((z.distance - l.distance).abs() < 1e-12);
            }
            (None, None, None, None) => {}
            other => panic!("inconsistent: {other:?}"),
        }
        // Closed form: |y|, |z| ≤ 0.1 at both ends, so the ray enters the near box through
        // its face x = −0.1 and leaves the far box [0.4, 0.6] × [−0.1, 0.1]² where the
        // first of its three slabs ends (slab method on the unit-speed ray).
        let length = direction.norm();
        let unit = direction / length;
        let entry = (-0.1 - origin.x) / unit.x;
        let slab_exit = |o: f64, d: f64, low: f64, high: f64| {
            if d > 0.0 {
                (high - o) / d
            } else if d < 0.0 {
                (low - o) / d
            } else {
                f64::INFINITY
            }
        };
        let exit = slab_exit(origin.x, unit.x, 0.4, 0.6)
            .min(slab_exit(origin.y, unit.y, -0.1, 0.1))
            .min(slab_exit(origin.z, unit.z, -0.1, 0.1));
        let (first, last) = (
            first.expect("hits the near box"),
            last.expect("hits the far box"),
        );
        assert!(
            (first.distance - entry).abs() < 1e-12,
            "{} vs {entry}",
            first.distance
        );
        assert!(
            (last.distance - exit).abs() < 1e-12,
            "{} vs {exit}",
            last.distance
        );
        assert!((last.point - (origin + exit * unit)).norm() < 1e-12);
    }
}

#[test]
fn bad_meshes_are_typed_errors() {
    let good = cuboid([0.1, 0.1, 0.1]);
    assert!(matches!(
        Mesh::new(&[], &[[0, 1, 2]]),
        Err(Error::Mesh { .. })
    ));
    assert!(matches!(
        Mesh::new(good.vertices(), &[]),
        Err(Error::Mesh { .. })
    ));
    let mut nan = good.vertices().to_vec();
    nan[3].y = f64::NAN;
    assert!(matches!(
        Mesh::new(&nan, good.faces()),
        Err(Error::NonFinite { index: 10, .. })
    ));
    assert!(matches!(
        Mesh::new(good.vertices(), &[[0, 1, 8]]),
        Err(Error::Mesh { .. })
    ));
    assert!(matches!(
        Mesh::from_flat(&[0.0; 9], &[0, 1, -1]),
        Err(Error::Mesh { .. })
    ));
    assert!(matches!(
        Mesh::from_flat(&[0.0; 8], &[0, 1, 2]),
        Err(Error::Shape { .. })
    ));
    // Only degenerate faces.
    let line = [
        Point3::origin(),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(2.0, 0.0, 0.0),
    ];
    assert!(matches!(
        Mesh::new(&line, &[[0, 1, 2]]),
        Err(Error::Mesh { .. })
    ));
    // Bad query inputs.
    assert!(matches!(
        good.closest_point(&Point3::new(f64::NAN, 0.0, 0.0), None),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        good.cast_ray(
            &Point3::origin(),
            &Vector3::zeros(),
            1.0,
            RayEnd::First,
            None
        ),
        Err(Error::InvalidValue { .. })
    ));
    assert!(matches!(
        good.closest_points(&[0.0; 4], None),
        Err(Error::Shape { .. })
    ));
}

#[test]
fn degenerate_faces_are_reported_and_skipped() {
    let good = cuboid([0.1, 0.1, 0.1]);
    let mut faces = good.faces().to_vec();
    faces.push([0, 0, 3]);
    faces.push([0, 7, 0]);
    let mesh = Mesh::new(good.vertices(), &faces).unwrap();
    assert_eq!(mesh.degenerate_faces(), &[12, 13]);
    assert!(mesh.is_closed());
    let found = mesh
        .closest_point(&Point3::new(0.5, 0.5, 0.5), None)
        .unwrap();
    assert!(found.triangle < 12);
}

#[test]
fn open_meshes_refuse_containment() {
    let good = cuboid([0.1, 0.1, 0.1]);
    let mesh = Mesh::new(good.vertices(), &good.faces()[..10]).unwrap();
    assert_eq!(mesh.topology(), Topology::Open);
    assert!(matches!(
        mesh.contains(&Point3::origin(), None),
        Err(Error::Mesh { .. })
    ));
    assert!(matches!(
        mesh.signed_distance(&Point3::origin(), None),
        Err(Error::Mesh { .. })
    ));
    assert!(!mesh.closest_point(&Point3::origin(), None).unwrap().inside);
    // Duplicated vertices (as in STL) are merged: still closed.
    let soup: Vec<Point3<f64>> = good
        .faces()
        .iter()
        .flat_map(|f| f.map(|i| good.vertices()[i as usize]))
        .collect();
    let faces: Vec<[u32; 3]> = (0..12).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
    assert!(Mesh::new(&soup, &faces).unwrap().is_closed());
}
