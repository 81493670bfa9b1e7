//! The field-model seam: flux density and its gradient per ampere of each coil.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::{Mat3, Vec3};

/// Flux density and its gradient at one point.
///
/// `FieldSample::default()` is the zero field (not glam's identity-matrix default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldSample {
    /// B in the world frame, T (or T/A when per ampere).
    pub b: Vec3,
    /// The gradient `grad[j][i] = dB_i/dx_j` in glam's column-major layout, so that
    /// `grad.col(j)` is `dB/dx_j` and `grad.row(i)` is `grad B_i`. T/m (or T/(m A)).
    /// In free space it is symmetric and traceless.
    pub grad: Mat3,
}

impl Default for FieldSample {
    /// The zero field with zero gradient.
    ///
    /// Written out because `glam::DMat3::default()` is the identity: a derived `Default` made
    /// every superposition that starts from it one T/m too large on the diagonal.
    fn default() -> Self {
        Self::ZERO
    }
}

impl FieldSample {
    /// No field, no gradient: the neutral element of superposition.
    pub const ZERO: Self = Self {
        b: Vec3::ZERO,
        grad: Mat3::ZERO,
    };

    /// `dB_i/dx_j`.
    #[must_use]
    pub fn dbi_dxj(&self, i: usize, j: usize) -> f64 {
        self.grad.col(j)[i]
    }

    /// This sample scaled by a current (or any factor).
    #[must_use]
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            b: self.b * factor,
            grad: self.grad * factor,
        }
    }

    /// The sum of two samples (superposition).
    #[must_use]
    pub fn add(&self, other: &Self) -> Self {
        Self {
            b: self.b + other.b,
            grad: self.grad + other.grad,
        }
    }
}

/// Why a field could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FieldError {
    /// The point lies on a current filament, where B is singular.
    #[error(
        "point ({x} m, {y} m, {z} m) lies on the wire of coil {coil}: the field is singular there"
    )]
    OnWire {
        /// Index of the coil in its set (0 for a lone loop).
        coil: usize,
        /// Point, world x, m.
        x: f64,
        /// Point, world y, m.
        y: f64,
        /// Point, world z, m.
        z: f64,
    },
    /// An input was NaN or infinite.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: String,
    },
    /// A geometric parameter is out of its domain (a radius <= 0, a zero axis).
    #[error("invalid geometry: {what}")]
    InvalidGeometry {
        /// What is wrong.
        what: String,
    },
}

/// A set of coils whose fields add linearly in their currents.
pub trait FieldModel {
    /// Number of independently driven coils.
    fn n_coils(&self) -> usize;

    /// B and its gradient per ampere of each coil at `p_world`, written to `out` (cleared first,
    /// `n_coils()` entries afterwards).
    ///
    /// # Errors
    /// [`FieldError::OnWire`] on a filament, [`FieldError::NonFinite`] for a non-finite point.
    fn unit_fields(&self, p_world: Vec3, out: &mut Vec<FieldSample>) -> Result<(), FieldError>;

    /// B and gradient of all coils together at `p_world` for the given currents.
    ///
    /// # Errors
    /// As [`FieldModel::unit_fields`].
    fn field(&self, p_world: Vec3, currents_a: &[f64]) -> Result<FieldSample, FieldError> {
        let mut unit = Vec::with_capacity(self.n_coils());
        self.unit_fields(p_world, &mut unit)?;
        Ok(unit
            .iter()
            .zip(currents_a)
            .fold(FieldSample::default(), |acc, (s, i)| acc.add(&s.scaled(*i))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: a derived `Default` took glam's identity matrix as the zero gradient, so
    /// every sum of coil fields that started from `default()` gained 1 T/m on the diagonal.
    #[test]
    fn regression_default_field_sample_is_zero() {
        let zero = FieldSample::default();
        assert_eq!(zero.b, Vec3::ZERO);
        assert_eq!(zero.grad, Mat3::ZERO);
        let s = FieldSample {
            b: Vec3::X,
            grad: Mat3::from_diagonal(Vec3::new(1.0, -0.5, -0.5)),
        };
        assert_eq!(zero.add(&s), s);
    }
}
