//! Binding of the solver side of the core: multi-frame IK, the terminal problem, tail
//! smoothing and re-targeting. Converts arrays, calls the core, converts back; the Python
//! wrappers in `genhoi/optimize.py` build the typed records.

use genhoi_core::contact_lock::{self, ContactLockSettings};
use genhoi_core::error::check_finite;
use genhoi_core::ik::{self, ActiveBound, BoundSide, IkRequest, IkSettings, IkTarget};
use genhoi_core::kinematics::{Dof, Frame, Kinematics};
use genhoi_core::lm::{ConvergenceReason, LmOptions, Status, Summary};
use genhoi_core::resolve::{self as resolving, PostContact};
use genhoi_core::retarget::{self as retargeting, RetargetRequest, TerminalConstraints};
use genhoi_core::smoothing::{self, RootPath};
use genhoi_core::terminal::{self, Reach, TerminalResult};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use numpy::ndarray::{Array1, Array2, Array3, ArrayView2, Axis};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3,
};
use pyo3::prelude::*;

use crate::convert::{expect_square, pose_pair_array, pose_pairs_array, read_matrix, row_major};
use crate::errors::{to_py, IntoPyResult, InvalidInputError, ShapeError};
use crate::robot::Humanoid;
use crate::terminal_params::PyTerminalParams;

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

/// The Python side's solve summary: `(initial_cost, cost, status, iterations, evaluations,
/// projected_gradient)`, the status named by [`status_name`].
type SummaryFields = (f64, f64, &'static str, usize, usize, f64);

/// A core [`Summary`] as [`SummaryFields`].
fn summary_fields(summary: &Summary) -> SummaryFields {
    (
        summary.initial_cost,
        summary.cost,
        status_name(summary.status),
        summary.iterations,
        summary.evaluations,
        summary.projected_gradient,
    )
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
    expect_square(name, m, 3)?;
    let matrix = Matrix3::from_fn(|r, c| m[[r, c]]);
    check_finite(name, m.iter()).py()?;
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

type IkOutput<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    SummaryFields,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Vec<(usize, &'static str)>,
);

/// Multi-frame IK. Targets are given column-wise: `links` (k,), `link_from_frames (k, 4, 4)`,
/// `positions (k, 3)` with `has_position` (k,), `rotations (k, 3, 3)` with `has_rotation`,
/// `weights (k, 2)` = (position, rotation). `bounds (n, 2)` or None (URDF limits for joints,
/// free root). Returns `(qpos, state, (initial_cost, cost, status, iterations, evaluations,
/// projected_gradient), position_errors, rotation_errors, active_bounds)`.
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
        check_finite(&format!("targets[{t}].link_from_frame"), offset.iter()).py()?;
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
    let qpos_init = row_major(&qpos_init);
    let reference = reference.as_ref().map(row_major);
    let settings = IkSettings {
        regularization,
        options: LmOptions {
            max_iterations,
            gradient_tolerance,
            step_tolerance,
            cost_tolerance,
            ..LmOptions::default()
        },
    };
    let request = IkRequest {
        qpos_init: &qpos_init,
        targets: &targets,
        dofs: &dofs,
        bounds: &bounds,
        reference: reference.as_deref(),
    };
    let solution = py
        .detach(|| ik::solve_ik(kinematics, &request, &settings))
        .py()?;
    Ok((
        Array1::from(solution.qpos).into_pyarray(py),
        Array1::from(solution.state).into_pyarray(py),
        summary_fields(&solution.summary),
        Array1::from(solution.position_errors).into_pyarray(py),
        Array1::from(solution.rotation_errors).into_pyarray(py),
        bound_pairs(&solution.active_bounds),
    ))
}

/// Reads `(2, 4, 4)` hand poses with validated rotations.
fn read_pair(name: &str, poses: &PyReadonlyArray3<'_, f64>) -> PyResult<[Isometry3<f64>; 2]> {
    let array = poses.as_array();
    if array.shape() != [2, 4, 4] {
        return Err(ShapeError::new_err(format!(
            "{name}: expected (2, 4, 4), got {:?}",
            array.shape()
        )));
    }
    let mut out = [Isometry3::identity(); 2];
    for (k, slot) in out.iter_mut().enumerate() {
        *slot = read_pose(&format!("{name}[{k}]"), array.index_axis(Axis(0), k))?;
    }
    Ok(out)
}

/// Reads a 4×4 pose, rejecting non-finite values and non-rotation blocks.
fn read_pose(name: &str, m: ArrayView2<'_, f64>) -> PyResult<Isometry3<f64>> {
    expect_square(name, m, 4)?;
    check_finite(name, m.iter()).py()?;
    let rotation = read_rotation(
        &format!("{name}[:3, :3]"),
        m.slice(numpy::ndarray::s![..3, ..3]),
    )?;
    Ok(Isometry3::from_parts(
        Translation3::new(m[[0, 3]], m[[1, 3]], m[[2, 3]]),
        rotation,
    ))
}

type TerminalOutput<'py> = (
    (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>),
    SummaryFields,
    ([f64; 2], [f64; 2]),
    Vec<(usize, &'static str)>,
    &'static str,
    Bound<'py, PyArray3<f64>>,
    ([f64; 3], Option<f64>),
);

fn terminal_output<'py>(py: Python<'py>, result: TerminalResult) -> TerminalOutput<'py> {
    (
        (
            Array1::from(result.qpos).into_pyarray(py),
            Array1::from(result.state).into_pyarray(py),
        ),
        summary_fields(&result.summary),
        (result.position_errors, result.rotation_errors),
        bound_pairs(&result.active_bounds),
        match result.reach {
            Reach::Reached => "reached",
            Reach::OutOfReach => "out_of_reach",
        },
        pose_pair_array(&result.targets).into_pyarray(py),
        (
            [
                result.center_of_mass.x,
                result.center_of_mass.y,
                result.center_of_mass.z,
            ],
            result.support_distance,
        ),
    )
}

