//! Copper conductors: resistance and current density from geometry, and coil inductance.

use std::f64::consts::PI;

use magnav_core::units::MU0;
use serde::{Deserialize, Serialize};

/// Resistivity of annealed copper at 20 deg C, ohm m (the IACS standard, 1/58 ohm mm^2/m).
pub const COPPER_RESISTIVITY_OHM_M: f64 = 1.724_1e-8;

/// Temperature coefficient of copper's resistance near 20 deg C, 1/K.
pub const COPPER_TEMPCO_PER_K: f64 = 0.003_93;

/// Density of copper, kg/m^3.
pub const COPPER_DENSITY_KG_M3: f64 = 8_960.0;

/// Specific heat of copper, J/(kg K).
pub const COPPER_SPECIFIC_HEAT_J_KG_K: f64 = 385.0;

/// The cross-section of a conductor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CrossSection {
    /// Round wire of this diameter, m.
    Round {
        /// Bare copper diameter, m.
        diameter_m: f64,
    },
    /// Rectangular track (a plated or etched microcoil track), m.
    Rectangular {
        /// Track width in the coil plane, m.
        width_m: f64,
        /// Copper thickness out of the plane, m.
        thickness_m: f64,
    },
}

impl CrossSection {
    /// Area, m^2.
    #[must_use]
    pub fn area_m2(&self) -> f64 {
        match *self {
            CrossSection::Round { diameter_m } => 0.25 * PI * diameter_m * diameter_m,
            CrossSection::Rectangular {
                width_m,
                thickness_m,
            } => width_m * thickness_m,
        }
    }
}

/// The conductor a coil is wound or etched from: its length, cross-section and resistivity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Conductor {
    /// Total conductor length, m.
    pub length_m: f64,
    /// Cross-section.
    pub cross_section: CrossSection,
    /// Resistivity at the reference temperature (20 deg C), ohm m.
    pub resistivity_ohm_m: f64,
}

impl Conductor {
    /// A copper conductor.
    #[must_use]
    pub fn copper(length_m: f64, cross_section: CrossSection) -> Self {
        Self {
            length_m,
            cross_section,
            resistivity_ohm_m: COPPER_RESISTIVITY_OHM_M,
        }
    }

    /// DC resistance at 20 deg C, ohm: rho L / A.
    #[must_use]
    pub fn resistance_ohm(&self) -> f64 {
        self.resistivity_ohm_m * self.length_m / self.cross_section.area_m2()
    }

    /// Current density at `current_a`, A/m^2 (signed as the current).
    #[must_use]
    pub fn current_density_a_per_m2(&self, current_a: f64) -> f64 {
        current_a / self.cross_section.area_m2()
    }

    /// Copper volume, m^3.
    #[must_use]
    pub fn volume_m3(&self) -> f64 {
        self.length_m * self.cross_section.area_m2()
    }

    /// Heat capacity of the copper alone, J/K (a lower bound for the coil's).
    #[must_use]
    pub fn copper_heat_capacity_j_per_k(&self) -> f64 {
        self.volume_m3() * COPPER_DENSITY_KG_M3 * COPPER_SPECIFIC_HEAT_J_KG_K
    }
}

/// Self-inductance of a circular coil of `turns` turns, mean radius `radius_m`, whose winding
/// bundle has an equivalent round cross-section of radius `bundle_radius_m`, H.
///
/// The thin-ring formula `mu0 N^2 R (ln(8R/a) - 7/4)` (uniform current in a round section,
/// low frequency). It is good to a few percent while `a` is well below `R`; a thick winding
/// makes it an estimate, which is all the current dynamics need.
#[must_use]
pub fn ring_inductance_h(radius_m: f64, turns: f64, bundle_radius_m: f64) -> f64 {
    MU0 * turns * turns * radius_m * ((8.0 * radius_m / bundle_radius_m).ln() - 1.75)
}

/// Self-inductance of a flat circular spiral of `turns` turns between the outer and inner
/// conductor diameters `d_out_m` and `d_in_m`, H.
///
/// The current-sheet expression of Mohan et al. (IEEE JSSC 34(10), 1999) with the circular
/// coefficients: `L = mu0 N^2 d_avg / 2 (ln(2.46 / phi) + 0.2 phi^2)`, with the fill ratio
/// `phi = (d_out - d_in) / (d_out + d_in)`; within a few percent for planar spirals.
#[must_use]
pub fn planar_spiral_inductance_h(turns: f64, d_out_m: f64, d_in_m: f64) -> f64 {
    let d_avg = 0.5 * (d_out_m + d_in_m);
    let fill = (d_out_m - d_in_m) / (d_out_m + d_in_m);
    0.5 * MU0 * turns * turns * d_avg * ((2.46 / fill).ln() + 0.2 * fill * fill)
}
