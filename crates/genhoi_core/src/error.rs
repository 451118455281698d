//! The one error type of the core. The binding maps every variant to a Python
//! exception (no wildcard arm), so adding a variant forces a decision there.

use thiserror::Error;

/// Every failure the core can report. `input` names the offending argument.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// An array or slice has the wrong length or shape.
    #[error("{input}: expected {expected}, got {actual}")]
    Shape {
        input: String,
        expected: String,
        actual: String,
    },
    /// An input holds NaN or infinity.
    #[error("{input}: contains a non-finite value at index {index}")]
    NonFinite { input: String, index: usize },
    /// An input is well-shaped and finite but not acceptable.
    #[error("{input}: {reason}")]
    InvalidValue { input: String, reason: String },
    /// The robot description could not be read or is not a usable tree.
    #[error("URDF: {reason}")]
    Urdf { reason: String },
    /// A link, joint or frame name that the model does not have.
    #[error("{kind} '{name}' not found in the model")]
    UnknownName { kind: &'static str, name: String },
    /// A triangle mesh is unusable (empty, a face index out of range, only degenerate faces)
    /// or lacks a property a query needs (containment needs a closed mesh).
    #[error("{input}: {reason}")]
    Mesh { input: String, reason: String },
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn shape(
        input: &str,
        expected: impl Into<String>,
        actual: impl Into<String>,
    ) -> Self {
        Error::Shape {
            input: input.to_owned(),
            expected: expected.into(),
            actual: actual.into(),
        }
    }

    pub(crate) fn mesh(input: &str, reason: impl Into<String>) -> Self {
        Error::Mesh {
            input: input.to_owned(),
            reason: reason.into(),
        }
    }

    pub(crate) fn invalid(input: &str, reason: impl Into<String>) -> Self {
        Error::InvalidValue {
            input: input.to_owned(),
            reason: reason.into(),
        }
    }
}

/// Fails with [`Error::Shape`] (`"{input}: expected {expected} values, got {actual}"`) unless a
/// slice of `actual` values has the `expected` length.
pub(crate) fn expect_len(input: &str, actual: usize, expected: usize) -> Result<()> {
    if actual != expected {
        return Err(Error::shape(
            input,
            format!("{expected} values"),
            actual.to_string(),
        ));
    }
    Ok(())
}

/// Fails with [`Error::NonFinite`] on the first NaN or infinity of `values` (its index in
/// iteration order).
pub fn check_finite<'a>(input: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<()> {
    match values.into_iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            input: input.to_owned(),
            index,
        }),
        None => Ok(()),
    }
}

/// Fails with [`Error::InvalidValue`] (`"{input}: must be finite and >= 0, got {value}"`)
/// unless `value` is finite and non-negative.
pub fn check_non_negative(input: &str, value: f64) -> Result<()> {
    if !(value.is_finite() && value >= 0.0) {
        return Err(Error::invalid(
            input,
            format!("must be finite and >= 0, got {value}"),
        ));
    }
    Ok(())
}

/// Fails with [`Error::InvalidValue`] (`"{input}: must be finite and > 0, got {value}"`)
/// unless `value` is finite and positive.
pub(crate) fn check_positive(input: &str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        return Err(Error::invalid(
            input,
            format!("must be finite and > 0, got {value}"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_checks_name_the_input_and_reject_nan_and_infinity() {
        assert_eq!(check_non_negative("w", 0.0), Ok(()));
        assert_eq!(check_positive("dt", 1e-300), Ok(()));
        let error = check_non_negative("w", -0.5).unwrap_err();
        assert_eq!(error.to_string(), "w: must be finite and >= 0, got -0.5");
        assert_eq!(
            check_positive("dt", 0.0).unwrap_err().to_string(),
            "dt: must be finite and > 0, got 0"
        );
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                check_non_negative("w", bad),
                Err(Error::InvalidValue { .. })
            ));
            assert!(check_positive("dt", bad).is_err());
        }
    }

    #[test]
    fn check_finite_reports_the_first_bad_index_of_any_iterable() {
        assert_eq!(check_finite("x", &[1.0, 2.0]), Ok(()));
        let values = [0.0, 1.0, f64::NAN, f64::INFINITY];
        assert_eq!(
            check_finite("x", values.iter()),
            Err(Error::NonFinite {
                input: "x".to_owned(),
                index: 2
            })
        );
    }
}
