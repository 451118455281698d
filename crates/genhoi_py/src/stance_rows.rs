//! Binding of the core's per-step stance QP rows (`genhoi_core::stance_rows`): reads the numpy
//! and MuJoCo arrays as flat row-major slices (a copy only for a non-C-contiguous input) and
//! writes into the caller's preallocated C-contiguous outputs. The GIL is kept: one call takes a
//! few µs, less than releasing and re-acquiring it would cost.

use genhoi_core::stance_rows::{
    self, DirectedRows, StanceRowGains, StanceRowsInputs, StanceRowsLayout, StanceRowsOutputs,
};
use numpy::{PyReadonlyArrayDyn, PyReadwriteArrayDyn};
use pyo3::prelude::*;

use crate::convert::{rebind_row_major, row_major, row_major_outputs};
use crate::errors::{IntoPyResult, InvalidInputError};

fn directed_rows(name: &str) -> PyResult<DirectedRows> {
    match name {
        "none" => Ok(DirectedRows::None),
        "shared_squeeze" => Ok(DirectedRows::SharedSqueeze),
        "per_hand" => Ok(DirectedRows::PerHand),
        other => Err(InvalidInputError::new_err(format!(
            "directed: expected 'none', 'shared_squeeze' or 'per_hand', got {other:?}"
        ))),
    }
}

/// The stance controller's fixed indices, foot corners and gains; :meth:`compute` writes one
/// step's QP rows (see `genhoi.tracking.whole_body.stance` and the core module for the maths).
#[pyclass(module = "genhoi._core", name = "StanceRows", frozen)]
pub struct StanceRows {
    inner: StanceRowsLayout,
}

