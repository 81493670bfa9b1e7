//! The planar rigid-body model of one robot and its exact substep integrator.

use magnav_core::{Pose2, RobotState, Vec2, units::G0};
use serde::{Deserialize, Serialize};

use crate::body::RobotBody;
use crate::drag::{DragModel, ResolvedDrag};
use crate::error::{DynamicsError, non_negative, positive};
use crate::friction::Friction;
use crate::loads::AppliedLoads;
use crate::material::Fluid;

/// Stop events handled within one substep before the rest of it is integrated without them
/// (more than two only happen in 2-D when friction turns the velocity within one substep).
const MAX_STOP_EVENTS: u32 = 8;
/// Largest turn of the velocity (sine of the angle) over one chunk of a substep with the
/// friction direction held.
const MAX_TURN_RAD: f64 = 0.01;
/// Largest relative speed change over one chunk with a speed-dependent drag held.
const MAX_SPEED_CHANGE: f64 = 0.02;
/// Smallest chunk as a fraction of the inertial time m/gamma (a physical scale, so that the
/// result hardly depends on how the step is cut into substeps) ...
const MIN_CHUNK_OF_TAU: f64 = 1e-4;
/// ... and of the substep (bounds the work of one substep).
const MIN_CHUNK_OF_SUBSTEP: f64 = 1.0 / 4096.0;

/// How a substep is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Integrator {
    /// The exact solution of m v' = F - f_k d - gamma v with the force, the friction direction
    /// and gamma held over the substep (exponential integrator), with stop events.
    #[default]
    Exact,
    /// The overdamped limit m -> 0: the robot moves at the speed where drag balances the force.
    Overdamped,
}

/// Everything that defines one robot's dynamics: plain data, as a scenario file states it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DynamicsConfig {
    /// Shape and materials.
    pub body: RobotBody,
    /// The fluid it moves in.
    pub fluid: Fluid,
    /// Drag laws.
    pub drag: DragModel,
    /// Friction against the floor.
    pub friction: Friction,
    /// Added-mass coefficient C_a: the inertial mass is m + C_a rho_fluid V (0.5 for a sphere in
    /// unbounded fluid; 0 reproduces the seed's m x'' exactly).
    pub added_mass_coefficient: f64,
    /// Gravitational acceleration, m/s^2.
    pub gravity_m_s2: f64,
    /// Substep integrator.
    pub integrator: Integrator,
}

impl DynamicsConfig {
    /// Defaults around a body: water, Stokes drag with the wall correction, Table 1 friction,
    /// C_a = 0.5, standard gravity, exact integration.
    #[must_use]
    pub fn with_body(body: RobotBody) -> Self {
        Self {
            body,
            fluid: Fluid::WATER,
            drag: DragModel::default(),
            friction: Friction::SEED_TABLE1,
            added_mass_coefficient: 0.5,
            gravity_m_s2: G0,
            integrator: Integrator::Exact,
        }
    }

    /// The seed's 4-coil robot (SU-8 with a Ni film) in water.
    #[must_use]
    pub fn four_coil_robot() -> Self {
        Self::with_body(RobotBody::su8_nickel_450x150())
    }

    /// The seed's 64-coil robot (NdFeB block) in water, overdamped: sliding on its film its
    /// inertial time is 1.9 ms, a fifth of a control tick, and the exact integrator spends most of
    /// a simulation resolving that transient (47 % of a fig8 run, the p99 tick 10 ms instead of 0.9).
    #[must_use]
    pub fn microcoil_robot() -> Self {
        Self {
            integrator: Integrator::Overdamped,
            ..Self::with_body(RobotBody::ndfeb_300x300x250())
        }
    }
}

/// Counters of one [`RobotDynamics::step_with_report`] call.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepReport {
    /// Substeps integrated.
    pub substeps: u32,
    /// Substeps that ended with the robot held by stiction.
    pub stuck_substeps: u32,
    /// Times sliding friction brought the velocity along its direction to zero.
    pub stop_events: u32,
    /// Substeps whose drag law clamped its Reynolds number.
    pub drag_clamped_substeps: u32,
    /// Substeps whose drag law was evaluated outside its validity range: the warning of the
    /// paper mode (Blasius needs 1e3 <= Re_L <= 5e5) and of Schiller-Naumann (Re_d <= 800).
    pub drag_outside_validity_substeps: u32,
    /// Largest Reynolds number seen (after clamping).
    pub max_reynolds: f64,
}

impl StepReport {
    /// Adds another report's counters to this one.
    pub fn merge(&mut self, other: &StepReport) {
        self.substeps += other.substeps;
        self.stuck_substeps += other.stuck_substeps;
        self.stop_events += other.stop_events;
        self.drag_clamped_substeps += other.drag_clamped_substeps;
        self.drag_outside_validity_substeps += other.drag_outside_validity_substeps;
        self.max_reynolds = self.max_reynolds.max(other.max_reynolds);
    }
}

