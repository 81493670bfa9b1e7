//! The quasi-static overdamped contact solver: projected Gauss-Seidel on the normal contact
//! forces, with each body's velocity from its own friction-limited force balance.

use magnav_core::{Pose2, Vec2};
use serde::{Deserialize, Serialize};

use crate::contact::{ContactPoint, Other};
use crate::error::{ManipulationError, positive};
use crate::friction::{Mobility, respond};
use crate::world::ContactWorld;

/// Tolerances and limits of [`QuasiStaticSolver`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolverConfig {
    /// Longest substep, s (the contact set and the stick/slip state are refreshed per substep).
    pub max_substep_s: f64,
    /// Largest displacement of any point of any body within one substep, m. With the contact
    /// margin at least twice this, a pair farther apart than the margin cannot meet within the
    /// substep: this is what rules out tunnelling.
    pub max_displacement_m: f64,
    /// Largest rotation of a body within one substep, rad: bounds the error of the linearised
    /// non-penetration constraint, about R theta^2 / 2 for a body of radius R.
    pub max_rotation_rad: f64,
    /// Stated penetration tolerance, m: [`StepReport::tolerance_exceeded`] flags a step that ends
    /// with a deeper overlap.
    pub penetration_tolerance_m: f64,
    /// Gauss-Seidel sweeps per solve, at most.
    pub max_iterations: u32,
    /// Convergence: every contact's complementarity residual, as a position error over the
    /// substep, below this, m.
    pub residual_tolerance_m: f64,
    /// Below this speed (of the centroid, and of the bounding circle by rotation) a body counts
    /// as resting and must overcome static friction, m/s.
    pub rest_speed_m_s: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            max_substep_s: 1e-3,
            max_displacement_m: 2e-6,
            max_rotation_rad: 5e-3,
            penetration_tolerance_m: 0.5e-6,
            max_iterations: 2000,
            residual_tolerance_m: 1e-13,
            rest_speed_m_s: 1e-12,
        }
    }
}

impl SolverConfig {
    /// Checks every limit.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`].
    pub fn validate(&self) -> Result<(), ManipulationError> {
        positive("max_substep_s", self.max_substep_s)?;
        positive("max_displacement_m", self.max_displacement_m)?;
        positive("max_rotation_rad", self.max_rotation_rad)?;
        positive("penetration_tolerance_m", self.penetration_tolerance_m)?;
        positive("residual_tolerance_m", self.residual_tolerance_m)?;
        positive("rest_speed_m_s", self.rest_speed_m_s)?;
        if self.max_iterations == 0 {
            return Err(ManipulationError::InvalidParameter {
                name: "max_iterations",
                value: 0.0,
                why: "must be >= 1",
            });
        }
        Ok(())
    }

    /// The contact margin: pairs closer than this enter the solve as (speculative) contacts.
    #[must_use]
    pub fn contact_margin_m(&self) -> f64 {
        2.0 * self.max_displacement_m + self.penetration_tolerance_m
    }
}

/// The contact force on one pair over a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairForce {
    /// Body on side a.
    pub body: usize,
    /// Side b.
    pub other: Other,
    /// Time-averaged force of b on a over the step, world, N.
    pub force_on_body_n: Vec2,
}

/// What one [`QuasiStaticSolver::step`] did.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepReport {
    /// Substeps taken.
    pub substeps: u32,
    /// Substeps cut shorter than `max_substep_s` by the displacement or rotation limit.
    pub limited_substeps: u32,
    /// Largest number of Gauss-Seidel sweeps in one solve.
    pub max_sweeps: u32,
    /// Solves that hit `max_iterations` before the residual tolerance.
    pub unconverged_solves: u32,
    /// Substeps in which a body broke loose from static friction.
    pub breakaways: u32,
    /// Time-averaged contact force on each body over the step, world, N (robots and obstacles
    /// included as sources): what a runner adds to a robot's loads when it integrates robots itself.
    pub contact_force_n: Vec<Vec2>,
    /// Time-averaged contact torque on each body about its centroid, N m.
    pub contact_torque_n_m: Vec<f64>,
    /// Time-averaged force per contacting pair (pairs that never pushed are left out).
    pub pair_forces: Vec<PairForce>,
    /// Deepest overlap at the end of the step, m.
    pub max_penetration_m: f64,
    /// True when that overlap exceeds the configured tolerance.
    pub tolerance_exceeded: bool,
}

/// The quasi-static overdamped contact solver (stateless: all state lives in the world).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct QuasiStaticSolver {
    /// Tolerances and limits.
    pub config: SolverConfig,
}

/// One row of the complementarity problem.
struct Row {
    a: usize,
    b: Option<usize>,
    other: Other,
    /// Generalised direction on a: (-n, -(r_a x n)); on b: (n, r_b x n).
    n: Vec2,
    ra_x_n: f64,
    rb_x_n: f64,
    distance_m: f64,
    /// J D^-1 J^T of the frictionless bodies: the coordinate step's curvature bound.
    k: f64,
    lambda: f64,
}

