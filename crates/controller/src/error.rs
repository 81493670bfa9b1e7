//! Why a dynamics model could not be built or stepped.

use thiserror::Error;

/// An error of the dynamics model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DynamicsError {
    /// A parameter is out of its domain (negative density, zero size, `mu_k > mu_s`).
    #[error("invalid parameter {name} = {value}: {why}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What the valid range is.
        why: &'static str,
    },
    /// A NaN or infinite input at run time (state, loads, step length).
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, DynamicsError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(DynamicsError::InvalidParameter {
            name,
            value,
            why: "must be finite and > 0",
        })
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, DynamicsError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(DynamicsError::InvalidParameter {
            name,
            value,
            why: "must be finite and >= 0",
        })
    }
}