/// One robot's dynamics with every constant derived from its [`DynamicsConfig`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotDynamics {
    config: DynamicsConfig,
    mass_kg: f64,
    inertial_mass_kg: f64,
    inertia_z_kg_m2: f64,
    buoyant_weight_n: f64,
    drag: ResolvedDrag,
}

impl RobotDynamics {
    /// Validates the configuration and derives mass, inertia, buoyant weight and drag.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] for any parameter out of its domain.
    pub fn new(config: DynamicsConfig) -> Result<Self, DynamicsError> {
        config.body.validate()?;
        config.fluid.validate()?;
        config.friction.validate()?;
        non_negative("added_mass_coefficient", config.added_mass_coefficient)?;
        non_negative("gravity_m_s2", config.gravity_m_s2)?;
        let drag = ResolvedDrag::new(&config.drag, &config.body, &config.fluid)?;
        let mass_kg = config.body.mass_kg();
        let added =
            config.added_mass_coefficient * config.fluid.density_kg_m3 * config.body.volume_m3();
        Ok(Self {
            mass_kg,
            inertial_mass_kg: mass_kg + added,
            inertia_z_kg_m2: config.body.inertia_z_kg_m2(),
            buoyant_weight_n: config
                .body
                .buoyant_weight_n(&config.fluid, config.gravity_m_s2),
            drag,
            config,
        })
    }

    /// The configuration this model was built from.
    #[must_use]
    pub fn config(&self) -> &DynamicsConfig {
        &self.config
    }

    /// Mass of the body, kg.
    #[must_use]
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// Mass plus added mass, kg: what multiplies the acceleration.
    #[must_use]
    pub fn inertial_mass_kg(&self) -> f64 {
        self.inertial_mass_kg
    }

    /// Moment of inertia about the vertical axis through the centroid, kg m^2.
    #[must_use]
    pub fn inertia_z_kg_m2(&self) -> f64 {
        self.inertia_z_kg_m2
    }

    /// Buoyant weight (rho_body - rho_fluid) V g, N.
    #[must_use]
    pub fn buoyant_weight_n(&self) -> f64 {
        self.buoyant_weight_n
    }

    /// The resolved drag.
    #[must_use]
    pub fn drag(&self) -> &ResolvedDrag {
        &self.drag
    }

    /// Normal load on the floor under an applied vertical force `force_z_n` (positive up), N.
    #[must_use]
    pub fn normal_load_n(&self, force_z_n: f64) -> f64 {
        self.config
            .friction
            .normal_load_n(self.buoyant_weight_n, force_z_n)
    }

    /// Inertial time m_inertial / gamma of the Stokes drag, s.
    #[must_use]
    pub fn inertial_time_s(&self) -> f64 {
        self.inertial_mass_kg / self.drag.stokes_n_s_per_m()
    }

    /// Rotational inertial time I / gamma_r, s.
    #[must_use]
    pub fn rotational_time_s(&self) -> f64 {
        self.inertia_z_kg_m2 / self.drag.rotational_n_m_s()
    }

    /// Advances `state` by `dt_s` under constant `loads`, in `substeps` equal substeps.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] for a non-finite state or load, [`DynamicsError::InvalidParameter`]
    /// for `dt_s <= 0` or `substeps == 0`.
    pub fn step(
        &self,
        state: &RobotState,
        loads: &AppliedLoads,
        dt_s: f64,
        substeps: u32,
    ) -> Result<RobotState, DynamicsError> {
        self.step_with_report(state, loads, dt_s, substeps)
            .map(|(s, _)| s)
    }

    /// As [`RobotDynamics::step`], with counters of what happened (stiction, drag-law warnings).
    ///
    /// # Errors
    /// As [`RobotDynamics::step`].
    pub fn step_with_report(
        &self,
        state: &RobotState,
        loads: &AppliedLoads,
        dt_s: f64,
        substeps: u32,
    ) -> Result<(RobotState, StepReport), DynamicsError> {
        if !(state.pose.is_finite() && state.v_world.is_finite() && state.omega_rad_s.is_finite()) {
            return Err(DynamicsError::NonFinite { what: "state" });
        }
        if !loads.is_finite() {
            return Err(DynamicsError::NonFinite { what: "loads" });
        }
        positive("dt_s", dt_s)?;
        if substeps == 0 {
            return Err(DynamicsError::InvalidParameter {
                name: "substeps",
                value: 0.0,
                why: "must be >= 1",
            });
        }
        let h = dt_s / f64::from(substeps);
        let mut report = StepReport::default();
        let mut s = *state;
        for _ in 0..substeps {
            s = self.substep(&s, loads, h, &mut report);
        }
        Ok((s, report))
    }

