//! Parameters of the allocators and why they can be rejected.

use magnav_core::RowKind;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A rejected allocator parameter.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A parameter is NaN, infinite or negative.
    #[error("parameter {name} must be finite and non-negative, got {value}")]
    Invalid {
        /// Which parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter outside the range in which it means what it says.
    #[error("parameter {name} must lie in [{min:e}, {max:e}], got {value}")]
    OutOfRange {
        /// Which parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The smallest allowed.
        min: f64,
        /// The largest allowed.
        max: f64,
    },
    /// Both `lambda` and `mu` are zero: the regularised objective would not be strictly convex.
    #[error("lambda and mu are both zero: the regularised problem has no unique answer")]
    NotStrictlyConvex,
}

/// Weights of the residual rows in the regularised objective, per unit of each kind of row.
///
/// The defaults make 1 uN, 1 mT and 1 nN m of error cost the same.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RowWeights {
    /// Weight of a force row, 1/N.
    pub force_per_n: f64,
    /// Weight of a field row, 1/T.
    pub field_per_t: f64,
    /// Weight of a torque row, 1/(N m).
    pub torque_per_n_m: f64,
}

impl Default for RowWeights {
    fn default() -> Self {
        Self {
            force_per_n: 1e6,
            field_per_t: 1e3,
            torque_per_n_m: 1e9,
        }
    }
}

impl RowWeights {
    /// The weight of one row kind.
    #[must_use]
    pub fn of(&self, kind: RowKind) -> f64 {
        match kind {
            RowKind::ForceX | RowKind::ForceY | RowKind::ForceZ => self.force_per_n,
            RowKind::FieldX | RowKind::FieldY | RowKind::FieldZ => self.field_per_t,
            RowKind::TorqueX | RowKind::TorqueY | RowKind::TorqueZ => self.torque_per_n_m,
        }
    }

    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        for (name, value) in [
            ("force_per_n", self.force_per_n),
            ("field_per_t", self.field_per_t),
            ("torque_per_n_m", self.torque_per_n_m),
        ] {
            check_param(name, value)?;
        }
        Ok(())
    }
}

pub(crate) fn check_param(name: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid { name, value })
    }
}
