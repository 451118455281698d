//! Triangle-mesh queries for contact geometry: closest point, first / last / all ray hits,
//! containment and signed distance, single and batched (rayon), in the mesh frame or in the
//! world frame through the object pose.
//!
//! # Backend: parry3d-f64 0.25.3, deliberately
//!
//! The queries run on [parry](https://parry.rs)'s `TriMesh` and its BVH. parry moved its math
//! types from nalgebra to glam at 0.26; 0.25.3 is its last nalgebra-based release and it uses
//! nalgebra 0.34, the same version as the rest of this crate, so parry's `Point<f64>`,
//! `Vector<f64>` and `Isometry<f64>` *are* our `nalgebra::Point3<f64>`, `Vector3<f64>`,
//! `Isometry3<f64>` and no conversion boundary is needed. Moving to parry ≥ 0.26 would need a
//! glam ↔ nalgebra conversion module placed here, at the only place parry is used.
//!
//! parry provides the mesh, its BVH (built once), the best-first traversal (`Bvh::find_best`,
//! `Bvh::leaves`) and the pseudo-normals. The per-node and per-triangle kernels are ours, for
//! speed: squared point–box distances and Ericson's point–triangle routine for closest points,
//! a precomputed-inverse slab test and two-sided Möller–Trumbore for rays. The unit tests check
//! both against parry's own `project_local_point` / `cast_local_ray`.
//!
//! # Validation and degenerate faces
//!
//! [`Mesh::new`] rejects empty inputs, non-finite coordinates ([`Error::NonFinite`]) and face
//! indices out of range ([`Error::Mesh`]). A face is *degenerate* when two of its indices are
//! equal or its area is numerically zero (`|(b − a) × (c − a)| ≤ ε · longest_edge²`, ε the f64
//! machine epsilon). Degenerate faces are kept in [`Mesh::faces`] (so face indices stay the
//! caller's), reported by [`Mesh::degenerate_faces`], and left out of every query: they have no
//! area, so on a closed mesh they carry no surface point that their neighbours do not, and they
//! have no normal to decide inside/outside with. A mesh whose faces are all degenerate is an
//! [`Error::Mesh`].
//!
//! # Closed meshes and how "inside" is decided
//!
//! Vertices with bit-identical coordinates are merged (as STL files duplicate them). The mesh is
//! [`Topology::Closed`] when, over its non-degenerate faces, every undirected edge is used by
//! exactly two faces that traverse it in opposite directions (watertight and consistently
//! wound); otherwise it is [`Topology::Open`]. A closed mesh with negative signed volume
//! (inward-facing winding) is re-wound internally ([`Winding::Inward`]) so its normals point out.
//!
//! Inside/outside is decided with angle-weighted **pseudo-normals** (Bærentzen & Aanæs, 2005):
//! the mesh is handed to parry with `TriMeshFlags::ORIENTED`, and a query point `p` with closest
//! surface point `c` is inside iff `(p − c) · n ≤ 0`, `n` being the face normal, the edge
//! pseudo-normal or the vertex pseudo-normal depending on which feature `c` lies on. This is
//! exact for closed, consistently oriented, non-self-intersecting meshes and costs nothing over
//! the closest-point query. Points on the surface count as inside. For open meshes
//! [`ClosestPoint::inside`] is always `false` and [`Mesh::contains`] /
//! [`Mesh::signed_distance`] fail with [`Error::Mesh`].
//!
//! # Conventions
//!
//! Metres; ray directions need not be unit length (they are normalised) and ray distances are
//! metric along the ray; `max_distance` may be `f64::INFINITY`. Signed distance is negative
//! inside. Every query takes an optional `pose`: `None` for mesh-frame inputs and outputs,
//! `Some(world_from_mesh)` (the object pose) for world-frame ones; distances are frame-free.
//! Batched forms take flat `[x0, y0, z0, x1, …]` slices and run in parallel with rayon once
//! there are at least [`PARALLEL_MIN_QUERIES`] queries.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::partitioning::BvhNode;
use parry3d_f64::query::Ray;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};
use rayon::prelude::*;

use crate::error::{check_finite, Error, Result};

/// Batches smaller than this run on the calling thread (rayon's fork/join costs more).
pub const PARALLEL_MIN_QUERIES: usize = 64;

