//! Binding of the core's inverse-dynamics QP assembly (`genhoi_core::qp_assembly`): reads the
//! numpy inputs as row-major slices (a copy only for a non-C-contiguous input), writes into the
//! caller's preallocated C-contiguous output arrays. The GIL is kept: one call takes ~10 µs,
//! less than releasing and re-acquiring it would cost a caller that has nothing else to run.

use genhoi_core::qp_assembly::{self, QpInputs, QpLayout, QpMatricesMut};
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::prelude::*;

use crate::convert::{rebind_row_major, rebind_row_major_matrix, row_major_outputs};
use crate::errors::IntoPyResult;

/// Sizes and constants of the stance inverse-dynamics QP; :meth:`assemble` writes one step's
/// dense matrices (see `genhoi.tracking.whole_body.qp` for the formulation and the units).
#[pyclass(module = "genhoi._core", name = "InverseDynamicsQpLayout", frozen)]
pub struct Layout {
    inner: QpLayout,
}

#[pymethods]
impl Layout {
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (nv, contact_points, constraint_rows, directed_forces, friction, min_normal_force, force_regularization, slack_weight))]
    fn new(
        nv: usize,
        contact_points: usize,
        constraint_rows: usize,
        directed_forces: usize,
        friction: f64,
        min_normal_force: f64,
        force_regularization: f64,
        slack_weight: f64,
    ) -> PyResult<Self> {
        let inner = QpLayout {
            nv,
            contact_points,
            constraint_rows,
            directed_forces,
            friction,
            min_normal_force,
            force_regularization,
            slack_weight,
        };
        inner.validate().py()?;
        Ok(Self { inner })
    }

    /// Number of QP variables `nv + 3 n_c + n_d + n_a`.
    #[getter]
    fn variables(&self) -> usize {
        self.inner.variables()
    }

    /// Rows of `A` (`6 + n_e`).
    #[getter]
    fn equality_rows(&self) -> usize {
        self.inner.equality_rows()
    }

    /// Rows of `C` (`5 n_c + n_d + n_a`).
    #[getter]
    fn inequality_rows(&self) -> usize {
        self.inner.inequality_rows()
    }

    /// Writes `H, g, A, b, C, l, u` (preallocated, C-contiguous float64) from one step's inputs;
    /// a wrong shape is a `ShapeError`, a NaN/∞ input a `NonFiniteError`, both naming the argument.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (mass, bias, contact_jacobian, constraint_matrix, constraint_target, task_matrix, task_target, task_weight, diagonal_weight, diagonal_target, torque_low, torque_high, directed_jacobian, directed_target, directed_weight, directed_low, directed_high, h, g, a, b, c, l, u))]
    fn assemble(
        &self,
        mass: PyReadonlyArray2<'_, f64>,
        bias: PyReadonlyArray1<'_, f64>,
        contact_jacobian: PyReadonlyArray2<'_, f64>,
        constraint_matrix: PyReadonlyArray2<'_, f64>,
        constraint_target: PyReadonlyArray1<'_, f64>,
        task_matrix: PyReadonlyArray2<'_, f64>,
        task_target: PyReadonlyArray1<'_, f64>,
        task_weight: PyReadonlyArray1<'_, f64>,
        diagonal_weight: PyReadonlyArray1<'_, f64>,
        diagonal_target: PyReadonlyArray1<'_, f64>,
        torque_low: PyReadonlyArray1<'_, f64>,
        torque_high: PyReadonlyArray1<'_, f64>,
        directed_jacobian: PyReadonlyArray2<'_, f64>,
        directed_target: PyReadonlyArray1<'_, f64>,
        directed_weight: PyReadonlyArray1<'_, f64>,
        directed_low: PyReadonlyArray1<'_, f64>,
        directed_high: PyReadonlyArray1<'_, f64>,
        mut h: PyReadwriteArray2<'_, f64>,
        mut g: PyReadwriteArray1<'_, f64>,
        mut a: PyReadwriteArray2<'_, f64>,
        mut b: PyReadwriteArray1<'_, f64>,
        mut c: PyReadwriteArray2<'_, f64>,
        mut l: PyReadwriteArray1<'_, f64>,
        mut u: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        rebind_row_major_matrix!(
            mass,
            contact_jacobian,
            constraint_matrix,
            task_matrix,
            directed_jacobian
        );
        rebind_row_major!(
            bias,
            constraint_target,
            task_target,
            task_weight,
            diagonal_weight,
            diagonal_target,
            torque_low,
            torque_high,
            directed_target,
            directed_weight,
            directed_low,
            directed_high
        );
        let inputs = QpInputs {
            mass,
            bias: &bias,
            contact_jacobian,
            constraint_matrix,
            constraint_target: &constraint_target,
            task_matrix,
            task_target: &task_target,
            task_weight: &task_weight,
            diagonal_weight: &diagonal_weight,
            diagonal_target: &diagonal_target,
            torque_low: &torque_low,
            torque_high: &torque_high,
            directed_jacobian,
            directed_target: &directed_target,
            directed_weight: &directed_weight,
            directed_low: &directed_low,
            directed_high: &directed_high,
        };
        row_major_outputs!(let mut out = QpMatricesMut { h, g, a, b, c, l, u });
        qp_assembly::assemble(&self.inner, &inputs, &mut out).py()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Layout>()
}