/// Per-body data of one solve.
struct Dyn {
    mobility: Mobility,
    force: Vec2,
    torque: f64,
    limit_static: f64,
    limit_kinetic: f64,
    /// Uses the static limit (it was resting and has not broken loose yet in this substep).
    stuck_candidate: bool,
    contact_force: Vec2,
    contact_torque: f64,
}

impl Dyn {
    fn limit(&self) -> f64 {
        if self.stuck_candidate {
            self.limit_static
        } else {
            self.limit_kinetic
        }
    }
    fn velocity(&self) -> (Vec2, f64) {
        respond(
            &self.mobility,
            self.limit(),
            self.force + self.contact_force,
            self.torque + self.contact_torque,
        )
    }
}

impl QuasiStaticSolver {
    /// A solver with `config`.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`] for a bad configuration.
    pub fn new(config: SolverConfig) -> Result<Self, ManipulationError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// Advances every body of `world` by `dt_s` under its held applied load, returning the contact
    /// forces. Velocities in the states are those of the last substep.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`] for `dt_s <= 0` or a bad body,
    /// [`ManipulationError::NonFinite`] for a non-finite state or load.
    pub fn step(
        &self,
        world: &mut ContactWorld,
        dt_s: f64,
    ) -> Result<StepReport, ManipulationError> {
        positive("dt_s", dt_s)?;
        for b in &world.bodies {
            b.validate()?;
        }
        let n = world.bodies.len();
        let mut report = StepReport {
            contact_force_n: vec![Vec2::ZERO; n],
            contact_torque_n_m: vec![0.0; n],
            ..StepReport::default()
        };
        let mut pair_impulse: Vec<(usize, Other, Vec2)> = Vec::new();
        let margin = self.config.contact_margin_m();
        let h_min = dt_s * 1e-7;
        let mut remaining = dt_s;
        let mut h_next = self.config.max_substep_s.min(dt_s);
        while remaining > 1e-12 * dt_s {
            let contacts = world.contacts(margin);
            let mut h = h_next.min(remaining);
            let mut limited = false;
            let (rows, dyns, velocities) = loop {
                let (rows, dyns, sweeps, converged, broke) = self.solve(world, &contacts, h);
                report.max_sweeps = report.max_sweeps.max(sweeps);
                let velocities: Vec<(Vec2, f64)> = dyns.iter().map(Dyn::velocity).collect();
                let ratio = world
                    .bodies
                    .iter()
                    .zip(&velocities)
                    .map(|(b, (v, w))| {
                        let disp = (v.length() + w.abs() * b.shape.bounding_radius_m()) * h;
                        (disp / self.config.max_displacement_m)
                            .max(w.abs() * h / self.config.max_rotation_rad)
                    })
                    .fold(0.0, f64::max);
                if ratio > 1.0 && h > h_min {
                    h = (h * 0.9 / ratio).max(h_min);
                    limited = true;
                    continue;
                }
                if !converged {
                    report.unconverged_solves += 1;
                }
                if broke {
                    report.breakaways += 1;
                }
                break (rows, dyns, velocities);
            };
            report.substeps += 1;
            report.limited_substeps += u32::from(limited);
            for (i, (b, (v, w))) in world.bodies.iter_mut().zip(&velocities).enumerate() {
                let p = b.state.pose;
                b.state.pose = Pose2::new(p.p_world + *v * h, p.heading_rad + w * h);
                b.state.v_world = *v;
                b.state.omega_rad_s = *w;
                report.contact_force_n[i] += dyns[i].contact_force * h;
                report.contact_torque_n_m[i] += dyns[i].contact_torque * h;
            }
            for r in rows.iter().filter(|r| r.lambda > 0.0) {
                let f = -r.n * r.lambda * h;
                match pair_impulse
                    .iter_mut()
                    .find(|(a, o, _)| *a == r.a && *o == r.other)
                {
                    Some(e) => e.2 += f,
                    None => pair_impulse.push((r.a, r.other, f)),
                }
            }
            remaining -= h;
            h_next = if limited {
                h * 1.5
            } else {
                (h * 2.0).min(self.config.max_substep_s)
            };
        }
        for f in &mut report.contact_force_n {
            *f /= dt_s;
        }
        for t in &mut report.contact_torque_n_m {
            *t /= dt_s;
        }
        report.pair_forces = pair_impulse
            .into_iter()
            .map(|(body, other, imp)| PairForce {
                body,
                other,
                force_on_body_n: imp / dt_s,
            })
            .collect();
        report.max_penetration_m = world.max_penetration_m();
        report.tolerance_exceeded = report.max_penetration_m > self.config.penetration_tolerance_m;
        Ok(report)
    }