    /// One substep of length `h_s` without input validation (the caller checked it), adding to
    /// `report`. Public so that a world that recomputes its loads every substep can call it.
    #[must_use]
    pub fn substep(
        &self,
        state: &RobotState,
        loads: &AppliedLoads,
        h_s: f64,
        report: &mut StepReport,
    ) -> RobotState {
        report.substeps += 1;
        let n_load = self.normal_load_n(loads.force_world.z);
        let (p_world, v_world) = match self.config.integrator {
            Integrator::Exact => self.translate_exact(
                state.pose.p_world,
                state.v_world,
                loads.force_xy(),
                n_load,
                h_s,
                report,
            ),
            Integrator::Overdamped => self.translate_overdamped(
                state.pose.p_world,
                state.v_world,
                loads.force_xy(),
                n_load,
                h_s,
                report,
            ),
        };
        let (heading_rad, omega_rad_s) = self.rotate(
            state.pose.heading_rad,
            state.omega_rad_s,
            loads.torque_z,
            h_s,
        );
        RobotState {
            pose: Pose2::new(p_world, heading_rad),
            v_world,
            omega_rad_s,
        }
    }

    fn record_drag(&self, speed: f64, report: &mut StepReport) -> f64 {
        let eval = self.drag.translational(speed);
        if eval.clamped {
            report.drag_clamped_substeps += 1;
        }
        if eval.outside_validity {
            report.drag_outside_validity_substeps += 1;
        }
        report.max_reynolds = report.max_reynolds.max(eval.reynolds);
        eval.gamma_n_s_per_m
    }

    fn translate_exact(
        &self,
        mut p: Vec2,
        mut v: Vec2,
        force: Vec2,
        n_load: f64,
        h: f64,
        report: &mut StepReport,
    ) -> (Vec2, Vec2) {
        let fr = &self.config.friction;
        let (f_s, f_k) = (fr.mu_static * n_load, fr.mu_kinetic * n_load);
        let m = self.inertial_mass_kg;
        self.record_drag(v.length(), report);
        let mut remaining = h;
        let mut chunk = h;
        let min_chunk = (MIN_CHUNK_OF_TAU * self.inertial_time_s()).min(MIN_CHUNK_OF_SUBSTEP * h);
        let mut events = 0;
        while remaining > 0.0 {
            let speed = v.length();
            let d = if speed <= fr.stick_speed_m_s {
                let f_abs = force.length();
                if f_abs <= f_s {
                    report.stuck_substeps += 1;
                    return (p, Vec2::ZERO);
                }
                force / f_abs
            } else {
                v / speed
            };
            // Drag of a speed-dependent law and the friction direction are held over a chunk.
            let gamma = self.drag.translational(speed).gamma_n_s_per_m;
            let f_net = force - f_k * d;
            let u0 = v.dot(d);
            let a = f_net.dot(d);
            let len = chunk.min(remaining);
            let t_stop = if a < 0.0 && events < MAX_STOP_EVENTS {
                Some(stop_time(u0, -a, gamma, m)).filter(|t| *t < len)
            } else {
                None
            };
            let t_adv = t_stop.unwrap_or(len);
            let (p1, v1) = advance(p, v, f_net, gamma, m, t_adv);
            // The along-d component is zero at a stop event by construction; drop its
            // round-off so the stiction test sees only the genuine cross-track speed.
            let v1 = if t_stop.is_some() {
                v1 - v1.dot(d) * d
            } else {
                v1
            };
            // Holding d and gamma is exact only while the velocity keeps its direction and
            // speed: where it turns (2-D friction) or changes speed a lot (nonlinear drag),
            // halve the chunk, so the error is bounded by the turn, not by the substep.
            let turned = f_k > 0.0
                && v1.length() > fr.stick_speed_m_s
                && if t_stop.is_some() {
                    // At a stop the left-over cross-track speed is the turn's trace.
                    v1.length() > MAX_TURN_RAD * speed
                } else {
                    v1.normalize().perp_dot(d).abs() > MAX_TURN_RAD
                };
            let speed_changed = !matches!(self.drag.law(), crate::drag::Drag::Stokes)
                && (v1.length() - speed).abs() > MAX_SPEED_CHANGE * speed.max(v1.length());
            if (turned || speed_changed) && t_adv > min_chunk {
                chunk = 0.5 * t_adv;
                continue;
            }
            if t_stop.is_some() {
                events += 1;
                report.stop_events += 1;
                p = p1;
                v = v1;
            } else if v1.length() > fr.stick_speed_m_s {
                // Corrector: hold the mid-chunk friction direction and drag instead of the
                // starting ones (second order in the chunk).
                let d_mid = (d + v1.normalize()).normalize_or(d);
                let gamma_mid = self
                    .drag
                    .translational(0.5 * (speed + v1.length()))
                    .gamma_n_s_per_m;
                (p, v) = advance(p, v, force - f_k * d_mid, gamma_mid, m, t_adv);
            } else {
                p = p1;
                v = v1;
            }
            remaining -= t_adv;
            // Where the velocity has settled the chunk may grow back.
            chunk = (2.0 * chunk).min(h);
        }
        (p, v)
    }

