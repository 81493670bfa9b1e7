//! A filamentary circular current loop at any pose.

use magnav_core::{FieldError, FieldSample, Vec3};
use serde::{Deserialize, Serialize};

use crate::axisymmetric::Filament;
use crate::frame::CoilFrame;
use crate::multipole::Multipole;

/// Largest radius of a loop or a spiral's turn, m (1000 km). The on-wire test squares distances
/// in radii, which overflow from about 1e154 m: a loop of radius 1e300 m called every point "on
/// the wire".
pub const MAX_COIL_RADIUS_M: f64 = 1e6;

/// A circular loop of `turns` co-located turns: radius R, centre and unit axis in the world.
///
/// A positive current flows counter-clockwise seen from the tip of the axis (right-hand rule),
/// so B at the centre points along +axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LoopSpec", into = "LoopSpec")]
pub struct CircularLoop {
    frame: CoilFrame,
    radius_m: f64,
    turns: f64,
    #[serde(skip)]
    filament: Filament,
    #[serde(skip)]
    multipole: Multipole,
}

/// The plain-data description of a [`CircularLoop`] (what scenario files hold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopSpec {
    /// Centre, world frame, m.
    pub center_world: Vec3,
    /// Axis, world frame (normalised on construction).
    pub axis_world: Vec3,
    /// Radius, m.
    pub radius_m: f64,
    /// Number of co-located turns.
    pub turns: f64,
}

impl TryFrom<LoopSpec> for CircularLoop {
    type Error = FieldError;
    fn try_from(s: LoopSpec) -> Result<Self, FieldError> {
        Self::new(s.center_world, s.axis_world, s.radius_m, s.turns)
    }
}

impl From<CircularLoop> for LoopSpec {
    fn from(l: CircularLoop) -> Self {
        Self {
            center_world: l.frame.center_world(),
            axis_world: l.frame.axis_world(),
            radius_m: l.radius_m,
            turns: l.turns,
        }
    }
}

impl CircularLoop {
    /// A loop centred at `center_world` with axis `axis_world` (any non-zero length; normalised),
    /// radius `radius_m` > 0 and `turns` (finite, may be fractional or negative to reverse).
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] or [`FieldError::InvalidGeometry`] for bad inputs.
    pub fn new(
        center_world: Vec3,
        axis_world: Vec3,
        radius_m: f64,
        turns: f64,
    ) -> Result<Self, FieldError> {
        let frame = CoilFrame::new(center_world, axis_world)?;
        if !radius_m.is_finite() || !turns.is_finite() {
            return Err(FieldError::NonFinite {
                what: "loop radius or turns".into(),
            });
        }
        if radius_m <= 0.0 || radius_m > crate::MAX_COIL_RADIUS_M {
            return Err(FieldError::InvalidGeometry {
                what: format!(
                    "loop radius {radius_m:?} m is not in (0, {:e}] m",
                    crate::MAX_COIL_RADIUS_M
                ),
            });
        }
        let filament = Filament::new(radius_m, turns);
        Ok(Self {
            frame,
            radius_m,
            turns,
            multipole: Multipole::new(std::slice::from_ref(&filament)),
            filament,
        })
    }

    /// The loop's pose.
    #[must_use]
    pub fn frame(&self) -> &CoilFrame {
        &self.frame
    }

    /// Radius, m.
    #[must_use]
    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// Number of turns.
    #[must_use]
    pub fn turns(&self) -> f64 {
        self.turns
    }

    pub(crate) fn filaments(&self) -> &[Filament] {
        std::slice::from_ref(&self.filament)
    }

    pub(crate) fn multipole(&self) -> &Multipole {
        &self.multipole
    }

    /// Magnetic moment per ampere, A m^2 / A: N pi R^2 along the axis.
    #[must_use]
    pub fn moment_per_ampere(&self) -> Vec3 {
        self.frame.axis_world() * (self.turns * std::f64::consts::PI * self.radius_m.powi(2))
    }

    /// B (T/A) and its gradient (T/(m A)) per ampere at `p_world`.
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for a non-finite point, [`FieldError::OnWire`] (coil 0) within
    /// [`crate::ON_WIRE_RELATIVE_DISTANCE`] radii of the filament.
    pub fn field_per_ampere(&self, p_world: Vec3) -> Result<FieldSample, FieldError> {
        if !p_world.is_finite() {
            return Err(non_finite_point());
        }
        let p = self.frame.coil_from_world(p_world);
        let r = crate::axisymmetric::cylinder_radius(p.x, p.y);
        let parts = self
            .filament
            .parts(r, p.z)
            .ok_or_else(|| on_wire(0, p_world))?;
        let (b, grad) = parts.cartesian(p.x, p.y, r);
        let (b, grad) = self.frame.field_to_world(b, grad);
        Ok(FieldSample { b, grad })
    }
}

pub(crate) fn non_finite_point() -> FieldError {
    FieldError::NonFinite {
        what: "field point".into(),
    }
}

pub(crate) fn on_wire(coil: usize, p_world: Vec3) -> FieldError {
    FieldError::OnWire {
        coil,
        x: p_world.x,
        y: p_world.y,
        z: p_world.z,
    }
}
