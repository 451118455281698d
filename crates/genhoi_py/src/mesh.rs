//! Binding of the core's `Mesh` (wrapped, not subclassed, by the Python `genhoi.Mesh`).
//!
//! One method per query, each taking an optional 4×4 rigid `pose` (`world_from_mesh`) as the
//! core does: `closest`, `cast` (first or last hit), `ray_all_hits`, `contains`,
//! `signed_distance`. Each takes one point `(3,)` (answering with scalars and `(3,)` arrays, on
//! the calling thread, for low overhead) or a batch `(N, 3)` (answering with arrays; the GIL is
//! released and the core runs the batch in parallel).

use genhoi_core::error::check_finite;
use genhoi_core::mesh::{ClosestPoint, RayEnd, RayHit, Topology, Winding};
use nalgebra::{Isometry3, Point3, Vector3};
use numpy::ndarray::{Array1, Array2, Ix2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use pyo3::IntoPyObjectExt;

use crate::convert::{read_rigid_matrix, row_major};
use crate::errors::{IntoPyResult, InvalidInputError, ShapeError};

/// A validated triangle mesh with its BVH, queried through parry (see `genhoi.Mesh`).
#[pyclass(module = "genhoi._core", name = "Mesh", frozen)]
pub struct Mesh {
    pub inner: genhoi_core::Mesh,
}

/// `(numpy, numpy.asarray(obj), its dtype kind)`; `refused()` is the error when numpy cannot
/// read `obj` as an array.
fn numpy_array<'py>(
    obj: &Bound<'py, PyAny>,
    refused: impl FnOnce() -> PyErr,
) -> PyResult<(Bound<'py, PyModule>, Bound<'py, PyAny>, String)> {
    let numpy = obj.py().import("numpy")?;
    let as_array = numpy
        .call_method1("asarray", (obj,))
        .map_err(|_| refused())?;
    let kind: String = as_array.getattr("dtype")?.getattr("kind")?.extract()?;
    Ok((numpy, as_array, kind))
}

/// Borrows `obj` as a float64 array, converting anything numpy reads as a real (bool, integer
/// or float) array; strings, objects and complex numbers are an `InvalidInputError` naming `name`.
fn float_array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(array) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(array.readonly());
    }
    let refused = || InvalidInputError::new_err(format!("{name}: expected a real numeric array"));
    let (numpy, as_array, kind) = numpy_array(obj, refused)?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
        return Err(InvalidInputError::new_err(format!(
            "{name}: expected a real numeric array, got dtype kind '{kind}'"
        )));
    }
    let converted = numpy
        .call_method1("ascontiguousarray", (&as_array, "float64"))
        .map_err(|_| refused())?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?.readonly())
}

/// Borrows `obj` as an int64 array. Anything else is converted only when every value is an
/// integer (a float index such as 2.5 is refused, never truncated).
fn index_array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, i64>> {
    if let Ok(array) = obj.cast::<PyArrayDyn<i64>>() {
        return Ok(array.readonly());
    }
    let (numpy, as_array, kind) = numpy_array(obj, || {
        InvalidInputError::new_err(format!("{name}: expected an integer array"))
    })?;
    let integral = match kind.as_str() {
        "i" | "u" | "b" => true,
        "f" => {
            let finite: bool = numpy
                .call_method1("all", (numpy.call_method1("isfinite", (&as_array,))?,))?
                .extract()?;
            finite
                && numpy
                    .call_method1(
                        "array_equal",
                        (&as_array, numpy.call_method1("round", (&as_array,))?),
                    )?
                    .extract::<bool>()?
        }
        _ => false,
    };
    if !integral || kind == "b" {
        return Err(InvalidInputError::new_err(format!(
            "{name}: expected integer vertex indices, got dtype kind '{kind}' with non-integer values"
        )));
    }
    let converted = numpy.call_method1("ascontiguousarray", (&as_array, "int64"))?;
    Ok(converted.cast_into::<PyArrayDyn<i64>>()?.readonly())
}

/// One `(3,)` point, or a batch `(N, 3)` as a flat vector.
enum Points {
    Single(Point3<f64>),
    Batch(Vec<f64>),
}

