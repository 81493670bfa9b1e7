//! The closed loop: tracker, planner, controller, actuation, one joint allocation, limits, world.
//!
//! One tick at the control rate (seed: 100 Hz):
//! 1. the tracker observes every robot (true pose plus seeded Gaussian noise);
//! 2. at the planner rate each robot's D* Lite learns which cells the other robots and the
//!    moving obstacles now cover, and replans from the robot's measured cell;
//! 3. each controller turns the distance to its next waypoint into a force demand;
//! 4. `magfield` gives each robot's force (and field) per ampere of every coil at its measured
//!    pose, and the known robot-robot magnetic forces are subtracted from the demands;
//! 5. ONE allocation over all robots gives the coil currents, clamped to their limits;
//! 6. the world integrates with substeps, from the exact fields of the applied currents on each
//!    magnet (volume-integrated), robot-robot magnetics, drag and friction; overlaps between
//!    robots, or with obstacles, are collision events.
//!
//! The controller only sees tracker output; the world only uses the currents actually applied.

use std::collections::BTreeSet;
use std::sync::{Mutex, OnceLock};

use controller::{
    AlphaBeta, AlphaBetaFilter, AppliedLoads, MeasurementFilter, PidConfig, PidController,
    PlantModel, suggest_config,
};
use magfield::{CoilSet, Wrench, WrenchColumns, actuation_into, actuation_rows_into};
use magnav_core::{
    Actuation, AllocationOutcome, AllocationRequest, Cell, CellChange, ControlInput, Controller,
    CurrentAllocator, Planner, Pose2, RobotDemand, RobotState, RowKind, Vec2, Vec3,
};
use planner_dstar::{DStarLite, Footprint, Obstacle, OccupancyGrid, inflate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::build::{CoilRig, RobotModel, coil_rig};
use crate::coil_book::CoilBook;
use crate::geometry::{Polygon, Rect};
use crate::joint::{JointPlan, PlanReport};
use crate::scenario::{
    AllocatorSpec, ControllerSpec, Coordination, Scenario, obstacle_polygons, um2,
};
use crate::world_step::{IndependentBodies, SteppedWorld, checked_step_each};

/// Why a run could not start or continue.
#[derive(Debug, Error)]
pub enum SimError {
    /// The scenario fails `validate` (a scenario made in code, not loaded from a file, is
    /// checked here): every error, `; `-separated.
    #[error("invalid scenario: {0}")]
    Invalid(String),
    /// The scenario describes something that cannot be built.
    #[error("cannot build the scenario: {0}")]
    Build(String),
    /// A stage failed in a way the loop cannot recover from.
    #[error("at t = {t_s:.3} s: {what}")]
    Runtime {
        /// Simulated time, s.
        t_s: f64,
        /// What failed.
        what: String,
    },
}

/// One row of `trace.csv`: one robot at one tick.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time, s.
    pub t_s: f64,
    /// Robot index.
    pub id: usize,
    /// True position, m.
    pub x_m: f64,
    /// True position, m.
    pub y_m: f64,
    /// True heading, rad.
    pub heading_rad: f64,
    /// Measured position, m.
    pub meas_x_m: f64,
    /// Measured position, m.
    pub meas_y_m: f64,
    /// Waypoint tracked, m.
    pub wp_x_m: f64,
    /// Waypoint tracked, m.
    pub wp_y_m: f64,
    /// Force demanded, N.
    pub fx_demand_n: f64,
    /// Force demanded, N.
    pub fy_demand_n: f64,
    /// Force achieved by the applied currents (true world), N.
    pub fx_true_n: f64,
    /// Force achieved by the applied currents (true world), N.
    pub fy_true_n: f64,
    /// Allocation outcome of this tick.
    pub outcome: String,
}

/// One row of `events.csv`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Event {
    /// Time, s.
    pub t_s: f64,
    /// `replan`, `no_path`, `collision`, `saturation`, `goal`, `limit_clamp`.
    pub kind: String,
    /// Robot index, or -1 for the whole system.
    pub robot: i64,
    /// Details.
    pub detail: String,
}

/// Per-robot results in `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RobotSummary {
    /// Robot name.
    pub name: String,
    /// True when the last goal was reached.
    pub reached_goal: bool,
    /// Time the last goal was first reached, s.
    pub time_to_goal_s: Option<f64>,
    /// RMS distance of the true position from the planned path while moving, m.
    pub rms_tracking_error_m: f64,
    /// Largest such distance, m.
    pub max_tracking_error_m: f64,
    /// Length of the path actually travelled, m.
    pub path_length_m: f64,
}

/// A robot's tracking error accumulated over a run (its distance from the planned path).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TrackingError {
    sq_sum: f64,
    count: usize,
    max: f64,
}

impl TrackingError {
    /// One sample, m.
    pub(crate) fn record(&mut self, e: f64) {
        self.sq_sum += e * e;
        self.count += 1;
        self.max = self.max.max(e);
    }

    /// The robot's summary with these errors.
    pub(crate) fn summary(
        &self,
        name: &str,
        reached_at: Option<f64>,
        path_length_m: f64,
    ) -> RobotSummary {
        RobotSummary {
            name: name.to_string(),
            reached_goal: reached_at.is_some(),
            time_to_goal_s: reached_at,
            rms_tracking_error_m: if self.count > 0 {
                (self.sq_sum / self.count as f64).sqrt()
            } else {
                0.0
            },
            max_tracking_error_m: self.max,
            path_length_m,
        }
    }
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed used.
    pub seed: u64,
    /// Every robot reached its last goal, with no collision and no limit violation.
    pub success: bool,
    /// Per robot.
    pub robots: Vec<RobotSummary>,
    /// Collision events (robot-robot and robot-obstacle contacts begun).
    pub collisions: usize,
    /// Largest applied current magnitude, A.
    pub max_current_a: f64,
    /// Ticks on which an allocated current had to be clamped to its limit (should be 0).
    pub current_limit_violations: usize,
    /// Integral of sum R I^2, J.
    pub energy_j: f64,
    /// Fraction of ticks whose allocation was not exact.
    pub saturated_fraction: f64,
    /// Planner time per replanning round, median, ms.
    pub planner_ms_p50: f64,
    /// Planner time per replanning round, 99th percentile, ms.
    pub planner_ms_p99: f64,
    /// Wall time per tick (control and the simulated world), median, us.
    pub tick_us_p50: f64,
    /// Wall time per tick (control and the simulated world), 99th percentile, us.
    pub tick_us_p99: f64,
    /// [`Summary::tick_us_p99`] over the ticks up to the last robot's arrival (the object's,
    /// in a formation push; every tick when it never comes), us. The ticks after it hold the
    /// robots at their goals, cost less, and on a long run dilute the whole run's percentile:
    /// the 100-robot swarm's last robot arrives at 175 s of 300.
    #[serde(default)]
    pub tick_us_p99_en_route: f64,
    /// Wall time of the control side of a tick, median, us: observation, estimation, planning,
    /// control, actuation and allocation up to the command sent, what a real loop must fit in
    /// its period (the world's substeps are the simulation's own cost).
    #[serde(default)]
    pub control_us_p50: f64,
    /// Wall time of the control side of a tick, 99th percentile, us.
    #[serde(default)]
    pub control_us_p99: f64,
    /// Wall time of the slowest tick's control side, us.
    #[serde(default)]
    pub control_us_max: f64,
    /// Ticks whose control side took longer than the control period: the deadlines a real
    /// loop on this machine would have missed.
    #[serde(default)]
    pub control_overruns: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s (setup included).
    pub wall_time_s: f64,
    /// Wall-clock time of the setup before the first tick, s: coil rig, field and column
    /// tables, robot models, gains, plans.
    #[serde(default)]
    pub setup_s: f64,
    /// Extra world steps taken because a frozen load would have moved a robot too far from its
    /// true trajectory: accepted steps beyond one per substep plus rejected tries, summed over
    /// the robots where each robot steps on its own (`world_step::checked_step_each`; the
    /// formation push steps all bodies together, `world_step::checked_step`).
    #[serde(default)]
    pub world_refinements: u64,
    /// The pushed object's metrics (formation-push scenarios only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<crate::push::ObjectSummary>,
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The summary.
    pub summary: Summary,
    /// One row per robot per tick.
    pub trace: Vec<TraceRow>,
    /// `(t, currents)` per tick.
    pub currents: Vec<(f64, Vec<f64>)>,
    /// Events in time order.
    pub events: Vec<Event>,
    /// Planned waypoints of each robot's first plan, m.
    pub first_plans: Vec<Vec<Vec2>>,
    /// The coils (for figures).
    pub rig: CoilRig,
    /// Static obstacles, m.
    pub obstacles: Vec<Polygon>,
    /// The pushed object's trace and plan (formation-push scenarios only).
    pub push: Option<crate::push::PushTrace>,
}

/// The robots' true states during one substep, with what their magnetic loads need, for the
/// error-controlled steps ([`checked_step_each`]).
#[derive(Clone)]
struct RobotsWorld<'a> {
    truths: Vec<RobotState>,
    models: Vec<&'a RobotModel>,
    rig: &'a CoilRig,
    flowing: &'a [f64],
    t_s: f64,
    kept: &'a LoadColumns,
}

impl RobotsWorld<'_> {
    /// Every robot's model and true pose.
    fn bodies(&self) -> Vec<(&RobotModel, Pose2)> {
        self.models
            .iter()
            .zip(&self.truths)
            .map(|(m, s)| (*m, s.pose))
            .collect()
    }
}

impl SteppedWorld for RobotsWorld<'_> {
    fn loads(&self) -> Result<Vec<Wrench>, SimError> {
        robot_loads(
            self.rig,
            self.flowing,
            &self.bodies(),
            (self.t_s, self.kept),
        )
    }

    fn refresh_loads(&self, stale: &[bool], loads: &mut [Wrench]) -> Result<(), SimError> {
        refresh_robot_loads(
            self.rig,
            self.flowing,
            &self.bodies(),
            stale,
            loads,
            (self.t_s, self.kept),
        )
    }

    fn advance(&mut self, loads: &[Wrench], h_s: f64) -> Result<(), SimError> {
        self.advance_each(loads, &vec![h_s; loads.len()])
    }

    fn robot_positions(&self) -> Vec<Vec2> {
        self.truths.iter().map(|s| s.pose.p_world).collect()
    }

    fn robot_drag(&self) -> Vec<f64> {
        self.models
            .iter()
            .map(|m| m.dynamics.drag().stokes_n_s_per_m())
            .collect()
    }
}

/// Robots in liquid move independently given their loads: contacts are events here, never
/// forces, so each robot takes its own steps ([`checked_step_each`]).
impl IndependentBodies for RobotsWorld<'_> {
    fn advance_each(&mut self, loads: &[Wrench], h_s: &[f64]) -> Result<(), SimError> {
        for (((truth, model), w), &h) in
            self.truths.iter_mut().zip(&self.models).zip(loads).zip(h_s)
        {
            if h == 0.0 {
                continue;
            }
            let l = AppliedLoads {
                force_world: w.force_world_n,
                torque_z: w.torque_world_nm.z,
            };
            *truth = model
                .dynamics
                .step(truth, &l, h, 1)
                .map_err(|e| SimError::Runtime {
                    t_s: self.t_s,
                    what: e.to_string(),
                })?;
        }
        Ok(())
    }

    fn restore(&mut self, from: &Self, which: &[bool]) {
        for ((truth, old), w) in self.truths.iter_mut().zip(&from.truths).zip(which) {
            if *w {
                *truth = *old;
            }
        }
    }
}

struct Agent {
    name: String,
    model: RobotModel,
    truth: RobotState,
    planner: DStarLite,
    /// Expansions D* Lite may spend on one repair: its first, fresh search's (set after it).
    planner_budget: Option<u64>,
    controller: PidController,
    goals: Vec<Vec2>,
    goal_index: usize,
    reference: Vec2,
    path_world: Vec<Vec2>,
    /// The joint plan's path as it last came (`path_world` is it continued from the reference).
    plan_path: Vec<Vec2>,
    dynamic_blocked: BTreeSet<Cell>,
    reached_at: Option<f64>,
    planner_ok: bool,
    planner_ok_before: bool,
    s_ref: f64,
    estimator: AlphaBetaFilter,
    last_achieved: Option<Vec2>,
    tracking: TrackingError,
    travelled_m: f64,
    in_collision: Vec<bool>,
}

/// From this many stacked rows on (eleven robots), a joint allocation is a swarm's
/// ([`allocate_swarm`]).
pub const SWARM_ROWS: usize = 32;

/// One allocation for every robot, in which a robot the coils cannot serve (off the array, say)
/// does not spoil the others: when the joint problem is not exact, the robots that cannot be
/// served alone are dropped (their targets freed) and the rest are allocated again. Returns the
/// allocation and the robots dropped.
///
/// # Errors
/// As [`CurrentAllocator::allocate`].
pub fn allocate_joint(
    allocator: &mut dyn CurrentAllocator,
    request: &AllocationRequest<'_>,
) -> Result<(magnav_core::Allocation, Vec<usize>), magnav_core::AllocError> {
    let answer = match allocate_dropping(allocator, request)? {
        Some(answer)
            if matches!(
                answer.0.outcome,
                AllocationOutcome::Exact | AllocationOutcome::Scaled { .. }
            ) =>
        {
            return Ok(answer);
        }
        other => other,
    };
    // Robots competing for the same coils can make the joint problem infeasible although each
    // is servable alone. A least-squares answer then bends every robot's force (tens of uN of
    // residual on a 16-robot swarm); scaling every demand by one factor keeps their directions.
    let scaled = current_opt::DirectionPreserving::new()
        .with_tolerance(JOINT_SCALE_TOLERANCE)
        .unwrap_or_default()
        .allocate(request)?;
    if let AllocationOutcome::Scaled { alpha } = scaled.outcome
        && alpha > 0.0
    {
        return Ok((scaled, Vec::new()));
    }
    or_fallback(allocator, request, answer)
}

/// `answer`, or where [`allocate_dropping`] left it to be computed, `allocator`'s own answer
/// to the whole `request` (its fallback: least squares, say), nobody dropped.
fn or_fallback(
    allocator: &mut dyn CurrentAllocator,
    request: &AllocationRequest<'_>,
    answer: Option<(magnav_core::Allocation, Vec<usize>)>,
) -> Result<(magnav_core::Allocation, Vec<usize>), magnav_core::AllocError> {
    match answer {
        Some(answer) => Ok(answer),
        None => Ok((allocator.allocate(request)?, Vec::new())),
    }
}

