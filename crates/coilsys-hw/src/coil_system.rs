//! A coil system: geometry, per-coil electrical and thermal limits, channel map, workspace.

use std::f64::consts::PI;

use magfield::{CircularLoop, Coil, CoilSet};
use magnav_core::{CoilLimits, FieldError, Vec2, Vec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::channel_map::ChannelMap;
use crate::conductor::{Conductor, CrossSection, planar_spiral_inductance_h, ring_inductance_h};
use crate::thermal::ThermalModel;

/// Electrical and thermal description of one coil channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoilChannel {
    /// Current, resistance (at 20 deg C) and slew limits.
    pub limits: CoilLimits,
    /// Self-inductance, H (with the resistance it sets the L/R current time constant).
    pub inductance_h: f64,
    /// Heating model and maximum temperature.
    pub thermal: ThermalModel,
    /// The conductor the resistance was computed from, when known.
    pub conductor: Option<Conductor>,
}

impl CoilChannel {
    /// The L/R time constant, s.
    #[must_use]
    pub fn time_constant_s(&self) -> f64 {
        self.inductance_h / self.limits.resistance_ohm
    }
}

/// The rectangle the robots move in, world frame, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// Lower-left corner, m.
    pub min_world: Vec2,
    /// Upper-right corner, m.
    pub max_world: Vec2,
}

impl Workspace {
    /// A rectangle centred on the origin with half-widths `half_x_m`, `half_y_m`.
    #[must_use]
    pub fn centered(half_x_m: f64, half_y_m: f64) -> Self {
        Self {
            min_world: Vec2::new(-half_x_m, -half_y_m),
            max_world: Vec2::new(half_x_m, half_y_m),
        }
    }

    /// True when `p_world` lies inside or on the boundary.
    #[must_use]
    pub fn contains(&self, p_world: Vec2) -> bool {
        p_world.cmpge(self.min_world).all() && p_world.cmple(self.max_world).all()
    }

    /// Width and height, m.
    #[must_use]
    pub fn size_m(&self) -> Vec2 {
        self.max_world - self.min_world
    }
}

/// The track of a planar spiral microcoil.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpiralTrack {
    /// Radius of the innermost turn's centre line, m.
    pub inner_radius_m: f64,
    /// Track width, m.
    pub track_width_m: f64,
    /// Gap between neighbouring turns, m.
    pub gap_m: f64,
    /// Copper thickness, m.
    pub thickness_m: f64,
    /// Number of turns.
    pub turns: usize,
}

impl SpiralTrack {
    /// The seed paper's microcoil: 10 turns, 7 um track and gap, radii 24..150 um, and an
    /// assumed 5 um copper thickness (the paper does not give it; 5 um puts the 1 A coil at
    /// ~2.7 W, the figure the project works with).
    #[must_use]
    pub fn seed() -> Self {
        Self {
            inner_radius_m: 24e-6,
            track_width_m: 7e-6,
            gap_m: 7e-6,
            thickness_m: 5e-6,
            turns: 10,
        }
    }

    /// Centre-line radius of every turn, innermost first, m.
    #[must_use]
    pub fn radii_m(&self) -> Vec<f64> {
        let pitch = self.track_width_m + self.gap_m;
        (0..self.turns)
            .map(|i| self.inner_radius_m + pitch * i as f64)
            .collect()
    }

    /// The track as a conductor: concentric turns of circumference 2 pi r each.
    #[must_use]
    pub fn conductor(&self) -> Conductor {
        let length_m = self.radii_m().iter().map(|r| 2.0 * PI * r).sum();
        Conductor::copper(
            length_m,
            CrossSection::Rectangular {
                width_m: self.track_width_m,
                thickness_m: self.thickness_m,
            },
        )
    }

    /// Inductance of the spiral, H (current-sheet approximation).
    #[must_use]
    pub fn inductance_h(&self) -> f64 {
        let radii = self.radii_m();
        let outer = radii.last().copied().unwrap_or(self.inner_radius_m);
        let d_out = 2.0 * outer + self.track_width_m;
        let d_in = 2.0 * self.inner_radius_m - self.track_width_m;
        planar_spiral_inductance_h(self.turns as f64, d_out, d_in)
    }
}

