//! The formation push (seed Fig. 9): the closed loop of `sim::run` with a passive object that the
//! robots push to its goal, and a contact solver in the world.
//!
//! One tick at the control rate:
//! 1. the tracker observes every robot and the object (true pose plus seeded Gaussian noise; the
//!    object's heading with the noise over its bounding radius, as from its outline's corners);
//!    alpha-beta filters give the estimates every model-based stage uses;
//! 2. the [`manipulation::FormationController`] turns the estimated object pose and robot
//!    positions into one reference per robot (approach, push, re-orient at turns, done);
//! 3. each robot's controller turns its reference into a force demand: the scenario's
//!    controller while travelling (the reference walks towards the formation's point at the
//!    cruise speed), and while pushing a proportional law with the robot's kinetic friction fed
//!    forward, so that each pusher's force on the object is the gain times its push depth (the
//!    formation steers the heading by pressing deeper on one side; an integral would wind up
//!    against the face and erase that difference);
//! 4. the actuation at the estimated poses, the robot-robot magnetic forces fed forward, ONE
//!    joint allocation over all robots, currents clamped to their limits;
//! 5. the world: at each substep the exact magnetic wrench of the applied currents on each
//!    robot plus the other robots' dipoles, then [`manipulation::QuasiStaticSolver`] moves
//!    robots, object and obstacles together (overdamped, non-penetrating, Coulomb friction).
//!
//! The run ends at `duration_s` or half a second after the formation is done.

mod files;
mod plot;
mod setup;
mod trace;

pub use files::{read_push_files, write_push_files};
pub use plot::draw_push;
pub use setup::{formation_config, formation_plan, object_shape, passive_body, static_obstacles};
pub use trace::{ObjectRow, ObjectSummary, PushTrace};

use controller::{AlphaBetaFilter, FeedForward, PidConfig, PidController, PidGains, PlantModel};
use magfield::actuation;
use magnav_core::{ControlInput, Controller, Pose2, RobotDemand, Vec2};
use manipulation::metrics::{PushMetrics, in_contact};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, FormationController, Other, Phase, QuasiStaticSolver,
    SolverBody, SolverConfig,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::build::{CoilRig, RobotModel, coil_rig};
use crate::coil_book::{CoilBook, force_gradient};
use crate::scenario::{Scenario, obstacle_polygons, um2};
use crate::sim::{
    Event, LoadColumns, RobotSummary, RunOutput, SimError, Summary, TickClock, TraceRow,
    TrackingError, attach_field_tables, estimator_gains, feed_forward_robot_robot, outcome_label,
    pid_config, refresh_robot_loads, robot_loads,
};
use crate::world_step::{SteppedWorld, checked_step};
use magfield::Wrench;
use manipulation::StepReport;

/// Time the loop keeps running after the formation is done (robots back off), s.
const SETTLE_S: f64 = 0.5;
/// The run ends as a failure when the formation has found no transit path for this long, s:
/// the robots hold still, so nothing would change (and every held tick replans).
const STUCK_S: f64 = 5.0;
/// When the joint demand is beyond the coils, this fraction of the largest reachable common
/// scale is asked for (`CoilBook::with_saturation_margin`): the last 20 % cost 7 times the
/// power on the array's weak coil lines, heat every coil and throw the robots.
const SATURATION_MARGIN: f64 = 0.8;
/// Largest power of one tick's allocation, W (`CoilBook::with_power_budget`): the three
/// pushers at their nominal force crossing a coil line cost ~20 W; above the budget a tick's
/// demands are scaled down together.
const POWER_BUDGET_W: f64 = 30.0;
/// Weight of the allocation's in-plane stiffness penalty, W / (N/m)^2
/// (`CoilBook::with_stiffness_cost`): 0.03 N/m, the 99th percentile of fig9's plain
/// allocations, costs 9 W; at the estimate's ~10 um pose error it makes a 0.3 uN force error.
const STIFFNESS_COST: f64 = 1e4;
/// A pusher has lost contact when it has not touched the object for this long, s: the
/// object's heading loop rocks it by ~10 um at the outer pushers, which parts a pusher from
/// the face for a tick or two without the formation letting go.
const CONTACT_LOSS_S: f64 = 0.1;

