//! Ray queries of [`Mesh`]: first, last and all hits, single and batched, in the mesh frame
//! or the world frame. The kernels: a precomputed-inverse slab test on parry's BVH nodes and
//! two-sided Möller–Trumbore on the triangles.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::partitioning::BvhNode;
use parry3d_f64::query::Ray;

use super::{check_points, map_indices, point_at, Mesh};
use crate::error::{check_finite, Error, Result};

/// An intersection of a ray with the mesh surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// The intersection point (same frame as the ray).
    pub point: Point3<f64>,
    /// Metric distance from the ray origin along the (normalised) direction (m).
    pub distance: f64,
    /// Index of the face (into [`Mesh::faces`]) that was hit.
    pub triangle: u32,
}

/// Which intersection of a ray [`Mesh::cast_ray`] / [`Mesh::cast_rays`] keep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayEnd {
    /// The nearest intersection.
    First,
    /// The farthest intersection within `max_distance` (where the ray leaves the object).
    Last,
}

fn check_ray_inputs(
    origin: &Point3<f64>,
    direction: &Vector3<f64>,
    max_distance: f64,
) -> Result<Vector3<f64>> {
    check_finite("origin", origin.coords.as_slice())?;
    check_finite("direction", direction.as_slice())?;
    check_max_distance(max_distance)?;
    unit_direction("direction", direction)
}

fn check_max_distance(max_distance: f64) -> Result<()> {
    if max_distance.is_nan() || max_distance < 0.0 {
        return Err(Error::invalid(
            "max_distance",
            format!("must be ≥ 0 (may be inf), got {max_distance}"),
        ));
    }
    Ok(())
}

fn unit_direction(input: &str, direction: &Vector3<f64>) -> Result<Vector3<f64>> {
    let norm = direction.norm();
    if norm <= f64::MIN_POSITIVE || !norm.is_finite() {
        return Err(Error::invalid(input, "a ray direction has zero length"));
    }
    Ok(direction / norm)
}

/// A ray with its precomputed inverse direction, for the slab and triangle tests.
struct RayData {
    origin: Point3<f64>,
    direction: Vector3<f64>,
    inverse: Vector3<f64>,
}

impl RayData {
    fn new(origin: &Point3<f64>, direction: &Vector3<f64>) -> Self {
        Self {
            origin: *origin,
            direction: *direction,
            inverse: direction.map(|d| 1.0 / d),
        }
    }

    /// Entry parameter (clamped at 0) of the ray into the box `[mins, maxs]` if it enters it
    /// before `limit`, else `f64::MAX`. An axis the ray is parallel to restricts nothing if
    /// the origin lies within that slab (boundary included) and rejects the box otherwise.
    #[inline]
    fn box_entry(&self, mins: &Point3<f64>, maxs: &Point3<f64>, limit: f64) -> f64 {
        let mut enter = 0.0f64;
        let mut exit = limit;
        for axis in 0..3 {
            if self.direction[axis] == 0.0 {
                if self.origin[axis] < mins[axis] || self.origin[axis] > maxs[axis] {
                    return f64::MAX;
                }
                continue;
            }
            let t1 = (mins[axis] - self.origin[axis]) * self.inverse[axis];
            let t2 = (maxs[axis] - self.origin[axis]) * self.inverse[axis];
            enter = enter.max(t1.min(t2));
            exit = exit.min(t1.max(t2));
        }
        if enter <= exit {
            enter
        } else {
            f64::MAX
        }
    }

    /// Möller–Trumbore, both faces: the parameter `t ≥ 0` where the ray crosses triangle `abc`.
    #[inline]
    fn triangle_hit(&self, a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<f64> {
        let edge1 = b - a;
        let edge2 = c - a;
        let p = self.direction.cross(&edge2);
        let determinant = edge1.dot(&p);
        if determinant == 0.0 || !determinant.is_finite() {
            return None;
        }
        let inverse = 1.0 / determinant;
        let offset = self.origin - a;
        let u = offset.dot(&p) * inverse;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = offset.cross(&edge1);
        let v = self.direction.dot(&q) * inverse;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let t = edge2.dot(&q) * inverse;
        (t >= 0.0).then_some(t)
    }
}

/// The ray `origin + t · unit` in the mesh frame; `pose` = `Some(world_from_mesh)` for world-frame
/// inputs.
fn local_ray(pose: Option<&Isometry3<f64>>, origin: &Point3<f64>, unit: &Vector3<f64>) -> Ray {
    match pose {
        None => Ray::new(*origin, *unit),
        Some(pose) => Ray::new(
            pose.inverse_transform_point(origin),
            pose.inverse_transform_vector(unit),
        ),
    }
}

/// A mesh-frame `hit` in the query's frame (the world frame when `pose` is given).
fn framed_hit(pose: Option<&Isometry3<f64>>, mut hit: RayHit) -> RayHit {
    if let Some(pose) = pose {
        hit.point = pose.transform_point(&hit.point);
    }
    hit
}

impl Mesh {
    fn hit(&self, ray: &Ray, distance: f64, triangle: u32) -> RayHit {
        RayHit {
            point: ray.point_at(distance),
            distance,
            triangle: self.face_of_triangle[triangle as usize],
        }
    }

    /// Nearest triangle hit `(triangle, t)` with `0 ≤ t ≤ limit`: best-first search of parry's
    /// BVH with a precomputed-inverse slab test and Möller–Trumbore (both faces) on the leaves.
    fn cast_first(&self, ray: &RayData, limit: f64) -> Option<(u32, f64)> {
        self.trimesh.bvh().find_best(
            limit,
            |node: &BvhNode, best| ray.box_entry(&node.mins(), &node.maxs(), best),
            |triangle, best| {
                let [a, b, c] = &self.corners[triangle as usize];
                ray.triangle_hit(a, b, c).filter(|&t| t <= best)
            },
        )
    }