/// Whether the mesh bounds a volume.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    /// Watertight and consistently wound: containment and signed distance are defined.
    Closed,
    /// Has boundary edges, non-manifold edges or inconsistent winding.
    Open,
}

/// The winding of the faces as given, for a closed mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Winding {
    /// Counter-clockwise seen from outside (positive signed volume): used as given.
    Outward,
    /// Clockwise seen from outside (negative volume): re-wound internally for the queries.
    Inward,
    /// Not defined: the mesh is open.
    Undefined,
}

/// The closest surface point to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoint {
    /// The surface point (same frame as the query).
    pub point: Point3<f64>,
    /// Unsigned distance from the query point to `point` (m).
    pub distance: f64,
    /// Index of the face (into [`Mesh::faces`]) that holds `point`.
    pub triangle: u32,
    /// The query point is inside the closed mesh (or on its surface); always `false` when open.
    pub inside: bool,
}

impl ClosestPoint {
    /// Distance signed negative inside.
    pub fn signed_distance(&self) -> f64 {
        if self.inside {
            -self.distance
        } else {
            self.distance
        }
    }
}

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

/// A validated triangle mesh with its BVH (see the module docs).
#[derive(Clone)]
pub struct Mesh {
    vertices: Vec<Point3<f64>>,
    faces: Vec<[u32; 3]>,
    degenerate_faces: Vec<u32>,
    face_of_triangle: Vec<u32>,
    topology: Topology,
    winding: Winding,
    trimesh: TriMesh,
    /// Corner positions of parry's triangles (outward winding), for the closest-point kernel.
    corners: Vec<[Point3<f64>; 3]>,
}

impl std::fmt::Debug for Mesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mesh")
            .field("vertices", &self.vertices.len())
            .field("faces", &self.faces.len())
            .field("degenerate_faces", &self.degenerate_faces.len())
            .field("topology", &self.topology)
            .field("winding", &self.winding)
            .finish()
    }
}

fn is_degenerate(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> bool {
    let longest = (b - a)
        .norm_squared()
        .max((c - b).norm_squared())
        .max((a - c).norm_squared());
    let doubled_area = (b - a).cross(&(c - a)).norm();
    doubled_area <= f64::EPSILON * longest
}

fn position_key(p: &Point3<f64>) -> [u64; 3] {
    // `+ 0.0` folds −0.0 into +0.0 so both merge.
    [
        (p.x + 0.0).to_bits(),
        (p.y + 0.0).to_bits(),
        (p.z + 0.0).to_bits(),
    ]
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

fn point_at(values: &[f64], index: usize) -> Point3<f64> {
    Point3::new(
        values[3 * index],
        values[3 * index + 1],
        values[3 * index + 2],
    )
}

fn check_points(input: &str, values: &[f64]) -> Result<usize> {
    if values.len() % 3 != 0 {
        return Err(Error::shape(
            input,
            "(N, 3) values (a multiple of 3)",
            values.len().to_string(),
        ));
    }
    check_finite(input, values)?;
    Ok(values.len() / 3)
}

/// Maps `f` over `0..count`, in parallel when the batch is large enough.
fn map_indices<T: Send>(count: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    if count >= PARALLEL_MIN_QUERIES {
        (0..count).into_par_iter().map(f).collect()
    } else {
        (0..count).map(f).collect()
    }
}

/// Which intersection of a ray [`Mesh::cast_ray`] / [`Mesh::cast_rays`] keep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayEnd {
    /// The nearest intersection.
    First,
    /// The farthest intersection within `max_distance` (where the ray leaves the object).
    Last,
}

/// Which feature of a triangle holds a closest point: a corner (0–2), an edge (0 = ab,
/// 1 = bc, 2 = ca, parry's pseudo-normal order) or the face interior.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feature {
    Vertex(u8),
    Edge(u8),
    Face,
}