/// The terminal problem: `qpos_ref (36,)`, world hand targets `(2, 4, 4)`, flat params.
/// Returns `((qpos, state), (initial_cost, cost, status, iterations, evaluations,
/// projected_gradient), (position_errors, rotation_errors), active_bounds, reach, targets,
/// (center_of_mass, support_distance))`.
#[pyfunction]
pub fn solve_terminal<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos_ref: PyReadonlyArray1<'py, f64>,
    targets: PyReadonlyArray3<'py, f64>,
    params: &PyTerminalParams,
) -> PyResult<TerminalOutput<'py>> {
    let params = &params.inner;
    let targets = read_pair("targets", &targets)?;
    let humanoid = &robot.inner;
    let result =
        terminal::solve_terminal(humanoid, &row_major(&qpos_ref), &targets, params).py()?;
    Ok(terminal_output(py, result))
}

/// The core robot of `robot`, its `qpos` width and the trajectory `qpos` (`(T, width)` with
/// `T >= 1`, a `ShapeError` naming `name` otherwise) as flat row-major data.
fn robot_trajectory<'a>(
    robot: &'a Humanoid,
    name: &str,
    qpos: &PyReadonlyArray2<'_, f64>,
) -> PyResult<(&'a genhoi_core::Humanoid, usize, Vec<f64>)> {
    let humanoid = &robot.inner;
    let width = humanoid.kinematics.qpos_len();
    let array = qpos.as_array();
    if array.ndim() != 2 || array.shape()[1] != width || array.shape()[0] == 0 {
        return Err(ShapeError::new_err(format!(
            "{name}: expected (T, {width}) with T >= 1, got {:?}",
            array.shape()
        )));
    }
    Ok((humanoid, width, row_major(qpos).into_owned()))
}

/// A flat row-major trajectory `width` wide as a `(len / width, width)` array.
fn trajectory_array(
    py: Python<'_>,
    qpos: Vec<f64>,
    width: usize,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let frames = qpos.len() / width;
    Ok(Array2::from_shape_vec((frames, width), qpos)
        .map_err(|e| ShapeError::new_err(e.to_string()))?
        .into_pyarray(py))
}

/// A stack of rigid 4×4 poses `(count, 4, 4)`, as isometries; `name` labels the errors and
/// `count` the leading axis in the shape message.
fn read_pose_stack(
    name: &str,
    count: &str,
    poses: &PyReadonlyArray3<'_, f64>,
) -> PyResult<Vec<Isometry3<f64>>> {
    let array = poses.as_array();
    if array.ndim() != 3 || array.shape()[1..] != [4, 4] {
        return Err(ShapeError::new_err(format!(
            "{name}: expected ({count}, 4, 4), got {:?}",
            array.shape()
        )));
    }
    (0..array.shape()[0])
        .map(|k| read_pose(&format!("{name}[{k}]"), array.index_axis(Axis(0), k)))
        .collect()
}

