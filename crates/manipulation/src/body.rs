//! The passive (non-magnetic) body and the planar state every body shares.

use serde::{Deserialize, Serialize};

use crate::error::{ManipulationError, non_negative, positive};
use crate::shape::ConvexShape;

/// The planar state of any body: pose, velocity, angular rate. The same type as a robot's
/// [`magnav_core::RobotState`], so the runner hands states back and forth without conversion.
pub type BodyState = magnav_core::RobotState;

/// Water at 20 C, kg/m^3 (the controller crate's `Fluid::WATER`).
pub const WATER_DENSITY_KG_M3: f64 = 998.0;

/// A passive body: a convex prism with no magnetisation, moved only by contact forces.
///
/// Plain data as a scenario states it; the overdamped model needs only the drag coefficients,
/// the friction coefficients and the normal load ([`PassiveBody::normal_load_n`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PassiveBody {
    /// Footprint in the body frame (origin at the centroid), m.
    pub shape: ConvexShape,
    /// Height of the prism, m (the volume is area x height, for buoyancy).
    pub height_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Translational drag coefficient, N s/m (force = coefficient x velocity).
    pub drag_n_s_per_m: f64,
    /// Rotational drag coefficient about the vertical centroid axis, N m s/rad.
    pub rotational_drag_n_m_s: f64,
    /// Static friction coefficient against the substrate.
    pub mu_static: f64,
    /// Kinetic friction coefficient against the substrate (<= `mu_static`).
    pub mu_kinetic: f64,
    /// Density of the surrounding fluid, kg/m^3.
    pub fluid_density_kg_m3: f64,
    /// Gravitational acceleration, m/s^2.
    pub gravity_m_s2: f64,
}

impl PassiveBody {
    /// Checks every field's domain.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ManipulationError> {
        positive("height_m", self.height_m)?;
        positive("mass_kg", self.mass_kg)?;
        positive("drag_n_s_per_m", self.drag_n_s_per_m)?;
        positive("rotational_drag_n_m_s", self.rotational_drag_n_m_s)?;
        non_negative("mu_static", self.mu_static)?;
        non_negative("mu_kinetic", self.mu_kinetic)?;
        non_negative("fluid_density_kg_m3", self.fluid_density_kg_m3)?;
        non_negative("gravity_m_s2", self.gravity_m_s2)?;
        if self.mu_kinetic > self.mu_static {
            return Err(ManipulationError::InvalidParameter {
                name: "mu_kinetic",
                value: self.mu_kinetic,
                why: "must not exceed mu_static",
            });
        }
        Ok(())
    }

    /// Volume, m^3.
    #[must_use]
    pub fn volume_m3(&self) -> f64 {
        self.shape.area_m2() * self.height_m
    }

    /// Normal load on the substrate, weight minus buoyancy, N (zero for a body that floats).
    #[must_use]
    pub fn normal_load_n(&self) -> f64 {
        ((self.mass_kg - self.fluid_density_kg_m3 * self.volume_m3()) * self.gravity_m_s2).max(0.0)
    }

    /// A prism of uniform density with Stokes-like drag estimated from its footprint: the drag of
    /// the volume-equivalent sphere of radius a, 6 pi mu a (translation) and 8 pi mu a^3
    /// (rotation), times `wall_factor` for the floor it glides on (the controller crate's wall
    /// correction is ~3 at a 1 um gap for these sizes). An order-of-magnitude model, like the
    /// robots'; give measured coefficients when known.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`] for a bad density, height, viscosity or factor.
    #[allow(clippy::too_many_arguments)]
    pub fn uniform_prism(
        shape: ConvexShape,
        height_m: f64,
        density_kg_m3: f64,
        viscosity_pa_s: f64,
        wall_factor: f64,
        mu_static: f64,
        mu_kinetic: f64,
    ) -> Result<Self, ManipulationError> {
        positive("density_kg_m3", density_kg_m3)?;
        positive("viscosity_pa_s", viscosity_pa_s)?;
        positive("wall_factor", wall_factor)?;
        positive("height_m", height_m)?;
        let volume = shape.area_m2() * height_m;
        let a = (3.0 * volume / (4.0 * std::f64::consts::PI)).cbrt();
        let body = Self {
            height_m,
            mass_kg: density_kg_m3 * volume,
            drag_n_s_per_m: 6.0 * std::f64::consts::PI * viscosity_pa_s * a * wall_factor,
            rotational_drag_n_m_s: 8.0
                * std::f64::consts::PI
                * viscosity_pa_s
                * a.powi(3)
                * wall_factor,
            mu_static,
            mu_kinetic,
            fluid_density_kg_m3: WATER_DENSITY_KG_M3,
            gravity_m_s2: magnav_core::units::G0,
            shape,
        };
        body.validate()?;
        Ok(body)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn normal_load_is_weight_minus_buoyancy() {
        // SU-8 (1190 kg/m^3) 1 mm x 1 mm x 100 um in water.
        let shape = ConvexShape::rectangle(1e-3, 1e-3).unwrap();
        let b = PassiveBody::uniform_prism(shape, 1e-4, 1190.0, 1e-3, 3.0, 0.3, 0.15).unwrap();
        let expect = (1190.0 - 998.0) * 1e-10 * magnav_core::units::G0;
        assert!((b.normal_load_n() - expect).abs() < 1e-12 * expect);
        let mut floating = b.clone();
        floating.mass_kg = 0.5 * floating.fluid_density_kg_m3 * floating.volume_m3();
        assert_eq!(floating.normal_load_n(), 0.0);
        let mut bad = b;
        bad.mu_kinetic = 0.5;
        assert!(bad.validate().is_err());
    }
}