impl Points {
    fn read(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        let array = float_array(name, obj)?;
        let shape = array.shape();
        match shape {
            [3] => {
                let s = row_major(&array);
                Ok(Points::Single(Point3::new(s[0], s[1], s[2])))
            }
            [_, 3] => Ok(Points::Batch(row_major(&array).into_owned())),
            _ => Err(ShapeError::new_err(format!(
                "{name}: expected (3,) or (N, 3), got {shape:?}"
            ))),
        }
    }

    fn flat(&self) -> &[f64] {
        match self {
            Points::Single(p) => p.coords.as_slice(),
            Points::Batch(v) => v,
        }
    }
}

fn read_pose(pose: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Isometry3<f64>>> {
    let Some(pose) = pose else { return Ok(None) };
    if pose.is_none() {
        return Ok(None);
    }
    let array = float_array("pose", pose)?;
    let view = array.as_array().into_dimensionality::<Ix2>().map_err(|_| {
        ShapeError::new_err(format!("pose: expected (4, 4), got {:?}", array.shape()))
    })?;
    check_finite("pose", view.iter()).py()?;
    Ok(Some(read_rigid_matrix("pose", view)?))
}

/// A `ShapeError` naming `name` unless `shape` is `(rows, 3)`.
fn expect_rows_of_three(name: &str, rows: &str, shape: &[usize]) -> PyResult<()> {
    if shape.len() != 2 || shape[1] != 3 {
        return Err(ShapeError::new_err(format!(
            "{name}: expected ({rows}, 3), got {shape:?}"
        )));
    }
    Ok(())
}

fn nan_point() -> Point3<f64> {
    Point3::new(f64::NAN, f64::NAN, f64::NAN)
}

fn point_array<'py>(py: Python<'py>, point: &Point3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, point.coords.as_slice())
}

/// `(N, 3)` array of `N` rows of three values given flat (row-major); zeros (`T::default()`)
/// in the unreachable case of a length that is not a multiple of three.
fn rows_of_three<T: numpy::Element + Clone + Default>(
    py: Python<'_>,
    flat: Vec<T>,
) -> Bound<'_, PyArray2<T>> {
    let count = flat.len() / 3;
    Array2::from_shape_vec((count, 3), flat)
        .unwrap_or_else(|_| Array2::from_elem((count, 3), T::default()))
        .into_pyarray(py)
}

fn points_array<'py>(
    py: Python<'py>,
    points: impl ExactSizeIterator<Item = Point3<f64>>,
) -> Bound<'py, PyArray2<f64>> {
    let mut flat = Vec::with_capacity(3 * points.len());
    for p in points {
        flat.extend_from_slice(p.coords.as_slice());
    }
    rows_of_three(py, flat)
}

fn topology_name(topology: Topology) -> &'static str {
    match topology {
        Topology::Closed => "closed",
        Topology::Open => "open",
    }
}

fn winding_name(winding: Winding) -> &'static str {
    match winding {
        Winding::Outward => "outward",
        Winding::Inward => "inward",
        Winding::Undefined => "undefined",
    }
}

/// `"first"` / `"last"` → the core's [`RayEnd`].
fn ray_end(name: &str) -> PyResult<RayEnd> {
    match name {
        "first" => Ok(RayEnd::First),
        "last" => Ok(RayEnd::Last),
        other => Err(InvalidInputError::new_err(format!(
            "selection: expected 'first' or 'last', got {other:?}"
        ))),
    }
}

/// `(point, distance, triangle, hit)` of a ray hit; a miss gives NaN, NaN, −1, false.
fn hit_fields(hit: Option<RayHit>) -> (Point3<f64>, f64, i64, bool) {
    match hit {
        Some(h) => (h.point, h.distance, i64::from(h.triangle), true),
        None => (nan_point(), f64::NAN, -1, false),
    }
}

/// The answer of a per-point query from its rows `(point, distance, triangle, flag)`:
/// `((3,), float, int, bool)` for one query point (`single`), else
/// `((N, 3), (N,), (N,) int64, (N,) bool)`.
fn query_rows(
    py: Python<'_>,
    rows: Vec<(Point3<f64>, f64, i64, bool)>,
    single: bool,
) -> PyResult<Bound<'_, PyTuple>> {
    if single {
        let (point, distance, triangle, flag) = rows[0];
        return PyTuple::new(
            py,
            [
                point_array(py, &point).into_any(),
                distance.into_bound_py_any(py)?,
                triangle.into_bound_py_any(py)?,
                flag.into_bound_py_any(py)?,
            ],
        );
    }
    let distances: Vec<f64> = rows.iter().map(|row| row.1).collect();
    let triangles: Vec<i64> = rows.iter().map(|row| row.2).collect();
    let flags: Vec<bool> = rows.iter().map(|row| row.3).collect();
    PyTuple::new(
        py,
        [
            points_array(py, rows.iter().map(|row| row.0)).into_any(),
            Array1::from(distances).into_pyarray(py).into_any(),
            Array1::from(triangles).into_pyarray(py).into_any(),
            Array1::from(flags).into_pyarray(py).into_any(),
        ],
    )
}

