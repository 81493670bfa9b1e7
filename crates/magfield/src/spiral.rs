//! A planar microcoil modelled as concentric circular turns.

use magnav_core::{FieldError, FieldSample, Vec3};
use serde::{Deserialize, Serialize};

use crate::axisymmetric::Filament;
use crate::circular_loop::{non_finite_point, on_wire};
use crate::frame::CoilFrame;
use crate::multipole::Multipole;

/// A planar spiral approximated by concentric one-turn circular filaments sharing one centre
/// and axis, all carrying the coil's current in the same sense.
///
/// This is how the seed paper models its microcoils (7 um track, 7 um gap, 10 turns): the
/// reconstruction uses filament radii 150, 136, ..., 24 um (track centre lines, pitch 14 um).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SpiralSpec", into = "SpiralSpec")]
pub struct PlanarSpiral {
    frame: CoilFrame,
    radii_m: Vec<f64>,
    #[serde(skip)]
    filaments: Vec<Filament>,
    #[serde(skip)]
    multipole: Multipole,
}

/// The plain-data description of a [`PlanarSpiral`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpiralSpec {
    /// Centre, world frame, m.
    pub center_world: Vec3,
    /// Axis, world frame (normalised on construction).
    pub axis_world: Vec3,
    /// Radius of each turn, m.
    pub radii_m: Vec<f64>,
}

impl TryFrom<SpiralSpec> for PlanarSpiral {
    type Error = FieldError;
    fn try_from(s: SpiralSpec) -> Result<Self, FieldError> {
        Self::from_radii(s.center_world, s.axis_world, &s.radii_m)
    }
}

impl From<PlanarSpiral> for SpiralSpec {
    fn from(s: PlanarSpiral) -> Self {
        Self {
            center_world: s.frame.center_world(),
            axis_world: s.frame.axis_world(),
            radii_m: s.radii_m,
        }
    }
}

impl PlanarSpiral {
    /// A spiral of `turns` turns whose innermost filament has radius `inner_radius_m` and whose
    /// filaments are `track_width_m + gap_m` apart (turn i has radius inner + i (track + gap)).
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] for zero turns, a non-positive inner radius or pitch,
    /// [`FieldError::NonFinite`] for non-finite inputs.
    pub fn new(
        center_world: Vec3,
        axis_world: Vec3,
        inner_radius_m: f64,
        track_width_m: f64,
        gap_m: f64,
        turns: usize,
    ) -> Result<Self, FieldError> {
        let pitch = track_width_m + gap_m;
        if !pitch.is_finite() || !inner_radius_m.is_finite() {
            return Err(FieldError::NonFinite {
                what: "spiral dimensions".into(),
            });
        }
        if pitch <= 0.0 || track_width_m < 0.0 || gap_m < 0.0 {
            return Err(FieldError::InvalidGeometry {
                what: format!("spiral track {track_width_m} m / gap {gap_m} m"),
            });
        }
        let radii: Vec<f64> = (0..turns)
            .map(|i| inner_radius_m + pitch * i as f64)
            .collect();
        Self::from_radii(center_world, axis_world, &radii)
    }

    /// The seed paper's microcoil at `center_world`, facing +z: 10 turns, 7 um track, 7 um gap,
    /// radii 24, 38, ..., 150 um.
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for a non-finite centre.
    pub fn seed_microcoil(center_world: Vec3) -> Result<Self, FieldError> {
        Self::new(center_world, Vec3::Z, 24e-6, 7e-6, 7e-6, 10)
    }

    /// A spiral with one filament per given radius.
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] for no radii or a radius <= 0, [`FieldError::NonFinite`]
    /// for non-finite inputs.
    pub fn from_radii(
        center_world: Vec3,
        axis_world: Vec3,
        radii_m: &[f64],
    ) -> Result<Self, FieldError> {
        let frame = CoilFrame::new(center_world, axis_world)?;
        if radii_m.is_empty() {
            return Err(FieldError::InvalidGeometry {
                what: "spiral without turns".into(),
            });
        }
        for &r in radii_m {
            if !r.is_finite() {
                return Err(FieldError::NonFinite {
                    what: "spiral radius".into(),
                });
            }
            if r <= 0.0 || r > crate::MAX_COIL_RADIUS_M {
                return Err(FieldError::InvalidGeometry {
                    what: format!(
                        "spiral radius {r:?} m is not in (0, {:e}] m",
                        crate::MAX_COIL_RADIUS_M
                    ),
                });
            }
        }
        let filaments: Vec<Filament> = radii_m.iter().map(|&r| Filament::new(r, 1.0)).collect();
        Ok(Self {
            frame,
            radii_m: radii_m.to_vec(),
            multipole: Multipole::new(&filaments),
            filaments,
        })
    }

    /// The spiral's pose.
    #[must_use]
    pub fn frame(&self) -> &CoilFrame {
        &self.frame
    }

    /// The filament radii, m.
    #[must_use]
    pub fn radii_m(&self) -> &[f64] {
        &self.radii_m
    }

    /// Largest filament radius, m.
    #[must_use]
    pub fn outer_radius_m(&self) -> f64 {
        self.radii_m.iter().copied().fold(0.0, f64::max)
    }

    /// Magnetic moment per ampere, A m^2 / A: pi sum R_i^2 along the axis.
    #[must_use]
    pub fn moment_per_ampere(&self) -> Vec3 {
        let area: f64 = self
            .radii_m
            .iter()
            .map(|r| std::f64::consts::PI * r * r)
            .sum();
        self.frame.axis_world() * area
    }

    pub(crate) fn filaments(&self) -> &[Filament] {
        &self.filaments
    }

    pub(crate) fn multipole(&self) -> &Multipole {
        &self.multipole
    }

    /// B and its gradient per ampere at `p_world` (sum over the filaments).
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for a non-finite point, [`FieldError::OnWire`] (coil 0) on a filament.
    pub fn field_per_ampere(&self, p_world: Vec3) -> Result<FieldSample, FieldError> {
        self.field_per_ampere_indexed(p_world, 0)
    }

    pub(crate) fn field_per_ampere_indexed(
        &self,
        p_world: Vec3,
        coil: usize,
    ) -> Result<FieldSample, FieldError> {
        if !p_world.is_finite() {
            return Err(non_finite_point());
        }
        let p = self.frame.coil_from_world(p_world);
        let r = crate::axisymmetric::cylinder_radius(p.x, p.y);
        // The filaments share the frame: sum the four axisymmetric scalars, convert once.
        let sum =
            Filament::sum_parts(&self.filaments, r, p.z).ok_or_else(|| on_wire(coil, p_world))?;
        let (b, grad) = sum.cartesian(p.x, p.y, r);
        let (b, grad) = self.frame.field_to_world(b, grad);
        Ok(FieldSample { b, grad })
    }
}
