//! Magnets: body shape (point dipole or cuboid), material (hard or soft) and planar pose.

use magnav_core::{FieldError, Mat3, Pose2, Vec3, units::MU0};
use serde::{Deserialize, Serialize};

use crate::quadrature::{MAX_ORDER, QuadNode, cuboid_nodes};

/// A robot's planar pose: centroid anywhere in the world, body rotated about +z by the heading.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MagnetPose {
    /// Centroid, world frame, m.
    pub p_world: Vec3,
    /// Heading of the body +x axis, rad, counter-clockwise about world +z.
    pub heading_rad: f64,
}

impl MagnetPose {
    /// A pose from a centroid and a heading.
    #[must_use]
    pub fn new(p_world: Vec3, heading_rad: f64) -> Self {
        Self {
            p_world,
            heading_rad,
        }
    }

    /// The planar pose `pose` lifted to height `z_m`.
    #[must_use]
    pub fn from_pose2(pose: &Pose2, z_m: f64) -> Self {
        Self::new(pose.p_world.extend(z_m), pose.heading_rad)
    }

    /// Rotation from the body frame to the world frame (about +z).
    #[must_use]
    pub fn world_from_body(&self) -> Mat3 {
        Mat3::from_rotation_z(self.heading_rad)
    }

    /// The body +x axis (the heading) in the world.
    #[must_use]
    pub fn heading_dir_world(&self) -> Vec3 {
        Vec3::new(self.heading_rad.cos(), self.heading_rad.sin(), 0.0)
    }

    pub(crate) fn check(&self) -> Result<(), FieldError> {
        if self.p_world.is_finite() && self.heading_rad.is_finite() {
            Ok(())
        } else {
            Err(FieldError::NonFinite {
                what: "magnet pose".into(),
            })
        }
    }
}

/// What the magnet is made of: how its magnetisation depends on the applied field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Material {
    /// A permanent magnet (NdFeB): magnetisation fixed in the body, A/m.
    Hard {
        /// Magnetisation in the body frame, A/m.
        magnetization_body_a_per_m: Vec3,
    },
    /// A soft, shape-anisotropic film (the nickel robots): magnetised along its easy axis (body +x,
    /// the heading) by the applied field's component on that axis, M = clamp(chi_eff H_x, +-Ms).
    Soft {
        /// Effective (shape-demagnetised) susceptibility along the easy axis, dimensionless.
        chi_eff: f64,
        /// Saturation magnetisation Ms, A/m.
        saturation_a_per_m: f64,
    },
}

impl Material {
    fn check(&self) -> Result<(), FieldError> {
        let ok = match *self {
            Material::Hard {
                magnetization_body_a_per_m: m,
            } => m.is_finite(),
            Material::Soft {
                chi_eff,
                saturation_a_per_m,
            } => {
                chi_eff.is_finite()
                    && chi_eff >= 0.0
                    && saturation_a_per_m.is_finite()
                    && saturation_a_per_m >= 0.0
            }
        };
        if ok {
            Ok(())
        } else {
            Err(FieldError::InvalidGeometry {
                what: format!("magnet material {self:?}"),
            })
        }
    }
}

/// The magnet's shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// All the moment at the centroid: F = V (M.grad) B there.
    PointDipole {
        /// Volume, m^3.
        volume_m3: f64,
    },
    /// A uniformly magnetised cuboid, axis-aligned in the body frame, integrated over its volume.
    Cuboid {
        /// Edge lengths along body x, y, z, m.
        size_body_m: Vec3,
    },
}

impl Body {
    /// Volume, m^3.
    #[must_use]
    pub fn volume_m3(&self) -> f64 {
        match *self {
            Body::PointDipole { volume_m3 } => volume_m3,
            Body::Cuboid { size_body_m } => size_body_m.x * size_body_m.y * size_body_m.z,
        }
    }
}

/// Quadrature order a cuboid starts with before [`Magnet::calibrate_order`] picks one.
pub const DEFAULT_CUBOID_ORDER: usize = 4;

