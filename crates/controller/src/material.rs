//! Densities and fluid properties of the materials the seed's robots are made of.

use serde::{Deserialize, Serialize};

use crate::error::{DynamicsError, positive};

/// Density of SU-8 photoresist (cured), kg/m^3.
pub const SU8_DENSITY_KG_M3: f64 = 1190.0;
/// Density of nickel, kg/m^3.
pub const NICKEL_DENSITY_KG_M3: f64 = 8908.0;
/// Density of sintered NdFeB, kg/m^3.
pub const NDFEB_DENSITY_KG_M3: f64 = 7500.0;

/// A Newtonian fluid the robot moves in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fluid {
    /// Density, kg/m^3.
    pub density_kg_m3: f64,
    /// Dynamic viscosity, Pa s.
    pub viscosity_pa_s: f64,
}

impl Fluid {
    /// Water near 20 C: rho = 998 kg/m^3, mu = 1.0e-3 Pa s.
    pub const WATER: Fluid = Fluid {
        density_kg_m3: 998.0,
        viscosity_pa_s: 1.0e-3,
    };

    /// Kinematic viscosity nu = mu / rho, m^2/s.
    #[must_use]
    pub fn kinematic_viscosity_m2_s(&self) -> f64 {
        self.viscosity_pa_s / self.density_kg_m3
    }

    /// Checks both properties are finite and positive.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] naming the bad property.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        positive("fluid.density_kg_m3", self.density_kg_m3)?;
        positive("fluid.viscosity_pa_s", self.viscosity_pa_s)?;
        Ok(())
    }
}

impl Default for Fluid {
    fn default() -> Self {
        Self::WATER
    }
}