/// Closest point of triangle `abc` to `p` (Ericson, Real-Time Collision Detection §5.1.5).
fn closest_on_triangle(
    p: &Point3<f64>,
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
) -> (Point3<f64>, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let denominator = 1.0 / (va + vb + vc);
    let v = vb * denominator;
    let w = vc * denominator;
    (a + ab * v + ac * w, Feature::Face)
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

/// Squared distance from `p` to the box `[mins, maxs]` (0 inside).
#[inline]
fn squared_distance_to_box(p: &Point3<f64>, mins: &Point3<f64>, maxs: &Point3<f64>) -> f64 {
    let mut sum = 0.0;
    for axis in 0..3 {
        let excess = (mins[axis] - p[axis]).max(p[axis] - maxs[axis]).max(0.0);
        sum += excess * excess;
    }
    sum
}

impl Mesh {
    /// Builds and validates a mesh from vertices and faces (indices into `vertices`, wound
    /// counter-clockwise seen from outside for a closed mesh; the reverse is detected).
    pub fn new(vertices: &[Point3<f64>], faces: &[[u32; 3]]) -> Result<Self> {
        if vertices.is_empty() {
            return Err(Error::mesh("vertices", "the mesh has no vertices"));
        }
        if faces.is_empty() {
            return Err(Error::mesh("faces", "the mesh has no faces"));
        }
        for (k, v) in vertices.iter().enumerate() {
            if let Some(axis) = v.coords.iter().position(|c| !c.is_finite()) {
                return Err(Error::NonFinite {
                    input: "vertices".to_owned(),
                    index: 3 * k + axis,
                });
            }
        }
        let count = vertices.len();
        for (f, face) in faces.iter().enumerate() {
            if let Some(&bad) = face.iter().find(|&&i| i as usize >= count) {
                return Err(Error::mesh(
                    "faces",
                    format!("face {f} refers to vertex {bad}, but there are only {count} vertices"),
                ));
            }
        }

        // Merge bit-identical vertices so that shared edges are recognised.
        let mut unique: Vec<Point3<f64>> = Vec::with_capacity(count);
        let mut merged_index = Vec::with_capacity(count);
        let mut seen: HashMap<[u64; 3], u32> = HashMap::with_capacity(count);
        for v in vertices {
            let next = unique.len() as u32;
            let index = *seen.entry(position_key(v)).or_insert(next);
            if index == next {
                unique.push(*v);
            }
            merged_index.push(index);
        }

        let mut degenerate_faces = Vec::new();
        let mut face_of_triangle = Vec::with_capacity(faces.len());
        let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(faces.len());
        for (f, face) in faces.iter().enumerate() {
            let [a, b, c] = face.map(|i| merged_index[i as usize]);
            if a == b
                || b == c
                || a == c
                || is_degenerate(
                    &unique[a as usize],
                    &unique[b as usize],
                    &unique[c as usize],
                )
            {
                degenerate_faces.push(f as u32);
            } else {
                face_of_triangle.push(f as u32);
                triangles.push([a, b, c]);
            }
        }
        if triangles.is_empty() {
            return Err(Error::mesh(
                "faces",
                format!("all {} faces are degenerate (zero area)", faces.len()),
            ));
        }

        let topology = Self::classify(&triangles);
        let winding = match topology {
            Topology::Open => Winding::Undefined,
            Topology::Closed => {
                let volume: f64 = triangles
                    .iter()
                    .map(|t| {
                        let [a, b, c] = t.map(|i| unique[i as usize].coords);
                        a.dot(&b.cross(&c))
                    })
                    .sum();
                if volume < 0.0 {
                    for t in &mut triangles {
                        t.swap(1, 2);
                    }
                    Winding::Inward
                } else {
                    Winding::Outward
                }
            }
        };
        let flags = match topology {
            Topology::Closed => TriMeshFlags::ORIENTED,
            Topology::Open => TriMeshFlags::empty(),
        };
        let corners: Vec<[Point3<f64>; 3]> = triangles
            .iter()
            .map(|t| t.map(|i| unique[i as usize]))
            .collect();
        let trimesh = TriMesh::with_flags(unique, triangles, flags)
            .map_err(|e| Error::mesh("faces", format!("parry rejected the mesh: {e}")))?;
        Ok(Self {
            vertices: vertices.to_vec(),
            faces: faces.to_vec(),
            degenerate_faces,
            face_of_triangle,
            topology,
            winding,
            corners,
            trimesh,
        })
    }

    /// [`Mesh::new`] from flat arrays: `vertices` `(n, 3)` row-major, `faces` `(m, 3)` row-major
    /// signed indices (as numpy hands them over); lengths and index ranges are checked.
    pub fn from_flat(vertices: &[f64], faces: &[i64]) -> Result<Self> {
        if vertices.len() % 3 != 0 {
            return Err(Error::shape(
                "vertices",
                "(n, 3) values",
                vertices.len().to_string(),
            ));
        }
        if faces.len() % 3 != 0 {
            return Err(Error::shape(
                "faces",
                "(m, 3) indices",
                faces.len().to_string(),
            ));
        }
        let points: Vec<Point3<f64>> = vertices
            .chunks_exact(3)
            .map(|v| Point3::new(v[0], v[1], v[2]))
            .collect();
        let count = points.len();
        if count == 0 {
            return Err(Error::mesh("vertices", "the mesh has no vertices"));
        }
        let mut triangles = Vec::with_capacity(faces.len() / 3);
        for (f, face) in faces.chunks_exact(3).enumerate() {
            let mut triangle = [0u32; 3];
            for (slot, &index) in triangle.iter_mut().zip(face) {
                if index < 0 || index as u64 >= count as u64 {
                    return Err(Error::mesh(
                        "faces",
                        format!("face {f} refers to vertex {index}, but there are only {count} vertices"),
                    ));
                }
                *slot = index as u32;
            }
            triangles.push(triangle);
        }
        Self::new(&points, &triangles)
    }

    fn classify(triangles: &[[u32; 3]]) -> Topology {
        // Per undirected edge: (uses, sum of directions); closed iff every edge is (2, 0).
        let mut edges: HashMap<(u32, u32), (u32, i32)> =
            HashMap::with_capacity(triangles.len() * 3 / 2);
        for t in triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (key, direction) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
                let entry = edges.entry(key).or_insert((0, 0));
                entry.0 += 1;
                entry.1 += direction;
            }
        }
        if edges
            .values()
            .all(|&(uses, direction)| uses == 2 && direction == 0)
        {
            Topology::Closed
        } else {
            Topology::Open
        }
    }

    /// The vertices as given.
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// The faces as given (face indices of query results refer to this list).
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Indices of the faces left out of the queries because they have no area.
    pub fn degenerate_faces(&self) -> &[u32] {
        &self.degenerate_faces
    }

    /// Closed or open (see the module docs).
    pub fn topology(&self) -> Topology {
        self.topology
    }

    /// `topology() == Topology::Closed`.
    pub fn is_closed(&self) -> bool {
        self.topology == Topology::Closed
    }

    /// Winding of the faces as given.
    pub fn winding(&self) -> Winding {
        self.winding
    }

    /// Axis-aligned bounds `(min, max)` of the queried triangles, mesh frame.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let aabb = self.trimesh.local_aabb();
        (aabb.mins, aabb.maxs)
    }

    /// The parry mesh the queries run on (merged vertices, degenerate faces removed, outward
    /// winding); its triangle `i` is face [`Mesh::face_of_triangle`]`(i)`.
    pub fn trimesh(&self) -> &TriMesh {
        &self.trimesh
    }

    /// The face index of parry triangle `triangle`.
    pub fn face_of_triangle(&self, triangle: u32) -> u32 {
        self.face_of_triangle[triangle as usize]
    }

    // ---- mesh-frame kernels (inputs already validated) -------------------------------------

    /// Best-first search of parry's BVH on squared distances (no square roots in the loop),
    /// with Ericson's point–triangle routine on the leaves; the side is decided once, at the
    /// winner, from the normal / pseudo-normal of the feature the closest point lies on.
    fn closest_local(&self, point: &Point3<f64>) -> ClosestPoint {
        let found = self.trimesh.bvh().find_best(
            f64::MAX,
            |node: &BvhNode, _best| squared_distance_to_box(point, &node.mins(), &node.maxs()),
            |triangle, _best| {
                let [a, b, c] = &self.corners[triangle as usize];
                let (closest, feature) = closest_on_triangle(point, a, b, c);
                Some(((closest - point).norm_squared(), (closest, feature)))
            },
        );
        match found {
            Some((triangle, (_, (closest, feature)))) => ClosestPoint {
                point: closest,
                distance: nalgebra::distance(&closest, point),
                triangle: self.face_of_triangle[triangle as usize],
                inside: self.is_inside(point, &closest, triangle, feature),
            },
            // Unreachable for finite inputs (the BVH is non-empty); stay total regardless.
            None => ClosestPoint {
                point: Point3::new(f64::NAN, f64::NAN, f64::NAN),
                distance: f64::INFINITY,
                triangle: u32::MAX,
                inside: false,
            },
        }
    }

    /// `(point − closest) · n ≤ 0` with `n` the pseudo-normal of `feature` (closed meshes only).
    fn is_inside(
        &self,
        point: &Point3<f64>,
        closest: &Point3<f64>,
        triangle: u32,
        feature: Feature,
    ) -> bool {
        let Some(pseudo_normals) = self.trimesh.pseudo_normals_if_oriented() else {
            return false;
        };
        if !self.is_closed() {
            return false;
        }
        let normal = match feature {
            Feature::Face => {
                let [a, b, c] = &self.corners[triangle as usize];
                (b - a).cross(&(c - a))
            }
            Feature::Edge(edge) => {
                pseudo_normals.edges_pseudo_normal[triangle as usize][edge as usize]
            }
            Feature::Vertex(corner) => {
                let vertex = self.trimesh.indices()[triangle as usize][corner as usize];
                pseudo_normals.vertices_pseudo_normal[vertex as usize]
            }
        };
        (point - closest).dot(&normal) <= 0.0
    }

    /// parry's own closest-point query, kept as the oracle of the unit tests.
    #[cfg(test)]
    fn closest_local_parry(&self, point: &Point3<f64>) -> Option<(Point3<f64>, bool)> {
        use parry3d_f64::query::PointQueryWithLocation;
        self.trimesh
            .project_local_point_and_get_location_with_max_dist(point, false, f64::MAX)
            .map(|(projection, _)| (projection.point, self.is_closed() && projection.is_inside))
    }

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

    /// `direction` unit length.
    fn first_hit_local(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<RayHit> {
        let ray = RayData::new(origin, direction);
        let limit = max_distance.min(f64::MAX);
        self.cast_first(&ray, limit)
            .filter(|&(_, t)| t <= max_distance)
            .map(|(triangle, t)| self.hit(&Ray::new(*origin, *direction), t, triangle))
    }

    /// parry's own ray cast, kept as the oracle of the unit tests.
    #[cfg(test)]
    fn first_hit_parry(&self, origin: &Point3<f64>, direction: &Vector3<f64>) -> Option<f64> {
        use parry3d_f64::shape::CompositeShapeRef;
        CompositeShapeRef(&self.trimesh)
            .cast_local_ray(&Ray::new(*origin, *direction), f64::MAX, false)
            .map(|(_, t)| t)
    }

    /// The farthest hit within `max_distance`: the first hit of the reversed ray cast from the
    /// far end of the ray's span inside the (slightly loosened) bounding box.
    fn last_hit_local(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<RayHit> {
        let ray = Ray::new(*origin, *direction);
        let aabb = self.trimesh.local_aabb();
        let margin = 1e-9 * (aabb.maxs - aabb.mins).norm() + 1e-12;
        let (_, exit) = aabb.loosened(margin).clip_ray_parameters(&ray)?;
        let far = exit.min(max_distance);
        if far < 0.0 {
            return None;
        }
        let reversed = Ray::new(ray.point_at(far), -direction);
        let (triangle, back) =
            self.cast_first(&RayData::new(&reversed.origin, &reversed.dir), far)?;
        let t = far - back;
        (t >= 0.0).then(|| RayHit {
            point: reversed.point_at(back),
            distance: t,
            triangle: self.face_of_triangle[triangle as usize],
        })
    }

    fn all_hits_local(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Vec<RayHit> {
        let ray = Ray::new(*origin, *direction);
        let data = RayData::new(origin, direction);
        let limit = max_distance.min(f64::MAX);
        let mut hits: Vec<RayHit> = self
            .trimesh
            .bvh()
            .leaves(|node: &BvhNode| data.box_entry(&node.mins(), &node.maxs(), limit) < f64::MAX)
            .filter_map(|triangle| {
                let [a, b, c] = &self.corners[triangle as usize];
                data.triangle_hit(a, b, c)
                    .filter(|&t| t <= max_distance)
                    .map(|t| self.hit(&ray, t, triangle))
            })
            .collect();
        hits.sort_by(|a, b| {
            a.distance
                .total_cmp(&b.distance)
                .then(a.triangle.cmp(&b.triangle))
        });
        hits
    }

    fn require_closed(&self, query: &str) -> Result<()> {
        match self.topology {
            Topology::Closed => Ok(()),
            Topology::Open => Err(Error::mesh(
                "mesh",
                format!("{query} needs a closed (watertight, consistently wound) mesh; this one is open"),
            )),
        }
    }

    // ---- framed implementations shared by the mesh-frame and world-frame APIs ---------------

    fn closest_framed(&self, frame: Option<&Isometry3<f64>>, point: &Point3<f64>) -> ClosestPoint {
        match frame {
            None => self.closest_local(point),
            Some(pose) => {
                let mut result = self.closest_local(&pose.inverse_transform_point(point));
                result.point = pose.transform_point(&result.point);
                result
            }
        }
    }

    fn ray_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        kernel: impl Fn(&Self, &Point3<f64>, &Vector3<f64>) -> Option<RayHit>,
    ) -> Option<RayHit> {
        match frame {
            None => kernel(self, origin, direction),
            Some(pose) => kernel(
                self,
                &pose.inverse_transform_point(origin),
                &pose.inverse_transform_vector(direction),
            )
            .map(|mut hit| {
                hit.point = pose.transform_point(&hit.point);
                hit
            }),
        }
    }

    fn closest_point_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        point: &Point3<f64>,
    ) -> Result<ClosestPoint> {
        check_finite("point", point.coords.as_slice())?;
        Ok(self.closest_framed(frame, point))
    }

    fn closest_points_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        points: &[f64],
    ) -> Result<Vec<ClosestPoint>> {
        let count = check_points("points", points)?;
        Ok(map_indices(count, |k| {
            self.closest_framed(frame, &point_at(points, k))
        }))
    }

    /// The first or last hit of a ray in the mesh frame.
    fn end_hit_local(
        &self,
        end: RayEnd,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<RayHit> {
        match end {
            RayEnd::First => self.first_hit_local(origin, direction, max_distance),
            RayEnd::Last => self.last_hit_local(origin, direction, max_distance),
        }
    }

    fn single_ray_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
        end: RayEnd,
    ) -> Result<Option<RayHit>> {
        let unit = check_ray_inputs(origin, direction, max_distance)?;
        Ok(self.ray_framed(frame, origin, &unit, |mesh, o, d| {
            mesh.end_hit_local(end, o, d, max_distance)
        }))
    }

    fn batch_rays_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        origins: &[f64],
        directions: &[f64],
        max_distance: f64,
        end: RayEnd,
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
            self.ray_framed(frame, &point_at(origins, k), &units[k], |mesh, o, d| {
                mesh.end_hit_local(end, o, d, max_distance)
            })
        }))
    }

    fn all_hits_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Result<Vec<RayHit>> {
        let unit = check_ray_inputs(origin, direction, max_distance)?;
        Ok(match frame {
            None => self.all_hits_local(origin, &unit, max_distance),
            Some(pose) => {
                let mut hits = self.all_hits_local(
                    &pose.inverse_transform_point(origin),
                    &pose.inverse_transform_vector(&unit),
                    max_distance,
                );
                for hit in &mut hits {
                    hit.point = pose.transform_point(&hit.point);
                }
                hits
            }
        })
    }

    /// `value` of the closest point of each of the flat `points`, for the closed-mesh `query`.
    fn closed_query_framed<T: Send>(
        &self,
        query: &str,
        frame: Option<&Isometry3<f64>>,
        points: &[f64],
        value: impl Fn(ClosestPoint) -> T + Sync + Send,
    ) -> Result<Vec<T>> {
        self.require_closed(query)?;
        let count = check_points("points", points)?;
        Ok(map_indices(count, |k| {
            value(self.closest_framed(frame, &point_at(points, k)))
        }))
    }

    fn signed_distances_framed(
        &self,
        frame: Option<&Isometry3<f64>>,
        points: &[f64],
    ) -> Result<Vec<f64>> {
        self.closed_query_framed("signed_distance", frame, points, |c| c.signed_distance())
    }

    fn contains_framed(&self, frame: Option<&Isometry3<f64>>, points: &[f64]) -> Result<Vec<bool>> {
        self.closed_query_framed("contains", frame, points, |c| c.inside)
    }

    // ---- public API: one form per query, `pose` = `Some(world_from_mesh)` for world-frame -------
    //
    // As parry's `*_local_*` / world-frame pairs, but one method: with `pose = None` inputs and
    // outputs are in the mesh frame; with `Some(world_from_mesh)` (the object pose) they are in the
    // world frame. Distances are frame-free.

    /// Closest surface point to `point`.
    pub fn closest_point(
        &self,
        point: &Point3<f64>,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<ClosestPoint> {
        self.closest_point_framed(pose, point)
    }

    /// [`Mesh::closest_point`] for flat `(N, 3)` points, in parallel.
    pub fn closest_points(
        &self,
        points: &[f64],
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<ClosestPoint>> {
        self.closest_points_framed(pose, points)
    }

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
        self.single_ray_framed(pose, origin, direction, max_distance, end)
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
        self.batch_rays_framed(pose, origins, directions, max_distance, end)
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
        self.all_hits_framed(pose, origin, direction, max_distance)
    }

    /// Whether `point` is inside the closed mesh (surface points count as inside).
    pub fn contains(&self, point: &Point3<f64>, pose: Option<&Isometry3<f64>>) -> Result<bool> {
        Ok(self.contains_framed(pose, point.coords.as_slice())?[0])
    }

    /// [`Mesh::contains`] for flat `(N, 3)` points, in parallel.
    pub fn contains_points(
        &self,
        points: &[f64],
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<bool>> {
        self.contains_framed(pose, points)
    }

    /// Distance to the surface of the closed mesh, negative inside (m).
    pub fn signed_distance(
        &self,
        point: &Point3<f64>,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<f64> {
        Ok(self.signed_distances_framed(pose, point.coords.as_slice())?[0])
    }

    /// [`Mesh::signed_distance`] for flat `(N, 3)` points, in parallel.
    pub fn signed_distances(
        &self,
        points: &[f64],
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<f64>> {
        self.signed_distances_framed(pose, points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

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

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64) / ((1u64 << 53) as f64)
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
        let mut state = 13u64;
        for _ in 0..2000 {
            let p = Point3::new(
                lcg(&mut state) - 0.4,
                lcg(&mut state) - 0.5,
                lcg(&mut state) - 0.5,
            );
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
        let mut state = 17u64;
        for _ in 0..2000 {
            let origin = Point3::new(
                2.0 * lcg(&mut state) - 1.0,
                2.0 * lcg(&mut state) - 1.0,
                2.0 * lcg(&mut state) - 1.0,
            );
            let target = Point3::new(
                0.3 * lcg(&mut state) - 0.15,
                0.5 * lcg(&mut state) - 0.25,
                0.7 * lcg(&mut state) - 0.35,
            );
            let direction = (target - origin).normalize();
            let ours = mesh
                .cast_ray(&origin, &direction, f64::INFINITY, RayEnd::First, None)
                .unwrap()
                .map(|h| h.distance);
            match (ours, mesh.first_hit_parry(&origin, &direction)) {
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
        let mut state = 7u64;
        for _ in 0..500 {
            let p = Point3::new(
                lcg(&mut state) - 0.5,
                lcg(&mut state) - 0.5,
                lcg(&mut state) - 0.5,
            );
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
        let mut state = 11u64;
        for _ in 0..100 {
            let p = Point3::new(
                lcg(&mut state),
                lcg(&mut state) - 0.7,
                lcg(&mut state) + 0.4,
            );
            let local = pose.inverse_transform_point(&p);
            let found = mesh.closest_point(&p, Some(&pose)).unwrap();
            assert!((found.signed_distance() - box_signed_distance(h, &local)).abs() < 1e-12);
            let expected_point =
                pose.transform_point(&mesh.closest_point(&local, None).unwrap().point);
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
        let mut state = 3u64;
        let points: Vec<f64> = (0..3 * 300).map(|_| lcg(&mut state) - 0.5).collect();
        let directions: Vec<f64> = (0..3 * 300).map(|_| lcg(&mut state) - 0.5).collect();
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
        let mut state = 5u64;
        for _ in 0..200 {
            let origin = Point3::new(
                -1.0,
                0.2 * lcg(&mut state) - 0.1,
                0.2 * lcg(&mut state) - 0.1,
            );
            let target = Point3::new(
                0.5,
                0.2 * lcg(&mut state) - 0.1,
                0.2 * lcg(&mut state) - 0.1,
            );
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
}