/// The joint allocation of a swarm ([`SWARM_ROWS`] rows or more): `swarm` (kept from tick to
/// tick, so its exact solve starts warm like the scenario's allocator) first, then
/// `allocator`'s fallback only when not even zero force is reachable (slew bounds).
///
/// A reachable demand gets the same min-power optimum as [`allocate_joint`]. An unreachable one
/// gets one scale per robot ([`current_opt::RobotScales`]): every robot keeps its direction, and
/// the robots whose coils are saturated by their neighbours slow down while the rest of the
/// swarm goes on. [`allocate_joint`]'s common scale made the robot with the least reach set
/// the pace of all 100 (scales of 0.05 to 0.5 for whole seconds of the 100-robot scenario), at
/// a search of many exact solves; here one exact solve of the shortfall problem answers, and a
/// robot its coils cannot serve alone needs no special case (it simply gets a small scale).
///
/// # Errors
/// As [`CurrentAllocator::allocate`].
pub fn allocate_swarm(
    swarm: &mut current_opt::RobotScales,
    allocator: &mut dyn CurrentAllocator,
    request: &AllocationRequest<'_>,
) -> Result<(magnav_core::Allocation, Vec<usize>), magnav_core::AllocError> {
    let allocation = swarm.allocate(request)?;
    match allocation.outcome {
        AllocationOutcome::Exact | AllocationOutcome::Scaled { .. } => Ok((allocation, Vec::new())),
        _ => {
            let answer = allocate_dropping(allocator, request)?;
            or_fallback(allocator, request, answer)
        }
    }
}

/// Zeroes the force rows of the coils whose force per ampere on this robot is within the
/// actuation's own error of zero: at most `tol` (the magnet's tolerance) times the largest
/// column force, the bound [`magfield::actuation`] guarantees for every column.
///
/// Why: a coil's force falls like the fourth power of the distance. The nine-row map's cutoff
/// models far columns by the point dipole instead of zeroing them (their field and torque are
/// larger), so its force rows are nonzero over three quarters of a 32 x 32 array; the force
/// rows' own cutoff ([`magfield::actuation_rows_into`]) reaches 376 coils of a robot over the
/// middle, where its bound is rigorous but not tight. Below the map's own error they carry no
/// information, and without them each robot's rows reach a hundred or so coils: the allocator
/// multiplies by coil ([`current_opt`]'s sparse products) and its Newton matrix costs the
/// nonzeros. The allocation's model of the force is then off by at most `tol` times the
/// largest column times the current in the pruned coils, of the order of the map's own bound;
/// the world, which uses the full wrench, and the feedback see the rest.
pub(crate) fn prune_faint_forces(a: &mut Actuation, tol: f64) {
    let rows: Vec<usize> = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ]
        .into_iter()
        .filter_map(|k| a.row_index(k))
        .collect();
    let n = a.n_coils();
    // `force_per_ampere` per coil, from the rows read once (it looks each row up per coil).
    let zero = vec![0.0; n];
    let component = |k| a.row_of(k).unwrap_or(&zero);
    let (fx, fy, fz) = (
        component(RowKind::ForceX),
        component(RowKind::ForceY),
        component(RowKind::ForceZ),
    );
    // Squared lengths, compared with the squared floor: one square root a map, not one a coil.
    let norms2: Vec<f64> = (0..n)
        .map(|c| fx[c] * fx[c] + fy[c] * fy[c] + fz[c] * fz[c])
        .collect();
    let floor = tol * norms2.iter().copied().fold(0.0, f64::max).sqrt();
    let floor2 = floor * floor;
    for r in rows {
        for (v, norm2) in a.row_mut(r).iter_mut().zip(&norms2) {
            if *norm2 <= floor2 {
                *v = 0.0;
            }
        }
    }
}

/// The relative residual at which a swarm's allocations stop
/// ([`current_opt::RobotScales::with_residual_tolerance`]): below a hundred-thousandth of the
/// error the loop's actuation columns are computed to ([`crate::build::CONTROL_TOLERANCE`],
/// 3e-4 of the largest), below which `prune_faint_forces` drops a coil's force. The kernel's
/// own 1e-12 and its polish to rounding cost the 100-robot run's allocations a quarter of their time at the
/// median tick (a twentieth at the crowded ticks' 99th percentile) for digits the model does
/// not have (docs/allocation.md, "Residual tolerance").
pub const SWARM_RESIDUAL_TOLERANCE: f64 = 1e-9;

/// Newton steps a swarm's allocation gives the demand as asked
/// ([`current_opt::RobotScales::with_attempt_steps`]) before it scales it. On the 100-robot run
/// 99.9 % of the attempts that met the demand took at most 12; the ones that failed after more
/// took 5-26 ms, and the control side missed its 10 ms period on those ticks
/// (docs/allocation.md, "A budget for the attempt").
pub const SWARM_ATTEMPT_STEPS: std::num::NonZeroUsize = match std::num::NonZeroUsize::new(12) {
    Some(n) => n,
    None => std::num::NonZeroUsize::MIN,
};

/// The allocator of [`allocate_swarm`], stopping at [`SWARM_RESIDUAL_TOLERANCE`], its attempt
/// as asked within [`SWARM_ATTEMPT_STEPS`], its shortfall solve's Newton matrix from every
/// entry: on the 100-robot run's own requests that took the slowest allocation from 24.6 to
/// 16.4 ms and cut the scaled ticks' median by 12 % (docs/allocation.md, "A budget for the
/// attempt").
#[must_use]
pub fn swarm_allocator() -> current_opt::RobotScales {
    // In range (test `the_swarm_tolerance_is_in_range`); were it not, the kernel's own.
    current_opt::RobotScales::new()
        .with_residual_tolerance(SWARM_RESIDUAL_TOLERANCE)
        .unwrap_or_default()
        .with_attempt_steps(SWARM_ATTEMPT_STEPS)
        .with_truncated_shortfall(false)
}

/// The joint allocation of `request` by `allocator`, with the robots it cannot serve alone
/// dropped where that lets the rest be served exactly ([`allocate_joint`]'s first stage).
///
/// `None` is the joint answer not computed: `allocator` met neither the joint demand nor a
/// retry exactly and declined to compute its fallback
/// ([`CurrentAllocator::allocate_without_fallback`]). The callers look for a common scale
/// first and want the fallback only where there is none: on fig9's contested pushes the
/// least-squares solve of the joint demand took up to 9.6 ms, to be thrown away.
fn allocate_dropping(
    allocator: &mut dyn CurrentAllocator,
    request: &AllocationRequest<'_>,
) -> Result<Option<(magnav_core::Allocation, Vec<usize>)>, magnav_core::AllocError> {
    let joint = allocator.allocate_without_fallback(request)?;
    let exact = |a: &Option<magnav_core::Allocation>| {
        a.as_ref()
            .is_some_and(|a| a.outcome == AllocationOutcome::Exact)
    };
    if request.robots.len() < 2 || exact(&joint) {
        return Ok(joint.map(|a| (a, Vec::new())));
    }
    let servable: Vec<bool> = request
        .robots
        .iter()
        .map(|d| {
            let alone = AllocationRequest {
                robots: std::slice::from_ref(d),
                ..*request
            };
            current_opt::MinPower::new()
                .allocate(&alone)
                .is_ok_and(|a| a.outcome == AllocationOutcome::Exact)
        })
        .collect();
    if servable.iter().all(|s| *s) || servable.iter().all(|s| !s) {
        return Ok(joint.map(|a| (a, Vec::new())));
    }
    // A robot the coils cannot serve alone keeps the share of its demand they can make alone
    // (scaled, direction kept); only one they cannot push at all is freed. Freeing a robot that
    // is merely asked too much leaves it stuck with no force at all.
    let reduced: Vec<RobotDemand> = request
        .robots
        .iter()
        .zip(&servable)
        .map(|(d, ok)| RobotDemand {
            actuation: d.actuation.clone(),
            targets: if *ok {
                d.targets.clone()
            } else {
                scaled_to_capacity(d, request)
            },
        })
        .collect();
    let mut retry = allocator.allocate_without_fallback(&AllocationRequest {
        robots: &reduced,
        ..*request
    })?;
    if !exact(&retry) {
        // Even the scaled shares do not fit together: free every unservable robot.
        let freed: Vec<RobotDemand> = reduced
            .into_iter()
            .zip(&servable)
            .map(|(d, ok)| RobotDemand {
                targets: if *ok { d.targets } else { Vec::new() },
                actuation: d.actuation,
            })
            .collect();
        retry = allocator.allocate_without_fallback(&AllocationRequest {
            robots: &freed,
            ..*request
        })?;
    }
    if let Some(retry) = retry.filter(|a| a.outcome == AllocationOutcome::Exact) {
        let dropped = servable
            .iter()
            .enumerate()
            .filter(|(_, s)| !**s)
            .map(|(k, _)| k)
            .collect();
        Ok(Some((retry, dropped)))
    } else {
        Ok(joint.map(|a| (a, Vec::new())))
    }
}

/// Relative tolerance of the common scale [`allocate_joint`] gives competing robots: a robot
/// slowed by 0.1 % more than it had to be is slowed by nothing its controller notices, and the
/// push runner's saturation margin takes 0.8 of the scale anyway. At 1e-9 the search was
/// clarabel's LP and a bisection: 18 ms on each of fig9's scaled ticks, whose control side then
/// ran over its 10 ms period (at 1e-3 the exact kernel alone brackets the scale; docs/runner.md,
/// "Session 31").
pub const JOINT_SCALE_TOLERANCE: f64 = 1e-3;

/// Relative tolerance of the scale [`scaled_to_capacity`] finds for a robot alone.
const CAPACITY_SCALE_TOLERANCE: f64 = 1e-2;

/// The targets of `demand` scaled to what the coils can make for it alone (a margin of 10 %
/// below the direction-preserving limit), or none when they cannot push it at all.
fn scaled_to_capacity(
    demand: &RobotDemand,
    request: &AllocationRequest<'_>,
) -> Vec<(RowKind, f64)> {
    let alone = AllocationRequest {
        robots: std::slice::from_ref(demand),
        ..*request
    };
    // The share is taken at 0.9 of the scale found: a percent of it is all the search needs
    // (and a coarse one skips clarabel's LP, most of a tick where a robot is unservable).
    match current_opt::DirectionPreserving::new()
        .with_tolerance(CAPACITY_SCALE_TOLERANCE)
        .unwrap_or_default()
        .allocate(&alone)
        .map(|a| a.outcome)
    {
        Ok(AllocationOutcome::Scaled { alpha }) if alpha > 1e-3 => demand
            .targets
            .iter()
            .map(|(k, v)| (*k, v * 0.9 * alpha))
            .collect(),
        _ => Vec::new(),
    }
}

/// A robot's magnet as the point dipole the robot-robot forces use: the moment of its
/// actuation magnetisation (it does not depend on where the body is), at its centroid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RobotDipole {
    p_world: Vec2,
    z_m: f64,
    moment_world: Vec3,
    /// The body's narrower side, m.
    width_m: f64,
}

impl RobotDipole {
    pub(crate) fn of(model: &RobotModel, pose: Pose2) -> Self {
        let magnet_pose = model.magnet_pose(pose.p_world, pose.heading_rad);
        Self {
            p_world: pose.p_world,
            z_m: model.magnet_z_m,
            moment_world: model.magnet.actuation_magnetization_world(&magnet_pose)
                * model.interaction_magnet.volume_m3(),
            width_m: model.size_m.x.min(model.size_m.y),
        }
    }

    /// Every robot's dipole, each computed once: a swarm's pair sums then take a dipole field
    /// per pair, not two poses and two rotations.
    pub(crate) fn all(bodies: &[(&RobotModel, Pose2)]) -> Vec<Self> {
        bodies.iter().map(|(m, p)| Self::of(m, *p)).collect()
    }

    /// The force and torque (about `dst`'s centroid) this dipole exerts on `dst`, as
    /// [`magfield::magnet_interaction`] of the two point dipoles.
    ///
    /// Without a contact model the bodies can overlap in the simulation, where the
    /// dipole-dipole force (which grows as 1/r^4) would fling them apart; the separation used
    /// is never less than the distance at which the bodies would touch, which is as close as
    /// real bodies get.
    fn pull_on(&self, dst: &Self) -> magfield::Wrench {
        let touch = 0.5 * (self.width_m + dst.width_m);
        let r = dst.p_world - self.p_world;
        let p_src = if r.length() < touch {
            let dir = if r.length() > 0.0 {
                r / r.length()
            } else {
                Vec2::X
            };
            dst.p_world - dir * touch
        } else {
            self.p_world
        };
        let r_world = dst.p_world.extend(dst.z_m) - p_src.extend(self.z_m);
        // The separation is at least `touch`; a non-finite pose gives a non-finite pull, which
        // the dynamics step rejects.
        magfield::dipole_dipole_wrench(self.moment_world, dst.moment_world, r_world)
    }
}

