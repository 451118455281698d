//! Binding of the solver side of the core: multi-frame IK, the terminal problem, tail
//! smoothing and re-targeting. Converts arrays, calls the core, converts back; the Python
//! wrappers in `genhoi/optimize.py` build the typed records.

use genhoi_core::ik::{self, ActiveBound, BoundSide, IkSettings, IkTarget};
use genhoi_core::kinematics::{Dof, Frame, Kinematics};
use genhoi_core::lm::{ConvergenceReason, LmOptions, Status};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use numpy::ndarray::{Array1, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::convert::read_matrix;
use crate::errors::{IntoPyResult, InvalidInputError, ShapeError};
use crate::robot::Humanoid;

/// Name of a solver status as the Python `SolveStatus` enum spells it.
pub fn status_name(status: Status) -> &'static str {
    match status {
        Status::Converged(ConvergenceReason::Gradient) => "converged_gradient",
        Status::Converged(ConvergenceReason::Step) => "converged_step",
        Status::Converged(ConvergenceReason::CostChange) => "converged_cost_change",
        Status::MaxIterations => "max_iterations",
        Status::Stalled => "stalled",
    }
}

/// `(index, "lower" | "upper")` pairs.
pub fn bound_pairs(bounds: &[ActiveBound]) -> Vec<(usize, &'static str)> {
    bounds
        .iter()
        .map(|b| {
            (
                b.index,
                match b.side {
                    BoundSide::Lower => "lower",
                    BoundSide::Upper => "upper",
                },
            )
        })
        .collect()
}

/// Reads a 3×3 rotation matrix, rejecting ones that are not orthonormal with det +1 (to 1e-6).
pub fn read_rotation(name: &str, m: ArrayView2<'_, f64>) -> PyResult<UnitQuaternion<f64>> {
    if m.shape() != [3, 3] {
        return Err(ShapeError::new_err(format!(
            "{name}: expected (3, 3), got {:?}",
            m.shape()
        )));
    }
    let matrix = Matrix3::from_fn(|r, c| m[[r, c]]);
    if matrix.iter().any(|v| !v.is_finite()) {
        return Err(crate::errors::NonFiniteError::new_err(format!(
            "{name}: contains a non-finite value"
        )));
    }
    let orthogonality = (matrix.transpose() * matrix - Matrix3::identity()).amax();
    if orthogonality > 1e-6 || matrix.determinant() < 0.0 {
        return Err(InvalidInputError::new_err(format!(
            "{name}: not a rotation matrix (|RᵀR − I|max = {orthogonality:.3e}, det = {:.6})",
            matrix.determinant()
        )));
    }
    Ok(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(matrix),
    ))
}

/// Maps DoF names (`root_x`, `root_y`, `root_z`, `root_roll`, `root_pitch`, `root_yaw` or a
/// joint name) to core DoFs.
pub fn parse_dofs(kinematics: &Kinematics, names: &[String]) -> PyResult<Vec<Dof>> {
    names
        .iter()
        .map(|name| {
            Ok(match name.as_str() {
                "root_x" => Dof::RootX,
                "root_y" => Dof::RootY,
                "root_z" => Dof::RootZ,
                "root_roll" => Dof::RootRoll,
                "root_pitch" => Dof::RootPitch,
                "root_yaw" => Dof::RootYaw,
                joint => Dof::Joint(kinematics.joint_index(joint).py()?),
            })
        })
        .collect()
}

/// LM options from the Python keyword values.
pub fn lm_options(
    max_iterations: usize,
    gradient_tolerance: f64,
    step_tolerance: f64,
    cost_tolerance: f64,
) -> PyResult<LmOptions> {
    for (value, name) in [
        (gradient_tolerance, "gradient_tolerance"),
        (step_tolerance, "step_tolerance"),
        (cost_tolerance, "cost_tolerance"),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(InvalidInputError::new_err(format!(
                "{name}: must be finite and >= 0, got {value}"
            )));
        }
    }
    Ok(LmOptions {
        max_iterations,
        gradient_tolerance,
        step_tolerance,
        cost_tolerance,
        ..LmOptions::default()
    })
}

type IkOutput<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    f64,
    f64,
    &'static str,
    usize,
    usize,
    f64,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Vec<(usize, &'static str)>,
);

