//! Binding of the core's batched rotation error (`genhoi_core::so3::rotation_errors_into`).

use genhoi_core::so3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::row_major;
use crate::errors::{IntoPyResult, ShapeError};

/// `(k, 3)` world-frame rotation vectors `Log(targets[i] · currents[i]ᵀ)` (rad) of `(k, 3, 3)`
/// rotation matrices.
#[pyfunction]
pub fn rotation_errors<'py>(
    py: Python<'py>,
    targets: PyReadonlyArray3<'py, f64>,
    currents: PyReadonlyArray3<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let k = targets.shape()[0];
    for (name, array) in [("targets", &targets), ("currents", &currents)] {
        if array.shape() != [k, 3, 3] {
            return Err(ShapeError::new_err(format!(
                "{name}: expected ({k}, 3, 3), got {:?}",
                array.shape()
            )));
        }
    }
    let mut out = vec![0.0; 3 * k];
    so3::rotation_errors_into(&row_major(&targets), &row_major(&currents), &mut out).py()?;
    let out =
        Array2::from_shape_vec((k, 3), out).map_err(|e| ShapeError::new_err(e.to_string()))?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rotation_errors, m)?)
}
