//! Exhaustive mapping from the core's error enum to the Python exceptions defined in
//! `genhoi/errors.py` (defined there so that they can also derive from `ValueError` /
//! `KeyError`).

use genhoi_core::Error;
use pyo3::import_exception;
use pyo3::prelude::*;

import_exception!(genhoi.errors, ShapeError);
import_exception!(genhoi.errors, NonFiniteError);
import_exception!(genhoi.errors, InvalidInputError);
import_exception!(genhoi.errors, UrdfError);
import_exception!(genhoi.errors, UnknownNameError);
import_exception!(genhoi.errors, MeshError);

/// Converts a core error into the matching Python exception. No wildcard arm: a new
/// variant must be mapped here.
pub fn to_py(error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::Shape { .. } => ShapeError::new_err(message),
        Error::NonFinite { .. } => NonFiniteError::new_err(message),
        Error::InvalidValue { .. } => InvalidInputError::new_err(message),
        Error::Urdf { .. } => UrdfError::new_err(message),
        Error::UnknownName { .. } => UnknownNameError::new_err(message),
        Error::Mesh { .. } => MeshError::new_err(message),
    }
}

/// `result.py()?` in binding code.
pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for genhoi_core::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}