/// Multi-frame IK. Targets are given column-wise: `links` (k,), `link_from_frames (k, 4, 4)`,
/// `positions (k, 3)` with `has_position` (k,), `rotations (k, 3, 3)` with `has_rotation`,
/// `weights (k, 2)` = (position, rotation). `bounds (n, 2)` or None (URDF limits for joints,
/// free root). Returns `(qpos, state, initial_cost, cost, status, iterations, evaluations,
/// projected_gradient, position_errors, rotation_errors, active_bounds)`.
#[pyfunction]
#[pyo3(signature = (robot, qpos_init, links, link_from_frames, positions, has_position, rotations, has_rotation, weights, dofs, bounds, regularization, reference, max_iterations, gradient_tolerance, step_tolerance, cost_tolerance))]
#[allow(clippy::too_many_arguments)]
pub fn solve_ik<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos_init: PyReadonlyArray1<'py, f64>,
    links: Vec<usize>,
    link_from_frames: PyReadonlyArray3<'py, f64>,
    positions: PyReadonlyArray2<'py, f64>,
    has_position: Vec<bool>,
    rotations: PyReadonlyArray3<'py, f64>,
    has_rotation: Vec<bool>,
    weights: PyReadonlyArray2<'py, f64>,
    dofs: Vec<String>,
    bounds: Option<PyReadonlyArray2<'py, f64>>,
    regularization: f64,
    reference: Option<PyReadonlyArray1<'py, f64>>,
    max_iterations: usize,
    gradient_tolerance: f64,
    step_tolerance: f64,
    cost_tolerance: f64,
) -> PyResult<IkOutput<'py>> {
    let kinematics = &robot.inner.kinematics;
    let k = links.len();
    let offsets = link_from_frames.as_array();
    let positions = positions.as_array();
    let rotations = rotations.as_array();
    let weights = weights.as_array();
    if offsets.shape() != [k, 4, 4]
        || positions.shape() != [k, 3]
        || rotations.shape() != [k, 3, 3]
        || weights.shape() != [k, 2]
        || has_position.len() != k
        || has_rotation.len() != k
    {
        return Err(ShapeError::new_err(format!(
            "targets: inconsistent shapes for {k} targets: offsets {:?}, positions {:?}, rotations {:?}, weights {:?}",
            offsets.shape(),
            positions.shape(),
            rotations.shape(),
            weights.shape()
        )));
    }
    let link_count = kinematics.link_count();
    let mut targets = Vec::with_capacity(k);
    for t in 0..k {
        if links[t] >= link_count {
            return Err(InvalidInputError::new_err(format!(
                "targets[{t}].link: index {} out of range",
                links[t]
            )));
        }
        let offset = offsets.index_axis(numpy::ndarray::Axis(0), t);
        if offset.iter().any(|v| !v.is_finite()) {
            return Err(crate::errors::NonFiniteError::new_err(format!(
                "targets[{t}].link_from_frame: non-finite"
            )));
        }
        read_rotation(
            &format!("targets[{t}].link_from_frame[:3, :3]"),
            offset.slice(numpy::ndarray::s![..3, ..3]),
        )?;
        let position = if has_position[t] {
            Some(Vector3::new(
                positions[[t, 0]],
                positions[[t, 1]],
                positions[[t, 2]],
            ))
        } else {
            None
        };
        let rotation = if has_rotation[t] {
            Some(read_rotation(
                &format!("targets[{t}].rotation"),
                rotations.index_axis(numpy::ndarray::Axis(0), t),
            )?)
        } else {
            None
        };
        targets.push(IkTarget {
            frame: Frame {
                link: links[t],
                link_from_frame: read_matrix(&format!("targets[{t}].link_from_frame"), offset)?,
            },
            position,
            rotation,
            position_weight: weights[[t, 0]],
            rotation_weight: weights[[t, 1]],
        });
    }
    let dofs = parse_dofs(kinematics, &dofs)?;
    let bounds: Vec<(f64, f64)> = match bounds {
        None => ik::default_bounds(kinematics, &dofs),
        Some(array) => {
            let array = array.as_array();
            if array.shape() != [dofs.len(), 2] {
                return Err(ShapeError::new_err(format!(
                    "bounds: expected ({}, 2), got {:?}",
                    dofs.len(),
                    array.shape()
                )));
            }
            (0..dofs.len())
                .map(|i| (array[[i, 0]], array[[i, 1]]))
                .collect()
        }
    };
    let qpos_init: Vec<f64> = qpos_init.as_array().iter().copied().collect();
    let reference: Option<Vec<f64>> = reference.map(|r| r.as_array().iter().copied().collect());
    let settings = IkSettings {
        regularization,
        options: lm_options(
            max_iterations,
            gradient_tolerance,
            step_tolerance,
            cost_tolerance,
        )?,
    };
    let solution = py
        .detach(|| {
            ik::solve_ik(
                kinematics,
                &qpos_init,
                &targets,
                &dofs,
                &bounds,
                reference.as_deref(),
                &settings,
            )
        })
        .py()?;
    let summary = solution.summary;
    Ok((
        Array1::from(solution.qpos).into_pyarray(py),
        Array1::from(solution.state).into_pyarray(py),
        summary.initial_cost,
        summary.cost,
        status_name(summary.status),
        summary.iterations,
        summary.evaluations,
        summary.projected_gradient,
        Array1::from(solution.position_errors).into_pyarray(py),
        Array1::from(solution.rotation_errors).into_pyarray(py),
        bound_pairs(&solution.active_bounds),
    ))
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_ik, m)?)?;
    Ok(())
}