struct Robot {
    name: String,
    model: RobotModel,
    transit: PidConfig,
    push: PidConfig,
    controller: PidController,
    pushing: bool,
    estimator: AlphaBetaFilter,
    reference: Vec2,
    last_achieved: Option<Vec2>,
    travelled_m: f64,
    tracking: TrackingError,
}

/// The contact world of one substep with what its magnetic loads need, for the error-controlled
/// step ([`checked_step`]); the solver's reports of the steps it keeps.
#[derive(Clone)]
struct PushWorld<'a> {
    world: ContactWorld,
    rig: &'a CoilRig,
    flowing: &'a [f64],
    models: Vec<&'a RobotModel>,
    solver: &'a QuasiStaticSolver,
    t_s: f64,
    reports: Vec<StepReport>,
    kept: &'a LoadColumns,
}

impl PushWorld<'_> {
    /// Every robot's model and pose (the world's bodies after the object).
    fn robots(&self) -> Vec<(&RobotModel, Pose2)> {
        self.models
            .iter()
            .enumerate()
            .map(|(k, m)| (*m, self.world.bodies[1 + k].state.pose))
            .collect()
    }
}

impl SteppedWorld for PushWorld<'_> {
    fn loads(&self) -> Result<Vec<Wrench>, SimError> {
        robot_loads(
            self.rig,
            self.flowing,
            &self.robots(),
            (self.t_s, self.kept),
        )
    }

    fn refresh_loads(&self, stale: &[bool], loads: &mut [Wrench]) -> Result<(), SimError> {
        refresh_robot_loads(
            self.rig,
            self.flowing,
            &self.robots(),
            stale,
            loads,
            (self.t_s, self.kept),
        )
    }

    fn advance(&mut self, loads: &[Wrench], h_s: f64) -> Result<(), SimError> {
        for (k, w) in loads.iter().enumerate() {
            let b = &mut self.world.bodies[1 + k];
            b.applied_force_n = w.force_world_n.truncate();
            b.applied_torque_n_m = w.torque_world_nm.z;
            b.normal_load_n = self.models[k].dynamics.normal_load_n(w.force_world_n.z);
        }
        let report = self
            .solver
            .step(&mut self.world, h_s)
            .map_err(|e| runtime(self.t_s)(e.to_string()))?;
        self.reports.push(report);
        Ok(())
    }

    fn robot_positions(&self) -> Vec<Vec2> {
        self.world.bodies[1..]
            .iter()
            .map(|b| b.state.pose.p_world)
            .collect()
    }

    fn robot_drag(&self) -> Vec<f64> {
        self.world.bodies[1..]
            .iter()
            .map(|b| b.drag_n_s_per_m)
            .collect()
    }
}

fn runtime(t_s: f64) -> impl Fn(String) -> SimError {
    move |what| SimError::Runtime { t_s, what }
}

/// The pushers' law: force = gain x depth along the error, plus the robot's kinetic friction
/// fed forward (so the force left for the object is the gain times the depth), no integral.
fn push_config(transit: &PidConfig, plant: &PlantModel, force_n: f64, depth_m: f64) -> PidConfig {
    PidConfig {
        gains: PidGains {
            kp_n_per_m: force_n / depth_m,
            ki_n_per_m_s: 0.0,
            kd_n_s_per_m: 0.0,
        },
        // Twice the nominal force: the heading correction presses up to twice as deep.
        max_force_n: 2.0 * force_n + plant.kinetic_friction_n,
        integral_deadband_m: 0.0,
        feed_forward: FeedForward {
            drag_n_s_per_m: 0.0,
            friction_n: plant.kinetic_friction_n,
            friction_min_error_m: 0.0,
            breakaway_n: 0.0,
        },
        ..*transit
    }
}