/// The point of the polyline `path` nearest to `p`: its distance from `p` and its arc length
/// along the path (a one-point path is that point, at arc length 0).
fn project_on_polyline(p: Vec2, path: &[Vec2]) -> (f64, f64) {
    if let [q] = path {
        return ((p - *q).length(), 0.0);
    }
    let (mut best, mut best_s, mut s_acc) = (f64::INFINITY, 0.0, 0.0);
    for w in path.windows(2) {
        let ab = w[1] - w[0];
        let len = ab.length();
        let t = if len > 0.0 {
            ((p - w[0]).dot(ab) / (len * len)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (p - (w[0] + ab * t)).length();
        if d < best {
            best = d;
            best_s = s_acc + t * len;
        }
        s_acc += len;
    }
    (if best.is_finite() { best } else { 0.0 }, best_s)
}

/// A reference this close to a new path is on it, m.
const ON_PATH_M: f64 = 1e-9;

/// A new `path` as the reference goes on along it from where it is, and the reference's arc
/// length on what is returned: where the reference lies on the path, the path itself; else the
/// reference first goes straight to its nearest point on it.
///
/// Projected onto the new path, the reference jumped there in one tick. A move of the joint
/// plan is complete once the robot is within a quarter cell of the move's end, and the next
/// path starts at that end: up to 250 um ahead on the 100-robot swarm, whose robots, held by
/// static friction until their controller's error had grown by as much, broke loose and were
/// thrown (up to 20 mm/s, 120 um a tick). D* Lite's paths start at the robot's cell's centre,
/// which the reference had not always reached: up to 123 um on fig7
/// (`regression_a_completed_move_does_not_jump_the_reference`; the fig7 and fig8 tests check
/// every run's reference).
fn continued_from(reference: Vec2, path: &[Vec2]) -> (Vec<Vec2>, f64) {
    let (off, s) = project_on_polyline(reference, path);
    if off <= ON_PATH_M {
        return (path.to_vec(), s);
    }
    let mut out = vec![reference, point_at(path, s).0];
    let mut along = 0.0;
    for w in path.windows(2) {
        along += (w[1] - w[0]).length();
        if along > s {
            out.push(w[1]);
        }
    }
    (out, 0.0)
}

/// The point at arc length `s` along `path` and the unit tangent there (zero past the end).
fn point_at(path: &[Vec2], s: f64) -> (Vec2, Vec2) {
    let mut rest = s.max(0.0);
    for w in path.windows(2) {
        let ab = w[1] - w[0];
        let len = ab.length();
        if rest < len && len > 0.0 {
            return (w[0] + ab * (rest / len), ab / len);
        }
        rest -= len;
    }
    (path.last().copied().unwrap_or(Vec2::ZERO), Vec2::ZERO)
}

/// Plans with D* Lite; when its repair runs out of budget, plans this tick with A* from scratch
/// on the same grid (D* Lite keeps its partial repair and resumes it on the next call). Returns
/// the result and A*'s path when A* found one.
fn plan_or_astar(
    planner: &mut DStarLite,
) -> (Result<(), magnav_core::PlanError>, Option<Vec<Cell>>) {
    let result = planner.plan().map(|_| ());
    if !matches!(result, Err(magnav_core::PlanError::BudgetExceeded { .. })) {
        return (result, None);
    }
    let (start, goal) = (planner.start(), planner.goal());
    match planner_dstar::AStar::new(planner.grid().clone(), start, goal) {
        Ok(mut astar) => {
            let r = astar.plan().map(|_| ());
            (r, astar.path())
        }
        Err(e) => (Err(e), None),
    }
}

fn plan_detail(report: &PlanReport) -> String {
    format!(
        "lacam: sum of costs {}, makespan {}, solved in {:.2} ms",
        report.sum_of_costs, report.makespan, report.solve_ms
    )
}

/// Wall times of a run's ticks: the whole tick and its control side (see [`Summary`]).
#[derive(Debug, Default)]
pub(crate) struct TickClock {
    start: Option<std::time::Instant>,
    tick_us: Vec<f64>,
    control_us: Vec<f64>,
}

impl TickClock {
    /// A tick begins.
    pub(crate) fn begin(&mut self) {
        self.start = Some(std::time::Instant::now());
    }

    fn since_begin_us(&self) -> f64 {
        self.start.map_or(0.0, |s| s.elapsed().as_secs_f64() * 1e6)
    }

    /// This tick's command is sent: the control side ends.
    pub(crate) fn control_done(&mut self) {
        let us = self.since_begin_us();
        self.control_us.push(us);
    }

    /// The tick (world included) ends.
    pub(crate) fn tick_done(&mut self) {
        let us = self.since_begin_us();
        self.tick_us.push(us);
    }

    /// The slowest control side (us) and the number of control sides longer than `period_s`.
    pub(crate) fn overruns(&self, period_s: f64) -> (f64, u64) {
        let period_us = period_s * 1e6;
        let worst = self.control_us.iter().copied().fold(0.0, f64::max);
        let over = self.control_us.iter().filter(|us| **us > period_us).count();
        (worst, over as u64)
    }

    /// The tick p99 of the ticks up to the one that ends at `end_s` (`dt_s` apart; every tick
    /// when `end_s` is `None`), us.
    pub(crate) fn tick_p99_until(&self, end_s: Option<f64>, dt_s: f64) -> f64 {
        let n = end_s.map_or(self.tick_us.len(), |end| {
            // Finite and non-negative by construction; as a tick count, rounded.
            ((end / dt_s).round().max(0.0) as usize).min(self.tick_us.len())
        });
        percentile(&mut self.tick_us[..n].to_vec(), 0.99)
    }

    /// Tick p50, tick p99, control side p50, control side p99, us.
    pub(crate) fn percentiles(&self) -> [f64; 4] {
        let (mut tick, mut control) = (self.tick_us.clone(), self.control_us.clone());
        [
            percentile(&mut tick, 0.5),
            percentile(&mut tick, 0.99),
            percentile(&mut control, 0.5),
            percentile(&mut control, 0.99),
        ]
    }
}

pub(crate) fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let rank = (q * (values.len() - 1) as f64).round() as usize;
    values[rank.min(values.len() - 1)]
}

/// The oriented rectangle of a robot's body as a polygon, m.
fn body_polygon(model: &RobotModel, pose: &Pose2) -> Polygon {
    let half = model.size_m.truncate() / 2.0;
    Polygon::new(
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .iter()
            .map(|&(sx, sy)| pose.world_from_body(Vec2::new(sx * half.x, sy * half.y)))
            .collect(),
    )
}

/// A disc that holds a polygon: centred on its vertices' mean, through its farthest vertex.
#[derive(Debug, Clone, Copy)]
struct Disc {
    center: Vec2,
    radius: f64,
}

impl Disc {
    fn around(polygon: &Polygon) -> Self {
        let n = polygon.points.len().max(1) as f64;
        let center = polygon.points.iter().copied().sum::<Vec2>() / n;
        let radius = polygon
            .points
            .iter()
            .map(|p| (*p - center).length())
            .fold(0.0, f64::max);
        Self { center, radius }
    }

    /// False only where the discs are apart by more than rounding: the polygons inside them
    /// then cannot overlap.
    fn may_meet(&self, other: &Self) -> bool {
        let reach = (self.radius + other.radius) * (1.0 + 1e-9);
        // NaN either side meets: the polygon test decides (as it did for every pair).
        let apart = (self.center - other.center).length();
        apart <= reach || apart.is_nan() || reach.is_nan()
    }
}

/// Separating-axis test of two convex polygons.
pub(crate) fn polygons_overlap(a: &Polygon, b: &Polygon) -> bool {
    let separated_by = |p: &Polygon, q: &Polygon| {
        let n = p.points.len();
        (0..n).any(|i| {
            let e = p.points[(i + 1) % n] - p.points[i];
            let axis = Vec2::new(-e.y, e.x);
            let (pmin, pmax) = p
                .points
                .iter()
                .map(|v| v.dot(axis))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| {
                    (lo.min(d), hi.max(d))
                });
            let (qmin, qmax) = q
                .points
                .iter()
                .map(|v| v.dot(axis))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| {
                    (lo.min(d), hi.max(d))
                });
            pmax < qmin || qmax < pmin
        })
    };
    !separated_by(a, b) && !separated_by(b, a)
}

/// Position of a moving obstacle's centre at time `t_s` (held at the ends of its path).
fn moving_center(path: &[(f64, f64, f64)], t_s: f64) -> Vec2 {
    let at = |k: usize| um2((path[k].1, path[k].2));
    match path.iter().position(|w| w.0 > t_s) {
        None => at(path.len() - 1),
        Some(0) => at(0),
        Some(k) => {
            let (t0, t1) = (path[k - 1].0, path[k].0);
            at(k - 1).lerp(at(k), (t_s - t0) / (t1 - t0))
        }
    }
}

fn parry_obstacle(poly: &Polygon) -> Option<Obstacle> {
    // parry2d-f64's vector is glam's DVec2, the same type as ours.
    let shape = parry2d_f64::shape::SharedShape::convex_hull(&poly.points)?;
    Some(Obstacle {
        world_from_shape: parry2d_f64::math::Pose::IDENTITY,
        shape,
    })
}

/// Builds the planner grid of a scenario with the static obstacles inflated for `model`.
pub(crate) fn static_grid(
    scenario: &Scenario,
    rig: &CoilRig,
    obstacles: &[Polygon],
    inflation_m: f64,
) -> Result<OccupancyGrid, SimError> {
    let cell = crate::scenario::um2((scenario.planner.cell_um, 0.0)).x;
    let (origin, w, h) = crate::build::planner_grid_layout(scenario, rig.workspace);
    // Saturating casts: a count past u32 is past `OccupancyGrid`'s cell limit too.
    let mut grid = OccupancyGrid::new(
        w as u32,
        h as u32,
        cell,
        origin,
        scenario.planner.connectivity,
    )
    .map_err(|e| SimError::Build(e.to_string()))?;
    let parry: Vec<Obstacle> = obstacles.iter().filter_map(parry_obstacle).collect();
    inflate(
        &mut grid,
        &parry,
        &Footprint::Disc {
            radius_m: inflation_m,
        },
    )
    .map_err(|e| SimError::Build(e.to_string()))?;
    Ok(grid)
}

/// The position controller of a robot from the scenario's `controller` field; `Auto` asks only
/// for what the coils can make at `start` (at least enough to break the robot loose).
///
/// # Errors
/// [`SimError::Build`] when the gains or the force capacity cannot be computed.
pub(crate) fn pid_config(
    scenario: &Scenario,
    rig: &CoilRig,
    model: &RobotModel,
    start: Vec2,
    heading_deg: f64,
    dt: f64,
    sigma: f64,
) -> Result<PidConfig, SimError> {
    let plant = PlantModel::from_dynamics(&model.dynamics);
    // Ask only for what the coils can make here: the integral then stays bounded
    // (anti-windup) instead of demanding forces no current can produce.
    // At least enough to break the robot loose; the allocator scales what it cannot make.
    let capacity = crate::build::force_capacity_n(rig, model, start, heading_deg.to_radians())
        .map_err(SimError::Build)?;
    let max_force = (0.5 * capacity).max(2.5 * plant.static_friction_n);
    let config: PidConfig = match scenario.controller {
        ControllerSpec::Auto => suggest_config(&plant, dt, sigma.max(1e-6), max_force)
            .map_err(|e| SimError::Build(e.to_string()))?,
        ControllerSpec::Pi {
            kp_n_per_m,
            ki_n_per_m_s,
        } => PidConfig::seed_pi(kp_n_per_m, ki_n_per_m_s, dt),
        ControllerSpec::Pid {
            kp_n_per_m,
            ki_n_per_m_s,
            kd_n_s_per_m,
        } => {
            let mut c = PidConfig::seed_pi(kp_n_per_m, ki_n_per_m_s, dt);
            c.gains.kd_n_s_per_m = kd_n_s_per_m;
            c
        }
    };
    Ok(config)
}

/// The alpha-beta gains of the pose estimate every model-based stage uses: the controller's
/// own filter when it has one.
///
/// # Errors
/// [`SimError::Build`] for a bad noise level.
pub(crate) fn estimator_gains(
    config: &PidConfig,
    sigma: f64,
    dt: f64,
) -> Result<AlphaBeta, SimError> {
    match config.filter {
        MeasurementFilter::AlphaBeta(g) => Ok(g),
        MeasurementFilter::None => AlphaBeta::from_noise(sigma.max(1e-6), 1.0, dt)
            .map_err(|e| SimError::Build(e.to_string())),
    }
}

/// Identical spirals share one field table (exact to 2e-10, checked when built): each face
/// node then costs a few multiply-adds instead of ten elliptic-integral loops. Built before
/// the robots, whose models calibrate against the coils (100 robots on 1024 exact spirals
/// took 40 s). On top of them, one column table per robot kind (`magfield` column tables,
/// exact to about 5e-7 of the largest column, checked when built) gives each coil's whole face
/// integral from one lookup.
///
/// # Errors
/// [`SimError::Build`] when the probe model or the table cannot be built.
pub(crate) fn attach_field_tables(scenario: &Scenario, rig: &mut CoilRig) -> Result<(), SimError> {
    if matches!(
        scenario.coil_system,
        crate::scenario::CoilSystemSpec::MicrocoilArray { .. }
    ) && let Some(spec) = scenario.robots.first()
    {
        let mut kinds: Vec<crate::scenario::RobotKind> = Vec::new();
        for spec in &scenario.robots {
            if !kinds.contains(&spec.kind) {
                kinds.push(spec.kind);
            }
        }
        if let Some(tabled) = cached_tables(&rig.coils, &kinds) {
            rig.coils = tabled;
            return Ok(());
        }
        let probe = crate::build::robot_model_uncalibrated(spec.kind).map_err(SimError::Build)?;
        let z = probe.magnet_z_m;
        let domain = magfield::TableDomain::for_planar_robot(&rig.coils, &probe.magnet, z, z, 1e-3)
            .map_err(|e| SimError::Build(e.to_string()))?;
        let plain = rig.coils.clone();
        rig.coils = rig
            .coils
            .clone()
            .with_field_tables(&domain)
            .map_err(|e| SimError::Build(e.to_string()))?;
        // Each robot kind's whole column per coil from one table lookup (built from the face
        // integrals the field tables just made cheap; about 0.1 s per kind on two cores).
        for &kind in &kinds {
            let model = crate::build::robot_model_uncalibrated(kind).map_err(SimError::Build)?;
            rig.coils
                .build_column_tables(&model.magnet, model.magnet_z_m, domain.rho_max_m)
                .map_err(|e| SimError::Build(e.to_string()))?;
        }
        remember_tables(plain, kinds, &rig.coils);
    }
    Ok(())
}

/// Coil sets with tables built earlier in this process, by their plain coils and robot kinds
/// (a sweep's runs, or a test's seeds, share one array: its tables are built once). Tables
/// are derived data, built the same whatever the threads, so a cached set is the one a
/// fresh build would give.
type TableCache = Vec<(CoilSet, Vec<crate::scenario::RobotKind>, CoilSet)>;

/// Most coil sets [`remember_tables`] keeps (the oldest is dropped).
const TABLE_CACHE_SETS: usize = 4;

fn table_cache() -> &'static std::sync::Mutex<TableCache> {
    static CACHE: std::sync::OnceLock<std::sync::Mutex<TableCache>> = std::sync::OnceLock::new();
    CACHE.get_or_init(|| std::sync::Mutex::new(Vec::new()))
}

/// Drops the coil sets with tables built earlier in this process: the next run on an array
/// builds its tables afresh.
pub fn clear_table_cache() {
    if let Ok(mut cache) = table_cache().lock() {
        cache.clear();
    }
}

fn cached_tables(plain: &CoilSet, kinds: &[crate::scenario::RobotKind]) -> Option<CoilSet> {
    // A poisoned lock only means another run panicked mid-insert: build afresh.
    let cache = table_cache().lock().ok()?;
    cache
        .iter()
        .find(|(coils, k, _)| coils == plain && k == kinds)
        .map(|(_, _, tabled)| tabled.clone())
}

fn remember_tables(plain: CoilSet, kinds: Vec<crate::scenario::RobotKind>, tabled: &CoilSet) {
    if let Ok(mut cache) = table_cache().lock() {
        if cache.len() >= TABLE_CACHE_SETS {
            cache.remove(0);
        }
        cache.push((plain, kinds, tabled.clone()));
    }
}