#[pymethods]
impl StanceRows {
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (columns, total_dofs, joint_qpos, foot_bodies, hand_sites, root_body, corners, robot_mass, foot_kp, foot_kd, com_kp, com_kd, pelvis_kp, pelvis_kd, hand_kp, hand_orientation_kp, hand_kd, hand_orientation_kd, hand_velocity_cap, hand_angular_velocity_cap, posture_kp, posture_kd, timestep))]
    fn new(
        columns: Vec<usize>,
        total_dofs: usize,
        joint_qpos: Vec<usize>,
        foot_bodies: [usize; 2],
        hand_sites: [usize; 2],
        root_body: usize,
        corners: Vec<[f64; 3]>,
        robot_mass: f64,
        foot_kp: f64,
        foot_kd: f64,
        com_kp: f64,
        com_kd: f64,
        pelvis_kp: f64,
        pelvis_kd: f64,
        hand_kp: f64,
        hand_orientation_kp: f64,
        hand_kd: f64,
        hand_orientation_kd: f64,
        hand_velocity_cap: f64,
        hand_angular_velocity_cap: f64,
        posture_kp: f64,
        posture_kd: f64,
        timestep: f64,
    ) -> PyResult<Self> {
        let inner = StanceRowsLayout {
            columns,
            total_dofs,
            joint_qpos,
            foot_bodies,
            hand_sites,
            root_body,
            corners,
            robot_mass,
            gains: StanceRowGains {
                foot_kp,
                foot_kd,
                com_kp,
                com_kd,
                pelvis_kp,
                pelvis_kd,
                hand_kp: [hand_kp, hand_orientation_kp],
                hand_kd: [hand_kd, hand_orientation_kd],
                hand_velocity_caps: [hand_velocity_cap, hand_angular_velocity_cap],
                posture_kp,
                posture_kd,
                timestep,
            },
        };
        inner.validate().py()?;
        Ok(Self { inner })
    }

    /// Rows of the stacked Jacobian buffer the caller fills (`(rows, nt)`).
    #[staticmethod]
    fn jacobian_rows() -> usize {
        stance_rows::jacobian_rows::TOTAL
    }

    /// Writes one step's rows into the outputs and returns the number of meaningful task rows
    /// (5 without palm targets, 17 with); a wrong shape is a `ShapeError`, a NaN/∞ rotation a
    /// `NonFiniteError`, a bad value an `InvalidInputError`, each naming the argument.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (mass, bias, passive, qpos, qvel, body_position, body_rotation, site_position, site_rotation, subtree_com, jacobians, foot_position, foot_rotation, support_center, target_qpos, target_qvel, hand_targets, previous_hand_targets, hand_force, hand_moment, normals, directed, carried_kg, out_mass, out_bias, contact_jacobian, constraint, constraint_target, task_matrix, task_target, diagonal_target, directed_jacobian, com_error))]
    fn compute(
        &self,
        mass: PyReadonlyArrayDyn<'_, f64>,
        bias: PyReadonlyArrayDyn<'_, f64>,
        passive: PyReadonlyArrayDyn<'_, f64>,
        qpos: PyReadonlyArrayDyn<'_, f64>,
        qvel: PyReadonlyArrayDyn<'_, f64>,
        body_position: PyReadonlyArrayDyn<'_, f64>,
        body_rotation: PyReadonlyArrayDyn<'_, f64>,
        site_position: PyReadonlyArrayDyn<'_, f64>,
        site_rotation: PyReadonlyArrayDyn<'_, f64>,
        subtree_com: PyReadonlyArrayDyn<'_, f64>,
        jacobians: PyReadonlyArrayDyn<'_, f64>,
        foot_position: PyReadonlyArrayDyn<'_, f64>,
        foot_rotation: PyReadonlyArrayDyn<'_, f64>,
        support_center: PyReadonlyArrayDyn<'_, f64>,
        target_qpos: PyReadonlyArrayDyn<'_, f64>,
        target_qvel: PyReadonlyArrayDyn<'_, f64>,
        hand_targets: Option<PyReadonlyArrayDyn<'_, f64>>,
        previous_hand_targets: Option<PyReadonlyArrayDyn<'_, f64>>,
        hand_force: PyReadonlyArrayDyn<'_, f64>,
        hand_moment: PyReadonlyArrayDyn<'_, f64>,
        normals: PyReadonlyArrayDyn<'_, f64>,
        directed: &str,
        carried_kg: f64,
        mut out_mass: PyReadwriteArrayDyn<'_, f64>,
        mut out_bias: PyReadwriteArrayDyn<'_, f64>,
        mut contact_jacobian: PyReadwriteArrayDyn<'_, f64>,
        mut constraint: PyReadwriteArrayDyn<'_, f64>,
        mut constraint_target: PyReadwriteArrayDyn<'_, f64>,
        mut task_matrix: PyReadwriteArrayDyn<'_, f64>,
        mut task_target: PyReadwriteArrayDyn<'_, f64>,
        mut diagonal_target: PyReadwriteArrayDyn<'_, f64>,
        mut directed_jacobian: PyReadwriteArrayDyn<'_, f64>,
        mut com_error: PyReadwriteArrayDyn<'_, f64>,
    ) -> PyResult<usize> {
        let directed = directed_rows(directed)?;
        rebind_row_major!(
            mass,
            bias,
            passive,
            qpos,
            qvel,
            body_position,
            body_rotation,
            site_position,
            site_rotation,
            subtree_com,
            jacobians,
            foot_position,
            foot_rotation,
            support_center,
            target_qpos,
            target_qvel,
            hand_force,
            hand_moment,
            normals
        );
        let hand_targets = hand_targets.as_ref().map(row_major);
        let previous_hand_targets = previous_hand_targets.as_ref().map(row_major);
        let inputs = StanceRowsInputs {
            mass: &mass,
            bias: &bias,
            passive: &passive,
            qpos: &qpos,
            qvel: &qvel,
            body_position: &body_position,
            body_rotation: &body_rotation,
            site_position: &site_position,
            site_rotation: &site_rotation,
            subtree_com: &subtree_com,
            jacobians: &jacobians,
            foot_position: &foot_position,
            foot_rotation: &foot_rotation,
            support_center: &support_center,
            target_qpos: &target_qpos,
            target_qvel: &target_qvel,
            hand_targets: hand_targets.as_deref(),
            previous_hand_targets: previous_hand_targets.as_deref(),
            hand_force: &hand_force,
            hand_moment: &hand_moment,
            normals: &normals,
            directed,
            carried_kg,
        };
        row_major_outputs!(let mut out = StanceRowsOutputs {
            mass: out_mass,
            bias: out_bias,
            contact_jacobian,
            constraint,
            constraint_target,
            task_matrix,
            task_target,
            diagonal_target,
            directed_jacobian,
            com_error,
        });
        stance_rows::compute(&self.inner, &inputs, &mut out).py()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<StanceRows>()
}
