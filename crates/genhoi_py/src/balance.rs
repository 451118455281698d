//! Binding of the core's centre of mass and support polygon (`genhoi_core::com`).

use genhoi_core::com;
use genhoi_core::error::check_non_negative;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::errors::{IntoPyResult, InvalidInputError};
use crate::optimize::parse_dofs;
use crate::robot::Humanoid;

fn read_qpos(robot: &Humanoid, qpos: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    let qpos: Vec<f64> = qpos.as_array().iter().copied().collect();
    robot.inner.kinematics.check_qpos("qpos", &qpos).py()?;
    Ok(qpos)
}

fn check_mass(object_mass: f64) -> PyResult<()> {
    check_non_negative("object_mass", object_mass).py()
}

type ComOutput<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// CoM (m, world) of robot + `object_mass` at the hands' midpoint and its Jacobian `(3, n)` with
/// respect to `dofs` (names as in `solve_ik`; None = the reduced state).
#[pyfunction]
#[pyo3(signature = (robot, qpos, object_mass, dofs=None))]
pub fn center_of_mass<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos: PyReadonlyArray1<'py, f64>,
    object_mass: f64,
    dofs: Option<Vec<String>>,
) -> PyResult<ComOutput<'py>> {
    let humanoid = &robot.inner;
    let qpos = read_qpos(robot, &qpos)?;
    check_mass(object_mass)?;
    let dofs = match dofs {
        Some(names) => parse_dofs(&humanoid.kinematics, &names)?,
        None => humanoid.reduced.dofs(),
    };
    if humanoid.kinematics.total_mass() <= 0.0 {
        return Err(InvalidInputError::new_err("robot: the model has no mass"));
    }
    let mut jacobian = vec![0.0; 3 * dofs.len()];
    let mut workspace = com::ComWorkspace::default();
    let c = com::system_com_jacobian_dofs_into(
        humanoid,
        &qpos,
        object_mass,
        &dofs,
        &mut workspace,
        &mut jacobian,
    );
    let mut out = Array2::<f64>::zeros((3, dofs.len()));
    for column in 0..dofs.len() {
        for axis in 0..3 {
            out[[axis, column]] = jacobian[3 * column + axis];
        }
    }
    Ok((
        Array1::from(vec![c.x, c.y, c.z]).into_pyarray(py),
        out.into_pyarray(py),
    ))
}

fn require_support(robot: &Humanoid) -> PyResult<()> {
    if robot.inner.support().is_empty() {
        return Err(InvalidInputError::new_err(
            "robot: no sole points (RobotSpec.sole_points) for a support polygon",
        ));
    }
    Ok(())
}

/// The support polygon `(k, 2)`: counter-clockwise ground-plane hull of the sole points.
#[pyfunction]
pub fn support_polygon<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let qpos = read_qpos(robot, &qpos)?;
    require_support(robot)?;
    let hull = com::support_polygon(&robot.inner, &qpos);
    let mut out = Array2::<f64>::zeros((hull.len(), 2));
    for (k, point) in hull.iter().enumerate() {
        out[[k, 0]] = point.x;
        out[[k, 1]] = point.y;
    }
    Ok(out.into_pyarray(py))
}

/// Signed distance (m, negative inside) of the ground projection of the CoM of robot +
/// `object_mass` to the support polygon.
#[pyfunction]
pub fn support_distance(
    robot: &Humanoid,
    qpos: PyReadonlyArray1<'_, f64>,
    object_mass: f64,
) -> PyResult<f64> {
    let qpos = read_qpos(robot, &qpos)?;
    check_mass(object_mass)?;
    require_support(robot)?;
    com::support_distance(&robot.inner, &qpos, object_mass)
        .map(|(d, _)| d)
        .ok_or_else(|| InvalidInputError::new_err("robot: no support polygon"))
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(center_of_mass, m)?)?;
    m.add_function(wrap_pyfunction!(support_polygon, m)?)?;
    m.add_function(wrap_pyfunction!(support_distance, m)?)?;
    Ok(())
}
