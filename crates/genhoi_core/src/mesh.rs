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

mod ray;
#[cfg(test)]
mod tests;

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3};
use parry3d_f64::partitioning::BvhNode;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};
use rayon::prelude::*;

use crate::error::{check_finite, Error, Result};

pub use ray::{RayEnd, RayHit};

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
    pub(super) fn closest_local_parry(&self, point: &Point3<f64>) -> Option<(Point3<f64>, bool)> {
        use parry3d_f64::query::PointQueryWithLocation;
        self.trimesh
            .project_local_point_and_get_location_with_max_dist(point, false, f64::MAX)
            .map(|(projection, _)| (projection.point, self.is_closed() && projection.is_inside))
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

    /// `value` of the closest point of each of the flat `points`, for the closed-mesh `query`.
    fn closed_query<T: Send>(
        &self,
        query: &str,
        pose: Option<&Isometry3<f64>>,
        points: &[f64],
        value: impl Fn(ClosestPoint) -> T + Sync + Send,
    ) -> Result<Vec<T>> {
        self.require_closed(query)?;
        let count = check_points("points", points)?;
        Ok(map_indices(count, |k| {
            value(self.closest_framed(pose, &point_at(points, k)))
        }))
    }

    // ---- public API: one form per query, `pose` = `Some(world_from_mesh)` for world-frame -------
    //
    // As parry's `*_local_*` / world-frame pairs, but one method: with `pose = None` inputs and
    // outputs are in the mesh frame; with `Some(world_from_mesh)` (the object pose) they are in the
    // world frame. Distances are frame-free. The ray queries are in `mesh/ray.rs`.

    /// Closest surface point to `point`.
    pub fn closest_point(
        &self,
        point: &Point3<f64>,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<ClosestPoint> {
        check_finite("point", point.coords.as_slice())?;
        Ok(self.closest_framed(pose, point))
    }

    /// [`Mesh::closest_point`] for flat `(N, 3)` points, in parallel.
    pub fn closest_points(
        &self,
        points: &[f64],
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<ClosestPoint>> {
        let count = check_points("points", points)?;
        Ok(map_indices(count, |k| {
            self.closest_framed(pose, &point_at(points, k))
        }))
    }

    /// Whether `point` is inside the closed mesh (surface points count as inside).
    pub fn contains(&self, point: &Point3<f64>, pose: Option<&Isometry3<f64>>) -> Result<bool> {
        Ok(self.contains_points(point.coords.as_slice(), pose)?[0])
    }

    /// [`Mesh::contains`] for flat `(N, 3)` points, in parallel.
    pub fn contains_points(
        &self,
        points: &[f64],
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<bool>> {
        self.closed_query("contains", pose, points, |c| c.inside)
    }

    /// Distance to the surface of the closed mesh, negative inside (m).
    pub fn signed_distance(
        &self,
        point: &Point3<f64>,
        pose: Option<&Isometry3<f64>>,
    ) -> Result<f64> {
        Ok(self.signed_distances(point.coords.as_slice(), pose)?[0])
    }

    /// [`Mesh::signed_distance`] for flat `(N, 3)` points, in parallel.
    pub fn signed_distances(
        &self,
        points: &[f64],
        pose: Option<&Isometry3<f64>>,
    ) -> Result<Vec<f64>> {
        self.closed_query("signed_distance", pose, points, |c| c.signed_distance())
    }
}
