//! Measurement filtering: an alpha-beta (steady-state constant-velocity Kalman) filter.

use magnav_core::{ControlError, Vec2};
use serde::{Deserialize, Serialize};

/// Gains of an alpha-beta filter (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlphaBeta {
    /// Position correction gain, in (0, 1].
    pub alpha: f64,
    /// Velocity correction gain, in (0, 4 - 2 alpha) (the stability triangle).
    pub beta: f64,
}

impl AlphaBeta {
    /// Gains checked against the stability region 0 < alpha <= 1, 0 < beta < 4 - 2 alpha.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] outside that region or for NaN.
    pub fn new(alpha: f64, beta: f64) -> Result<Self, ControlError> {
        if !(alpha.is_finite() && alpha > 0.0 && alpha <= 1.0) {
            return Err(ControlError::InvalidParameter {
                name: "filter.alpha",
                value: alpha,
                why: "must be in (0, 1]",
            });
        }
        if !(beta.is_finite() && beta > 0.0 && beta < 4.0 - 2.0 * alpha) {
            return Err(ControlError::InvalidParameter {
                name: "filter.beta",
                value: beta,
                why: "must be in (0, 4 - 2 alpha)",
            });
        }
        Ok(Self { alpha, beta })
    }

    /// The steady-state Kalman gains of a constant-velocity model (Kalata 1984) for a
    /// measurement noise `sigma_measure_m` (m), a white acceleration noise `sigma_accel_m_s2`
    /// (m/s^2) and a sample period `period_s`: with the tracking index
    /// lambda = sigma_a T^2 / sigma_m, r = sqrt(lambda^2 + 8 lambda),
    /// alpha = -(lambda^2 + 8 lambda - (lambda + 4) r) / 8, beta = (lambda^2 + 4 lambda - lambda r) / 4.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] for a non-positive or NaN argument.
    pub fn from_noise(
        sigma_measure_m: f64,
        sigma_accel_m_s2: f64,
        period_s: f64,
    ) -> Result<Self, ControlError> {
        for (name, value) in [
            ("filter.sigma_measure_m", sigma_measure_m),
            ("filter.sigma_accel_m_s2", sigma_accel_m_s2),
            ("filter.period_s", period_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ControlError::InvalidParameter {
                    name,
                    value,
                    why: "must be finite and > 0",
                });
            }
        }
        let lambda = sigma_accel_m_s2 * period_s * period_s / sigma_measure_m;
        let r = (lambda * lambda + 8.0 * lambda).sqrt();
        let alpha = -(lambda * lambda + 8.0 * lambda - (lambda + 4.0) * r) / 8.0;
        let beta = (lambda * lambda + 4.0 * lambda - lambda * r) / 4.0;
        Self::new(alpha.min(1.0), beta)
    }
}

/// The running state of an alpha-beta filter on a planar position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlphaBetaFilter {
    gains: AlphaBeta,
    state: Option<(Vec2, Vec2)>,
}

impl AlphaBetaFilter {
    /// A filter that starts at its first measurement with zero velocity.
    #[must_use]
    pub fn new(gains: AlphaBeta) -> Self {
        Self { gains, state: None }
    }

    /// Takes a measurement `z_world` (m) after `period_s` and returns the estimated
    /// (position m, velocity m/s).
    pub fn update(&mut self, z_world: Vec2, period_s: f64) -> (Vec2, Vec2) {
        let next = match self.state {
            None => (z_world, Vec2::ZERO),
            Some((p, v)) => {
                let p_pred = p + v * period_s;
                let r = z_world - p_pred;
                (
                    p_pred + self.gains.alpha * r,
                    v + (self.gains.beta / period_s) * r,
                )
            }
        };
        self.state = Some(next);
        next
    }

    /// Forgets the estimate.
    pub fn reset(&mut self) {
        self.state = None;
    }
}