/// Why a coil system is not usable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SystemError {
    /// The geometry was rejected by the field model.
    #[error("geometry: {0}")]
    Field(#[from] FieldError),
    /// Coils, channels and the channel map disagree in length.
    #[error("{coils} coils, {channels} channel descriptions, channel map of {map}")]
    Shape {
        /// Coils in the field model.
        coils: usize,
        /// Channel descriptions.
        channels: usize,
        /// Entries in the channel map.
        map: usize,
    },
    /// A limit or model parameter is not finite or out of range.
    #[error("coil {coil}: {what}")]
    InvalidChannel {
        /// The coil.
        coil: usize,
        /// What is wrong.
        what: String,
    },
}

/// A complete coil system: what the field model, the allocator and the safety guard share.
///
/// Coil `i` is column `i` of the actuation map, entry `i` of `channels`, and is wired to
/// driver channel `channel_map.channel_of(i)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoilSystem {
    /// A short name for reports.
    pub name: String,
    /// Coil geometry, in coil order.
    pub coils: CoilSet,
    /// Electrical and thermal description, in coil order.
    pub channels: Vec<CoilChannel>,
    /// Coil index <-> driver channel.
    pub channel_map: ChannelMap,
    /// The rectangle the robots move in.
    pub workspace: Workspace,
    /// Height of the robot centroids above the coil plane, m.
    pub robot_plane_z_m: f64,
}

impl CoilSystem {
    /// The reconstruction's 4-coil system: four 250-turn coils of R = 10 mm whose centres sit
    /// 15 mm from the workspace centre on -x, -y, +x, +y (coils 0..3, in that order), with axes
    /// -x, -y, -x, -y, so coils 0 and 2 (and 1 and 3) form gradient pairs when driven with
    /// opposite currents. Robots move in the plane z = 0.
    ///
    /// Assumed (not in the paper): 0.5 mm copper wire (1.38 ohm), 2 A limit, 1000 A/s slew (a
    /// 24 V amplifier could drive 27 kA/s into the 0.89 mH coil; 1000 A/s is an amplifier's),
    /// R_th = 8 K/W, C_th = the copper's own heat capacity (10.6 J/K), T_max = 120 deg C, a
    /// 10 x 10 mm workspace.
    ///
    /// # Errors
    /// Never for these constants; the `Result` carries the geometry checks.
    pub fn four_coil() -> Result<Self, SystemError> {
        const TURNS: f64 = 250.0;
        const RADIUS_M: f64 = 10e-3;
        const OFFSET_M: f64 = 15e-3;
        const WIRE_D_M: f64 = 0.5e-3;
        let placements = [
            (Vec3::new(-OFFSET_M, 0.0, 0.0), Vec3::NEG_X),
            (Vec3::new(0.0, -OFFSET_M, 0.0), Vec3::NEG_Y),
            (Vec3::new(OFFSET_M, 0.0, 0.0), Vec3::NEG_X),
            (Vec3::new(0.0, OFFSET_M, 0.0), Vec3::NEG_Y),
        ];
        let mut coils = CoilSet::default();
        for (center, axis) in placements {
            coils.push(CircularLoop::new(center, axis, RADIUS_M, TURNS)?);
        }
        let conductor = Conductor::copper(
            TURNS * 2.0 * PI * RADIUS_M,
            CrossSection::Round {
                diameter_m: WIRE_D_M,
            },
        );
        // Square-packed winding: N d^2 of cross-section, as a round bundle of equal area.
        let bundle_radius = (TURNS * WIRE_D_M * WIRE_D_M / PI).sqrt();
        let channel = CoilChannel {
            limits: CoilLimits {
                max_current_a: 2.0,
                resistance_ohm: conductor.resistance_ohm(),
                max_slew_a_per_s: Some(1000.0),
            },
            inductance_h: ring_inductance_h(RADIUS_M, TURNS, bundle_radius),
            thermal: ThermalModel::copper(
                8.0,
                conductor.copper_heat_capacity_j_per_k(),
                25.0,
                120.0,
            ),
            conductor: Some(conductor),
        };
        Self::new(
            "4coil".into(),
            coils,
            vec![channel; 4],
            ChannelMap::identity(4),
            Workspace::centered(5e-3, 5e-3),
            0.0,
        )
    }

