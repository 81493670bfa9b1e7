//! Coulomb friction with stiction against the floor.

use serde::{Deserialize, Serialize};

use crate::error::{DynamicsError, non_negative, positive};

/// Coulomb friction with a static and a kinetic coefficient (the seed's Eq. 6).
///
/// The normal load is N = max(0, W_b - F_z + adhesion): the buoyant weight, minus the upward
/// magnetic force, plus any adhesion. A lifted robot (N = 0) has no friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Friction {
    /// Static coefficient mu_s (dimensionless, >= mu_k).
    pub mu_static: f64,
    /// Kinetic coefficient mu_k (dimensionless).
    pub mu_kinetic: f64,
    /// Extra normal load from adhesion (van der Waals, electrostatics), N.
    pub adhesion_n: f64,
    /// Karnopp's dead band: a robot slower than this is at rest, m/s. Keeps a state that
    /// was handed in with round-off velocity from sliding forever at a nano-metre per second.
    pub stick_speed_m_s: f64,
}

impl Friction {
    /// No friction at all.
    pub const NONE: Friction = Friction {
        mu_static: 0.0,
        mu_kinetic: 0.0,
        adhesion_n: 0.0,
        stick_speed_m_s: 1e-12,
    };

    /// The seed's Table 1: mu_s = 0.3, mu_k = 0.15, no adhesion.
    pub const SEED_TABLE1: Friction = Friction {
        mu_static: 0.3,
        mu_kinetic: 0.15,
        adhesion_n: 0.0,
        stick_speed_m_s: 1e-12,
    };

    /// Checks the coefficients are finite, non-negative and mu_s >= mu_k.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] naming the bad coefficient.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        non_negative("friction.mu_static", self.mu_static)?;
        non_negative("friction.mu_kinetic", self.mu_kinetic)?;
        non_negative("friction.adhesion_n", self.adhesion_n)?;
        positive("friction.stick_speed_m_s", self.stick_speed_m_s)?;
        if self.mu_kinetic > self.mu_static {
            return Err(DynamicsError::InvalidParameter {
                name: "friction.mu_kinetic",
                value: self.mu_kinetic,
                why: "must be <= mu_static (a sliding contact never holds more than a resting one)",
            });
        }
        Ok(())
    }

    /// Normal load max(0, W_b - F_z + adhesion), N.
    #[must_use]
    pub fn normal_load_n(&self, buoyant_weight_n: f64, force_z_n: f64) -> f64 {
        (buoyant_weight_n - force_z_n + self.adhesion_n).max(0.0)
    }
}

impl Default for Friction {
    fn default() -> Self {
        Self::SEED_TABLE1
    }
}