/// The scenario's allocator.
///
/// # Errors
/// [`SimError::Build`] for a bad regularisation.
pub(crate) fn make_allocator(spec: AllocatorSpec) -> Result<Box<dyn CurrentAllocator>, SimError> {
    Ok(match spec {
        AllocatorSpec::MinPower => Box::new(current_opt::MinPower::new()),
        AllocatorSpec::DirectionPreserving => Box::new(current_opt::DirectionPreserving::new()),
        AllocatorSpec::Regularised => Box::new(
            current_opt::Regularised::new(1e-6, 0.0).map_err(|e| SimError::Build(e.to_string()))?,
        ),
    })
}

/// Subtracts from each robot's force targets the magnetic force the other robots exert on it at
/// the poses the controller believes (`bodies`, in demand order).
pub(crate) fn feed_forward_robot_robot(
    demands: &mut [RobotDemand],
    bodies: &[(&RobotModel, Pose2)],
) {
    if bodies.len() < 2 {
        return;
    }
    let dipoles = RobotDipole::all(bodies);
    // A swarm's hundred robots feel 99 dipoles each: one robot per core, each sum as alone.
    let Ok(known) = per_robot(demands.len(), |k| {
        let mut known = Vec3::ZERO;
        for (_, src) in dipoles.iter().enumerate().filter(|(j, _)| *j != k) {
            known += src.pull_on(&dipoles[k]).force_world_n;
        }
        Ok::<_, std::convert::Infallible>(known)
    });
    for (demand, known) in demands.iter_mut().zip(known) {
        current_opt::subtract_feed_forward(demand, known);
    }
}

/// The trace's label of an allocation outcome.
pub(crate) fn outcome_label(outcome: AllocationOutcome) -> String {
    match outcome {
        AllocationOutcome::Exact => "exact".to_owned(),
        AllocationOutcome::Scaled { alpha } => format!("scaled({alpha:.3})"),
        AllocationOutcome::LeastSquares { residual } => format!("least_squares({residual:.3e})"),
        AllocationOutcome::Infeasible => "infeasible".to_owned(),
    }
}

/// Each robot's wrench columns at the pose its load was last evaluated at. A substep ends where
/// the world last evaluated every moving robot's load, and the next substep only changes the
/// currents: its first loads are then contractions of these columns, not new integrals. A
/// robot held by friction turns, and on a rig with column tables its columns are turned with it
/// ([`WrenchColumns::turn`]): in fig8 most robot-ticks are of robots waiting their turn, and
/// in the 100-robot swarm seven loads in ten are of a robot that turned in place. The
/// other robots' pull is kept too, with the dipoles it was summed from: at a substep's start no
/// robot has moved since, and a swarm's 99 dipole interactions per robot are not summed again;
/// nor are they where the robots only turned (a moment along z does not turn with the body).
pub(crate) struct LoadColumns(Vec<Mutex<KeptLoad>>);

/// One robot's kept columns and robot-robot wrench ([`LoadColumns`]).
#[derive(Default)]
pub(crate) struct KeptLoad {
    columns: Option<WrenchColumns>,
    /// Every robot's dipole when `pull` was summed.
    sources: Vec<RobotDipole>,
    /// The other robots' wrench on this one from `sources`.
    pull: Wrench,
}

impl LoadColumns {
    /// Empty columns for `robots` robots.
    pub(crate) fn new(robots: usize) -> Self {
        Self(
            (0..robots)
                .map(|_| Mutex::new(KeptLoad::default()))
                .collect(),
        )
    }
}

/// The true magnetic wrench on robot `k` of `bodies` (model and true pose of every robot): the
/// exact field of the currents flowing on its magnet plus the other robots' dipoles. The
/// robots move in the plane, so of the coils' torque only its z component is held to the
/// tolerance ([`WrenchColumns::planar`]; on a 32 x 32 array that keeps a robot's columns to
/// the few hundred coils its force needs, not the thousand its tilting torque reaches). Robot
/// `k`'s columns in `kept` are used where they know every driven coil and are at its pose (or
/// at its centroid, turned to its heading), and replaced else.
///
/// # Errors
/// When the field cannot be evaluated.
pub(crate) fn magnetic_wrench(
    rig: &CoilRig,
    currents: &[f64],
    bodies: &[(&RobotModel, Pose2)],
    k: usize,
    (kept, dipoles): (&LoadColumns, &OnceLock<Vec<RobotDipole>>),
) -> Result<magfield::Wrench, magnav_core::FieldError> {
    let (model, pose) = bodies[k];
    let magnet_pose = model.magnet_pose(pose.p_world, pose.heading_rad);
    // Each robot's slot is only ever taken by its own evaluation: never contended, and a
    // poisoned slot (a panic elsewhere) holds columns as good as before.
    let mut slot = kept.0[k]
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    // The columns are reused at the same pose, and turned where only the heading moved (a
    // robot that friction holds still turns under its torque); `try_wrench` then says whether
    // they cover the currents (asking `covers` first read the swarm's thousand currents twice).
    let reusable = match slot.columns.as_mut() {
        Some(c) if *c.pose() == magnet_pose => true,
        Some(c) => c.turn(&model.magnet, &magnet_pose)?,
        None => false,
    };
    let kept_wrench = match slot.columns.as_ref().filter(|_| reusable) {
        Some(c) => c.try_wrench(currents, &model.magnet)?,
        None => None,
    };
    let mut w = match kept_wrench {
        Some(w) => w,
        None => {
            let c = WrenchColumns::planar(&rig.coils, currents, &model.magnet, &magnet_pose)?;
            let w = c.wrench(currents, &model.magnet)?;
            slot.columns = Some(c);
            w
        }
    };
    // The pull is a function of the dipoles alone: the same dipoles, the same sum.
    let dipoles = dipoles.get_or_init(|| RobotDipole::all(bodies));
    if slot.sources != *dipoles {
        let mut pull = Wrench::default();
        for (_, src) in dipoles.iter().enumerate().filter(|(j, _)| *j != k) {
            let iw = src.pull_on(&dipoles[k]);
            pull.force_world_n += iw.force_world_n;
            pull.torque_world_nm += iw.torque_world_nm;
        }
        slot.sources.clone_from(dipoles);
        slot.pull = pull;
    }
    w.force_world_n += slot.pull.force_world_n;
    w.torque_world_nm += slot.pull.torque_world_nm;
    Ok(w)
}

/// [`robot_loads`] of the robots marked in `stale` only, written into `loads`.
pub(crate) fn refresh_robot_loads(
    rig: &CoilRig,
    currents: &[f64],
    bodies: &[(&RobotModel, Pose2)],
    stale: &[bool],
    loads: &mut [Wrench],
    (t_s, kept): (f64, &LoadColumns),
) -> Result<(), SimError> {
    let which: Vec<usize> = (0..bodies.len()).filter(|&k| stale[k]).collect();
    // Summed once for every robot whose pull is stale.
    let dipoles = OnceLock::new();
    let fresh = per_robot(which.len(), |j| {
        magnetic_wrench(rig, currents, bodies, which[j], (kept, &dipoles))
    })
    .map_err(|e| SimError::Runtime {
        t_s,
        what: e.to_string(),
    })?;
    for (k, w) in which.into_iter().zip(fresh) {
        loads[k] = w;
    }
    Ok(())
}

/// Below this many robots, per-robot work runs on the calling thread: waking the thread pool
/// and waiting for it (tens of microseconds, a third of fig8's run) costs more than three
/// robots' columns from the column tables.
pub(crate) const PARALLEL_ROBOTS: usize = 8;

/// `f(k)` for every robot k < n, one robot per core from [`PARALLEL_ROBOTS`] on. Each result
/// is computed alone, so it does not depend on the threads.
pub(crate) fn per_robot<T: Send, E: Send>(
    n: usize,
    f: impl Fn(usize) -> Result<T, E> + Sync + Send,
) -> Result<Vec<T>, E> {
    per_robot_with(vec![(); n], |k, ()| f(k))
}

/// [`per_robot`] with one item per robot handed to `f` (robot k's is `items[k]`), such as a
/// buffer to fill.
pub(crate) fn per_robot_with<T: Send, U: Send, E: Send>(
    items: Vec<T>,
    f: impl Fn(usize, T) -> Result<U, E> + Sync + Send,
) -> Result<Vec<U>, E> {
    if items.len() < PARALLEL_ROBOTS {
        items
            .into_iter()
            .enumerate()
            .map(|(k, t)| f(k, t))
            .collect()
    } else {
        items
            .into_par_iter()
            .enumerate()
            .map(|(k, t)| f(k, t))
            .collect()
    }
}

/// The magnetic wrench on every robot of `bodies` ([`magnetic_wrench`]), per robot
/// ([`per_robot`]).
pub(crate) fn robot_loads(
    rig: &CoilRig,
    currents: &[f64],
    bodies: &[(&RobotModel, Pose2)],
    at: (f64, &LoadColumns),
) -> Result<Vec<Wrench>, SimError> {
    let mut loads = vec![Wrench::default(); bodies.len()];
    let every = vec![true; bodies.len()];
    refresh_robot_loads(rig, currents, bodies, &every, &mut loads, at)?;
    Ok(loads)
}

/// Runs a scenario to its end. `progress` is called with the fraction done now and then.
///
/// The run itself goes on one of rayon's workers (the calling thread's pool, else the global
/// one), so that its per-robot passes (actuation maps, wrenches) start on the running thread.
/// Called from outside a pool, every pass was injected into it while the caller blocked, and on
/// about one tick in six of the 100-robot run one worker did all hundred robots alone: the
/// swarm's actuation maps took 3.5 ms at their 90th percentile, against 2.4 ms on a worker
/// (2.0 ms at the median either way).
///
/// A scenario made in code has not met `validate` as a loaded one has, and a value outside its
/// domain could hang the run or overflow it, so it is validated here too (about a millisecond,
/// the swarm's joint plan included).
///
/// # Errors
/// [`SimError::Invalid`] for a scenario `validate` refuses; [`SimError`] if the scenario cannot
/// be built or a stage fails irrecoverably.
pub fn run(scenario: &Scenario, progress: impl FnMut(f64) + Send) -> Result<RunOutput, SimError> {
    let text = ron::to_string(scenario).unwrap_or_default();
    let errors: Vec<String> = crate::scenario::validate(scenario, &text, "scenario")
        .into_iter()
        .filter(|d| d.severity == crate::scenario::Severity::Error)
        .map(|d| d.message)
        .collect();
    if !errors.is_empty() {
        return Err(SimError::Invalid(errors.join("; ")));
    }
    rayon::scope(|_| run_here(scenario, progress))
}

