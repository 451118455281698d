//! Conversions between numpy arrays and core types; the only place that knows both.

use std::borrow::Cow;

use nalgebra::{Isometry3, Matrix4};
use numpy::ndarray::{Array3, Array4, ArrayView2, ArrayViewMut2, Axis, Dimension};
use numpy::{
    Element, PyReadonlyArray, PyReadonlyArrayDyn, PyReadwriteArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::errors::{InvalidInputError, ShapeError};

/// Writes an isometry as a row-major 4×4 homogeneous matrix.
pub fn write_matrix(pose: &Isometry3<f64>, mut out: ArrayViewMut2<'_, f64>) {
    let m: Matrix4<f64> = pose.to_homogeneous();
    for r in 0..4 {
        for c in 0..4 {
            out[[r, c]] = m[(r, c)];
        }
    }
}

/// Both hands' poses as a `(2, 4, 4)` stack of homogeneous matrices ([`write_matrix`]).
pub fn pose_pair_array(pair: &[Isometry3<f64>; 2]) -> Array3<f64> {
    let mut out = Array3::<f64>::zeros((2, 4, 4));
    for (hand, pose) in pair.iter().enumerate() {
        write_matrix(pose, out.index_axis_mut(Axis(0), hand));
    }
    out
}

/// `T` pairs of hand poses as a `(T, 2, 4, 4)` stack of homogeneous matrices ([`write_matrix`]).
pub fn pose_pairs_array(pairs: &[[Isometry3<f64>; 2]]) -> Array4<f64> {
    let mut out = Array4::<f64>::zeros((pairs.len(), 2, 4, 4));
    for (t, pair) in pairs.iter().enumerate() {
        for (hand, pose) in pair.iter().enumerate() {
            write_matrix(
                pose,
                out.index_axis_mut(Axis(0), t).index_axis_mut(Axis(0), hand),
            );
        }
    }
    out
}

/// A `ShapeError` naming `name` unless `m` is `size × size`.
pub fn expect_square(name: &str, m: ArrayView2<'_, f64>, size: usize) -> PyResult<()> {
    if m.shape() != [size, size] {
        return Err(ShapeError::new_err(format!(
            "{name}: expected ({size}, {size}), got {:?}",
            m.shape()
        )));
    }
    Ok(())
}

/// Reads a 4×4 homogeneous matrix (rotation re-orthonormalised through a quaternion).
pub fn read_matrix(name: &str, m: ArrayView2<'_, f64>) -> PyResult<Isometry3<f64>> {
    expect_square(name, m, 4)?;
    let mut matrix = Matrix4::<f64>::zeros();
    for r in 0..4 {
        for c in 0..4 {
            matrix[(r, c)] = m[[r, c]];
        }
    }
    let rotation =
        nalgebra::Rotation3::from_matrix_unchecked(matrix.fixed_view::<3, 3>(0, 0).into_owned());
    Ok(Isometry3::from_parts(
        nalgebra::Translation3::new(matrix[(0, 3)], matrix[(1, 3)], matrix[(2, 3)]),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// Largest deviation from orthonormality (`|RᵀR − I|`, elementwise) accepted in a rigid pose.
pub const RIGID_TOLERANCE: f64 = 1e-6;

/// Reads a 4×4 homogeneous matrix that must be a rigid transform: rotation block orthonormal
/// within [`RIGID_TOLERANCE`] with determinant +1 and last row `[0, 0, 0, 1]`. A scale, a
/// shear, a reflection or a projective last row is an `InvalidInputError` naming `name` (never
/// silently re-orthonormalised).
pub fn read_rigid_matrix(name: &str, m: ArrayView2<'_, f64>) -> PyResult<Isometry3<f64>> {
    expect_square(name, m, 4)?;
    let last_row = [m[[3, 0]], m[[3, 1]], m[[3, 2]], m[[3, 3]]];
    if last_row != [0.0, 0.0, 0.0, 1.0] {
        return Err(InvalidInputError::new_err(format!(
            "{name}: not a rigid transform (last row {last_row:?}, expected [0, 0, 0, 1])"
        )));
    }
    let rotation = nalgebra::Matrix3::from_fn(|r, c| m[[r, c]]);
    let deviation = (rotation.transpose() * rotation - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if deviation > RIGID_TOLERANCE || rotation.determinant() <= 0.0 {
        return Err(InvalidInputError::new_err(format!(
            "{name}: not a rigid transform (rotation block deviates from orthonormal by {deviation:.3e}, \
             determinant {:.6}; scale and shear are not supported)",
            rotation.determinant()
        )));
    }
    read_matrix(name, m)
}

/// The elements of an array of any shape in row-major order: borrowed when it is C-contiguous
/// (no allocation), else copied.
pub fn row_major<'a, T: Element + Copy, D: Dimension>(
    array: &'a PyReadonlyArray<'_, T, D>,
) -> Cow<'a, [T]> {
    // `as_slice` also accepts Fortran-ordered arrays: only a C-ordered one is row-major.
    match array.as_slice() {
        Ok(slice) if array.is_c_contiguous() => Cow::Borrowed(slice),
        _ => Cow::Owned(array.as_array().iter().copied().collect()),
    }
}

/// Rebinds each named numpy input as its row-major elements ([`row_major`]), so that a binding
/// passes `&name` on by name rather than by its position in an array of inputs.
macro_rules! rebind_row_major {
    ($($name:ident),+ $(,)?) => {
        $(let $name = $crate::convert::row_major(&$name);)+
    };
}
pub(crate) use rebind_row_major;

/// Rebinds each named 2-D numpy input as a core `RowMajor` matrix of its shape, a length
/// mismatch being an error naming the argument (the data as in [`rebind_row_major`]).
macro_rules! rebind_row_major_matrix {
    ($($name:ident),+ $(,)?) => {
        $(
            let data = $crate::convert::row_major(&$name);
            let shape = numpy::PyUntypedArrayMethods::shape(&*$name);
            let $name = $crate::errors::IntoPyResult::py(
                genhoi_core::qp_assembly::RowMajor::new(stringify!($name), &data, shape[0], shape[1]),
            )?;
        )+
    };
}
pub(crate) use rebind_row_major_matrix;

/// `let mut $binding = $Struct { field: <output>, … };` where each output is the caller's
/// preallocated array of that name (or of the name after the colon) as its row-major elements,
/// written in place ([`row_major_mut`]: an array that is not C-contiguous is an
/// `InvalidInputError` naming the argument). Each output is named once, as it is passed on.
macro_rules! row_major_outputs {
    (let mut $binding:ident = $Struct:ident { $($field:ident $(: $argument:ident)?),+ $(,)? }) => {
        let mut $binding = $Struct {
            $($field: $crate::convert::row_major_outputs!(@output $field $($argument)?),)+
        };
    };
    (@output $field:ident) => {
        $crate::convert::row_major_mut(stringify!($field), &mut $field)?
    };
    (@output $field:ident $argument:ident) => {
        $crate::convert::row_major_mut(stringify!($argument), &mut $argument)?
    };
}
pub(crate) use row_major_outputs;

/// A caller's preallocated output array as its row-major elements, written in place; an array
/// that is not C-contiguous is an `InvalidInputError` naming `name`.
pub fn row_major_mut<'a, D: Dimension>(
    name: &str,
    array: &'a mut PyReadwriteArray<'_, f64, D>,
) -> PyResult<&'a mut [f64]> {
    if !array.is_c_contiguous() {
        return Err(InvalidInputError::new_err(format!(
            "{name}: must be a C-contiguous float64 array"
        )));
    }
    array.as_slice_mut().map_err(|_| {
        InvalidInputError::new_err(format!("{name}: must be a contiguous float64 array"))
    })
}

/// A contiguous f64 copy of an array of any shape, with its shape.
pub fn to_vec(array: &PyReadonlyArrayDyn<'_, f64>) -> (Vec<f64>, Vec<usize>) {
    (row_major(array).into_owned(), array.shape().to_vec())
}

/// Borrow-or-copy helper that keeps the fast path allocation-free for contiguous arrays.
pub fn with_slice<R>(array: &PyReadonlyArrayDyn<'_, f64>, f: impl FnOnce(&[f64]) -> R) -> R {
    f(&row_major(array))
}

/// Shape check with a typed error naming the input.
pub fn expect_last_dim(name: &str, shape: &[usize], width: usize) -> PyResult<()> {
    if shape.is_empty() || shape[shape.len() - 1] != width || shape.len() > 2 {
        return Err(ShapeError::new_err(format!(
            "{name}: expected ({width},) or (T, {width}), got {shape:?}"
        )));
    }
    Ok(())
}