impl Mesh {
    /// One value per point from `query` (run with the GIL released): a scalar for `(3,)`, an
    /// array for `(N, 3)`.
    fn per_point<'py, T>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        pose: Option<&Bound<'py, PyAny>>,
        query: impl Fn(&genhoi_core::Mesh, &[f64], Option<&Isometry3<f64>>) -> genhoi_core::Result<Vec<T>>
            + Send
            + Sync,
    ) -> PyResult<Bound<'py, PyAny>>
    where
        T: Copy + Send + numpy::Element + for<'a> IntoPyObject<'a>,
    {
        let points = Points::read("points", points)?;
        let pose = read_pose(pose)?;
        let inner = &self.inner;
        let flat = points.flat();
        let values = py.detach(|| query(inner, flat, pose.as_ref())).py()?;
        match points {
            Points::Single(_) => values[0].into_bound_py_any(py),
            Points::Batch(_) => Ok(Array1::from(values).into_pyarray(py).into_any()),
        }
    }
}

#[pymethods]
impl Mesh {
    /// Builds and validates a mesh: `vertices (n, 3)` float (m), `faces (m, 3)` int indices.
    #[new]
    fn new(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let vertex_array = float_array("vertices", vertices)?;
        let face_array = index_array("faces", faces)?;
        expect_rows_of_three("vertices", "n", vertex_array.shape())?;
        expect_rows_of_three("faces", "m", face_array.shape())?;
        let vertex_data = row_major(&vertex_array).into_owned();
        let face_data = row_major(&face_array).into_owned();
        let inner = py
            .detach(|| genhoi_core::Mesh::from_flat(&vertex_data, &face_data))
            .py()?;
        Ok(Self { inner })
    }