/// Runs a formation-push scenario (one with an `object`) to its end.
///
/// # Errors
/// [`SimError`] if the scenario cannot be built or a stage fails irrecoverably.
#[allow(clippy::too_many_lines)]
pub fn run_push(scenario: &Scenario, mut progress: impl FnMut(f64)) -> Result<RunOutput, SimError> {
    let wall_start = std::time::Instant::now();
    let spec = scenario
        .object
        .as_ref()
        .ok_or_else(|| SimError::Build("a push needs an object".into()))?;
    let mut rig = coil_rig(&scenario.coil_system).map_err(SimError::Build)?;
    let obstacles = obstacle_polygons(scenario);
    let dt = 1.0 / scenario.rates.control_hz;
    let sigma = um2((scenario.tracker.noise_um, 0.0)).x;
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    let noise = Normal::new(0.0, sigma.max(0.0)).map_err(|e| SimError::Build(e.to_string()))?;

    let plan = formation_plan(scenario, &rig).map_err(SimError::Build)?;
    let route = plan.route().to_vec();
    let config = *plan.config();
    let object_shape = plan.object().clone();
    let mut formation = FormationController::new(plan);
    let solver = QuasiStaticSolver::new(SolverConfig::default())
        .map_err(|e| SimError::Build(e.to_string()))?;

    attach_field_tables(scenario, &mut rig)?;
    let mut robots = Vec::with_capacity(scenario.robots.len());
    let mut bodies = Vec::with_capacity(scenario.robots.len() + 1);
    let start_pose = Pose2::new(um2(spec.start_um), spec.start_heading_deg.to_radians());
    let at = |pose: Pose2| BodyState {
        pose,
        ..BodyState::default()
    };
    for r in &scenario.robots {
        let start = um2(r.start_um);
        let model = crate::build::robot_model_uncalibrated(r.kind).map_err(SimError::Build)?;
        let transit = pid_config(scenario, &rig, &model, start, r.heading_deg, dt, sigma)?;
        let plant = PlantModel::from_dynamics(&model.dynamics);
        let push = push_config(
            &transit,
            &plant,
            spec.formation.push_force_un * 1e-6,
            config.push_depth_m,
        );
        let (c_t, c_r, mu_s, mu_k) = setup::robot_contact_params(&model.dynamics);
        let size = model.size_m;
        let shape =
            ConvexShape::rectangle(size.x, size.y).map_err(|e| SimError::Build(e.to_string()))?;
        bodies.push(SolverBody::robot(
            shape,
            at(Pose2::new(start, r.heading_deg.to_radians())),
            c_t,
            c_r,
            model.dynamics.buoyant_weight_n(),
            mu_s,
            mu_k,
        ));
        robots.push(Robot {
            name: r.name.clone(),
            estimator: AlphaBetaFilter::new(estimator_gains(&transit, sigma, dt)?),
            controller: PidController::new(transit).map_err(|e| SimError::Build(e.to_string()))?,
            transit,
            push,
            pushing: false,
            model,
            reference: start,
            last_achieved: None,
            travelled_m: 0.0,
            tracking: TrackingError::default(),
        });
    }
    let n = robots.len();
    // Body 0 is the object, body 1 + k robot k.
    let fluid = robots
        .first()
        .map(|r| r.model.dynamics.config().fluid)
        .unwrap_or(controller::Fluid::WATER);
    let object = passive_body(spec, &fluid).map_err(SimError::Build)?;
    bodies.insert(0, SolverBody::passive(&object, at(start_pose)));
    let mut world = ContactWorld {
        bodies,
        obstacles: static_obstacles(scenario).map_err(SimError::Build)?,
    };
    let n_obs = world.obstacles.len();
    let gains = robots
        .first()
        .map(|r| estimator_gains(&r.transit, sigma, dt))
        .transpose()?
        .ok_or_else(|| SimError::Build("a push needs robots".into()))?;
    let mut object_estimator = AlphaBetaFilter::new(gains);
    let mut heading_estimator = AlphaBetaFilter::new(gains);
    let heading_sigma = sigma / object_shape.bounding_radius_m();

    let (mut trace, mut events) = (Vec::new(), Vec::new());
    let mut push_trace = PushTrace {
        outline: object_shape.vertices_m().to_vec(),
        route: route.clone(),
        ..PushTrace::default()
    };
    let mut metrics = PushMetrics::default();
    let mut clock = TickClock::default();
    let mut coils = CoilBook::new(scenario.allocator, &rig, dt, scenario.rates.substeps)?
        .with_saturation_margin(SATURATION_MARGIN)
        .with_power_budget(POWER_BUDGET_W)
        .with_stiffness_cost(STIFFNESS_COST);
    let mut was_regaining = vec![false; n];
    let mut robot_obstacle = vec![false; n * n_obs];
    let mut robot_robot = vec![false; n * n];
    let mut object_obstacle = vec![false; n_obs];
    let (mut n_robot_obstacle, mut n_robot_robot, mut n_object_obstacle) = (0usize, 0usize, 0usize);
    let mut max_penetration = 0.0f64;
    let mut apart_ticks = vec![u32::MAX; n];
    let loss_ticks = (CONTACT_LOSS_S / dt).round().max(1.0) as u32;
    let mut done_at: Option<f64> = None;
    let mut last_phase: Option<(Phase, usize)> = None;
    let mut failing_since: Option<f64> = None;
    let cruise = scenario.reference.speed_um_s * 1e-6;
    let ticks = (scenario.duration_s / dt).round() as u64;
    let mut ticks_run = 0u64;
    let mut refinements = 0u64;
    let kept = LoadColumns::new(robots.len());
    let setup_s = wall_start.elapsed().as_secs_f64();

    for tick in 0..ticks {
        clock.begin();
        let t = tick as f64 * dt;
        if tick % 100 == 0 {
            progress(tick as f64 / ticks as f64);
        }
        if done_at.is_some_and(|d| t >= d + SETTLE_S) {
            break;
        }
        ticks_run += 1;
        // 1. Observe.
        let measured: Vec<Vec2> = (0..n)
            .map(|k| {
                world.bodies[1 + k].state.pose.p_world
                    + Vec2::new(noise.sample(&mut rng), noise.sample(&mut rng))
            })
            .collect();
        let estimated: Vec<Vec2> = robots
            .iter_mut()
            .zip(&measured)
            .map(|(r, z)| r.estimator.update(*z, dt).0)
            .collect();
        let true_object = world.bodies[0].state.pose;
        let object_z =
            true_object.p_world + Vec2::new(noise.sample(&mut rng), noise.sample(&mut rng));
        let heading_z =
            true_object.heading_rad + heading_sigma / sigma.max(1e-12) * noise.sample(&mut rng);
        let object_hat = Pose2::new(
            object_estimator.update(object_z, dt).0,
            heading_estimator.update(Vec2::new(heading_z, 0.0), dt).0.x,
        );

        // 2. The formation.
        let update = match formation.update(&object_hat, &estimated) {
            Ok(u) => {
                failing_since = None;
                u
            }
            Err(e) => {
                let since = *failing_since.get_or_insert(t);
                if since == t {
                    events.push(Event {
                        t_s: t,
                        kind: "formation_hold".into(),
                        robot: -1,
                        detail: e.to_string(),
                    });
                }
                if t - since >= STUCK_S {
                    events.push(Event {
                        t_s: t,
                        kind: "formation_stuck".into(),
                        robot: -1,
                        detail: format!("no transit path for {STUCK_S} s: the run ends here"),
                    });
                    break;
                }
                manipulation::FormationUpdate {
                    phase: formation.phase(),
                    segment: formation.segment(),
                    references: robots.iter().map(|r| r.reference).collect(),
                    slots: robots.iter().map(|r| r.reference).collect(),
                    heading_error_rad: 0.0,
                    regaining: vec![false; n],
                }
            }
        };
        if last_phase != Some((update.phase, update.segment)) {
            events.push(Event {
                t_s: t,
                kind: "phase".into(),
                robot: -1,
                detail: format!("{:?}, segment {}", update.phase, update.segment),
            });
            if update.phase == Phase::Push {
                push_trace
                    .slots
                    .push((update.segment, update.slots.clone()));
            }
            last_phase = Some((update.phase, update.segment));
        }
        for (k, (now, was)) in update
            .regaining
            .iter()
            .zip(was_regaining.iter_mut())
            .enumerate()
        {
            if *now && !*was {
                events.push(Event {
                    t_s: t,
                    kind: "pusher_regain".into(),
                    robot: k as i64,
                    detail: format!("{} lost the face: back round to its slot", robots[k].name),
                });
            }
            *was = *now;
        }
        if update.phase == Phase::Done && done_at.is_none() {
            done_at = Some(t);
        }

        // 3. Control; 4. actuation at the estimated pose.
        let pushing = update.phase == Phase::Push;
        let mut demands = Vec::with_capacity(n);
        let mut forces = Vec::with_capacity(n);
        let mut gradients = Vec::with_capacity(n);
        for (k, r) in robots.iter_mut().enumerate() {
            if pushing != r.pushing {
                // A fresh law per mode: the transit integral must not press on the face.
                let c = if pushing { r.push } else { r.transit };
                r.controller = PidController::new(c).map_err(|e| SimError::Build(e.to_string()))?;
                r.pushing = pushing;
                r.last_achieved = None;
            }
            // The reference walks towards the formation's point at the cruise speed (the
            // path follower's carrot would otherwise ask for a whole lookahead at once).
            let target = update.references[k];
            let step = target - r.reference;
            let max_step = cruise * dt;
            let moved = if step.length() > max_step {
                step * (max_step / step.length())
            } else {
                step
            };
            r.reference += moved;
            let input = ControlInput {
                t_s: t,
                measured_p_world: measured[k],
                reference_p_world: r.reference,
                reference_v_world: if pushing { Vec2::ZERO } else { moved / dt },
                achieved_force_world: r.last_achieved,
            };
            let f = r
                .controller
                .command(&input)
                .map_err(|e| runtime(t)(e.to_string()))?
                .force_world;
            let heading = world.bodies[1 + k].state.pose.heading_rad;
            let pose = r.model.magnet_pose(estimated[k], heading);
            let act = actuation(&rig.coils, &r.model.magnet, &pose)
                .map_err(|e| runtime(t)(e.to_string()))?;
            gradients
                .push(force_gradient(&rig, &r.model, estimated[k], heading).map_err(runtime(t))?);
            demands.push(RobotDemand {
                actuation: act,
                targets: r.model.targets(f, heading),
            });
            forces.push(f);
        }
        let believed: Vec<(&RobotModel, Pose2)> = robots
            .iter()
            .enumerate()
            .map(|(k, r)| {
                (
                    &r.model,
                    Pose2::new(estimated[k], world.bodies[1 + k].state.pose.heading_rad),
                )
            })
            .collect();
        let unfed: Vec<Vec<f64>> = demands
            .iter()
            .map(|d| d.targets.iter().map(|(_, v)| *v).collect())
            .collect();
        feed_forward_robot_robot(&mut demands, &believed);
        // The fed-forward part of each target: the margin and the budget scale the rest only.
        let keep: Vec<Vec<f64>> = demands
            .iter()
            .zip(&unfed)
            .map(|(d, before)| {
                d.targets
                    .iter()
                    .zip(before)
                    .map(|((_, after), b)| b - after)
                    .collect()
            })
            .collect();

        // 5. One allocation for every robot, clamped to the limits.
        let h = dt / f64::from(scenario.rates.substeps);
        let (allocation, achieved) =
            coils.allocate_stiff(&demands, &keep, &gradients, t, dt, h, &mut events)?;
        clock.control_done();
        for (r, f) in robots.iter_mut().zip(achieved) {
            r.last_achieved = f.or(r.last_achieved);
        }

        // 6. The world: magnetic loads, then the contact solver, per substep.
        let substeps = scenario.rates.substeps;
        let mut true_force = vec![Vec2::ZERO; n];
        let mut touching_object = vec![false; n];
        let mut ro_now = vec![false; n * n_obs];
        let mut rr_now = vec![false; n * n];
        let mut oo_now = vec![false; n_obs];
        let before: Vec<Vec2> = (0..n)
            .map(|k| world.bodies[1 + k].state.pose.p_world)
            .collect();
        for s in 0..substeps {
            let flowing = coils.substep(t, s, h)?;
            let mut stepped = PushWorld {
                world: world.clone(),
                rig: &rig,
                flowing,
                models: robots.iter().map(|r| &r.model).collect(),
                solver: &solver,
                t_s: t,
                reports: Vec::new(),
                kept: &kept,
            };
            let loads = stepped.loads()?;
            if s == 0 {
                for (f, w) in true_force.iter_mut().zip(&loads) {
                    *f = w.force_world_n.truncate();
                }
            }
            refinements += u64::from(checked_step(&mut stepped, &loads, h)?);
            world = stepped.world;
            for report in &stepped.reports {
                max_penetration = max_penetration.max(report.max_penetration_m);
                for (k, c) in touching_object.iter_mut().enumerate() {
                    *c |= in_contact(report, 1 + k, 0);
                }
                for f in report
                    .pair_forces
                    .iter()
                    .filter(|f| f.force_on_body_n.length() > 0.0)
                {
                    match (f.body, f.other) {
                        (0, Other::Obstacle(o)) => oo_now[o] = true,
                        (b, Other::Obstacle(o)) if b >= 1 => ro_now[(b - 1) * n_obs + o] = true,
                        (a, Other::Body(b)) if a >= 1 && b >= 1 => {
                            let (i, j) = (a.min(b) - 1, a.max(b) - 1);
                            rr_now[i * n + j] = true;
                        }
                        _ => {}
                    }
                }
            }
        }
        coils.end_tick(t, &mut events);
        // Contacts begun this tick.
        let mut begun = |now: &[bool], was: &mut [bool], what: &dyn Fn(usize) -> (i64, String)| {
            let mut count = 0;
            for (idx, (nw, w)) in now.iter().zip(was.iter_mut()).enumerate() {
                if *nw && !*w {
                    count += 1;
                    let (robot, detail) = what(idx);
                    events.push(Event {
                        t_s: t + dt,
                        kind: "collision".into(),
                        robot,
                        detail,
                    });
                }
                *w = *nw;
            }
            count
        };
        let names: Vec<&str> = robots.iter().map(|r| r.name.as_str()).collect();
        n_robot_obstacle += begun(&ro_now, &mut robot_obstacle, &|i| {
            (
                (i / n_obs.max(1)) as i64,
                format!(
                    "{} touches obstacle {}",
                    names[i / n_obs.max(1)],
                    i % n_obs.max(1) + 1
                ),
            )
        });
        n_robot_robot += begun(&rr_now, &mut robot_robot, &|i| {
            (
                (i / n) as i64,
                format!("{} touches robot {}", names[i / n], names[i % n]),
            )
        });
        n_object_obstacle += begun(&oo_now, &mut object_obstacle, &|i| {
            (-1, format!("the object touches obstacle {}", i + 1))
        });

        // Metrics and traces.
        let positions: Vec<Vec2> = (0..n)
            .map(|k| world.bodies[1 + k].state.pose.p_world)
            .collect();
        let object_now = world.bodies[0].state.pose;
        let held: Vec<bool> = touching_object
            .iter()
            .zip(apart_ticks.iter_mut())
            .map(|(touch, apart)| {
                *apart = if *touch { 0 } else { apart.saturating_add(1) };
                *apart < loss_ticks
            })
            .collect();
        metrics.record(&update, object_now.p_world, &positions, &held);
        let label = outcome_label(allocation.outcome);
        for (k, r) in robots.iter_mut().enumerate() {
            let p = positions[k];
            r.travelled_m += (p - before[k]).length();
            if pushing && touching_object[k] {
                let e = (p - update.slots[k]).length();
                r.tracking.record(e);
            }
            trace.push(TraceRow {
                t_s: t + dt,
                id: k,
                x_m: p.x,
                y_m: p.y,
                heading_rad: world.bodies[1 + k].state.pose.heading_rad,
                meas_x_m: measured[k].x,
                meas_y_m: measured[k].y,
                wp_x_m: r.reference.x,
                wp_y_m: r.reference.y,
                fx_demand_n: forces[k].x,
                fy_demand_n: forces[k].y,
                fx_true_n: true_force[k].x,
                fy_true_n: true_force[k].y,
                outcome: label.clone(),
            });
        }
        push_trace.rows.push(ObjectRow {
            t_s: t + dt,
            x_m: object_now.p_world.x,
            y_m: object_now.p_world.y,
            heading_rad: object_now.heading_rad,
        });
        clock.tick_done();
    }
    progress(1.0);

    let final_pose = world.bodies[0].state.pose;
    let goal = um2(spec.goal_um);
    let goal_heading = spec
        .goal_heading_deg
        .unwrap_or(spec.start_heading_deg)
        .to_radians();
    let final_error_m = (final_pose.p_world - goal).length();
    let heading_error = (final_pose.heading_rad - goal_heading + std::f64::consts::PI)
        .rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    let object_success = final_error_m <= spec.tolerance.position_um * 1e-6
        && heading_error.abs() <= spec.tolerance.heading_deg.to_radians();
    let route_length_m = route.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let object_summary = ObjectSummary {
        success: object_success,
        final_error_m,
        final_heading_error_rad: heading_error,
        path_rmse_m: metrics.path_rmse_m(&route),
        completion_time_s: done_at,
        max_formation_error_m: metrics.max_formation_error_m,
        contact_loss_events: metrics.contact_loss_events,
        robot_obstacle_collisions: n_robot_obstacle,
        robot_robot_collisions: n_robot_robot,
        object_obstacle_contacts: n_object_obstacle,
        route_turns: route.len().saturating_sub(2),
        route_length_m,
        phase_time_s: metrics.phase_ticks.map(|k| f64::from(k) * dt),
        max_penetration_m: max_penetration,
    };
    let robot_summaries: Vec<RobotSummary> = robots
        .iter()
        .map(|r| r.tracking.summary(&r.name, done_at, r.travelled_m))
        .collect();
    let [tick_us_p50, tick_us_p99, control_us_p50, control_us_p99] = clock.percentiles();
    // `done_at` is the start of the tick in which the object arrived: through its end.
    let tick_us_p99_en_route = clock.tick_p99_until(done_at.map(|t| t + dt), dt);
    let (control_us_max, control_overruns) = clock.overruns(dt);
    let summary = Summary {
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        success: object_success && n_robot_obstacle == 0 && coils.clamps == 0,
        robots: robot_summaries,
        collisions: n_robot_obstacle + n_robot_robot,
        max_current_a: coils.max_current_a,
        current_limit_violations: coils.clamps,
        energy_j: coils.energy_j,
        saturated_fraction: if ticks_run > 0 {
            coils.not_exact as f64 / ticks_run as f64
        } else {
            0.0
        },
        planner_ms_p50: 0.0,
        planner_ms_p99: 0.0,
        tick_us_p50,
        tick_us_p99,
        tick_us_p99_en_route,
        control_us_p50,
        control_us_p99,
        control_us_max,
        control_overruns,
        sim_time_s: ticks_run as f64 * dt,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        setup_s,
        world_refinements: refinements,
        object: Some(object_summary),
    };
    Ok(RunOutput {
        summary,
        trace,
        currents: coils.log,
        events,
        first_plans: push_trace
            .slots
            .first()
            .map(|(_, s)| s.iter().map(|p| vec![*p]).collect())
            .unwrap_or_else(|| vec![Vec::new(); n]),
        rig,
        obstacles,
        push: Some(push_trace),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use controller::{AntiWindup, MeasurementFilter};

    #[test]
    fn a_pusher_presses_with_the_gain_times_its_depth_plus_its_friction() {
        let plant = PlantModel {
            inertial_mass_kg: 1e-7,
            drag_n_s_per_m: 9e-5,
            kinetic_friction_n: 0.2e-6,
            static_friction_n: 0.4e-6,
        };
        let transit = PidConfig {
            anti_windup: AntiWindup::Clamping,
            filter: MeasurementFilter::None,
            ..PidConfig::seed_pi(1e-3, 1e-2, 0.01)
        };
        let cfg = push_config(&transit, &plant, 0.6e-6, 100e-6);
        for (depth, expect) in [(100e-6, 0.8e-6), (50e-6, 0.5e-6), (200e-6, 1.4e-6)] {
            let mut c = PidController::new(cfg).unwrap();
            // Held against the face, the force does not creep: no integral.
            for tick in 0..50 {
                let input = ControlInput {
                    t_s: f64::from(tick) * 0.01,
                    measured_p_world: Vec2::ZERO,
                    reference_p_world: Vec2::new(depth, 0.0),
                    reference_v_world: Vec2::ZERO,
                    achieved_force_world: None,
                };
                let f = c.command(&input).unwrap().force_world;
                assert!((f.x - expect).abs() < 1e-12, "depth {depth}: {f:?}");
                assert_eq!(f.y, 0.0);
            }
        }
    }
}