/// Tail smoothing of `qpos_traj (T, 36)` toward `qpos_opt (36,)` at `key_frame`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn smooth_tail<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos_traj: PyReadonlyArray2<'py, f64>,
    key_frame: usize,
    qpos_opt: PyReadonlyArray1<'py, f64>,
    window: usize,
    params: &PyTerminalParams,
    root_path: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let root_path = RootPath::from_name(root_path).py()?;
    let params = &params.inner;
    let (humanoid, width, data) = robot_trajectory(robot, "qpos_traj", &qpos_traj)?;
    let opt = row_major(&qpos_opt);
    let state_opt = humanoid
        .state_from_qpos(&opt)
        .map_err(|e| to_py(rename(e, "qpos_opt")))?;
    let bounds = terminal::terminal_bounds(humanoid, params).py()?;
    let out = py
        .detach(|| {
            smoothing::smooth_tail(
                humanoid, &data, key_frame, &state_opt, window, &bounds, root_path,
            )
        })
        .py()?;
    trajectory_array(py, out, width)
}

fn rename(error: genhoi_core::Error, input: &str) -> genhoi_core::Error {
    use genhoi_core::Error;
    match error {
        Error::Shape {
            expected, actual, ..
        } => Error::Shape {
            input: input.to_owned(),
            expected,
            actual,
        },
        Error::NonFinite { index, .. } => Error::NonFinite {
            input: input.to_owned(),
            index,
        },
        Error::InvalidValue { reason, .. } => Error::InvalidValue {
            input: input.to_owned(),
            reason,
        },
        other => other,
    }
}

/// Re-targeting for `P` object poses `(P, 4, 4)` (parallel when `P > 1`, GIL released).
/// Returns `(qpos (P, T, 36), [terminal outputs])`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn retarget<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos_traj: PyReadonlyArray2<'py, f64>,
    key_frame: usize,
    object_from_hands: PyReadonlyArray3<'py, f64>,
    world_from_objects: PyReadonlyArray3<'py, f64>,
    params: &PyTerminalParams,
    window: usize,
    root_path: &str,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Vec<TerminalOutput<'py>>)> {
    let root_path = RootPath::from_name(root_path).py()?;
    let params = &params.inner;
    let (humanoid, width, data) = robot_trajectory(robot, "qpos_traj", &qpos_traj)?;
    let constraints = TerminalConstraints {
        object_from_hands: read_pair("object_from_hands", &object_from_hands)?,
        key_frame,
    };
    let poses = read_pose_stack("object_poses", "P", &world_from_objects)?;
    let request = RetargetRequest {
        qpos_traj: &data,
        constraints: &constraints,
        params,
        window,
        root_path,
    };
    let results = if poses.len() == 1 {
        vec![retargeting::retarget(humanoid, &request, &poses[0]).py()?]
    } else {
        py.detach(|| retargeting::retarget_batch(humanoid, &request, &poses))
            .py()?
    };
    let frames = data.len() / width;
    let mut qpos = Array3::<f64>::zeros((results.len(), frames, width));
    let mut outputs = Vec::with_capacity(results.len());
    for (k, result) in results.into_iter().enumerate() {
        for (slot, value) in qpos.index_axis_mut(Axis(0), k).iter_mut().zip(&result.qpos) {
            *slot = *value;
        }
        outputs.push(terminal_output(py, result.terminal));
    }
    Ok((qpos.into_pyarray(py), outputs))
}

type ResolveOutput<'py> = (
    Bound<'py, PyArray2<f64>>,
    usize,
    usize,
    TerminalOutput<'py>,
    [f64; 3],
);