/// [`run`] on the calling thread.
#[allow(clippy::too_many_lines)]
fn run_here(scenario: &Scenario, mut progress: impl FnMut(f64)) -> Result<RunOutput, SimError> {
    if scenario.object.is_some() {
        return crate::push::run_push(scenario, progress);
    }
    let wall_start = std::time::Instant::now();
    let mut rig = coil_rig(&scenario.coil_system).map_err(SimError::Build)?;
    let obstacles = obstacle_polygons(scenario);
    // Bounding discs of the static obstacles, for the collision pairs (below).
    let obstacle_discs: Vec<Disc> = obstacles.iter().map(Disc::around).collect();
    let dt = 1.0 / scenario.rates.control_hz;
    let plan_every = (scenario.rates.control_hz / scenario.rates.planner_hz)
        .round()
        .max(1.0) as u64;
    let sigma = crate::scenario::um2((scenario.tracker.noise_um, 0.0)).x;
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    let noise = Normal::new(0.0, sigma.max(0.0)).map_err(|e| SimError::Build(e.to_string()))?;

    attach_field_tables(scenario, &mut rig)?;
    let mut agents = Vec::with_capacity(scenario.robots.len());
    // Robots of one kind share a model and a grid. The model is not calibrated: the volume
    // rule's order serves only the brute-force `_volume` references, and the loop's actuation
    // and wrenches are error-controlled per call (the calibration was 13 ms of fig8's setup and
    // 0.13 s of the swarm's, for the same trace bit for bit).
    let mut models: Vec<(crate::scenario::RobotKind, RobotModel, OccupancyGrid)> = Vec::new();
    for spec in &scenario.robots {
        if !models.iter().any(|(k, _, _)| *k == spec.kind) {
            let model =
                crate::build::robot_model_uncalibrated(spec.kind).map_err(SimError::Build)?;
            let inflation = crate::build::inflation_m(scenario, spec.kind);
            let grid = static_grid(scenario, &rig, &obstacles, inflation)?;
            models.push((spec.kind, model, grid));
        }
    }
    let model_of = |spec: &crate::scenario::RobotSpec| {
        models
            .iter()
            .find(|(k, _, _)| *k == spec.kind)
            .map(|(_, m, g)| (m, g))
            .ok_or_else(|| SimError::Build(format!("no model for `{}`", spec.name)))
    };
    // Each robot's gains come from the coils' force capacity at its start (eight allocations):
    // independent per robot, so on every core (3 ms each on 1024 coils).
    let configs: Vec<PidConfig> = scenario
        .robots
        .par_iter()
        .map(|spec| {
            let (model, _) = model_of(spec)?;
            pid_config(
                scenario,
                &rig,
                model,
                um2(spec.start_um),
                spec.heading_deg,
                dt,
                sigma,
            )
        })
        .collect::<Result<_, _>>()?;
    for (spec, config) in scenario.robots.iter().zip(configs) {
        let start = um2(spec.start_um);
        let (model, grid) = model_of(spec).map(|(m, g)| (m.clone(), g.clone()))?;
        let start_cell = grid.cell_at_world(start).ok_or_else(|| {
            SimError::Build(format!(
                "robot `{}` starts outside the planner grid",
                spec.name
            ))
        })?;
        let goals: Vec<Vec2> = spec.goals_um.iter().map(|g| um2(*g)).collect();
        let goal_cell = grid.cell_at_world(goals[0]).ok_or_else(|| {
            SimError::Build(format!(
                "robot `{}`: goal outside the planner grid",
                spec.name
            ))
        })?;
        let planner = DStarLite::new(grid, start_cell, goal_cell)
            .map_err(|e| SimError::Build(e.to_string()))?;
        let estimator_gains = estimator_gains(&config, sigma, dt)?;
        let controller = PidController::new(config).map_err(|e| SimError::Build(e.to_string()))?;
        agents.push(Agent {
            name: spec.name.clone(),
            truth: RobotState {
                pose: Pose2::new(start, spec.heading_deg.to_radians()),
                ..RobotState::default()
            },
            model,
            planner,
            planner_budget: None,
            controller,
            goals,
            goal_index: 0,
            reference: start,
            path_world: vec![start],
            plan_path: Vec::new(),
            dynamic_blocked: BTreeSet::new(),
            reached_at: None,
            planner_ok: false,
            planner_ok_before: true,
            s_ref: 0.0,
            estimator: AlphaBetaFilter::new(estimator_gains),
            last_achieved: None,
            tracking: TrackingError::default(),
            travelled_m: 0.0,
            in_collision: vec![
                false;
                scenario.robots.len()
                    + obstacles.len()
                    + scenario.moving_obstacles.len()
            ],
        });
    }

    let mut coils = CoilBook::new(scenario.allocator, &rig, dt, scenario.rates.substeps)?;
    let mut trace = Vec::new();
    let mut events = Vec::new();
    let mut joint = match scenario.coordination {
        Coordination::Independent => None,
        Coordination::Mapf(spec) => {
            let grid = agents
                .first()
                .map(|a| a.planner.grid().clone())
                .ok_or_else(|| SimError::Build("a scenario needs a robot".into()))?;
            let (plan, report) =
                JointPlan::for_scenario(scenario, &spec, &grid).map_err(SimError::Build)?;
            events.push(Event {
                t_s: 0.0,
                kind: "mapf_plan".into(),
                robot: -1,
                detail: plan_detail(&report),
            });
            Some(plan)
        }
    };
    let mut first_plans: Vec<Vec<Vec2>> = vec![Vec::new(); agents.len()];
    let mut planner_ms = Vec::new();
    let mut clock = TickClock::default();
    let mut collisions = 0usize;
    let mut refinements = 0u64;
    let ticks = (scenario.duration_s / dt).round() as u64;
    let n = agents.len();
    let kept = LoadColumns::new(n);
    let cruise = scenario.reference.speed_um_s * 1e-6;
    let lead = scenario.reference.lead_um * 1e-6;
    let goal_tol = 0.25 * crate::scenario::um2((scenario.planner.cell_um, 0.0)).x;
    let separation = match (scenario.planner.separation_um, &scenario.coil_system) {
        (Some(v), _) => v * 1e-6,
        (None, crate::scenario::CoilSystemSpec::MicrocoilArray { .. }) => {
            1.5 * scenario.planner.cell_um * 1e-6
        }
        (None, crate::scenario::CoilSystemSpec::FourCoil { .. }) => 0.0,
    };

    let mut maps = vec![Actuation::zeros(Vec::new(), 0); n];
    let setup_s = wall_start.elapsed().as_secs_f64();
    for tick in 0..ticks {
        clock.begin();
        let t = tick as f64 * dt;
        if tick % 100 == 0 {
            progress(tick as f64 / ticks as f64);
        }
        // 1. Observe.
        let measured: Vec<Vec2> = agents
            .iter()
            .map(|a| {
                a.truth.pose.p_world + Vec2::new(noise.sample(&mut rng), noise.sample(&mut rng))
            })
            .collect();

        // The pose every model-based stage uses (actuation, planning, feed-forward) is filtered:
        // the force per ampere changes by tens of percent over 20 um between two coils.
        let estimated: Vec<Vec2> = agents
            .iter_mut()
            .zip(&measured)
            .map(|(a, z)| a.estimator.update(*z, dt).0)
            .collect();

        // 2. Replan (coordinated: advance the joint plan's execution every tick).
        if let Some(plan) = joint.as_mut() {
            let plan_start = std::time::Instant::now();
            for (a, path) in agents.iter_mut().zip(plan.step(&estimated, goal_tol)) {
                if path != a.plan_path {
                    // Towards the move's end (or the cell to wait in) straight from the
                    // reference: round a corner it is cut inside the cell the robot has
                    // reached. Through the move's start, a robot stuck beside the corner
                    // projected onto the few micrometres before it and held its reference
                    // back (fig8 seed 8: no robot reached its goal).
                    if let Some(end) = path.last() {
                        (a.path_world, a.s_ref) =
                            continued_from(a.reference, std::slice::from_ref(end));
                    }
                    a.plan_path = path;
                }
                a.planner_ok = true;
            }
            for (k, first) in first_plans.iter_mut().enumerate() {
                if first.is_empty() {
                    *first = plan.route_world(k);
                }
            }
            planner_ms.push(plan_start.elapsed().as_secs_f64() * 1e3);
        } else if tick % plan_every == 0 {
            let plan_start = std::time::Instant::now();
            for k in 0..n {
                let grid = agents[k].planner.grid();
                let cell = grid.cell_size_m();
                // Cells the other robots (and moving obstacles) cover, grown by this robot's reach.
                let mut blocked = BTreeSet::new();
                let mut cover = |center: Vec2, radius: f64, grid: &OccupancyGrid| {
                    let r = (radius / cell).ceil() as i64;
                    if let Some(c) = grid.cell_at_world(center) {
                        for dy in -r..=r {
                            for dx in -r..=r {
                                let (x, y) = (i64::from(c.x) + dx, i64::from(c.y) + dy);
                                if x < 0
                                    || y < 0
                                    || x >= i64::from(grid.width())
                                    || y >= i64::from(grid.height())
                                {
                                    continue;
                                }
                                let cc = Cell::new(x as u32, y as u32);
                                if (grid.cell_center_world(cc) - center).length() < radius {
                                    blocked.insert(cc);
                                }
                            }
                        }
                    }
                };
                for j in 0..n {
                    if j != k {
                        let radius = (agents[j].model.bounding_radius_m()
                            + agents[k].model.bounding_radius_m())
                        .max(separation);
                        cover(estimated[j], radius, grid);
                    }
                }
                for m in &scenario.moving_obstacles {
                    let radius =
                        0.5 * um2(m.size_um).length() + agents[k].model.bounding_radius_m();
                    cover(moving_center(&m.path, t), radius, grid);
                }
                let a = &mut agents[k];
                let own = a.planner.grid().cell_at_world(estimated[k]);
                if let Some(own) = own {
                    blocked.remove(&own);
                }
                let mut changes: Vec<CellChange> = a
                    .dynamic_blocked
                    .difference(&blocked)
                    .map(|c| CellChange::Unblock(*c))
                    .collect();
                changes.extend(
                    blocked
                        .difference(&a.dynamic_blocked)
                        .map(|c| CellChange::Block(*c)),
                );
                // Static obstacles stay blocked: only cells the dynamic set owns are unblocked.
                let _ = a.planner.update_cells(&changes);
                a.dynamic_blocked = blocked;
                if let Some(own) = own {
                    let _ = a.planner.move_start(own);
                }
                // D* Lite repairs its search; where the changes sit near the goal a repair can
                // cost more than a fresh search (2.8x in planner-dstar's replan bench). Its
                // budget is therefore what its first, fresh search cost: past that, A* plans
                // this tick's path and D* Lite resumes its repair on the next.
                let (result, fresh) = plan_or_astar(&mut a.planner);
                if fresh.is_some() {
                    events.push(Event {
                        t_s: t,
                        kind: "astar_fallback".into(),
                        robot: k as i64,
                        detail: format!(
                            "D* Lite repair over its budget of {} expansions",
                            a.planner_budget.unwrap_or(0)
                        ),
                    });
                } else if a.planner_budget.is_none() && result.is_ok() {
                    let budget = a.planner.last_expansions().max(64);
                    a.planner_budget = Some(budget);
                    a.planner.set_budget(Some(budget));
                }
                a.planner_ok_before = a.planner_ok;
                a.planner_ok = result.is_ok();
                match result {
                    Ok(_) => {
                        if let Some(path) = fresh.or_else(|| a.planner.path()) {
                            let grid = a.planner.grid();
                            let mut cells: Vec<Vec2> =
                                path.iter().map(|c| grid.cell_center_world(*c)).collect();
                            let final_goal = a.goals[a.goal_index];
                            if let Some(last) = cells.last_mut() {
                                *last = final_goal;
                            }
                            (a.path_world, a.s_ref) = continued_from(a.reference, &cells);
                            if first_plans[k].is_empty() {
                                first_plans[k] = a.path_world.clone();
                            }
                        }
                    }
                    Err(e) => {
                        // Hold where the path was lost until one opens (another robot moves
                        // away). Re-anchoring to the estimate every replan would let the robot
                        // drift with nothing pulling it back.
                        if a.planner_ok_before {
                            a.reference = estimated[k];
                        }
                        events.push(Event {
                            t_s: t,
                            kind: "no_path".into(),
                            robot: k as i64,
                            detail: e.to_string(),
                        });
                    }
                }
            }
            planner_ms.push(plan_start.elapsed().as_secs_f64() * 1e3);
        }

        // 3. Control; 4. actuation at the measured pose.
        let mut poses = Vec::with_capacity(n);
        let mut targets = Vec::with_capacity(n);
        let mut forces = Vec::with_capacity(n);
        for (k, a) in agents.iter_mut().enumerate() {
            // The reference moves along the path at the cruise speed, never more than `lead`
            // ahead of the robot: a stuck robot is not asked for more, a robot thrown ahead by
            // stiction waits for it.
            let (reference, tangent) = if a.planner_ok {
                let s_robot = project_on_polyline(estimated[k], &a.path_world).1;
                a.s_ref = (a.s_ref + cruise * dt).min(s_robot + lead);
                point_at(&a.path_world, a.s_ref)
            } else {
                (a.reference, Vec2::ZERO)
            };
            a.reference = reference;
            let input = ControlInput {
                t_s: t,
                measured_p_world: measured[k],
                reference_p_world: reference,
                reference_v_world: tangent * cruise,
                achieved_force_world: a.last_achieved,
            };
            let f = a
                .controller
                .command(&input)
                .map_err(|e| SimError::Runtime {
                    t_s: t,
                    what: e.to_string(),
                })?
                .force_world;
            // A soft robot's moment lies along its body axis, which the holding field turns within
            // milliseconds: hold the field along the direction of motion, on whichever end of the
            // body is closer, and expect the moment there.
            let mut heading = a.truth.pose.heading_rad;
            let motion = a.reference - estimated[k];
            // Below the noise level the direction is noise: keep the axis where it is.
            if motion.length() > 3.0 * sigma.max(1e-6) && motion.is_finite() {
                let want = motion.y.atan2(motion.x);
                let d = (want - heading + std::f64::consts::FRAC_PI_2)
                    .rem_euclid(std::f64::consts::PI)
                    - std::f64::consts::FRAC_PI_2;
                heading += d;
            }
            poses.push(a.model.magnet_pose(estimated[k], heading));
            targets.push(a.model.targets(f, heading));
            forces.push(f);
        }
        // Each robot's actuation is independent of the others' (a swarm's pruned with it).
        let swarm = targets.iter().map(Vec::len).sum::<usize>() >= SWARM_ROWS;
        // Into last tick's maps: a swarm's hundred maps over 1024 coils are not allocated again.
        // A swarm's allocation reads its robots' target rows alone, and a map of those groups
        // (the force's, for NdFeB) has its own, nearer cutoff: half the cost of all nine rows.
        let actuations: Vec<Actuation> = per_robot_with(std::mem::take(&mut maps), |k, mut a| {
            let magnet = &agents[k].model.control_magnet;
            if swarm {
                let kinds: Vec<RowKind> = targets[k].iter().map(|(kind, _)| *kind).collect();
                actuation_rows_into(&rig.coils, magnet, &poses[k], &kinds, &mut a)?;
                prune_faint_forces(&mut a, magnet.tolerance());
            } else {
                actuation_into(&rig.coils, magnet, &poses[k], &mut a)?;
            }
            Ok::<_, magnav_core::FieldError>(a)
        })
        .map_err(|e| SimError::Runtime {
            t_s: t,
            what: e.to_string(),
        })?;
        let mut demands: Vec<RobotDemand> = actuations
            .into_iter()
            .zip(targets)
            .map(|(actuation, targets)| RobotDemand { actuation, targets })
            .collect();
        // Known robot-robot forces (from the measured poses) are fed forward.
        let believed: Vec<(&RobotModel, Pose2)> = agents
            .iter()
            .zip(&estimated)
            .map(|(a, p)| (&a.model, Pose2::new(*p, a.truth.pose.heading_rad)))
            .collect();
        feed_forward_robot_robot(&mut demands, &believed);

        // 5. One allocation for every robot.
        let h = dt / f64::from(scenario.rates.substeps);
        let (allocation, achieved) = coils.allocate(&demands, t, dt, h, &mut events)?;
        clock.control_done();
        maps = demands.into_iter().map(|d| d.actuation).collect();
        for (a, f) in agents.iter_mut().zip(achieved) {
            a.last_achieved = f.or(a.last_achieved);
        }

        // 6. The world, driven by the currents the guarded driver reports flowing: the command
        //    is re-sent at every substep (the guard's heartbeat), the driver's L/R lag and the
        //    coils' heating advance with it.
        let substeps = scenario.rates.substeps;
        let h = dt / f64::from(substeps);
        let mut true_force = vec![Vec2::ZERO; n];
        for s in 0..substeps {
            let flowing = coils.substep(t, s, h)?;
            let mut stepped = RobotsWorld {
                truths: agents.iter().map(|a| a.truth).collect(),
                models: agents.iter().map(|a| &a.model).collect(),
                rig: &rig,
                flowing,
                t_s: t,
                kept: &kept,
            };
            let loads = stepped.loads()?;
            if s == 0 {
                for (first, w) in true_force.iter_mut().zip(&loads) {
                    *first = w.force_world_n.truncate();
                }
            }
            refinements += u64::from(checked_step_each(&mut stepped, &loads, h)?);
            let truths = stepped.truths;
            for (a, truth) in agents.iter_mut().zip(truths) {
                a.travelled_m += (truth.pose.p_world - a.truth.pose.p_world).length();
                a.truth = truth;
            }
        }

        coils.end_tick(t, &mut events);

        // Collisions: contacts that begin this tick.
        let bodies: Vec<Polygon> = agents
            .iter()
            .map(|a| body_polygon(&a.model, &a.truth.pose))
            .collect();
        let moving: Vec<Polygon> = scenario
            .moving_obstacles
            .iter()
            .map(|m| Rect::centered(moving_center(&m.path, t + dt), um2(m.size_um)).to_polygon())
            .collect();
        // A swarm has thousands of pairs a tick: those whose bounding discs are apart cannot
        // touch, and a pair's name is written only for an event.
        let discs: Vec<Disc> = bodies.iter().map(Disc::around).collect();
        let moving_discs: Vec<Disc> = moving.iter().map(Disc::around).collect();
        for k in 0..n {
            let others = (k + 1..n)
                .map(|j| (j, &bodies[j], &discs[j]))
                .chain(
                    obstacles
                        .iter()
                        .zip(&obstacle_discs)
                        .enumerate()
                        .map(|(o, (p, d))| (n + o, p, d)),
                )
                .chain(
                    moving
                        .iter()
                        .zip(&moving_discs)
                        .enumerate()
                        .map(|(o, (p, d))| (n + obstacles.len() + o, p, d)),
                );
            for (slot, poly, disc) in others {
                let touching = discs[k].may_meet(disc) && polygons_overlap(&bodies[k], poly);
                if touching && !agents[k].in_collision[slot] {
                    collisions += 1;
                    let what = if slot < n {
                        format!("robot {}", agents[slot].name)
                    } else if slot < n + obstacles.len() {
                        format!("obstacle {}", slot - n + 1)
                    } else {
                        format!("moving obstacle {}", slot - n - obstacles.len() + 1)
                    };
                    events.push(Event {
                        t_s: t + dt,
                        kind: "collision".into(),
                        robot: k as i64,
                        detail: format!("{} touches {what}", agents[k].name),
                    });
                }
                agents[k].in_collision[slot] = touching;
            }
        }

        // Goals, metrics, trace.
        for (k, a) in agents.iter_mut().enumerate() {
            let p = a.truth.pose.p_world;
            let goal = a.goals[a.goal_index];
            if (p - goal).length() < goal_tol {
                if a.goal_index + 1 < a.goals.len() {
                    a.goal_index += 1;
                    if let Some(plan) = joint.as_mut() {
                        let (kind, detail) = match plan.set_goal(k, a.goals[a.goal_index]) {
                            Ok(report) => ("mapf_plan", plan_detail(&report)),
                            Err(why) => ("mapf_hold", why),
                        };
                        events.push(Event {
                            t_s: t + dt,
                            kind: kind.into(),
                            robot: k as i64,
                            detail,
                        });
                    }
                    let grid = a.planner.grid();
                    if let (Some(s), Some(g)) = (
                        grid.cell_at_world(p),
                        grid.cell_at_world(a.goals[a.goal_index]),
                    ) {
                        let _ = a.planner.reset(s, g);
                        // The next search is fresh again: it sets the new budget.
                        a.planner.set_budget(None);
                        a.planner_budget = None;
                    }
                    events.push(Event {
                        t_s: t + dt,
                        kind: "goal".into(),
                        robot: k as i64,
                        detail: format!("waypoint goal {} reached", a.goal_index),
                    });
                } else if a.reached_at.is_none() {
                    a.reached_at = Some(t + dt);
                    events.push(Event {
                        t_s: t + dt,
                        kind: "goal".into(),
                        robot: k as i64,
                        detail: "final goal reached".into(),
                    });
                }
            }
            if a.reached_at.is_none() {
                let e = project_on_polyline(p, &a.path_world).0;
                a.tracking.record(e);
            }
            trace.push(TraceRow {
                t_s: t + dt,
                id: k,
                x_m: p.x,
                y_m: p.y,
                heading_rad: a.truth.pose.heading_rad,
                meas_x_m: measured[k].x,
                meas_y_m: measured[k].y,
                wp_x_m: a.reference.x,
                wp_y_m: a.reference.y,
                fx_demand_n: forces[k].x,
                fy_demand_n: forces[k].y,
                fx_true_n: true_force[k].x,
                fy_true_n: true_force[k].y,
                outcome: outcome_label(coils.robot_outcome(k, allocation.outcome)),
            });
        }
        clock.tick_done();
    }
    progress(1.0);

    let robots: Vec<RobotSummary> = agents
        .iter()
        .map(|a| a.tracking.summary(&a.name, a.reached_at, a.travelled_m))
        .collect();
    let [tick_us_p50, tick_us_p99, control_us_p50, control_us_p99] = clock.percentiles();
    // A robot that arrives in the tick starting at t records t + dt: the end of that tick.
    let last_arrival = agents
        .iter()
        .map(|a| a.reached_at)
        .try_fold(0.0_f64, |last, at| at.map(|at| last.max(at)));
    let tick_us_p99_en_route = clock.tick_p99_until(last_arrival, dt);
    let (control_us_max, control_overruns) = clock.overruns(dt);
    let summary = Summary {
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        success: robots.iter().all(|r| r.reached_goal) && collisions == 0 && coils.clamps == 0,
        robots,
        collisions,
        max_current_a: coils.max_current_a,
        current_limit_violations: coils.clamps,
        energy_j: coils.energy_j,
        saturated_fraction: if ticks > 0 {
            coils.not_exact as f64 / ticks as f64
        } else {
            0.0
        },
        planner_ms_p50: percentile(&mut planner_ms.clone(), 0.5),
        planner_ms_p99: percentile(&mut planner_ms, 0.99),
        tick_us_p50,
        tick_us_p99,
        tick_us_p99_en_route,
        control_us_p50,
        control_us_p99,
        control_us_max,
        control_overruns,
        sim_time_s: ticks as f64 * dt,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
        setup_s,
        world_refinements: refinements,
        object: None,
    };
    Ok(RunOutput {
        summary,
        trace,
        currents: coils.log,
        events,
        first_plans,
        rig,
        obstacles,
        push: None,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use magnav_core::{CoilLimits, RowKind};

    /// `f` of the request for `robots` on as many 1 A, 2 ohm coils as their maps have
    /// columns, from rest, over a 10 ms tick.
    fn at_rest<T>(robots: &[RobotDemand], f: impl FnOnce(&AllocationRequest<'_>) -> T) -> T {
        let n = robots[0].actuation.n_coils();
        let limits = vec![CoilLimits::new(1.0, 2.0); n];
        f(&AllocationRequest {
            robots,
            limits: &limits,
            previous_a: &vec![0.0; n],
            dt_s: 0.01,
        })
    }

    /// `allocate_joint` of `robots` [`at_rest`].
    fn joint(
        allocator: &mut dyn CurrentAllocator,
        robots: &[RobotDemand],
    ) -> (magnav_core::Allocation, Vec<usize>) {
        at_rest(robots, |request| {
            allocate_joint(allocator, request).unwrap()
        })
    }

    /// The slowest control side, and the control sides longer than the period (not those
    /// equal to it); the whole ticks do not count.
    #[test]
    fn overruns_count_the_control_sides_longer_than_the_period() {
        let clock = TickClock {
            start: None,
            tick_us: vec![30_000.0; 5],
            control_us: vec![5_000.0, 12_000.0, 10_000.0, 9_000.0, 15_000.0],
        };
        assert_eq!(clock.overruns(0.01), (15_000.0, 2));
        assert_eq!(clock.overruns(0.02), (15_000.0, 0));
        assert_eq!(TickClock::default().overruns(0.01), (0.0, 0));
    }

    /// The en-route p99 reads the ticks up to the arrival alone: 200 dear ticks en route, then
    /// 800 cheap ones holding. The whole run's p99 is then the dear ticks' 95th percentile, the
    /// en-route one their 99th; an arrival that never comes (or after the run) reads every
    /// tick.
    #[test]
    fn the_en_route_p99_leaves_out_the_ticks_after_the_last_arrival() {
        let tick_us: Vec<f64> = (0..1000)
            .map(|k| if k < 200 { 5_000.0 + k as f64 } else { 1_000.0 })
            .collect();
        let clock = TickClock {
            start: None,
            tick_us,
            control_us: Vec::new(),
        };
        let [_, whole, _, _] = clock.percentiles();
        assert_eq!(whole, 5_000.0 + 189.0);
        // Arrival at the end of tick 199 (t = 1.99 s + dt).
        assert_eq!(clock.tick_p99_until(Some(2.0), 0.01), 5_000.0 + 197.0);
        assert_eq!(clock.tick_p99_until(None, 0.01), whole);
        // Past the run's end: every tick.
        assert_eq!(clock.tick_p99_until(Some(50.0), 0.01), whole);
    }

    /// `swarm_allocator` falls back to the kernel's own tolerance only for a constant out of
    /// range: it is not.
    #[test]
    fn the_swarm_tolerance_is_in_range() {
        assert!(
            current_opt::RobotScales::new()
                .with_residual_tolerance(SWARM_RESIDUAL_TOLERANCE)
                .is_ok()
        );
    }

    /// Fed forward one robot per core (a swarm) or on the calling thread (a few robots), each
    /// robot's targets lose exactly the other robots' pull summed for it alone.
    #[test]
    fn each_robot_is_fed_forward_the_pull_of_the_others() {
        let model =
            crate::build::robot_model_uncalibrated(crate::scenario::RobotKind::NdFeB).unwrap();
        for robots in [3usize, 12] {
            let bodies: Vec<(&RobotModel, Pose2)> = (0..robots)
                .map(|k| {
                    // Off a lattice: no robot's pull cancels by symmetry.
                    let (x, y) = ((k % 4) as f64, (k / 4) as f64);
                    let p = Vec2::new(1e-3 * x + 1e-5 * y * y, 1.1e-3 * y + 2e-5 * x * x);
                    (&model, Pose2::new(p, 0.3 * k as f64))
                })
                .collect();
            let targets = vec![
                (RowKind::ForceX, 1e-6),
                (RowKind::ForceY, -2e-6),
                (RowKind::ForceZ, 0.0),
            ];
            let demand = RobotDemand {
                actuation: Actuation::zeros(
                    vec![RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ],
                    4,
                ),
                targets,
            };
            let mut demands = vec![demand.clone(); robots];
            feed_forward_robot_robot(&mut demands, &bodies);
            let dipoles = RobotDipole::all(&bodies);
            for (k, got) in demands.iter().enumerate() {
                let mut known = Vec3::ZERO;
                for j in (0..robots).filter(|j| *j != k) {
                    known += dipoles[j].pull_on(&dipoles[k]).force_world_n;
                }
                assert!(known.length() > 0.0);
                let mut want = demand.clone();
                current_opt::subtract_feed_forward(&mut want, known);
                let bits = |d: &RobotDemand| -> Vec<u64> {
                    d.targets.iter().map(|(_, v)| v.to_bits()).collect()
                };
                assert_eq!(bits(got), bits(&want), "robot {k} of {robots}");
            }
        }
    }

    /// Regression: one robot the coils could not reach made the joint allocation least-squares,
    /// which gave every robot wrong forces (fig8 ran saturated 95 % of the time at ~7 kJ).
    #[test]
    fn regression_an_unservable_robot_does_not_spoil_the_others() {
        let kinds = vec![RowKind::ForceX, RowKind::ForceY];
        let mut near = Actuation::zeros(kinds.clone(), 3);
        near.set(RowKind::ForceX, 0, 1e-6);
        near.set(RowKind::ForceY, 1, 1e-6);
        near.set(RowKind::ForceX, 2, 0.2e-6);
        // Off the array: the coils barely reach it.
        let mut far = Actuation::zeros(kinds, 3);
        far.set(RowKind::ForceX, 2, 1e-12);
        let robots = [
            RobotDemand {
                actuation: near,
                targets: vec![(RowKind::ForceX, 0.3e-6), (RowKind::ForceY, -0.2e-6)],
            },
            RobotDemand {
                actuation: far,
                targets: vec![(RowKind::ForceX, 0.5e-6), (RowKind::ForceY, 0.0)],
            },
        ];
        let mut allocator = current_opt::MinPower::new();
        let limits = [CoilLimits::new(1.0, 2.0); 3];
        let request = AllocationRequest {
            robots: &robots,
            limits: &limits,
            previous_a: &[0.0; 3],
            dt_s: 0.01,
        };
        let plain = allocator.allocate(&request).unwrap();
        assert_ne!(
            plain.outcome,
            AllocationOutcome::Exact,
            "the joint problem is infeasible"
        );
        let (a, dropped) = joint(&mut allocator, &robots);
        assert_eq!(a.outcome, AllocationOutcome::Exact);
        assert_eq!(dropped, vec![1]);
        let f = robots[0].actuation.apply(&a.currents_a);
        assert!(
            (f[0] - 0.3e-6).abs() < 1e-15 && (f[1] + 0.2e-6).abs() < 1e-15,
            "{f:?}"
        );
        assert!(a.currents_a.iter().all(|i| i.abs() <= 1.0));
    }

    /// Regression (fig8, seed 2): a robot asked for more than the coils could make for it was
    /// dropped, got no force at all and stayed stuck on its coil for the rest of the run.
    #[test]
    fn regression_a_robot_asked_too_much_is_scaled_not_dropped() {
        let kinds = vec![RowKind::ForceX];
        let mut a0 = Actuation::zeros(kinds.clone(), 2);
        a0.set(RowKind::ForceX, 0, 1e-6);
        let mut a1 = Actuation::zeros(kinds, 2);
        a1.set(RowKind::ForceX, 1, 1e-6);
        let robots = [
            RobotDemand {
                actuation: a0,
                targets: vec![(RowKind::ForceX, 0.5e-6)],
            },
            // 1 A can make 1 uN: 2 uN is too much.
            RobotDemand {
                actuation: a1,
                targets: vec![(RowKind::ForceX, 2e-6)],
            },
        ];
        let mut allocator = current_opt::MinPower::new();
        let (a, dropped) = joint(&mut allocator, &robots);
        assert_eq!(a.outcome, AllocationOutcome::Exact);
        assert_eq!(dropped, vec![1]);
        let f0 = robots[0].actuation.apply(&a.currents_a)[0];
        let f1 = robots[1].actuation.apply(&a.currents_a)[0];
        assert!((f0 - 0.5e-6).abs() < 1e-15, "{f0}");
        // 90 % of what the coil can make, in the asked direction, the capacity found to its
        // search's tolerance below the largest (never above it).
        let least = 0.9e-6 * (1.0 - CAPACITY_SCALE_TOLERANCE);
        assert!((least..=0.9e-6 * (1.0 + 1e-12)).contains(&f1), "{f1}");
        assert!(a.currents_a.iter().all(|i| i.abs() <= 1.0));
    }

    /// Regression (swarm_16): robots each servable alone but competing for the same coils got a
    /// least-squares answer that bent every force (saturated 85 % of ticks, robots thrown).
    #[test]
    fn regression_a_crowded_joint_problem_is_scaled_not_least_squares() {
        let robots = contested_pair();
        let (a, _) = joint(&mut current_opt::MinPower::new(), &robots);
        let AllocationOutcome::Scaled { alpha } = a.outcome else {
            panic!("{:?}", a.outcome)
        };
        // I0 = 0.8 alpha, I1 = -1.6 alpha: the second coil limits alpha to 0.625.
        assert!((alpha - 0.625).abs() < 1e-3, "{alpha}");
        let f0 = robots[0].actuation.apply(&a.currents_a)[0];
        let f1 = robots[1].actuation.apply(&a.currents_a)[0];
        assert!((f0 - 0.8e-6 * alpha).abs() < 1e-12 && (f1 + 0.8e-6 * alpha).abs() < 1e-12);
        assert!(a.currents_a.iter().all(|i| i.abs() <= 1.0 + 1e-12));
    }

    /// `MinPower` that counts the calls which may compute its least-squares fallback.
    struct CountingFallbacks {
        inner: current_opt::MinPower,
        full_calls: usize,
    }

    impl CurrentAllocator for CountingFallbacks {
        fn allocate(
            &mut self,
            request: &AllocationRequest<'_>,
        ) -> Result<magnav_core::Allocation, magnav_core::AllocError> {
            self.full_calls += 1;
            self.inner.allocate(request)
        }
        fn allocate_without_fallback(
            &mut self,
            request: &AllocationRequest<'_>,
        ) -> Result<Option<magnav_core::Allocation>, magnav_core::AllocError> {
            self.inner.allocate_without_fallback(request)
        }
    }

    /// Two robots pulling one shared coil in opposite directions: servable alone, not together
    /// (a common scale of 0.625 serves both).
    fn contested_pair() -> [RobotDemand; 2] {
        let mut a0 = Actuation::zeros(vec![RowKind::ForceX], 2);
        a0.set(RowKind::ForceX, 0, 1e-6);
        let mut a1 = Actuation::zeros(vec![RowKind::ForceX], 2);
        a1.set(RowKind::ForceX, 0, 1e-6);
        a1.set(RowKind::ForceX, 1, 1e-6);
        [
            RobotDemand {
                actuation: a0,
                targets: vec![(RowKind::ForceX, 0.8e-6)],
            },
            RobotDemand {
                actuation: a1,
                targets: vec![(RowKind::ForceX, -0.8e-6)],
            },
        ]
    }

    /// Regression (fig9): a contested push computed the joint demand's least-squares fallback
    /// (up to 9.6 ms) and then threw it away for the common scale, and its control side ran
    /// over the 10 ms period. The fallback is now computed only where it is the answer: where
    /// slew bounds keep even zero force out of reach, the answer is the allocator's own, bit
    /// for bit, as before.
    #[test]
    fn regression_a_scaled_joint_answer_does_not_compute_the_fallback_it_discards() {
        let robots = contested_pair();
        let mut counted = CountingFallbacks {
            inner: current_opt::MinPower::new(),
            full_calls: 0,
        };
        let (a, _) = joint(&mut counted, &robots);
        assert!(
            matches!(a.outcome, AllocationOutcome::Scaled { .. }),
            "{:?}",
            a.outcome
        );
        assert_eq!(counted.full_calls, 0);
        // The common scale's currents, as before.
        let common = at_rest(&robots, |request| {
            current_opt::DirectionPreserving::new()
                .with_tolerance(JOINT_SCALE_TOLERANCE)
                .unwrap()
                .allocate(request)
                .unwrap()
        });
        assert_eq!(a, common);

        // From 1 A in both coils at 10 A/s, a 10 ms tick keeps them within 0.1 A of it: the
        // force on the first robot is at least 0.9 uN, never 0.8 alpha uN, so there is no scale.
        let limits = [CoilLimits {
            max_slew_a_per_s: Some(10.0),
            ..CoilLimits::new(1.0, 2.0)
        }; 2];
        let request = AllocationRequest {
            robots: &robots,
            limits: &limits,
            previous_a: &[1.0, 1.0],
            dt_s: 0.01,
        };
        let mut counted = CountingFallbacks {
            inner: current_opt::MinPower::new(),
            full_calls: 0,
        };
        let (a, dropped) = allocate_joint(&mut counted, &request).unwrap();
        assert_eq!(counted.full_calls, 1);
        assert!(dropped.is_empty());
        assert!(
            matches!(a.outcome, AllocationOutcome::LeastSquares { .. }),
            "{:?}",
            a.outcome
        );
        assert_eq!(a, current_opt::MinPower::new().allocate(&request).unwrap());
        assert!(a.currents_a.iter().all(|i| (0.9 - 1e-12..=1.0).contains(i)));
    }

    /// In-plane force rows over `n` coils, each entry uniform in +-1 uN/A.
    fn random_force_rows(rng: &mut ChaCha8Rng, n: usize) -> Actuation {
        use rand::RngExt;
        let mut act = Actuation::zeros(vec![RowKind::ForceX, RowKind::ForceY], n);
        for r in 0..2 {
            for l in 0..n {
                act.row_mut(r)[l] = rng.random_range(-1e-6..1e-6);
            }
        }
        act
    }

    /// 16 robots (32 rows) sharing 48 coils, each row a random mix of every coil, asking
    /// `ask` times what the currents `x0` in the box make: the swarm request of `allocate_swarm`.
    fn swarm_request(seed: u64, ask: f64) -> (Vec<RobotDemand>, Vec<CoilLimits>) {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = 48;
        let limits = vec![CoilLimits::new(1.0, 2.0); n];
        let x0: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let robots = (0..16)
            .map(|_| {
                let act = random_force_rows(&mut rng, n);
                let kinds = act.kinds().to_vec();
                let f = act.apply(&x0);
                RobotDemand {
                    targets: kinds
                        .into_iter()
                        .zip(f.into_iter().map(|v| ask * v))
                        .collect(),
                    actuation: act,
                }
            })
            .collect();
        (robots, limits)
    }

    /// The stacked problem of `request` and the largest common scale of its demands that the
    /// coils can make (clarabel's LP, the oracle).
    fn largest_common_scale(request: &AllocationRequest<'_>) -> (current_opt::StackedProblem, f64) {
        let problem = current_opt::StackedProblem::from_request(request).unwrap();
        let largest = current_opt::max_scale_clarabel(&problem, current_opt::OracleAccuracy::Tight)
            .unwrap()
            .extra[0];
        (problem, largest)
    }

    /// Robots competing for the coils get one common scale no more than
    /// [`JOINT_SCALE_TOLERANCE`] below the largest reachable one (clarabel's LP), with every
    /// robot's force at that scale of its demand and every current in its box.
    #[test]
    fn the_joint_scale_is_within_its_tolerance_of_the_largest() {
        use rand::RngExt;
        let mut scaled = 0;
        for seed in 0..32 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let n = 12;
            let limits = vec![CoilLimits::new(1.0, 2.0); n];
            let robots: Vec<RobotDemand> = (0..3)
                .map(|_| {
                    let act = random_force_rows(&mut rng, n);
                    let kinds = act.kinds().to_vec();
                    RobotDemand {
                        targets: kinds
                            .into_iter()
                            .map(|k| (k, rng.random_range(-3e-6..3e-6)))
                            .collect(),
                        actuation: act,
                    }
                })
                .collect();
            let request = AllocationRequest {
                robots: &robots,
                limits: &limits,
                previous_a: &vec![0.0; n],
                dt_s: 0.01,
            };
            let (problem, largest) = largest_common_scale(&request);
            let (a, dropped) = allocate_joint(&mut current_opt::MinPower::new(), &request).unwrap();
            if !dropped.is_empty() {
                // A robot the coils cannot serve alone was scaled to its own capacity first.
                continue;
            }
            let AllocationOutcome::Scaled { alpha } = a.outcome else {
                // Servable after all: exact, and clarabel agrees.
                assert_eq!(a.outcome, AllocationOutcome::Exact, "seed {seed}");
                assert!(largest >= 1.0 - 1e-6, "seed {seed}: {largest}");
                continue;
            };
            scaled += 1;
            assert!(
                alpha <= largest + 1e-6 && alpha >= largest * (1.0 - JOINT_SCALE_TOLERANCE) - 1e-6,
                "seed {seed}: {alpha} vs the largest {largest}"
            );
            assert!(problem.within_bounds(&a.currents_a), "seed {seed}");
            for d in &robots {
                let f = d.actuation.apply(&a.currents_a);
                for (fr, (_, t)) in f.iter().zip(&d.targets) {
                    assert!(
                        (fr - alpha * t).abs() <= 1e-9 * t.abs().max(1e-6),
                        "seed {seed}"
                    );
                }
            }
        }
        assert!(
            scaled >= 8,
            "only {scaled} of 32 requests were scaled jointly"
        );
    }

    /// A crowded swarm keeps every robot's direction at its own scale, in the box, and moves
    /// faster on average than at the largest common scale (clarabel's LP), which slows every
    /// robot to the pace of the most crowded one.
    #[test]
    fn a_crowded_swarm_gets_one_scale_per_robot() {
        for seed in 0..4 {
            let (robots, limits) = swarm_request(seed, 3.0);
            let n = limits.len();
            let previous = vec![0.0; n];
            let request = AllocationRequest {
                robots: &robots,
                limits: &limits,
                previous_a: &previous,
                dt_s: 0.01,
            };
            let (problem, largest) = largest_common_scale(&request);
            assert!(largest < 1.0, "seed {seed}: the swarm must be crowded");
            let mut swarm = swarm_allocator();
            let (a, dropped) =
                allocate_swarm(&mut swarm, &mut current_opt::MinPower::new(), &request).unwrap();
            assert!(dropped.is_empty());
            let AllocationOutcome::Scaled { alpha } = a.outcome else {
                panic!("seed {seed}: {:?}", a.outcome)
            };
            let scales = swarm.scales().to_vec();
            assert_eq!(alpha, scales.iter().copied().fold(1.0, f64::min));
            let mean = scales.iter().sum::<f64>() / scales.len() as f64;
            assert!(
                mean > largest,
                "seed {seed}: mean scale {mean} vs {largest}"
            );
            assert!(problem.within_bounds(&a.currents_a));
            // Each row misses its scaled target by at most the swarm's tolerance of the most
            // it could be with these currents, `|a_r| |I|` ([`SWARM_RESIDUAL_TOLERANCE`]).
            let i_norm = a.currents_a.iter().map(|v| v * v).sum::<f64>().sqrt();
            for (d, s) in robots.iter().zip(&scales) {
                let f = d.actuation.apply(&a.currents_a);
                for (fr, (kind, t)) in f.iter().zip(&d.targets) {
                    let row = d.actuation.row_of(*kind).unwrap_or(&[]);
                    let reach = row.iter().map(|v| v * v).sum::<f64>().sqrt() * i_norm;
                    assert!(
                        (fr - s * t).abs() <= SWARM_RESIDUAL_TOLERANCE * reach,
                        "seed {seed}: {fr} vs {s} x {t} (reach {reach})"
                    );
                }
            }
        }
    }

    /// A swarm the coils can serve gets the min-power currents of `allocate_joint`, to the
    /// swarm's tolerance.
    #[test]
    fn a_servable_swarm_gets_the_min_power_currents() {
        let (robots, limits) = swarm_request(9, 0.5);
        let previous = vec![0.0; limits.len()];
        let request = AllocationRequest {
            robots: &robots,
            limits: &limits,
            previous_a: &previous,
            dt_s: 0.01,
        };
        let (swarm, _) = allocate_swarm(
            &mut swarm_allocator(),
            &mut current_opt::MinPower::new(),
            &request,
        )
        .unwrap();
        let (joint, _) = allocate_joint(&mut current_opt::MinPower::new(), &request).unwrap();
        assert_eq!(swarm.outcome, AllocationOutcome::Exact);
        let largest = joint.currents_a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (x, y) in swarm.currents_a.iter().zip(&joint.currents_a) {
            assert!(
                (x - y).abs() <= SWARM_RESIDUAL_TOLERANCE * largest,
                "{x} vs {y}"
            );
        }
    }

    /// Past its budget D* Lite hands the tick to A*: the path is still a shortest one.
    #[test]
    fn a_repair_over_budget_falls_back_to_an_optimal_astar_path() {
        let mut grid =
            OccupancyGrid::new(40, 40, 1e-3, Vec2::ZERO, planner_dstar::Connectivity::Four)
                .unwrap();
        let (start, goal) = (Cell::new(0, 0), Cell::new(39, 39));
        let mut planner = DStarLite::new(grid.clone(), start, goal).unwrap();
        assert!(planner.plan().is_ok());
        planner.set_budget(Some(5));
        // A wall across the goal's corner: the repair near the goal touches most of the grid.
        let wall: Vec<Cell> = (20..40).map(|x| Cell::new(x, 30)).collect();
        let changes: Vec<CellChange> = wall.iter().map(|c| CellChange::Block(*c)).collect();
        planner.update_cells(&changes).unwrap();
        for c in &wall {
            grid.set_blocked(*c, true).unwrap();
        }
        let (result, fresh) = plan_or_astar(&mut planner);
        assert!(result.is_ok());
        let path = fresh.expect("A* was used");
        let cost = planner_dstar::path_cost(&grid, &path).unwrap();
        let mut reference = planner_dstar::AStar::new(grid, start, goal).unwrap();
        reference.plan().unwrap();
        assert_eq!(Some(cost), reference.path_cost());
        assert_eq!(path.first(), Some(&start));
        assert_eq!(path.last(), Some(&goal));
    }

    #[test]
    fn a_servable_joint_problem_is_left_alone() {
        let mut act = Actuation::zeros(vec![RowKind::ForceX], 2);
        act.set(RowKind::ForceX, 0, 1e-6);
        act.set(RowKind::ForceX, 1, 1e-6);
        let robots = [
            RobotDemand {
                actuation: act.clone(),
                targets: vec![(RowKind::ForceX, 0.1e-6)],
            },
            RobotDemand {
                actuation: act,
                targets: vec![(RowKind::ForceX, 0.1e-6)],
            },
        ];
        let (a, dropped) = joint(&mut current_opt::MinPower::new(), &robots);
        assert_eq!(a.outcome, AllocationOutcome::Exact);
        assert!(dropped.is_empty());
    }

    /// The rig of scenario `text` with the run's tables, the NdFeB robot, and two sets of
    /// currents on every coil.
    fn tabled_rig(text: &str, name: &str) -> (CoilRig, RobotModel, [Vec<f64>; 2]) {
        let scenario = Scenario::parse(text, name).unwrap();
        let mut rig = coil_rig(&scenario.coil_system).unwrap();
        attach_field_tables(&scenario, &mut rig).unwrap();
        let model =
            crate::build::robot_model_uncalibrated(crate::scenario::RobotKind::NdFeB).unwrap();
        let n = rig.coils.len();
        let a: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64 * 0.7).sin()).collect();
        let b: Vec<f64> = (0..n).map(|i| 0.2 * (i as f64 * 1.3).cos()).collect();
        (rig, model, [a, b])
    }

    /// Robot 0's loads through one `LoadColumns`, step after step (its currents, its pose and
    /// the other robot's), are bit for bit `fresh` (the coils' wrench evaluated afresh at the
    /// magnet's pose) plus the other robot's pull.
    fn assert_kept_loads_are_fresh(
        rig: &CoilRig,
        model: &RobotModel,
        steps: &[(&Vec<f64>, Pose2, Pose2)],
        fresh: impl Fn(&[f64], &magfield::MagnetPose) -> Wrench,
    ) {
        let kept = LoadColumns::new(2);
        for &(currents, pose, other) in steps {
            let bodies = [(model, pose), (model, other)];
            let got =
                magnetic_wrench(rig, currents, &bodies, 0, (&kept, &OnceLock::new())).unwrap();
            let mut want = fresh(currents, &model.magnet_pose(pose.p_world, pose.heading_rad));
            let iw = RobotDipole::of(model, other).pull_on(&RobotDipole::of(model, pose));
            want.force_world_n += iw.force_world_n;
            want.torque_world_nm += iw.torque_world_nm;
            assert_eq!(got, want, "{pose:?}");
        }
    }

    /// The world's kept columns and pull (`LoadColumns`) are invisible: on fig8's tabled rig,
    /// a load at the same pose with new currents (reused), at a new heading (turned), at a new
    /// centroid (fresh) and beside a robot that moved (the pull summed again) is, bit for bit,
    /// the wrench evaluated afresh plus the other robot's.
    #[test]
    fn kept_load_columns_give_the_fresh_loads() {
        let (rig, model, [a, b]) = tabled_rig(
            include_str!("../../../scenarios/fig8_three_robots_64coil.ron"),
            "fig8",
        );
        let here = Pose2::new(Vec2::new(0.4e-3, -0.9e-3), 0.2);
        let other = Pose2::new(Vec2::new(-1.2e-3, 0.5e-3), 1.0);
        let turned = Pose2::new(here.p_world, 0.25);
        let moved = Pose2::new(here.p_world + Vec2::new(3e-6, 0.0), 0.25);
        let away = Pose2::new(other.p_world + Vec2::new(0.0, 50e-6), 1.0);
        let steps = [
            (&a, here, other),
            (&b, here, other),
            (&b, turned, other),
            (&a, moved, other),
            (&a, moved, away),
        ];
        assert_kept_loads_are_fresh(&rig, &model, &steps, |currents, pose| {
            magfield::wrench(&rig.coils, currents, &model.magnet, pose).unwrap()
        });
    }

    /// On the 100-robot swarm's 32 x 32 array (beyond the all-tabled sets) a robot held in
    /// place turns, and its kept columns turn with it: a load at the same pose with new
    /// currents, at a new heading, beside a neighbour that turned (the pull kept) and at a new
    /// centroid is, bit for bit, the planar columns' wrench evaluated afresh plus the other
    /// robot's.
    #[test]
    fn kept_load_columns_turn_on_the_swarms_array() {
        let (rig, model, [a, b]) = tabled_rig(
            include_str!("../../../scenarios/swarm_100_robots_32x32.ron"),
            "swarm",
        );
        let here = Pose2::new(Vec2::new(1.4e-3, -2.9e-3), 0.2);
        let other = Pose2::new(Vec2::new(-1.2e-3, 0.5e-3), 1.0);
        let turned = Pose2::new(here.p_world, 0.25);
        let turned_back = Pose2::new(here.p_world, -2.0);
        let moved = Pose2::new(here.p_world + Vec2::new(3e-6, 0.0), 0.25);
        // The neighbour turned in place: its dipole (along z) and so the pull are as before.
        let other_turned = Pose2::new(other.p_world, -0.7);
        let steps = [
            (&a, here, other),
            (&b, here, other),
            (&b, turned, other),
            (&a, turned_back, other_turned),
            (&a, moved, other_turned),
        ];
        assert_kept_loads_are_fresh(&rig, &model, &steps, |currents, pose| {
            WrenchColumns::planar(&rig.coils, currents, &model.magnet, pose)
                .unwrap()
                .wrench(currents, &model.magnet)
                .unwrap()
        });
    }

    proptest::proptest! {
        /// Two robot bodies anywhere, at any headings: wherever the polygons overlap, their
        /// bounding discs meet, so skipping the pairs whose discs are apart loses no contact;
        /// and bodies a millimetre further apart are skipped.
        #[test]
        fn bodies_that_touch_have_meeting_discs(
            x in -400e-6f64..400e-6, y in -400e-6f64..400e-6,
            h0 in -3.2f64..3.2, h1 in -3.2f64..3.2,
        ) {
            let model =
                crate::build::robot_model_uncalibrated(crate::scenario::RobotKind::NickelSu8).unwrap();
            let a = body_polygon(&model, &Pose2::new(Vec2::ZERO, h0));
            let b = body_polygon(&model, &Pose2::new(Vec2::new(x, y), h1));
            if polygons_overlap(&a, &b) {
                proptest::prop_assert!(Disc::around(&a).may_meet(&Disc::around(&b)));
            }
            let far = body_polygon(&model, &Pose2::new(Vec2::new(x + 1e-3, y), h1));
            proptest::prop_assert!(!Disc::around(&a).may_meet(&Disc::around(&far)));
        }
    }

    /// The robot-robot pull from dipoles computed once is the interaction of the two
    /// point-dipole magnets posed afresh (to rounding: the pull takes the one-pass pair
    /// formula, [`magfield::dipole_dipole_wrench`]), for hard and soft robots at headings and
    /// separations all round; where the bodies overlap, the source sits at touching distance.
    #[test]
    fn dipole_pull_is_the_point_dipoles_interaction() {
        use crate::scenario::RobotKind;
        for kind in [RobotKind::NdFeB, RobotKind::NickelSu8] {
            let model = crate::build::robot_model_uncalibrated(kind).unwrap();
            let interaction = |src: Pose2, dst: Pose2| {
                let state = |p: Pose2| {
                    let pose = model.magnet_pose(p.p_world, p.heading_rad);
                    magfield::MagnetState {
                        magnet: &model.interaction_magnet,
                        pose,
                        magnetization_world: model.magnet.actuation_magnetization_world(&pose),
                    }
                };
                magfield::magnet_interaction(&state(src), &state(dst)).unwrap()
            };
            let dst = Pose2::new(Vec2::new(0.1e-3, -0.2e-3), 0.3);
            for k in 0..24 {
                let angle = f64::from(k) * 0.61;
                let d = 0.3e-3 * (1.0 + f64::from(k % 5));
                let src = Pose2::new(
                    dst.p_world + Vec2::new(angle.cos(), angle.sin()) * d,
                    f64::from(k) * 0.37,
                );
                let got = RobotDipole::of(&model, src).pull_on(&RobotDipole::of(&model, dst));
                let want = interaction(src, dst);
                let close = |a: Vec3, b: Vec3| (a - b).length() <= 1e-13 * b.length();
                assert!(want.force_world_n.length() > 0.0, "{kind:?} {k}");
                assert!(close(got.force_world_n, want.force_world_n), "{kind:?} {k}");
                assert!(
                    close(got.torque_world_nm, want.torque_world_nm),
                    "{kind:?} {k}"
                );
            }
            // Overlapping: the pull is that of the source moved out to touching distance.
            let touch = model.size_m.x.min(model.size_m.y);
            let src = Pose2::new(dst.p_world + Vec2::new(0.2 * touch, 0.0), 1.1);
            let at_touch = Pose2::new(dst.p_world + Vec2::new(touch, 0.0), 1.1);
            let got = RobotDipole::of(&model, src).pull_on(&RobotDipole::of(&model, dst));
            let want = interaction(at_touch, dst);
            let scale = want.force_world_n.length();
            assert!(scale > 0.0);
            assert!((got.force_world_n - want.force_world_n).length() <= 1e-12 * scale);
        }
    }

    /// The 100-robot scenario's 32 x 32 microcoil array at its defaults.
    fn array_32x32() -> CoilRig {
        crate::build::coil_rig(&crate::scenario::CoilSystemSpec::MicrocoilArray {
            rows: 32,
            cols: 32,
            pitch_um: None,
            max_current_a: None,
        })
        .unwrap()
    }

    /// A robot over the 32 x 32 array: the coils pruned from its force rows are most of the
    /// array, each within the tolerance of the largest column, and the rest (and every field
    /// and torque row) are untouched.
    #[test]
    fn pruning_drops_only_forces_within_the_maps_error() {
        let rig = array_32x32();
        let model = crate::build::robot_model(
            crate::scenario::RobotKind::NdFeB,
            &rig.coils,
            Vec2::new(1e-3, -2e-3),
        )
        .unwrap();
        let pose = model.magnet_pose(Vec2::new(1e-3, -2e-3), 0.4);
        let full = magfield::actuation(&rig.coils, &model.magnet, &pose).unwrap();
        let mut pruned = full.clone();
        let tol = model.magnet.tolerance();
        prune_faint_forces(&mut pruned, tol);
        let n = full.n_coils();
        let largest = (0..n)
            .map(|c| full.force_per_ampere(c).length())
            .fold(0.0, f64::max);
        let mut dropped = 0;
        for c in 0..n {
            let (f, p) = (full.force_per_ampere(c), pruned.force_per_ampere(c));
            if p == Vec3::ZERO && f != Vec3::ZERO {
                dropped += 1;
                assert!(f.length() <= tol * largest, "coil {c}: {f:?}");
            } else {
                assert_eq!(f, p, "coil {c}");
            }
        }
        for r in 3..9 {
            assert_eq!(full.row(r), pruned.row(r));
        }
        assert!(dropped > n / 2, "only {dropped} of {n} pruned");
    }

    /// The loop's maps are the control magnet's ([`crate::build::CONTROL_TOLERANCE`]): over the
    /// 32 x 32 array, pruned as a swarm's, every coil's force per ampere is within that
    /// tolerance (plus the reference's own) of the largest column from the every-coil
    /// reference, and they keep fewer coils than maps at the world's tolerance would.
    #[test]
    fn the_loops_maps_meet_the_control_tolerance_with_fewer_coils() {
        use crate::build::{ACTUATION_TOLERANCE, CONTROL_TOLERANCE};
        let rig = array_32x32();
        let model =
            crate::build::robot_model_uncalibrated(crate::scenario::RobotKind::NdFeB).unwrap();
        assert_eq!(model.control_magnet.tolerance(), CONTROL_TOLERANCE);
        assert_eq!(model.magnet.tolerance(), ACTUATION_TOLERANCE);
        let force = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];
        let kept = |a: &Actuation| {
            (0..a.n_coils())
                .filter(|c| a.force_per_ampere(*c) != Vec3::ZERO)
                .count()
        };
        let (mut control_kept, mut world_kept) = (0, 0);
        for (x_um, y_um, heading) in [
            (1000.0, -2000.0, 0.4),
            (-3250.0, 250.0, 2.0),
            (7000.0, 6500.0, -1.0),
        ] {
            let p = Vec2::new(x_um * 1e-6, y_um * 1e-6);
            let pose = model.magnet_pose(p, heading);
            let reference =
                magfield::actuation_every_coil(&rig.coils, &model.magnet, &pose).unwrap();
            let largest = (0..reference.n_coils())
                .map(|c| reference.force_per_ampere(c).length())
                .fold(0.0, f64::max);
            let mut maps = Vec::new();
            for magnet in [&model.control_magnet, &model.magnet] {
                let mut a = Actuation::zeros(Vec::new(), 0);
                actuation_rows_into(&rig.coils, magnet, &pose, &force, &mut a).unwrap();
                prune_faint_forces(&mut a, magnet.tolerance());
                maps.push(a);
            }
            for c in 0..reference.n_coils() {
                let error = (maps[0].force_per_ampere(c) - reference.force_per_ampere(c)).length();
                assert!(
                    error <= (CONTROL_TOLERANCE + ACTUATION_TOLERANCE) * largest,
                    "({x_um}, {y_um}) um, coil {c}: {error:e} of {largest:e}"
                );
            }
            control_kept += kept(&maps[0]);
            world_kept += kept(&maps[1]);
            // The tolerance is far below what the tracker's 20 um do to the same map anyway
            // (300 to 540 times it at these poses).
            let noisy_pose = model.magnet_pose(p + Vec2::new(20e-6, 0.0), heading);
            let noisy =
                magfield::actuation_every_coil(&rig.coils, &model.magnet, &noisy_pose).unwrap();
            let moved = (0..reference.n_coils())
                .map(|c| (noisy.force_per_ampere(c) - reference.force_per_ampere(c)).length())
                .fold(0.0, f64::max);
            assert!(
                moved > 100.0 * CONTROL_TOLERANCE * largest,
                "20 um move the map by {moved:e} of {largest:e}"
            );
        }
        assert!(
            control_kept < world_kept,
            "{control_kept} coils kept at the control tolerance, {world_kept} at the world's"
        );
    }

    /// Regression: when a move of the joint plan was complete (the robot within a quarter cell
    /// of its end), the reference was projected onto the next move, which starts at that end,
    /// and jumped there in one tick: 245 um on the 100-robot swarm, whose robots were then
    /// thrown at up to 20 mm/s. A new path now continues the reference: for a move on round a
    /// corner, a wait, and a D* Lite path that starts at a cell centre the reference has not
    /// reached, it first goes to the new path; on a move back, it is on it already.
    #[test]
    fn regression_a_completed_move_does_not_jump_the_reference() {
        let um = |x: f64, y: f64| Vec2::new(x, y) * 1e-6;
        let step = 5e-6; // 500 um/s for one 10 ms tick
        // The robot came along +x to the cell at (0, 0) and its reference is 250 um short of it.
        let reference = um(-250.0, 0.0);
        // The new path, the points the reference passes through, and whether the projection
        // jumped.
        let paths = [
            (
                vec![um(0.0, 0.0), um(0.0, 1000.0)],
                vec![reference, um(0.0, 0.0), um(0.0, 1000.0)],
                true,
            ), // round a corner
            (
                vec![um(0.0, 0.0), um(-1000.0, 0.0)],
                vec![um(0.0, 0.0), um(-1000.0, 0.0)],
                false,
            ), // back: on the path, 250 um along it
            (vec![um(0.0, 0.0)], vec![reference, um(0.0, 0.0)], true), // wait in the cell
            (
                vec![um(0.0, -500.0), um(0.0, 500.0), um(1000.0, 500.0)],
                vec![reference, um(0.0, 0.0), um(0.0, 500.0), um(1000.0, 500.0)],
                true,
            ), // a path beside the reference: to its nearest point first
        ];
        for (plan, through, jumped) in paths {
            // What the reference did before: a quarter cell in one tick.
            let projected = point_at(&plan, project_on_polyline(reference, &plan).1 + step).0;
            assert_eq!(
                (projected - reference).length() > 200e-6,
                jumped,
                "{plan:?}"
            );
            let (path, s) = continued_from(reference, &plan);
            assert_eq!(path, through, "{plan:?}");
            assert!(
                (point_at(&path, s).0 - reference).length() < 1e-12,
                "{plan:?}"
            );
            // Tick by tick at the cruise speed, the reference moves one step at a time to the
            // path's end and stays there.
            let end = *plan.last().unwrap();
            let mut last = reference;
            for tick in 1..800 {
                let now = point_at(&path, s + f64::from(tick) * step).0;
                assert!(
                    (now - last).length() <= step * (1.0 + 1e-9),
                    "{plan:?} tick {tick}"
                );
                last = now;
            }
            assert_eq!(last, end, "{plan:?}");
        }
    }
}
