//! Hydrodynamic drag on a robot gliding over the workspace floor.
//!
//! The default is Stokes drag of the volume-equivalent sphere times Leith's shape factor, with a
//! near-wall correction for a sphere a small gap above a plane. The seed's Eq. 12
//! (gamma = 1.328 / sqrt(Re)) is kept as an opt-in mode and read as what it is, the Blasius
//! flat-plate skin-friction coefficient; see `docs/dynamics.md` for every formula.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::body::RobotBody;
use crate::error::{DynamicsError, positive};
use crate::material::Fluid;

/// Blasius' laminar flat plate is a boundary-layer result: below this plate Reynolds number the
/// layer is not thin compared with the plate and the formula is outside its validity.
pub const BLASIUS_RE_MIN: f64 = 1.0e3;
/// Above this plate Reynolds number a flat-plate boundary layer turns turbulent.
pub const BLASIUS_RE_MAX: f64 = 5.0e5;
/// Schiller-Naumann's correlation is fitted for sphere Reynolds numbers up to about 800.
pub const SCHILLER_NAUMANN_RE_MAX: f64 = 800.0;

/// Gap over radius below which the lubrication asymptote is used for the translational wall factor.
const LUBRICATION_GAP_OVER_A: f64 = 0.1;
/// Gap over radius above which the method-of-reflections series (Faxen) is used.
const FAXEN_GAP_OVER_A: f64 = 0.5;

/// How translational drag depends on speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Drag {
    /// Linear Stokes drag, gamma = 6 pi mu a K f_wall (valid for Re << 1).
    #[default]
    Stokes,
    /// Stokes drag times the Schiller-Naumann factor 1 + 0.15 Re_d^0.687 (Re_d <= 800).
    StokesSchillerNaumann,
    /// The seed's Eq. 12 as a flat-plate skin friction: F = C_f (1/2) rho v^2 A with
    /// C_f = 1.328 / sqrt(Re_L), Re_L = rho v L / mu clamped to `[re_min, re_max]`.
    PaperFlatPlate {
        /// Smallest Reynolds number used in C_f (C_f is singular at v = 0).
        re_min: f64,
        /// Largest Reynolds number used in C_f.
        re_max: f64,
    },
}

/// The dynamic shape factor K that scales the equivalent sphere's Stokes drag.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum ShapeFactor {
    /// Leith's correlation from the cuboid's projected and surface areas.
    #[default]
    Leith,
    /// A given K (1 = the volume-equivalent sphere).
    Fixed(f64),
}

/// The correction for the floor's hydrodynamic interaction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WallCorrection {
    /// Unbounded fluid.
    None,
    /// The equivalent sphere glides with its lowest point `gap_m` above a plane wall.
    EquivalentSphere {
        /// Lubrication gap between the body and the floor, m (> 0: the factor diverges at contact).
        gap_m: f64,
    },
    /// A flat-bottomed body slides on a liquid film of thickness `gap_m`: the film's Couette
    /// shear, `mu A / gap` (and `mu J / gap` in rotation, `J` the footprint's polar moment of
    /// area), adds to the unbounded Stokes drag of the equivalent sphere. For a 300 um square at
    /// a 1 um film the film term is 7x the sphere's wall-corrected drag: a sphere touches the
    /// floor at a point, a cuboid with its whole face.
    SlidingPlate {
        /// Film thickness between the body's bottom face and the floor, m (> 0).
        gap_m: f64,
    },
}

impl Default for WallCorrection {
    fn default() -> Self {
        // A micron-scale film under the robot (roughness, electrostatic stand-off).
        WallCorrection::SlidingPlate { gap_m: 1.0e-6 }
    }
}

/// The full drag configuration of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct DragModel {
    /// Translational law.
    pub drag: Drag,
    /// Shape factor of the Stokes modes.
    pub shape: ShapeFactor,
    /// Floor correction of the Stokes modes and of the rotational drag.
    pub wall: WallCorrection,
}

/// The translational drag at one speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DragEval {
    /// Drag force over speed, N s/m (the slope of the secant through the origin).
    pub gamma_n_s_per_m: f64,
    /// The Reynolds number the law used (plate length for the paper mode, sphere diameter
    /// otherwise), after clamping.
    pub reynolds: f64,
    /// True when the Reynolds number was clamped.
    pub clamped: bool,
    /// True when the law was evaluated outside its stated validity range.
    pub outside_validity: bool,
}