    /// The first hit; `ray.dir` unit length, mesh frame (as every kernel below).
    fn first_hit_local(&self, ray: &Ray, max_distance: f64) -> Option<RayHit> {
        let data = RayData::new(&ray.origin, &ray.dir);
        let limit = max_distance.min(f64::MAX);
        self.cast_first(&data, limit)
            .filter(|&(_, t)| t <= max_distance)
            .map(|(triangle, t)| self.hit(ray, t, triangle))
    }

    /// parry's own ray cast, kept as the oracle of the unit tests.
    #[cfg(test)]
    pub(super) fn first_hit_parry(&self, ray: &Ray) -> Option<f64> {
        use parry3d_f64::shape::CompositeShapeRef;
        CompositeShapeRef(&self.trimesh)
            .cast_local_ray(ray, f64::MAX, false)
            .map(|(_, t)| t)
    }

    /// The farthest hit within `max_distance`: the first hit of the reversed ray cast from the
    /// far end of the ray's span inside the (slightly loosened) bounding box.
    fn last_hit_local(&self, ray: &Ray, max_distance: f64) -> Option<RayHit> {
        let aabb = self.trimesh.local_aabb();
        let margin = 1e-9 * (aabb.maxs - aabb.mins).norm() + 1e-12;
        let (_, exit) = aabb.loosened(margin).clip_ray_parameters(ray)?;
        let far = exit.min(max_distance);
        if far < 0.0 {
            return None;
        }
        let reversed = Ray::new(ray.point_at(far), -ray.dir);
        let (triangle, back) =
            self.cast_first(&RayData::new(&reversed.origin, &reversed.dir), far)?;
        let t = far - back;
        (t >= 0.0).then(|| RayHit {
            point: reversed.point_at(back),
            distance: t,
            triangle: self.face_of_triangle[triangle as usize],
        })
    }

    /// Every hit within `max_distance`, nearest first (ties by face index).
    fn all_hits_local(&self, ray: &Ray, max_distance: f64) -> Vec<RayHit> {
        let data = RayData::new(&ray.origin, &ray.dir);
        let limit = max_distance.min(f64::MAX);
        let mut hits: Vec<RayHit> = self
            .trimesh
            .bvh()
            .leaves(|node: &BvhNode| data.box_entry(&node.mins(), &node.maxs(), limit) < f64::MAX)
            .filter_map(|triangle| {
                let [a, b, c] = &self.corners[triangle as usize];
                data.triangle_hit(a, b, c)
                    .filter(|&t| t <= max_distance)
                    .map(|t| self.hit(ray, t, triangle))
            })
            .collect();
        hits.sort_by(|a, b| {
            a.distance
                .total_cmp(&b.distance)
                .then(a.triangle.cmp(&b.triangle))
        });
        hits
    }

    /// The first or last hit of a ray.
    fn end_hit_local(&self, end: RayEnd, ray: &Ray, max_distance: f64) -> Option<RayHit> {
        match end {
            RayEnd::First => self.first_hit_local(ray, max_distance),
            RayEnd::Last => self.last_hit_local(ray, max_distance),
        }
    }

    // ---- public API (see the parent module: `pose` = `Some(world_from_mesh)` for world-frame) --

    /// The `end` intersection (first or last) of the ray `origin + t · direction / |direction|`,
    /// `0 ≤ t ≤ max_distance`.
    pub fn cast_ray(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
        end: RayEnd,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Option<RayHit>> {
        let unit = check_ray_inputs(origin, direction, max_distance)?;
        let hit = self.end_hit_local(end, &local_ray(pose, origin, &unit), max_distance);
        Ok(hit.map(|hit| framed_hit(pose, hit)))
    }

    /// [`Mesh::cast_ray`] for flat `(N, 3)` origins and directions, in parallel.
    pub fn cast_rays(
        &self,
        origins: &[f64],
        directions: &[f64],
        max_distance: f64,
        end: RayEnd,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<Option<RayHit>>> {
        let count = check_points("origins", origins)?;
        let directions_count = check_points("directions", directions)?;
        if directions_count != count {
            return Err(Error::shape(
                "directions",
                format!("({count}, 3) like origins"),
                format!("({directions_count}, 3)"),
            ));
        }
        check_max_distance(max_distance)?;
        let units: Vec<Vector3<f64>> = (0..count)
            .map(|k| {
                unit_direction("directions", &point_at(directions, k).coords).map_err(|_| {
                    Error::invalid(
                        &format!("directions[{k}]"),
                        "a ray direction has zero length",
                    )
                })
            })
            .collect::<Result<_>>()?;
        Ok(map_indices(count, |k| {
            let ray = local_ray(pose, &point_at(origins, k), &units[k]);
            self.end_hit_local(end, &ray, max_distance)
                .map(|hit| framed_hit(pose, hit))
        }))
    }

    /// Every intersection of the ray within `max_distance`, nearest first. A ray through an
    /// edge or vertex reports one hit per face it touches there.
    pub fn ray_hits(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<RayHit>> {
        let unit = check_ray_inputs(origin, direction, max_distance)?;
        let hits = self.all_hits_local(&local_ray(pose, origin, &unit), max_distance);
        Ok(hits.into_iter().map(|hit| framed_hit(pose, hit)).collect())
    }
}