    /// The reconstruction's 8 x 8 microcoil array ([`Self::microcoil_array`] with a 500 um pitch
    /// and the seed spiral).
    ///
    /// # Errors
    /// Never for these constants.
    pub fn microcoil_8x8() -> Result<Self, SystemError> {
        Self::microcoil_array(8, 8, 500e-6, SpiralTrack::seed())
    }

    /// A `rows` x `cols` array of identical +z-facing spiral microcoils, `pitch_m` apart, centred
    /// on the origin in the plane z = 0.
    ///
    /// Coil order is row-major from the lowest y, lowest x: coil `row * cols + col` sits at
    /// `x = (col - (cols-1)/2) pitch`, `y = (row - (rows-1)/2) pitch` (rows along +y, columns
    /// along +x). The robots move in the plane z = 275 um (a 250 um robot standing on a 150 um
    /// cover slip), over the array's footprint.
    ///
    /// Limits: 1 A, 1000 A/s, resistance from the track geometry, T_max = 100 deg C; assumed
    /// thermal path R_th = 60 K/W and C_th = 0.3 mJ/K (the substrate under one coil), which
    /// makes 1 A (~2.7 W) unsustainable: the continuous limit is ~0.6 A.
    ///
    /// # Errors
    /// [`SystemError::Field`] for a non-positive pitch or an invalid spiral.
    pub fn microcoil_array(
        rows: usize,
        cols: usize,
        pitch_m: f64,
        spiral: SpiralTrack,
    ) -> Result<Self, SystemError> {
        let coils = CoilSet::spiral_array(cols, rows, pitch_m, Vec3::ZERO, &spiral.radii_m())?;
        let conductor = spiral.conductor();
        let channel = CoilChannel {
            limits: CoilLimits {
                max_current_a: 1.0,
                resistance_ohm: conductor.resistance_ohm(),
                max_slew_a_per_s: Some(1000.0),
            },
            inductance_h: spiral.inductance_h(),
            thermal: ThermalModel::copper(60.0, 3e-4, 25.0, 100.0),
            conductor: Some(conductor),
        };
        let n = rows * cols;
        Self::new(
            format!("microcoil{rows}x{cols}"),
            coils,
            vec![channel; n],
            ChannelMap::identity(n),
            Workspace::centered(0.5 * cols as f64 * pitch_m, 0.5 * rows as f64 * pitch_m),
            275e-6,
        )
    }