/// The tolerance a new magnet's [`crate::actuation`] and [`crate::wrench`] meet (relative to the
/// largest column, see [`Magnet::with_tolerance`]).
pub const DEFAULT_TOLERANCE: f64 = 1e-6;

/// A magnet: body, material, the tolerance of the error-controlled actuation and the fixed
/// volume rule of the brute-force paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MagnetSpec", into = "MagnetSpec")]
pub struct Magnet {
    body: Body,
    material: Material,
    order: usize,
    tolerance: f64,
    nodes: Vec<QuadNode>,
}

/// The plain-data description of a [`Magnet`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagnetSpec {
    /// Shape.
    pub body: Body,
    /// Material.
    pub material: Material,
    /// Gauss-Legendre order per axis of the volume rule (1 for a point dipole).
    pub order: usize,
    /// Relative tolerance of [`crate::actuation`] and [`crate::wrench`] (default
    /// [`DEFAULT_TOLERANCE`] when absent).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
}

fn default_tolerance() -> f64 {
    DEFAULT_TOLERANCE
}

impl TryFrom<MagnetSpec> for Magnet {
    type Error = FieldError;
    fn try_from(s: MagnetSpec) -> Result<Self, FieldError> {
        Self::new(s.body, s.material)?
            .with_order(s.order)?
            .with_tolerance(s.tolerance)
    }
}

impl From<Magnet> for MagnetSpec {
    fn from(m: Magnet) -> Self {
        Self {
            body: m.body,
            material: m.material,
            order: m.order,
            tolerance: m.tolerance,
        }
    }
}