/// The drag of one body in one fluid, with everything that does not depend on speed precomputed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResolvedDrag {
    law: Drag,
    /// Stokes translational coefficient with shape and wall factors, N s/m.
    stokes_n_s_per_m: f64,
    /// Rotational coefficient about z, N m s.
    rotational_n_m_s: f64,
    /// rho / mu, s/m^2 (turns speed times length into a Reynolds number).
    rho_over_mu: f64,
    /// Fluid density, kg/m^3.
    rho: f64,
    /// Diameter of the volume-equivalent sphere, m.
    sphere_diameter_m: f64,
    /// Plate length (the body's x extent), m.
    plate_length_m: f64,
    /// Wetted plate area (the footprint), m^2.
    plate_area_m2: f64,
}

impl ResolvedDrag {
    /// Precomputes the drag of `body` in `fluid`.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] for a non-positive gap, shape factor or Reynolds bound.
    pub fn new(model: &DragModel, body: &RobotBody, fluid: &Fluid) -> Result<Self, DynamicsError> {
        body.validate()?;
        fluid.validate()?;
        let a = body.volume_equivalent_radius_m();
        let k = match model.shape {
            ShapeFactor::Leith => body.leith_shape_factor(),
            ShapeFactor::Fixed(k) => positive("drag.shape_factor", k)?,
        };
        let mu = fluid.viscosity_pa_s;
        // (translational factor, rotational factor, film N s/m, film N m s)
        let (wall_t, wall_r, film_t, film_r) = match model.wall {
            WallCorrection::None => (1.0, 1.0, 0.0, 0.0),
            WallCorrection::EquivalentSphere { gap_m } => {
                let gap = positive("drag.wall.gap_m", gap_m)?;
                let h_over_a = 1.0 + gap / a;
                (
                    translational_wall_factor(h_over_a),
                    rotational_wall_factor(h_over_a),
                    0.0,
                    0.0,
                )
            }
            WallCorrection::SlidingPlate { gap_m } => {
                let gap = positive("drag.wall.gap_m", gap_m)?;
                let area = body.plan_area_m2();
                let polar = area
                    * (body.length_x_m * body.length_x_m + body.width_y_m * body.width_y_m)
                    / 12.0;
                (1.0, 1.0, mu * area / gap, mu * polar / gap)
            }
        };
        if let Drag::PaperFlatPlate { re_min, re_max } = model.drag {
            positive("drag.re_min", re_min)?;
            positive("drag.re_max", re_max)?;
            if re_max < re_min {
                return Err(DynamicsError::InvalidParameter {
                    name: "drag.re_max",
                    value: re_max,
                    why: "must be >= re_min",
                });
            }
        }
        Ok(Self {
            law: model.drag,
            stokes_n_s_per_m: 6.0 * PI * mu * a * k * wall_t + film_t,
            rotational_n_m_s: 8.0 * PI * mu * a.powi(3) * wall_r + film_r,
            rho_over_mu: fluid.density_kg_m3 / mu,
            rho: fluid.density_kg_m3,
            sphere_diameter_m: 2.0 * a,
            plate_length_m: body.length_x_m,
            plate_area_m2: body.plan_area_m2(),
        })
    }

    /// The linear (Stokes) translational coefficient, N s/m: the drag at vanishing speed of the
    /// Stokes modes, and the value the gain helper and the feed-forward use.
    #[must_use]
    pub fn stokes_n_s_per_m(&self) -> f64 {
        self.stokes_n_s_per_m
    }

    /// Rotational drag coefficient about z, N m s (torque = -coefficient * omega).
    #[must_use]
    pub fn rotational_n_m_s(&self) -> f64 {
        self.rotational_n_m_s
    }

    /// The translational law.
    #[must_use]
    pub fn law(&self) -> Drag {
        self.law
    }