    /// A system from its parts, validated.
    ///
    /// # Errors
    /// [`SystemError`] when the lengths disagree or a parameter is out of range.
    pub fn new(
        name: String,
        coils: CoilSet,
        channels: Vec<CoilChannel>,
        channel_map: ChannelMap,
        workspace: Workspace,
        robot_plane_z_m: f64,
    ) -> Result<Self, SystemError> {
        let s = Self {
            name,
            coils,
            channels,
            channel_map,
            workspace,
            robot_plane_z_m,
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks lengths and parameter ranges (call it after deserialising a system).
    ///
    /// # Errors
    /// [`SystemError`] on the first problem found.
    pub fn validate(&self) -> Result<(), SystemError> {
        let (coils, channels, map) = (
            self.coils.len(),
            self.channels.len(),
            self.channel_map.len(),
        );
        if coils != channels || coils != map {
            return Err(SystemError::Shape {
                coils,
                channels,
                map,
            });
        }
        for (coil, c) in self.channels.iter().enumerate() {
            let bad = |what: &str| {
                Err(SystemError::InvalidChannel {
                    coil,
                    what: what.into(),
                })
            };
            let l = &c.limits;
            if !(l.max_current_a.is_finite() && l.max_current_a >= 0.0) {
                return bad("max current must be finite and >= 0");
            }
            if !(l.resistance_ohm.is_finite() && l.resistance_ohm > 0.0) {
                return bad("resistance must be finite and > 0");
            }
            if l.max_slew_a_per_s
                .is_some_and(|s| !(s.is_finite() && s > 0.0))
            {
                return bad("slew limit must be finite and > 0");
            }
            if !(c.inductance_h.is_finite() && c.inductance_h >= 0.0) {
                return bad("inductance must be finite and >= 0");
            }
            let t = &c.thermal;
            let finite = [
                t.r_th_k_per_w,
                t.c_th_j_per_k,
                t.ambient_c,
                t.max_c,
                t.tempco_per_k,
                t.reference_c,
            ]
            .iter()
            .all(|v| v.is_finite());
            if !finite || t.r_th_k_per_w <= 0.0 || t.c_th_j_per_k <= 0.0 || t.max_c <= t.ambient_c {
                return bad("thermal model needs finite R_th, C_th > 0 and T_max > T_ambient");
            }
        }
        let ws = &self.workspace;
        if !(ws.min_world.is_finite() && ws.max_world.is_finite())
            || ws.min_world.cmpge(ws.max_world).any()
            || !self.robot_plane_z_m.is_finite()
        {
            return Err(SystemError::InvalidChannel {
                coil: usize::MAX,
                what: "workspace must be a finite, non-empty rectangle".into(),
            });
        }
        Ok(())
    }

    /// Number of coils.
    #[must_use]
    pub fn n_coils(&self) -> usize {
        self.coils.len()
    }

    /// The field model (a [`magnav_core::FieldModel`]).
    #[must_use]
    pub fn field_model(&self) -> &CoilSet {
        &self.coils
    }

    /// The coils' geometry.
    #[must_use]
    pub fn coil(&self, i: usize) -> Option<&Coil> {
        self.coils.coils().get(i)
    }

    /// Per-coil limits, in coil order (what the allocator takes).
    #[must_use]
    pub fn limits(&self) -> Vec<CoilLimits> {
        self.channels.iter().map(|c| c.limits).collect()
    }

    /// Per-coil thermal models, in coil order.
    #[must_use]
    pub fn thermal_models(&self) -> Vec<ThermalModel> {
        self.channels.iter().map(|c| c.thermal).collect()
    }

    /// Joule power of coil `i` at `current_a` and 20 deg C, W (`None` for no such coil).
    #[must_use]
    pub fn power_w(&self, i: usize, current_a: f64) -> Option<f64> {
        let c = self.channels.get(i)?;
        Some(c.limits.resistance_ohm * current_a * current_a)
    }

    /// Joule power of coil `i` at `current_a` and `temperature_c`, W.
    #[must_use]
    pub fn power_at_w(&self, i: usize, current_a: f64, temperature_c: f64) -> Option<f64> {
        let c = self.channels.get(i)?;
        Some(
            c.thermal
                .power_w(c.limits.resistance_ohm, temperature_c, current_a),
        )
    }

    /// Total Joule power of all coils at 20 deg C, W (`currents_a` in coil order).
    #[must_use]
    pub fn total_power_w(&self, currents_a: &[f64]) -> f64 {
        self.channels
            .iter()
            .zip(currents_a)
            .map(|(c, i)| c.limits.resistance_ohm * i * i)
            .sum()
    }

    /// Current density in coil `i`'s conductor at `current_a`, A/m^2 (`None` when the
    /// conductor is not described).
    #[must_use]
    pub fn current_density_a_per_m2(&self, i: usize, current_a: f64) -> Option<f64> {
        Some(
            self.channels
                .get(i)?
                .conductor?
                .current_density_a_per_m2(current_a),
        )
    }

    /// The largest current coil `i` can carry forever without reaching its T_max, A.
    #[must_use]
    pub fn max_continuous_current_a(&self, i: usize) -> Option<f64> {
        let c = self.channels.get(i)?;
        Some(c.thermal.max_continuous_current_a(c.limits.resistance_ohm))
    }
}
