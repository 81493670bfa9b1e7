//! The pose of an axisymmetric coil: its centre and the right-handed frame whose +z is its axis.

use magnav_core::{FieldError, Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// Where a coil sits: `world_from_coil` maps coil-frame vectors (coil axis = +z) to the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoilFrame {
    center_world: Vec3,
    axis_world: Vec3,
    world_from_coil: Mat3,
    // The planar arrays all face +z: skipping two 3x3 products there is a measurable win.
    axis_is_z: bool,
}

impl CoilFrame {
    /// A frame centred at `center_world` whose +z is `axis_world` (normalised here).
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for a non-finite input, [`FieldError::InvalidGeometry`] for a zero axis.
    pub fn new(center_world: Vec3, axis_world: Vec3) -> Result<Self, FieldError> {
        if !center_world.is_finite() || !axis_world.is_finite() {
            return Err(FieldError::NonFinite {
                what: "coil centre or axis".into(),
            });
        }
        // A tiny or huge axis is a direction all the same: scaled to its largest entry first its
        // squares neither underflow nor overflow (1e-300 and 1e300 were "zero length"). A usual
        // one keeps the plain division, bit for bit.
        let len = axis_world.length();
        let axis_world = if len.is_normal() && (1e-150..1e150).contains(&len) {
            axis_world
        } else {
            axis_world / axis_world.abs().max_element()
        };
        let len = axis_world.length();
        if len <= 0.0 || !len.is_finite() {
            return Err(FieldError::InvalidGeometry {
                what: "coil axis has zero length".into(),
            });
        }
        let e3 = axis_world / len;
        let axis_is_z = e3 == Vec3::Z;
        let world_from_coil = if axis_is_z {
            Mat3::IDENTITY
        } else {
            let (e1, _) = e3.any_orthonormal_pair();
            // e2 = e3 x e1 makes the frame right-handed, so counter-clockwise about e3 stays so.
            Mat3::from_cols(e1, e3.cross(e1), e3)
        };
        Ok(Self {
            center_world,
            axis_world: e3,
            world_from_coil,
            axis_is_z,
        })
    }

    /// Centre, world frame, m.
    #[must_use]
    pub fn center_world(&self) -> Vec3 {
        self.center_world
    }

    /// Unit axis, world frame.
    #[must_use]
    pub fn axis_world(&self) -> Vec3 {
        self.axis_world
    }

    /// Rotation from the coil frame to the world frame.
    #[must_use]
    pub fn world_from_coil(&self) -> Mat3 {
        self.world_from_coil
    }

    /// A world point in the coil frame.
    #[inline]
    pub(crate) fn coil_from_world(self, p_world: Vec3) -> Vec3 {
        let d = p_world - self.center_world;
        if self.axis_is_z {
            d
        } else {
            self.world_from_coil.transpose() * d
        }
    }

    /// A world vector in the coil frame.
    #[inline]
    pub(crate) fn vector_from_world(self, v_world: Vec3) -> Vec3 {
        if self.axis_is_z {
            v_world
        } else {
            self.world_from_coil.transpose() * v_world
        }
    }

    /// A coil-frame vector in the world frame.
    #[inline]
    pub(crate) fn vector_to_world(self, v_coil: Vec3) -> Vec3 {
        if self.axis_is_z {
            v_coil
        } else {
            self.world_from_coil * v_coil
        }
    }

    /// A coil-frame field and gradient in the world frame (G_world = R G R^T).
    #[inline]
    pub(crate) fn field_to_world(self, b_coil: Vec3, grad_coil: Mat3) -> (Vec3, Mat3) {
        if self.axis_is_z {
            (b_coil, grad_coil)
        } else {
            let r = self.world_from_coil;
            (r * b_coil, r * grad_coil * r.transpose())
        }
    }
}