impl Magnet {
    /// A magnet of the given body and material (a cuboid starts at [`DEFAULT_CUBOID_ORDER`]).
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] for a non-positive volume or size, a negative or
    /// non-finite material constant.
    pub fn new(body: Body, material: Material) -> Result<Self, FieldError> {
        material.check()?;
        let (order, ok) = match body {
            Body::PointDipole { volume_m3 } => (1, volume_m3.is_finite() && volume_m3 > 0.0),
            Body::Cuboid { size_body_m } => (
                DEFAULT_CUBOID_ORDER,
                size_body_m.is_finite() && size_body_m.min_element() > 0.0,
            ),
        };
        if !ok {
            return Err(FieldError::InvalidGeometry {
                what: format!("magnet body {body:?}"),
            });
        }
        let mut m = Self {
            body,
            material,
            order: 1,
            tolerance: DEFAULT_TOLERANCE,
            nodes: Vec::new(),
        };
        m.set_order(order)?;
        Ok(m)
    }

    /// A point dipole of volume `volume_m3`.
    ///
    /// # Errors
    /// As [`Magnet::new`].
    pub fn point_dipole(volume_m3: f64, material: Material) -> Result<Self, FieldError> {
        Self::new(Body::PointDipole { volume_m3 }, material)
    }

    /// A cuboid of edge lengths `size_body_m` (body x, y, z).
    ///
    /// # Errors
    /// As [`Magnet::new`].
    pub fn cuboid(size_body_m: Vec3, material: Material) -> Result<Self, FieldError> {
        Self::new(Body::Cuboid { size_body_m }, material)
    }

    /// This magnet with quadrature order `order` per axis.
    ///
    /// # Errors
    /// As [`Magnet::set_order`].
    pub fn with_order(mut self, order: usize) -> Result<Self, FieldError> {
        self.set_order(order)?;
        Ok(self)
    }

    /// Sets the Gauss-Legendre order per axis (ignored, kept 1, for a point dipole).
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] for 0 or more than [`MAX_ORDER`].
    pub fn set_order(&mut self, order: usize) -> Result<(), FieldError> {
        if order == 0 || order > MAX_ORDER {
            return Err(FieldError::InvalidGeometry {
                what: format!("quadrature order {order} not in 1..={MAX_ORDER}"),
            });
        }
        match self.body {
            Body::PointDipole { .. } => {
                self.order = 1;
                self.nodes = vec![QuadNode {
                    offset_body: Vec3::ZERO,
                    weight: 1.0,
                }];
            }
            Body::Cuboid { size_body_m } => {
                self.order = order;
                self.nodes = cuboid_nodes(size_body_m, order);
            }
        }
        Ok(())
    }

    /// This magnet with relative tolerance `tol` for [`crate::actuation`] and [`crate::wrench`]:
    /// every coil's force column is within `tol` times the largest column force of the exact
    /// volume integral, and likewise its torque and centroid field (an a-priori estimate with a
    /// safety factor, checked against the converged volume rule by the tests).
    ///
    /// # Errors
    /// As [`Magnet::set_tolerance`].
    pub fn with_tolerance(mut self, tol: f64) -> Result<Self, FieldError> {
        self.set_tolerance(tol)?;
        Ok(self)
    }

    /// Sets the relative tolerance (see [`Magnet::with_tolerance`]).
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] unless 0 < `tol` < 1 (tighter than about 1e-12 the
    /// field itself is not that accurate, and the rules stop at [`MAX_ORDER`]).
    pub fn set_tolerance(&mut self, tol: f64) -> Result<(), FieldError> {
        if !(tol > 0.0 && tol < 1.0) {
            return Err(FieldError::InvalidGeometry {
                what: format!("actuation tolerance {tol} not in (0, 1)"),
            });
        }
        self.tolerance = tol;
        Ok(())
    }

    /// The relative tolerance of [`crate::actuation`] and [`crate::wrench`].
    #[must_use]
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// The shape.
    #[must_use]
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// The material.
    #[must_use]
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// Volume, m^3.
    #[must_use]
    pub fn volume_m3(&self) -> f64 {
        self.body.volume_m3()
    }

    /// Order per axis of the volume rule ([`Magnet::nodes`]) that the brute-force paths
    /// ([`crate::actuation_volume`], [`crate::wrench_volume`]) and [`crate::magnet_interaction`] use.
    #[must_use]
    pub fn order(&self) -> usize {
        self.order
    }

    /// The quadrature nodes (body frame).
    #[must_use]
    pub fn nodes(&self) -> &[QuadNode] {
        &self.nodes
    }

    /// Magnetisation in the world (A/m) when the applied field at the centroid is `b_applied_world`.
    ///
    /// Hard: the body magnetisation rotated by the heading (the field is ignored). Soft: along the
    /// heading, `clamp(chi_eff B.u / mu0, -Ms, Ms)` with u the heading direction.
    #[must_use]
    pub fn magnetization_world(&self, pose: &MagnetPose, b_applied_world: Vec3) -> Vec3 {
        match self.material {
            Material::Hard {
                magnetization_body_a_per_m,
            } => pose.world_from_body() * magnetization_body_a_per_m,
            Material::Soft {
                chi_eff,
                saturation_a_per_m,
            } => {
                let u = pose.heading_dir_world();
                let h_easy = b_applied_world.dot(u) / MU0;
                u * (chi_eff * h_easy).clamp(-saturation_a_per_m, saturation_a_per_m)
            }
        }
    }

    /// The magnetisation the linear actuation map assumes, A/m.
    ///
    /// Hard: as [`Magnet::magnetization_world`]. Soft: saturated along the heading (+Ms u), the
    /// operating point in which the field is held along the heading and the force is linear in
    /// the currents.
    #[must_use]
    pub fn actuation_magnetization_world(&self, pose: &MagnetPose) -> Vec3 {
        match self.material {
            Material::Hard { .. } => self.magnetization_world(pose, Vec3::ZERO),
            Material::Soft {
                saturation_a_per_m, ..
            } => pose.heading_dir_world() * saturation_a_per_m,
        }
    }

    /// Quadrature nodes in the world: (position, volume weight V w_k) at `pose`.
    pub(crate) fn world_nodes(
        &self,
        pose: &MagnetPose,
    ) -> Result<impl Iterator<Item = (Vec3, Vec3, f64)> + '_, FieldError> {
        pose.check()?;
        let rot = pose.world_from_body();
        let v = self.volume_m3();
        let p = pose.p_world;
        Ok(self.nodes.iter().map(move |n| {
            let off = rot * n.offset_body;
            (p + off, off, v * n.weight)
        }))
    }
}