    /// Drag force over speed at `speed_m_s` (>= 0).
    #[must_use]
    pub fn translational(&self, speed_m_s: f64) -> DragEval {
        let speed = speed_m_s.abs();
        match self.law {
            Drag::Stokes => DragEval {
                gamma_n_s_per_m: self.stokes_n_s_per_m,
                reynolds: self.rho_over_mu * speed * self.sphere_diameter_m,
                clamped: false,
                outside_validity: false,
            },
            Drag::StokesSchillerNaumann => {
                let re = self.rho_over_mu * speed * self.sphere_diameter_m;
                DragEval {
                    gamma_n_s_per_m: self.stokes_n_s_per_m * (1.0 + 0.15 * re.powf(0.687)),
                    reynolds: re,
                    clamped: false,
                    outside_validity: re > SCHILLER_NAUMANN_RE_MAX,
                }
            }
            Drag::PaperFlatPlate { re_min, re_max } => {
                let re_raw = self.rho_over_mu * speed * self.plate_length_m;
                let re = re_raw.clamp(re_min, re_max);
                let c_f = 1.328 / re.sqrt();
                DragEval {
                    // F / v = C_f (1/2) rho v A: zero at rest, which is why the integrator
                    // handles a vanishing gamma.
                    gamma_n_s_per_m: c_f * 0.5 * self.rho * speed * self.plate_area_m2,
                    reynolds: re,
                    clamped: re != re_raw,
                    outside_validity: !(BLASIUS_RE_MIN..=BLASIUS_RE_MAX).contains(&re_raw),
                }
            }
        }
    }
}

/// Wall factor f (drag over unbounded Stokes drag) of a sphere translating parallel to a plane,
/// its centre `h_over_a` radii from the plane (> 1).
///
/// Gap delta = h - a. For delta/a <= 0.1 the Goldman-Cox-Brenner (1967) lubrication asymptote
/// f = -(8/15) ln(delta/a) + 0.9588; for delta/a >= 0.5 Faxen's reflection series
/// 1 / (1 - 9/16 x + 1/8 x^3 - 45/256 x^4 - 1/16 x^5), x = a/h; in between, linear
/// interpolation in ln(delta/a) between the two end values (continuous; within 2 % of O'Neill's
/// exact values on the tabulated points).
#[must_use]
pub fn translational_wall_factor(h_over_a: f64) -> f64 {
    let gap = (h_over_a - 1.0).max(f64::MIN_POSITIVE);
    let lubrication = |g: f64| -(8.0 / 15.0) * g.ln() + 0.9588;
    let faxen = |g: f64| {
        let x = 1.0 / (1.0 + g);
        1.0 / (1.0 - 9.0 / 16.0 * x + x.powi(3) / 8.0 - 45.0 / 256.0 * x.powi(4) - x.powi(5) / 16.0)
    };
    if gap <= LUBRICATION_GAP_OVER_A {
        lubrication(gap)
    } else if gap >= FAXEN_GAP_OVER_A {
        faxen(gap)
    } else {
        let (l0, l1) = (LUBRICATION_GAP_OVER_A.ln(), FAXEN_GAP_OVER_A.ln());
        let t = (gap.ln() - l0) / (l1 - l0);
        (1.0 - t) * lubrication(LUBRICATION_GAP_OVER_A) + t * faxen(FAXEN_GAP_OVER_A)
    }
}

/// Wall factor of a sphere rotating about the axis normal to a plane, its centre `h_over_a`
/// radii from the plane (>= 1): Jeffery's (1915) exact series
/// sum_{n>=1} (sinh alpha / sinh(n alpha))^3 with cosh alpha = h / a. Equals zeta(3) = 1.202 at
/// contact and 1 + (a/h)^3 / 8 far away.
#[must_use]
pub fn rotational_wall_factor(h_over_a: f64) -> f64 {
    let alpha = h_over_a.max(1.0).acosh();
    if alpha < 1e-6 {
        return 1.202_056_903_159_594; // zeta(3), the contact limit
    }
    let s1 = alpha.sinh();
    let mut sum = 0.0;
    for n in 1..=100_000u32 {
        let na = f64::from(n) * alpha;
        // sinh overflows past ~710; the terms are negligible long before.
        if na > 700.0 {
            break;
        }
        let term = (s1 / na.sinh()).powi(3);
        sum += term;
        if term < 1e-16 * sum {
            break;
        }
    }
    sum
}