    /// One substep's complementarity solve: rows, per-body data with the converged contact
    /// forces, sweeps of the last pass, whether it converged, and whether a body broke loose.
    fn solve(
        &self,
        world: &ContactWorld,
        contacts: &[ContactPoint],
        h: f64,
    ) -> (Vec<Row>, Vec<Dyn>, u32, bool, bool) {
        let mut dyns: Vec<Dyn> = world
            .bodies
            .iter()
            .map(|b| {
                let spin = b.state.omega_rad_s.abs() * b.shape.bounding_radius_m();
                Dyn {
                    mobility: b.mobility(),
                    force: b.applied_force_n,
                    torque: b.applied_torque_n_m,
                    limit_static: b.mu_static * b.normal_load_n,
                    limit_kinetic: b.mu_kinetic * b.normal_load_n,
                    stuck_candidate: b.state.v_world.length() <= self.config.rest_speed_m_s
                        && spin <= self.config.rest_speed_m_s,
                    contact_force: Vec2::ZERO,
                    contact_torque: 0.0,
                }
            })
            .collect();
        let mut rows: Vec<Row> = contacts
            .iter()
            .map(|c| {
                let a = c.body;
                let b = match c.other {
                    Other::Body(j) => Some(j),
                    Other::Obstacle(_) => None,
                };
                let n = c.normal_world;
                let ra = c.point_a_world - world.bodies[a].state.pose.p_world;
                let ra_x_n = ra.perp_dot(n);
                let ma = &dyns[a].mobility;
                let mut k = 1.0 / ma.c_t + ra_x_n * ra_x_n / ma.c_r;
                let rb_x_n = match b {
                    Some(j) => {
                        let rb = c.point_b_world - world.bodies[j].state.pose.p_world;
                        let mb = &dyns[j].mobility;
                        let x = rb.perp_dot(n);
                        k += 1.0 / mb.c_t + x * x / mb.c_r;
                        x
                    }
                    None => 0.0,
                };
                Row {
                    a,
                    b,
                    other: c.other,
                    n,
                    ra_x_n,
                    rb_x_n,
                    distance_m: c.distance_m,
                    k,
                    lambda: 0.0,
                }
            })
            .collect();
        let mut broke = false;
        let mut sweeps = 0;
        let mut converged = rows.is_empty();
        // Break-loose passes: a resting body is held with the static limit; one that moves
        // anyway has broken loose and is re-solved with the kinetic limit (warm-started).
        for _pass in 0..=dyns.len() {
            (sweeps, converged) = self.gauss_seidel(&mut rows, &mut dyns, h);
            let mut changed = false;
            for d in &mut dyns {
                if d.stuck_candidate {
                    let (v, w) = d.velocity();
                    if v != Vec2::ZERO || w != 0.0 {
                        d.stuck_candidate = false;
                        changed = true;
                    }
                }
            }
            broke |= changed;
            if !changed {
                break;
            }
        }
        (rows, dyns, sweeps, converged, broke)
    }

    /// Projected Gauss-Seidel on the normal forces; returns (sweeps, converged).
    fn gauss_seidel(&self, rows: &mut [Row], dyns: &mut [Dyn], h: f64) -> (u32, bool) {
        if rows.is_empty() {
            return (0, true);
        }
        let tol = self.config.residual_tolerance_m / h;
        // Each body's velocity as of its present contact force: a row that leaves its forces
        // alone (a speculative contact that stays open) leaves its bodies' velocities too, and
        // the next row of that body need not solve its friction response again.
        let mut velocity: Vec<Option<(Vec2, f64)>> = vec![None; dyns.len()];
        for sweep in 1..=self.config.max_iterations {
            let mut worst: f64 = 0.0;
            for r in rows.iter_mut() {
                let (va, wa) = *velocity[r.a].get_or_insert_with(|| dyns[r.a].velocity());
                let mut rate = -(r.n.dot(va) + r.ra_x_n * wa);
                if let Some(j) = r.b {
                    let (vb, wb) = *velocity[j].get_or_insert_with(|| dyns[j].velocity());
                    rate += r.n.dot(vb) + r.rb_x_n * wb;
                }
                // Gap after the substep, as a rate: must be >= 0, complementary to lambda.
                let residual = r.distance_m / h + rate;
                let viol = if r.lambda > 0.0 {
                    residual.abs()
                } else {
                    (-residual).max(0.0)
                };
                worst = worst.max(viol);
                let new = (r.lambda - residual / r.k).max(0.0);
                let dl = new - r.lambda;
                if dl != 0.0 {
                    r.lambda = new;
                    dyns[r.a].contact_force -= r.n * dl;
                    dyns[r.a].contact_torque -= r.ra_x_n * dl;
                    velocity[r.a] = None;
                    if let Some(j) = r.b {
                        dyns[j].contact_force += r.n * dl;
                        dyns[j].contact_torque += r.rb_x_n * dl;
                        velocity[j] = None;
                    }
                }
            }
            if worst <= tol {
                return (sweep, true);
            }
        }
        (self.config.max_iterations, false)
    }
}
