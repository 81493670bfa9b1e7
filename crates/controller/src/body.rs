//! The robot's rigid body: a layered cuboid, its mass, inertia and buoyant weight.

use serde::{Deserialize, Serialize};

use crate::error::{DynamicsError, positive};
use crate::material::{Fluid, NDFEB_DENSITY_KG_M3, NICKEL_DENSITY_KG_M3, SU8_DENSITY_KG_M3};

/// One horizontal layer of a robot (all layers share the footprint).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// Thickness along body z, m.
    pub thickness_m: f64,
    /// Density, kg/m^3.
    pub density_kg_m3: f64,
}

/// A cuboid robot of footprint `length_x_m` x `width_y_m` built from stacked layers.
///
/// The body +x axis is the long axis (the heading of [`magnav_core::Pose2`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotBody {
    /// Extent along body x, m.
    pub length_x_m: f64,
    /// Extent along body y, m.
    pub width_y_m: f64,
    /// Layers from the bottom up; the height is the sum of their thicknesses.
    pub layers: Vec<Layer>,
}

impl RobotBody {
    /// The seed's 4-coil robot: 450 x 150 x 50 um of SU-8 under a 500 nm sputtered Ni film.
    #[must_use]
    pub fn su8_nickel_450x150() -> Self {
        Self {
            length_x_m: 450e-6,
            width_y_m: 150e-6,
            layers: vec![
                Layer {
                    thickness_m: 50e-6,
                    density_kg_m3: SU8_DENSITY_KG_M3,
                },
                Layer {
                    thickness_m: 0.5e-6,
                    density_kg_m3: NICKEL_DENSITY_KG_M3,
                },
            ],
        }
    }

    /// The seed's 64-coil robot: a 300 x 300 x 250 um NdFeB block.
    #[must_use]
    pub fn ndfeb_300x300x250() -> Self {
        Self {
            length_x_m: 300e-6,
            width_y_m: 300e-6,
            layers: vec![Layer {
                thickness_m: 250e-6,
                density_kg_m3: NDFEB_DENSITY_KG_M3,
            }],
        }
    }

    /// Checks the footprint and every layer are finite and positive, and that there is a layer.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] naming the bad dimension or density.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        positive("body.length_x_m", self.length_x_m)?;
        positive("body.width_y_m", self.width_y_m)?;
        if self.layers.is_empty() {
            return Err(DynamicsError::InvalidParameter {
                name: "body.layers",
                value: 0.0,
                why: "a body needs at least one layer",
            });
        }
        for layer in &self.layers {
            positive("body.layer.thickness_m", layer.thickness_m)?;
            positive("body.layer.density_kg_m3", layer.density_kg_m3)?;
        }
        Ok(())
    }

    /// Total height, m.
    #[must_use]
    pub fn height_m(&self) -> f64 {
        self.layers.iter().map(|l| l.thickness_m).sum()
    }

    /// Plan (footprint) area Lx Ly, m^2.
    #[must_use]
    pub fn plan_area_m2(&self) -> f64 {
        self.length_x_m * self.width_y_m
    }

    /// Volume Lx Ly Lz, m^3.
    #[must_use]
    pub fn volume_m3(&self) -> f64 {
        self.plan_area_m2() * self.height_m()
    }

    /// Surface area 2 (Lx Ly + Lx Lz + Ly Lz), m^2.
    #[must_use]
    pub fn surface_area_m2(&self) -> f64 {
        let (lx, ly, lz) = (self.length_x_m, self.width_y_m, self.height_m());
        2.0 * (lx * ly + lx * lz + ly * lz)
    }

    /// Mass, sum of rho_i Lx Ly t_i, kg.
    #[must_use]
    pub fn mass_kg(&self) -> f64 {
        self.layers
            .iter()
            .map(|l| l.density_kg_m3 * l.thickness_m)
            .sum::<f64>()
            * self.plan_area_m2()
    }

    /// Moment of inertia about the vertical axis through the centroid, m (Lx^2 + Ly^2) / 12, kg m^2.
    ///
    /// Exact for stacked layers: they share the footprint, and their vertical offsets do not
    /// enter the inertia about a vertical axis.
    #[must_use]
    pub fn inertia_z_kg_m2(&self) -> f64 {
        self.mass_kg() * (self.length_x_m.powi(2) + self.width_y_m.powi(2)) / 12.0
    }

    /// Buoyant weight (m - rho_fluid V) g, N (negative for a body lighter than the fluid).
    #[must_use]
    pub fn buoyant_weight_n(&self, fluid: &Fluid, gravity_m_s2: f64) -> f64 {
        (self.mass_kg() - fluid.density_kg_m3 * self.volume_m3()) * gravity_m_s2
    }

    /// Radius of the sphere of equal volume, (3 V / 4 pi)^(1/3), m.
    #[must_use]
    pub fn volume_equivalent_radius_m(&self) -> f64 {
        (3.0 * self.volume_m3() / (4.0 * std::f64::consts::PI)).cbrt()
    }

    /// Leith's (1987) dynamic shape factor for in-plane motion, averaged over body x and y.
    ///
    /// K = (1/3) d_n / d_v + (2/3) d_s / d_v, with d_v the volume-equivalent diameter, d_s the
    /// surface-equivalent diameter and d_n the diameter of the circle of the area projected
    /// normal to the motion (Ly Lz for motion along x, Lx Lz along y).
    #[must_use]
    pub fn leith_shape_factor(&self) -> f64 {
        let pi = std::f64::consts::PI;
        let d_v = 2.0 * self.volume_equivalent_radius_m();
        let d_s = (self.surface_area_m2() / pi).sqrt();
        let lz = self.height_m();
        let k_along = |projected_m2: f64| {
            let d_n = (4.0 * projected_m2 / pi).sqrt();
            (d_n / d_v) / 3.0 + 2.0 * (d_s / d_v) / 3.0
        };
        0.5 * (k_along(self.width_y_m * lz) + k_along(self.length_x_m * lz))
    }
}