    fn translate_overdamped(
        &self,
        p: Vec2,
        v: Vec2,
        force: Vec2,
        n_load: f64,
        h: f64,
        report: &mut StepReport,
    ) -> (Vec2, Vec2) {
        let fr = &self.config.friction;
        let (f_s, f_k) = (fr.mu_static * n_load, fr.mu_kinetic * n_load);
        let f_abs = force.length();
        let at_rest = v.length() <= fr.stick_speed_m_s;
        // Without inertia the velocity is along the force, so friction is too.
        if (at_rest && f_abs <= f_s) || f_abs <= f_k {
            report.stuck_substeps += 1;
            return (p, Vec2::ZERO);
        }
        let drive = f_abs - f_k;
        let speed = self.balance_speed(drive, report);
        let v1 = force / f_abs * speed;
        (p + v1 * h, v1)
    }

    /// The speed at which drag equals `drive_n` (> 0).
    fn balance_speed(&self, drive_n: f64, report: &mut StepReport) -> f64 {
        let drag_force = |s: f64| self.drag.translational(s).gamma_n_s_per_m * s;
        let stokes = drive_n / self.drag.stokes_n_s_per_m();
        let speed = if matches!(self.drag.law(), crate::drag::Drag::Stokes) {
            stokes
        } else {
            // Every law's force is increasing in speed: bracket, then bisect.
            let mut hi = stokes.max(1e-9);
            let mut guard = 0;
            while drag_force(hi) < drive_n && guard < 200 {
                hi *= 2.0;
                guard += 1;
            }
            let mut lo = 0.0;
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if drag_force(mid) < drive_n {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        self.record_drag(speed, report);
        speed
    }

    fn rotate(&self, theta: f64, omega: f64, torque: f64, h: f64) -> (f64, f64) {
        let gamma_r = self.drag.rotational_n_m_s();
        match self.config.integrator {
            Integrator::Exact => {
                let (dtheta, omega1) = advance_1d(omega, torque, gamma_r, self.inertia_z_kg_m2, h);
                (theta + dtheta, omega1)
            }
            Integrator::Overdamped => {
                let omega1 = torque / gamma_r;
                (theta + omega1 * h, omega1)
            }
        }
    }
}

/// (1 - e^-x) / x, 1 at x = 0.
fn phi(x: f64) -> f64 {
    if x < 1e-12 { 1.0 } else { -(-x).exp_m1() / x }
}

/// (x - 1 + e^-x) / x^2, 1/2 at x = 0 (series below 1e-2, where the direct form cancels).
fn psi(x: f64) -> f64 {
    if x < 1e-2 {
        0.5 - x / 6.0 + x * x / 24.0 - x * x * x / 120.0 + x * x * x * x / 720.0
    } else {
        (x + (-x).exp_m1()) / (x * x)
    }
}

/// Exact solution of m v' = f - gamma v over `t`: the position change and final velocity.
fn advance(p: Vec2, v: Vec2, f: Vec2, gamma: f64, m: f64, t: f64) -> (Vec2, Vec2) {
    let x = gamma / m * t;
    let e = (-x).exp();
    let acc = f / m;
    let v1 = v * e + acc * (t * phi(x));
    let p1 = p + v * (t * phi(x)) + acc * (t * t * psi(x));
    (p1, v1)
}

/// The scalar version of [`advance`]: (displacement, final rate).
fn advance_1d(w: f64, f: f64, gamma: f64, m: f64, t: f64) -> (f64, f64) {
    let x = gamma / m * t;
    let acc = f / m;
    let w1 = w * (-x).exp() + acc * t * phi(x);
    let dq = w * t * phi(x) + acc * t * t * psi(x);
    (dq, w1)
}

/// Time for u' = -(decel + gamma u) / m to bring u0 >= 0 to zero: (m/gamma) ln(1 + u0 gamma / decel).
fn stop_time(u0: f64, decel: f64, gamma: f64, m: f64) -> f64 {
    let z = u0 * gamma / decel;
    let ratio = if z < 1e-12 { 1.0 } else { z.ln_1p() / z };
    m * u0 / decel * ratio
}