/// The online terminal re-solve at the handover: `reference_qpos (T, 36)`, `key_frame`,
/// `now_frame` (fractional), `measured_qpos (36,)`, un-biased world contacts `(2, 4, 4)`,
/// params, `fps`, `blend_s`, `post_contact` (`"offset"` | `"contact_locked"`). Returns
/// `(qpos (T', 36), new key frame, inserted frames, terminal output, [dx, dy, dyaw])`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn resolve_from_state<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    reference_qpos: PyReadonlyArray2<'py, f64>,
    key_frame: usize,
    now_frame: f64,
    measured_qpos: PyReadonlyArray1<'py, f64>,
    targets: PyReadonlyArray3<'py, f64>,
    params: &PyTerminalParams,
    fps: f64,
    blend_s: f64,
    post_contact: &str,
) -> PyResult<ResolveOutput<'py>> {
    let post_contact = PostContact::from_name(post_contact).py()?;
    let (humanoid, width, data) = robot_trajectory(robot, "reference_qpos", &reference_qpos)?;
    let measured = row_major(&measured_qpos);
    let targets = read_pair("targets", &targets)?;
    let params = &params.inner;
    let resolved = py
        .detach(|| {
            resolving::resolve_from_state(
                humanoid,
                &data,
                key_frame,
                now_frame,
                &measured,
                &targets,
                params,
                fps,
                blend_s,
                post_contact,
            )
        })
        .py()?;
    let qpos = trajectory_array(py, resolved.blend.qpos, width)?;
    Ok((
        qpos,
        resolved.blend.key_frame,
        resolved.blend.inserted_frames,
        terminal_output(py, resolved.terminal),
        resolved.root_correction,
    ))
}

type LockOutput<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray4<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// Contact-locked reference: `qpos (T, 36)`, `key_frame`, un-biased world contacts
/// `(2, 4, 4)`, `object_path (T, 4, 4)` or None, params (inward bias, waist box), IK weights.
/// Returns `(qpos (T, 36), targets (T − N, 2, 4, 4), position_errors (T − N, 2),
/// rotation_errors (T − N, 2))`.
#[pyfunction]
#[pyo3(signature = (robot, qpos, key_frame, targets, object_path, params, position_weight, rotation_weight, regularization, max_iterations))]
#[allow(clippy::too_many_arguments)]
pub fn contact_locked_reference<'py>(
    py: Python<'py>,
    robot: &Humanoid,
    qpos: PyReadonlyArray2<'py, f64>,
    key_frame: usize,
    targets: PyReadonlyArray3<'py, f64>,
    object_path: Option<PyReadonlyArray3<'py, f64>>,
    params: &PyTerminalParams,
    position_weight: f64,
    rotation_weight: f64,
    regularization: f64,
    max_iterations: usize,
) -> PyResult<LockOutput<'py>> {
    let (humanoid, width, data) = robot_trajectory(robot, "qpos", &qpos)?;
    let targets = read_pair("targets", &targets)?;
    let path = object_path
        .map(|array| read_pose_stack("object_path", "T", &array))
        .transpose()?;
    let settings = ContactLockSettings {
        position_weight,
        rotation_weight,
        regularization,
        options: genhoi_core::lm::LmOptions {
            max_iterations,
            ..ContactLockSettings::default().options
        },
    };
    let params = &params.inner;
    let locked = py
        .detach(|| {
            contact_lock::contact_locked_reference(
                humanoid,
                &data,
                key_frame,
                &targets,
                path.as_deref(),
                params,
                &settings,
            )
        })
        .py()?;
    let count = locked.targets.len();
    let poses = pose_pairs_array(&locked.targets);
    let mut position_errors = Array2::<f64>::zeros((count, 2));
    let mut rotation_errors = Array2::<f64>::zeros((count, 2));
    for k in 0..count {
        for hand in 0..2 {
            position_errors[[k, hand]] = locked.position_errors[k][hand];
            rotation_errors[[k, hand]] = locked.rotation_errors[k][hand];
        }
    }
    Ok((
        trajectory_array(py, locked.qpos, width)?,
        poses.into_pyarray(py),
        position_errors.into_pyarray(py),
        rotation_errors.into_pyarray(py),
    ))
}

/// The core's defaults of the contact-lock IK weights, by field name.
#[pyfunction]
pub fn contact_lock_defaults(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    let defaults = ContactLockSettings::default();
    let out = pyo3::types::PyDict::new(py);
    out.set_item("position_weight", defaults.position_weight)?;
    out.set_item("rotation_weight", defaults.rotation_weight)?;
    out.set_item("regularization", defaults.regularization)?;
    out.set_item("max_iterations", defaults.options.max_iterations)?;
    Ok(out)
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(solve_ik, m)?)?;
    m.add_function(wrap_pyfunction!(solve_terminal, m)?)?;
    m.add_function(wrap_pyfunction!(smooth_tail, m)?)?;
    m.add_function(wrap_pyfunction!(retarget, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(contact_locked_reference, m)?)?;
    m.add_function(wrap_pyfunction!(contact_lock_defaults, m)?)?;
    m.add_class::<PyTerminalParams>()?;
    Ok(())
}