    /// `(n, 3)` vertices as given (m, mesh frame).
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points_array(py, self.inner.vertices().iter().copied())
    }

    /// `(m, 3)` faces as given (int64).
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let faces = self.inner.faces();
        let flat: Vec<i64> = faces.iter().flat_map(|f| f.map(i64::from)).collect();
        rows_of_three(py, flat)
    }

    /// Indices of the zero-area faces, left out of the queries.
    #[getter]
    fn degenerate_faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let faces: Vec<i64> = self
            .inner
            .degenerate_faces()
            .iter()
            .map(|&f| i64::from(f))
            .collect();
        Array1::from(faces).into_pyarray(py)
    }

    /// "closed" or "open".
    #[getter]
    fn topology(&self) -> &'static str {
        topology_name(self.inner.topology())
    }

    /// "outward", "inward" (re-wound internally) or "undefined" (open mesh).
    #[getter]
    fn winding(&self) -> &'static str {
        winding_name(self.inner.winding())
    }

    /// Whether the mesh is closed (containment and signed distance are defined).
    #[getter]
    fn is_closed(&self) -> bool {
        self.inner.is_closed()
    }

    /// `(2, 3)` axis-aligned bounds `[min, max]` (m, mesh frame).
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (lower, upper) = self.inner.bounds();
        points_array(py, [lower, upper].into_iter())
    }

    /// Closest points with their face and inside flag, `(points, distances, triangles, inside)`:
    /// `(3,)` → `((3,), float, int, bool)`, `(N, 3)` → `((N, 3), (N,), (N,) int64, (N,) bool)`.
    #[pyo3(signature = (points, pose=None))]
    fn closest<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        pose: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let points = Points::read("points", points)?;
        let pose = read_pose(pose)?;
        let inner = &self.inner;
        let found: Vec<ClosestPoint> = match &points {
            Points::Single(p) => vec![inner.closest_point(p, pose.as_ref()).py()?],
            Points::Batch(flat) => py
                .detach(|| inner.closest_points(flat, pose.as_ref()))
                .py()?,
        };
        let rows = found
            .iter()
            .map(|c| (c.point, c.distance, i64::from(c.triangle), c.inside));
        query_rows(py, rows.collect(), matches!(points, Points::Single(_)))
    }

    /// Ray casts keeping the `selection` ("first" or "last") hit of each ray:
    /// `(points, distances, triangles, hit)`; misses give NaN points/distances and triangle −1.
    /// An origin or a direction `(3,)` is shared by a batch of the other.
    #[pyo3(signature = (origins, directions, max_distance=f64::INFINITY, pose=None, selection="first"))]
    fn cast<'py>(
        &self,
        py: Python<'py>,
        origins: &Bound<'py, PyAny>,
        directions: &Bound<'py, PyAny>,
        max_distance: f64,
        pose: Option<&Bound<'py, PyAny>>,
        selection: &str,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let end = ray_end(selection)?;
        let origins = Points::read("origins", origins)?;
        let directions = Points::read("directions", directions)?;
        let pose = read_pose(pose)?;
        let inner = &self.inner;
        let single = matches!(
            (&origins, &directions),
            (Points::Single(_), Points::Single(_))
        );
        let hits: Vec<Option<RayHit>> = match (origins, directions) {
            (Points::Single(o), Points::Single(d)) => vec![inner
                .cast_ray(
                    &o,
                    &Vector3::from(d.coords),
                    max_distance,
                    end,
                    pose.as_ref(),
                )
                .py()?],
            (o, d) => {
                let (o, d) = match (o, d) {
                    (Points::Single(o), Points::Batch(d)) => {
                        (o.coords.as_slice().repeat(d.len() / 3), d)
                    }
                    (Points::Batch(o), Points::Single(d)) => {
                        let count = o.len() / 3;
                        (o, d.coords.as_slice().repeat(count))
                    }
                    (Points::Batch(o), Points::Batch(d)) => (o, d),
                    (Points::Single(o), Points::Single(d)) => {
                        (o.coords.as_slice().to_vec(), d.coords.as_slice().to_vec())
                    }
                };
                py.detach(|| inner.cast_rays(&o, &d, max_distance, end, pose.as_ref()))
                    .py()?
            }
        };
        query_rows(py, hits.into_iter().map(hit_fields).collect(), single)
    }

    /// Every hit along one ray, nearest first: `(points (K, 3), distances (K,), triangles (K,))`.
    #[pyo3(signature = (origin, direction, max_distance=f64::INFINITY, pose=None))]
    fn ray_all_hits<'py>(
        &self,
        py: Python<'py>,
        origin: &Bound<'py, PyAny>,
        direction: &Bound<'py, PyAny>,
        max_distance: f64,
        pose: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let (Points::Single(origin), Points::Single(direction)) = (
            Points::read("origin", origin)?,
            Points::read("direction", direction)?,
        ) else {
            return Err(ShapeError::new_err(
                "origin, direction: expected one ray, (3,) each",
            ));
        };
        let direction = Vector3::from(direction.coords);
        let pose = read_pose(pose)?;
        let hits = self
            .inner
            .ray_hits(&origin, &direction, max_distance, pose.as_ref())
            .py()?;
        let distances: Vec<f64> = hits.iter().map(|h| h.distance).collect();
        let triangles: Vec<i64> = hits.iter().map(|h| i64::from(h.triangle)).collect();
        PyTuple::new(
            py,
            [
                points_array(py, hits.iter().map(|h| h.point)).into_any(),
                Array1::from(distances).into_pyarray(py).into_any(),
                Array1::from(triangles).into_pyarray(py).into_any(),
            ],
        )
    }

    /// Inside test of a closed mesh: `(3,)` → bool, `(N, 3)` → `(N,)` bool.
    #[pyo3(signature = (points, pose=None))]
    fn contains<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        pose: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.per_point(py, points, pose, |mesh, flat, pose| {
            mesh.contains_points(flat, pose)
        })
    }

    /// Signed distance to a closed mesh, negative inside (m): `(3,)` → float, `(N, 3)` → `(N,)`.
    #[pyo3(signature = (points, pose=None))]
    fn signed_distance<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        pose: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.per_point(py, points, pose, |mesh, flat, pose| {
            mesh.signed_distances(flat, pose)
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Mesh({} vertices, {} faces, {} degenerate, {})",
            self.inner.vertices().len(),
            self.inner.faces().len(),
            self.inner.degenerate_faces().len(),
            topology_name(self.inner.topology())
        )
    }
}
