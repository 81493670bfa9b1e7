//! The coils' side of every tick of the closed loop: ONE joint allocation within the limits the
//! guarded driver allows for the next tick, the hardware clamp, the slew-limited command at each
//! substep through [`HardwareLoop`], and the books (energy, peak current, clamps, saturation,
//! the current log, the guard's events). `sim::run` and `push::run_push` share it.

use magnav_core::{
    Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator, RobotDemand,
    RowKind, Vec2,
};

use crate::build::{CoilRig, RobotModel};
use crate::hardware::HardwareLoop;
use crate::scenario::AllocatorSpec;
use crate::sim::{Event, SimError, allocate_joint, make_allocator};
use magfield::actuation;

/// The allocator, the guarded driver and their books for one run.
pub struct CoilBook {
    allocator: Box<dyn CurrentAllocator>,
    /// The joint allocator of a swarm ([`crate::sim::allocate_swarm`]).
    swarm: current_opt::RobotScales,
    hardware: HardwareLoop,
    rig_limits: Vec<magnav_core::CoilLimits>,
    /// The currents commanded this tick, A.
    pub commanded_a: Vec<f64>,
    /// The currents flowing at the last substep, A.
    pub flowing_a: Vec<f64>,
    /// Integral of sum R I^2 over the flowing currents, J.
    pub energy_j: f64,
    /// Largest flowing current magnitude, A.
    pub max_current_a: f64,
    /// Ticks whose allocation had to be clamped, plus substeps with a current above its limit.
    pub clamps: usize,
    /// Ticks whose allocation was not exact.
    pub not_exact: usize,
    /// `(t, flowing currents)` per tick.
    pub log: Vec<(f64, Vec<f64>)>,
    /// Fraction of the largest common scale of an infeasible joint demand that is asked for
    /// (1: the largest itself). See [`CoilBook::with_saturation_margin`].
    saturation_margin: f64,
    /// Ticks whose scaled demand was backed off by the saturation margin.
    pub backed_off: usize,
    /// Largest electrical power of one allocation, W. See [`CoilBook::with_power_budget`].
    power_budget_w: f64,
    /// Ticks whose demand was scaled down to the power budget.
    pub power_limited: usize,
    /// Each robot's own scale when the last allocation was a crowded swarm's (else empty).
    robot_scales: Vec<f64>,
    /// Per swarm robot: ticks scaled below [`STARVED_SCALE`], less the ticks it was not (see
    /// [`starvation_priority`]).
    starved_ticks: Vec<u32>,
    /// Weight of the stiffness penalty, W / (N/m)^2 (0: off; [`CoilBook::with_stiffness_cost`]).
    stiffness_cost: f64,
}

/// One robot's force gradient per ampere of every coil, N/(m A): the rows dFx/dx, dFy/dy and
/// dFx/dy at its estimated pose (what [`CoilBook::with_stiffness_cost`] penalises).
pub type StiffnessRows = [Vec<f64>; 3];

/// Step of the central differences of [`force_gradient`], m.
pub const GRADIENT_STEP_M: f64 = 5e-6;

/// The force gradient rows (dFx/dx, dFy/dy, dFx/dy, per ampere of every coil) of a robot at
/// `p_world`, by central differences of its actuation ([`GRADIENT_STEP_M`] either side).
///
/// # Errors
/// A message when the actuation fails or lacks a force row.
pub fn force_gradient(
    rig: &CoilRig,
    model: &RobotModel,
    p_world: Vec2,
    heading: f64,
) -> Result<StiffnessRows, String> {
    let d = GRADIENT_STEP_M;
    let at = |shift: Vec2| {
        actuation(
            &rig.coils,
            &model.magnet,
            &model.magnet_pose(p_world + shift, heading),
        )
        .map_err(|e| e.to_string())
    };
    let (ex, ey) = (Vec2::new(d, 0.0), Vec2::new(0.0, d));
    let [xp, xm, yp, ym] = [at(ex)?, at(-ex)?, at(ey)?, at(-ey)?];
    let diff =
        |plus: &Actuation, minus: &Actuation, kind| match (plus.row_of(kind), minus.row_of(kind)) {
            (Some(a), Some(b)) => Ok(a.iter().zip(b).map(|(a, b)| (a - b) / (2.0 * d)).collect()),
            _ => Err(format!("no {kind:?} row")),
        };
    Ok([
        diff(&xp, &xm, RowKind::ForceX)?,
        diff(&yp, &ym, RowKind::ForceY)?,
        diff(&yp, &ym, RowKind::ForceX)?,
    ])
}

/// A swarm robot scaled below this is starved for that tick.
pub const STARVED_SCALE: f64 = 0.9;
/// Ticks of starvation that double a robot's shortfall cost.
pub const STARVATION_DOUBLING_TICKS: u32 = 20;
/// The largest factor starvation puts on a robot's shortfall cost.
pub const MAX_STARVATION_PRIORITY: f64 = 1000.0;
/// Where the starvation count stops (see [`starvation_priority`]).
pub const STARVATION_COUNT_CAP: u32 = 40 * STARVATION_DOUBLING_TICKS;

/// The factor on a swarm robot's shortfall cost ([`current_opt::RobotScales::set_priorities`])
/// after `starved_ticks` net ticks of starvation: it doubles every
/// [`STARVATION_DOUBLING_TICKS`], up to [`MAX_STARVATION_PRIORITY`].
///
/// Why: the shortfall cost trades a robot's force for coil power. A robot on a dead spot (over
/// a coil centre, where the coil beneath pushes nothing in the plane) needs dear currents: at
/// the plain cost one got 36-45 % of its demand, 0.28 uN at its true pose against the 0.43 uN
/// of static friction, for 84 s, while the whole 100-robot plan waited for it. The count rises
/// while the robot is starved and falls while it is not, so its priority settles where it gets
/// what it needs, and decays once it has moved on. The count stops at
/// [`STARVATION_COUNT_CAP`]: the priority is at its cap from 200 ticks on, so a robot starved
/// that long keeps the full priority for up to 6 s after it is served.
#[must_use]
pub fn starvation_priority(starved_ticks: u32) -> f64 {
    2f64.powf(f64::from(starved_ticks) / f64::from(STARVATION_DOUBLING_TICKS))
        .min(MAX_STARVATION_PRIORITY)
}

impl CoilBook {
    /// The scenario's allocator and a guarded driver for `rig`, started one substep before 0
    /// (silent for five ticks, the guard zeroes the coils).
    ///
    /// # Errors
    /// [`SimError::Build`] for a bad allocator setting or driver configuration.
    pub fn new(
        spec: AllocatorSpec,
        rig: &CoilRig,
        dt: f64,
        substeps: u32,
    ) -> Result<Self, SimError> {
        let mut hardware = HardwareLoop::new(rig, 5.0 * dt).map_err(SimError::Build)?;
        hardware
            .start(-dt / f64::from(substeps))
            .map_err(SimError::Build)?;
        let n = rig.coils.len();
        Ok(Self {
            allocator: make_allocator(spec)?,
            swarm: crate::sim::swarm_allocator(),
            hardware,
            rig_limits: rig.limits.clone(),
            commanded_a: vec![0.0; n],
            flowing_a: vec![0.0; n],
            energy_j: 0.0,
            max_current_a: 0.0,
            clamps: 0,
            not_exact: 0,
            log: Vec::new(),
            saturation_margin: 1.0,
            backed_off: 0,
            power_budget_w: f64::INFINITY,
            power_limited: 0,
            robot_scales: Vec::new(),
            starved_ticks: Vec::new(),
            stiffness_cost: 0.0,
        })
    }

    /// Penalise the in-plane stiffness of the allocated currents at each robot: the allocation
    /// minimises `sum R I^2 + cost |G I|^2` instead of the power alone, `G I` the force gradient
    /// rows (dFx/dx, dFy/dy, dFx/dy) given to [`CoilBook::allocate_stiff`], `cost` in
    /// W / (N/m)^2. A non-finite or non-positive cost leaves it off.
    ///
    /// Why: a minimum-power allocation can put a robot on a saddle of its magnet's potential,
    /// where a few micrometres of pose error turn the force against the demand and grow it
    /// (fig9 seed 1 at 43.91 s: a pusher asked for 0.72 uN ran 328 um backwards in one tick).
    /// The penalty is the power problem with one virtual coil per gradient row, as
    /// `RobotScales` adds its shortfalls: the virtual coil's "current" is the row's value.
    #[must_use]
    pub fn with_stiffness_cost(mut self, cost: f64) -> Self {
        if cost.is_finite() && cost > 0.0 {
            self.stiffness_cost = cost;
        }
        self
    }

    /// When the joint demand is beyond what the coils can make, ask for `margin` (in (0, 1]) of
    /// the largest common scale alpha instead of alpha itself, at minimum power.
    ///
    /// Why: at alpha the direction-preserving allocation sits on the edge of the reachable set,
    /// where the power grows without bound for the last few per cent of force. On the microcoil
    /// array three pushers crossing the coil lines where their push direction is weakest ask
    /// for 0.6 uN each and reach alpha = 0.88 with 304 of 320 coils at their derated limit
    /// (453 W); 0.8 alpha needs 64 W and 132 coils. Those edge ticks also heat every coil, so
    /// the guard's next-tick limits fall and the next ticks are infeasible too, and they throw
    /// the robots: hundreds of coils at their limit in a delicate balance make several uN at a
    /// true pose 20 um from the estimated one. A margin outside (0, 1] leaves the default (1).
    #[must_use]
    pub fn with_saturation_margin(mut self, margin: f64) -> Self {
        if margin.is_finite() && margin > 0.0 && margin <= 1.0 {
            self.saturation_margin = margin;
        }
        self
    }

    /// ONE allocation for every robot's demand ([`allocate_joint`]) within what the coils may
    /// carry this tick without heating past the guard's threshold, clamped to the scenario's
    /// limits (nothing above a limit reaches the coils). Returns the allocation and the in-plane
    /// force it achieves for each robot (its first two rows).
    ///
    /// # Errors
    /// [`SimError::Runtime`] when the allocator fails.
    pub fn allocate(
        &mut self,
        demands: &[RobotDemand],
        t: f64,
        dt: f64,
        h: f64,
        events: &mut Vec<Event>,
    ) -> Result<(magnav_core::Allocation, Vec<Option<Vec2>>), SimError> {
        self.allocate_keeping(demands, &[], t, dt, h, events)
    }

    /// As [`CoilBook::allocate`], with `keep[k][r]` the part of robot k's target row r that the
    /// saturation margin and the power budget leave whole when they scale the demands (the
    /// scaled target is s (target + keep) - keep; missing entries are 0): the known
    /// robot-robot forces fed forward. Scaled with the rest, a pusher at scale 0.35 felt 65 % of
    /// its neighbour's 0.4 uN repulsion uncompensated and drifted off its face. When keeping
    /// them whole cannot be met (or not within the budget in three tries), everything is
    /// scaled.
    ///
    /// # Errors
    /// [`SimError::Runtime`] when the allocator fails.
    pub fn allocate_keeping(
        &mut self,
        demands: &[RobotDemand],
        keep: &[Vec<f64>],
        t: f64,
        dt: f64,
        h: f64,
        events: &mut Vec<Event>,
    ) -> Result<(magnav_core::Allocation, Vec<Option<Vec2>>), SimError> {
        self.allocate_stiff(demands, keep, &[], t, dt, h, events)
    }

    /// As [`CoilBook::allocate_keeping`], with every robot's force gradient rows for the
    /// stiffness penalty ([`CoilBook::with_stiffness_cost`]; ignored when it is off, when
    /// `stiffness` does not give one entry per robot, and for swarms).
    ///
    /// # Errors
    /// [`SimError::Runtime`] when the allocator fails.
    #[allow(clippy::too_many_arguments)]
    pub fn allocate_stiff(
        &mut self,
        demands: &[RobotDemand],
        keep: &[Vec<f64>],
        stiffness: &[StiffnessRows],
        t: f64,
        dt: f64,
        h: f64,
        events: &mut Vec<Event>,
    ) -> Result<(magnav_core::Allocation, Vec<Option<Vec2>>), SimError> {
        let n_coils = self.rig_limits.len();
        let n_robots = demands.len();
        let mut previous = self.commanded_a.clone();
        let mut tick_limits = self.hardware.limits_for_next_tick(dt, h);
        let rows: usize = demands.iter().map(|d| d.targets.len()).sum();
        let augmented = if self.stiffness_cost > 0.0
            && rows < crate::sim::SWARM_ROWS
            && !stiffness.is_empty()
            && stiffness.len() == n_robots
        {
            self.with_virtual_stiffness(demands, stiffness, &mut tick_limits, &mut previous)
        } else {
            None
        };
        let demands = augmented.as_deref().unwrap_or(demands);
        let request = AllocationRequest {
            robots: demands,
            limits: &tick_limits,
            previous_a: &previous,
            dt_s: dt,
        };
        let joint = if rows >= crate::sim::SWARM_ROWS {
            self.starved_ticks.resize(demands.len(), 0);
            let priorities: Vec<f64> = self
                .starved_ticks
                .iter()
                .map(|t| starvation_priority(*t))
                .collect();
            // Finite and positive by construction.
            let _ = self.swarm.set_priorities(&priorities);
            crate::sim::allocate_swarm(&mut self.swarm, self.allocator.as_mut(), &request)
        } else {
            allocate_joint(self.allocator.as_mut(), &request)
        };
        let (allocation, dropped) = joint.map_err(|e| SimError::Runtime {
            t_s: t,
            what: e.to_string(),
        })?;
        self.robot_scales.clear();
        if rows >= crate::sim::SWARM_ROWS {
            if self.swarm.last_fell_back() {
                // The dear ticks of a swarm: the shortfall solve stalled from zero and warm.
                events.push(Event {
                    t_s: t,
                    kind: "swarm_fallback".into(),
                    robot: -1,
                    detail: "the per-robot scales stalled: one common scale for every robot".into(),
                });
            }
            if matches!(allocation.outcome, AllocationOutcome::Scaled { .. }) {
                self.robot_scales.extend_from_slice(self.swarm.scales());
            }
            for (k, t) in self.starved_ticks.iter_mut().enumerate() {
                let s = self.robot_scales.get(k).copied().unwrap_or(1.0);
                *t = if s < STARVED_SCALE {
                    (*t + 1).min(STARVATION_COUNT_CAP)
                } else {
                    t.saturating_sub(1)
                };
            }
        }
        for k in dropped {
            events.push(Event {
                t_s: t,
                kind: "unservable".into(),
                robot: k as i64,
                detail: "demand scaled to what the coils can make for this robot alone, or freed"
                    .into(),
            });
        }
        let mut allocation = match allocation.outcome {
            AllocationOutcome::Scaled { alpha } if self.saturation_margin < 1.0 && alpha > 0.0 => {
                let scale = self.saturation_margin * alpha;
                let backed = match self.scaled_allocation(&request, scale, keep, t)? {
                    Some(a) => Some(a),
                    None => self.scaled_allocation(&request, scale, &[], t)?,
                };
                match backed {
                    Some(a) => {
                        self.backed_off += 1;
                        self.robot_scales.clear();
                        a
                    }
                    None => allocation,
                }
            }
            _ => allocation,
        };
        let scale = match allocation.outcome {
            AllocationOutcome::Exact => Some(1.0),
            AllocationOutcome::Scaled { alpha } => Some(alpha),
            _ => None,
        };
        let power = self.power_w(&allocation.currents_a);
        if let Some(scale) = scale
            && power > self.power_budget_w
        {
            let budget = self.power_budget_w;
            let within = scale * (budget / power).sqrt() * (1.0 - 1e-9);
            // Keeping the fed-forward part whole, the power is no longer s^2 P: a few tries.
            let mut s_try = within;
            let mut found = None;
            for _ in 0..3 {
                let Some(a) = self.scaled_allocation(&request, s_try, keep, t)? else {
                    break;
                };
                let p = self.power_w(&a.currents_a);
                if p <= budget * (1.0 + 1e-9) {
                    found = Some(a);
                    break;
                }
                s_try *= (budget / p).sqrt() * (1.0 - 1e-9);
            }
            if found.is_none() {
                found = self.scaled_allocation(&request, within, &[], t)?;
            }
            if let Some(a) = found {
                self.power_limited += 1;
                self.robot_scales.clear();
                allocation = a;
            }
        }
        if allocation.outcome != AllocationOutcome::Exact {
            self.not_exact += 1;
        }
        // The virtual stiffness coils and rows end here.
        allocation.currents_a.truncate(n_coils);
        allocation.achieved.truncate(n_robots);
        let mut clamped = false;
        for ((i, lim), out) in allocation
            .currents_a
            .iter()
            .zip(&self.rig_limits)
            .zip(self.commanded_a.iter_mut())
        {
            let c = if i.is_finite() {
                i.clamp(-lim.max_current_a, lim.max_current_a)
            } else {
                0.0
            };
            clamped |= c != *i;
            *out = c;
        }
        if clamped {
            self.clamps += 1;
            events.push(Event {
                t_s: t,
                kind: "limit_clamp".into(),
                robot: -1,
                detail: "allocator returned a current beyond its limit".into(),
            });
        }
        let achieved = allocation
            .achieved
            .iter()
            .map(|a| (a.len() >= 2).then(|| Vec2::new(a[0], a[1])))
            .collect();
        Ok((allocation, achieved))
    }

    /// The demands with one virtual coil per stiffness row appended (zero columns in the real
    /// robots' rows) and one pseudo-robot per robot whose three rows ask `G I - g0 z = 0`: the
    /// virtual coil's current `z` is the row's value over `g0` (the largest gradient entry, so
    /// the rows stay well scaled), and its resistance `cost g0^2` makes its power
    /// `cost (G I)^2`. `None` when the gradients are all zero or not finite.
    fn with_virtual_stiffness(
        &self,
        demands: &[RobotDemand],
        stiffness: &[StiffnessRows],
        limits: &mut Vec<CoilLimits>,
        previous: &mut Vec<f64>,
    ) -> Option<Vec<RobotDemand>> {
        let n_coils = self.rig_limits.len();
        let g0 = stiffness
            .iter()
            .flat_map(|rows| rows.iter().flatten())
            .fold(0.0f64, |m, g| m.max(g.abs()));
        let sizes_agree = demands.iter().all(|d| d.actuation.n_coils() == n_coils)
            && stiffness.iter().flatten().all(|row| row.len() == n_coils);
        if !(g0 > 0.0 && g0.is_finite() && sizes_agree) {
            return None;
        }
        let width = n_coils + 3 * stiffness.len();
        let mut out: Vec<RobotDemand> = demands
            .iter()
            .map(|d| {
                let mut a = Actuation::zeros(d.actuation.kinds().to_vec(), width);
                for r in 0..d.actuation.rows() {
                    a.row_mut(r)[..n_coils].copy_from_slice(d.actuation.row(r));
                }
                RobotDemand {
                    actuation: a,
                    targets: d.targets.clone(),
                }
            })
            .collect();
        let kinds = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];
        for (k, rows) in stiffness.iter().enumerate() {
            let mut a = Actuation::zeros(kinds.to_vec(), width);
            for (r, row) in rows.iter().enumerate() {
                let dst = a.row_mut(r);
                dst[..n_coils].copy_from_slice(row);
                dst[n_coils + 3 * k + r] = -g0;
            }
            out.push(RobotDemand {
                actuation: a,
                targets: kinds.iter().map(|kind| (*kind, 0.0)).collect(),
            });
        }
        // |G I| / g0 is at most the sum of |I|: a bound the virtual coils never reach.
        let bound = self
            .rig_limits
            .iter()
            .map(|l| l.max_current_a)
            .sum::<f64>()
            .max(1.0);
        limits.extend(std::iter::repeat_n(
            CoilLimits {
                max_current_a: bound,
                resistance_ohm: self.stiffness_cost * g0 * g0,
                max_slew_a_per_s: None,
            },
            3 * stiffness.len(),
        ));
        previous.extend(std::iter::repeat_n(0.0, 3 * stiffness.len()));
        Some(out)
    }

    /// What the last allocation did for robot `k` whose joint outcome was `joint`: a crowded
    /// swarm's robots each have their own scale ([`current_opt::RobotScales`]).
    #[must_use]
    pub fn robot_outcome(&self, k: usize, joint: AllocationOutcome) -> AllocationOutcome {
        match self.robot_scales.get(k) {
            Some(s) if *s >= 1.0 => AllocationOutcome::Exact,
            Some(s) => AllocationOutcome::Scaled { alpha: *s },
            None => joint,
        }
    }

    /// The minimum-power allocation of every demand scaled by `scale` around `keep` (see
    /// [`CoilBook::allocate_keeping`]), labelled `Scaled` with it; `None` when the allocator
    /// cannot meet that exactly.
    fn scaled_allocation(
        &mut self,
        request: &AllocationRequest<'_>,
        scale: f64,
        keep: &[Vec<f64>],
        t: f64,
    ) -> Result<Option<magnav_core::Allocation>, SimError> {
        let scaled: Vec<RobotDemand> = request
            .robots
            .iter()
            .enumerate()
            .map(|(k, d)| RobotDemand {
                actuation: d.actuation.clone(),
                targets: d
                    .targets
                    .iter()
                    .enumerate()
                    .map(|(r, (kind, v))| {
                        let o = keep
                            .get(k)
                            .and_then(|row| row.get(r))
                            .copied()
                            .unwrap_or(0.0);
                        (*kind, scale * (v + o) - o)
                    })
                    .collect(),
            })
            .collect();
        let mut out = self
            .allocator
            .allocate(&AllocationRequest {
                robots: &scaled,
                ..*request
            })
            .map_err(|e| SimError::Runtime {
                t_s: t,
                what: e.to_string(),
            })?;
        if out.outcome != AllocationOutcome::Exact {
            return Ok(None);
        }
        out.outcome = AllocationOutcome::Scaled { alpha: scale };
        Ok(Some(out))
    }

    /// Scales every demand down (one common factor, directions kept) when its minimum-power
    /// allocation would dissipate more than `budget_w`, W (a non-positive or non-finite budget
    /// leaves none).
    ///
    /// Why: on the microcoil array the power a force costs varies by a factor of several
    /// hundred with the robot's place over the coils (0.6 uN along x costs 0.08 W between two
    /// coil columns and 46 W on one), and near the edge of what the coils can make it grows
    /// without bound. Ticks above 30 W were a third of the fig9 push and three quarters of its
    /// energy. A robot there gets less force for a tick or two and moves on. With the box
    /// limits symmetric about zero, s I is feasible for s d whenever I is for d, so the
    /// allocation at s = sqrt(budget / P) costs at most s^2 P = budget: one re-allocation.
    #[must_use]
    pub fn with_power_budget(mut self, budget_w: f64) -> Self {
        if budget_w.is_finite() && budget_w > 0.0 {
            self.power_budget_w = budget_w;
        }
        self
    }

    /// Electrical power of `currents_a`, W.
    fn power_w(&self, currents_a: &[f64]) -> f64 {
        currents_a
            .iter()
            .zip(&self.rig_limits)
            .map(|(i, l)| l.resistance_ohm * i * i)
            .sum()
    }

    /// Substep `s` (of length `h`) of the tick at `t`: a slew-limited amplifier ramps to the
    /// command, a substep's worth of slew at a time (the allocator kept the whole step within the
    /// tick; a hair inside the guard's limit so that round-off is not an intervention); the
    /// command is re-sent (the guard's heartbeat) and the driver's L/R lag and the coils' heating
    /// advance. Returns the currents flowing, which drive the world.
    ///
    /// # Errors
    /// [`SimError::Runtime`] when the driver or the guard fails.
    pub fn substep(&mut self, t: f64, s: u32, h: f64) -> Result<&[f64], SimError> {
        let ramp: Vec<f64> = self
            .commanded_a
            .iter()
            .zip(self.hardware.sent_a())
            .zip(&self.rig_limits)
            .map(|((i, i0), l)| match l.max_slew_a_per_s {
                Some(slew) => {
                    let step = slew * h * (1.0 - 1e-9);
                    (i0 + (i - i0).clamp(-step, step)).clamp(i.min(*i0), i.max(*i0))
                }
                None => *i,
            })
            .collect();
        let start_a = self
            .hardware
            .apply(t + f64::from(s) * h, &ramp)
            .map_err(|what| SimError::Runtime { t_s: t, what })?;
        let (mean_a, mean_sq_a2) = self.hardware.over_substep(&start_a, h);
        self.energy_j += mean_sq_a2
            .iter()
            .zip(&self.rig_limits)
            .map(|(i2, l)| l.resistance_ohm * i2)
            .sum::<f64>()
            * h;
        // The mean lies between the start and the command, so the start and the mean bound
        // what flows.
        self.max_current_a = start_a
            .iter()
            .chain(&mean_a)
            .fold(self.max_current_a, |m, i| m.max(i.abs()));
        self.flowing_a = mean_a;
        if start_a
            .iter()
            .zip(&self.rig_limits)
            .chain(self.flowing_a.iter().zip(&self.rig_limits))
            .any(|(i, l)| i.abs() > l.max_current_a * (1.0 + 1e-9))
        {
            self.clamps += 1;
        }
        Ok(&self.flowing_a)
    }

    /// Ends the tick at `t`: logs the flowing currents and the guard's events.
    pub fn end_tick(&mut self, t: f64, events: &mut Vec<Event>) {
        self.log.push((t, self.flowing_a.clone()));
        for e in self.hardware.take_events() {
            events.push(Event {
                t_s: e.t_s,
                kind: "guard".into(),
                robot: -1,
                detail: format!("{:?}", e.kind),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::scenario::{CoilSystemSpec, RobotKind};

    /// A robot never starved has the plain cost; the factor doubles every
    /// `STARVATION_DOUBLING_TICKS` net ticks of starvation and stops at the cap.
    #[test]
    fn starvation_doubles_the_priority_up_to_its_cap() {
        assert_eq!(starvation_priority(0), 1.0);
        let d = STARVATION_DOUBLING_TICKS;
        assert!((starvation_priority(d) - 2.0).abs() < 1e-12);
        assert!((starvation_priority(3 * d) - 8.0).abs() < 1e-12);
        for t in 0..40 * d {
            assert!(starvation_priority(t + 1) >= starvation_priority(t));
        }
        assert_eq!(
            starvation_priority(STARVATION_COUNT_CAP),
            MAX_STARVATION_PRIORITY
        );
    }

    /// The 8 x 8 microcoil array at 0.75 A.
    fn array_8x8() -> CoilRig {
        crate::build::coil_rig(&CoilSystemSpec::MicrocoilArray {
            rows: 8,
            cols: 8,
            pitch_um: Some(500.0),
            max_current_a: Some(0.75),
        })
        .unwrap()
    }

    /// The stiffness penalty: the demand is still met exactly, the penalised stiffness is
    /// smaller than the plain allocation's, and the penalised objective is no larger than the
    /// plain allocation's value of it (the plain currents are feasible for the penalised
    /// problem, so anything else would not be its minimum).
    #[test]
    fn the_stiffness_penalty_keeps_the_demand_and_lowers_the_stiffness() {
        let rig = array_8x8();
        // 38 um before a coil centre and 59 um off its row, as fig9 seed 1's thrown pusher.
        let p = Vec2::new(-0.788e-3, -0.809e-3);
        let model = crate::build::robot_model(RobotKind::NdFeB, &rig.coils, p).unwrap();
        let demand = RobotDemand {
            actuation: magfield::actuation(&rig.coils, &model.magnet, &model.magnet_pose(p, 0.0))
                .unwrap(),
            targets: model.targets(Vec2::new(0.72e-6, 0.01e-6), 0.0),
        };
        let gradient = force_gradient(&rig, &model, p, 0.0).unwrap();
        let stiffness = |i: &[f64]| -> f64 {
            gradient
                .iter()
                .map(|row| row.iter().zip(i).map(|(g, c)| g * c).sum::<f64>().powi(2))
                .sum()
        };
        let power = |i: &[f64]| -> f64 {
            i.iter()
                .zip(&rig.limits)
                .map(|(c, l)| l.resistance_ohm * c * c)
                .sum()
        };
        let (dt, h, cost) = (0.01, 0.005, 1e4);
        let allocate = |cost: f64| {
            let mut book = CoilBook::new(AllocatorSpec::MinPower, &rig, dt, 2)
                .unwrap()
                .with_stiffness_cost(cost);
            book.allocate_stiff(
                std::slice::from_ref(&demand),
                &[],
                std::slice::from_ref(&gradient),
                0.0,
                dt,
                h,
                &mut Vec::new(),
            )
            .unwrap()
        };
        // A zero cost leaves the penalty off: the plain minimum-power allocation.
        let (a0, _) = allocate(0.0);
        let (a1, achieved) = allocate(cost);
        assert_eq!(a1.outcome, AllocationOutcome::Exact);
        assert_eq!(a1.currents_a.len(), rig.coils.len());
        assert_eq!(achieved.len(), 1);
        let made = demand.actuation.apply(&a1.currents_a);
        for (kind, want) in &demand.targets {
            let r = demand.actuation.row_index(*kind).unwrap();
            assert!(
                (made[r] - want).abs() < 1e-3 * 0.72e-6,
                "{kind:?}: {} vs {want}",
                made[r]
            );
        }
        let (k0, k1) = (stiffness(&a0.currents_a), stiffness(&a1.currents_a));
        assert!(k1 < k0, "stiffness^2 {k1} vs plain {k0}");
        let objective = |i: &[f64]| power(i) + cost * stiffness(i);
        assert!(
            objective(&a1.currents_a) <= objective(&a0.currents_a) * (1.0 + 1e-6),
            "{} vs {}",
            objective(&a1.currents_a),
            objective(&a0.currents_a)
        );
        println!(
            "plain: {:.3} W, |G I| {:.4} N/m; penalised: {:.3} W, |G I| {:.4} N/m",
            power(&a0.currents_a),
            k0.sqrt(),
            power(&a1.currents_a),
            k1.sqrt()
        );
    }

    /// Regression (fig9 throws): the driver reports the current at the start of a substep,
    /// which at the first substep of a tick is still the last tick's command. The world ran
    /// that substep on it: half of every tick (two substeps) pushed each robot with the last
    /// tick's currents at its new pose, a transient of 1.3 uN at the median and up to 6.7 uN on
    /// fig9 seed 6 against 0.4 uN pushes. A substep now flows the mean current of the coils'
    /// L/R response to the command (tens of nanoseconds on the microcoils).
    #[test]
    fn regression_the_first_substep_flows_the_new_command() {
        let rig = array_8x8();
        let p = Vec2::new(0.25e-3, 0.0);
        let model = crate::build::robot_model(RobotKind::NdFeB, &rig.coils, p).unwrap();
        let demand = |f: Vec2| RobotDemand {
            actuation: magfield::actuation(&rig.coils, &model.magnet, &model.magnet_pose(p, 0.0))
                .unwrap(),
            targets: model.targets(f, 0.0),
        };
        let (dt, h) = (0.01, 0.005);
        let mut events = Vec::new();
        let mut book = CoilBook::new(AllocatorSpec::MinPower, &rig, dt, 2).unwrap();
        let mut energy = 0.0;
        for (tick, f) in [Vec2::new(0.5e-6, 0.0), Vec2::new(-0.5e-6, 0.3e-6)]
            .into_iter()
            .enumerate()
        {
            let t = tick as f64 * dt;
            let (a, _) = book.allocate(&[demand(f)], t, dt, h, &mut events).unwrap();
            assert_eq!(a.outcome, AllocationOutcome::Exact);
            let largest = a.currents_a.iter().fold(0.0f64, |m, i| m.max(i.abs()));
            assert!(largest > 0.05, "a real command: {largest} A");
            for s in 0..2 {
                let flowing = book.substep(t, s, h).unwrap().to_vec();
                for (i, c) in flowing.iter().zip(&a.currents_a) {
                    assert!((i - c).abs() <= 1e-5 * largest, "substep {s}: {i} vs {c}");
                }
                energy += a
                    .currents_a
                    .iter()
                    .zip(&rig.limits)
                    .map(|(i, l)| l.resistance_ohm * i * i)
                    .sum::<f64>()
                    * h;
            }
            book.end_tick(t, &mut events);
        }
        assert!(
            (book.energy_j - energy).abs() <= 1e-4 * energy,
            "{} vs {energy}",
            book.energy_j
        );
    }

    /// Regression (fig9, ~50 W for three robots): three NdFeB pushers side by side on a coil
    /// column, where a push along x is weakest, asked for 0.6 uN each. At the largest common
    /// scale the allocation drove nearly every coil to its limit; the margin asks for 0.8 of it,
    /// keeps every robot's direction and costs a fraction of the power, and a power budget
    /// caps it.
    #[test]
    fn regression_a_saturated_push_does_not_drive_every_coil_to_its_limit() {
        let rig = array_8x8();
        // Coil centres at -1.75 + 0.5 k mm: x on a column, y between rows, 1 mm apart.
        let at: Vec<Vec2> = [-1.0e-3, 0.0, 1.0e-3]
            .iter()
            .map(|&y| Vec2::new(-0.25e-3, y))
            .collect();
        let model = crate::build::robot_model(RobotKind::NdFeB, &rig.coils, at[1]).unwrap();
        let push = Vec2::new(0.6e-6, 0.0);
        let demands: Vec<RobotDemand> = at
            .iter()
            .map(|p| RobotDemand {
                actuation: magfield::actuation(
                    &rig.coils,
                    &model.magnet,
                    &model.magnet_pose(*p, 0.0),
                )
                .unwrap(),
                targets: model.targets(push, 0.0),
            })
            .collect();
        let power = |a: &magnav_core::Allocation| -> f64 {
            a.currents_a
                .iter()
                .zip(&rig.limits)
                .map(|(i, l)| l.resistance_ohm * i * i)
                .sum()
        };
        let (dt, h) = (0.01, 0.005);
        let mut events = Vec::new();
        let mut edge = CoilBook::new(AllocatorSpec::MinPower, &rig, dt, 2).unwrap();
        let (at_edge, _) = edge.allocate(&demands, 0.0, dt, h, &mut events).unwrap();
        let AllocationOutcome::Scaled { alpha } = at_edge.outcome else {
            panic!(
                "the push must be beyond the coils here: {:?}",
                at_edge.outcome
            );
        };
        let mut margin = CoilBook::new(AllocatorSpec::MinPower, &rig, dt, 2)
            .unwrap()
            .with_saturation_margin(0.8);
        let (backed, achieved) = margin.allocate(&demands, 0.0, dt, h, &mut events).unwrap();
        let AllocationOutcome::Scaled { alpha: asked } = backed.outcome else {
            panic!("{:?}", backed.outcome);
        };
        assert!((asked - 0.8 * alpha).abs() < 1e-12, "{asked} vs {alpha}");
        assert_eq!(margin.backed_off, 1);
        // Each robot gets 0.8 alpha of its push, in its direction (no bending).
        for f in achieved {
            let f = f.unwrap();
            assert!((f - push * asked).length() < 1e-3 * push.length(), "{f:?}");
        }
        let at_limit = |a: &magnav_core::Allocation| {
            a.currents_a
                .iter()
                .filter(|i| i.abs() > 0.99 * 0.75)
                .count()
        };
        // A part kept whole (a fed-forward repulsion on robot 0): only the rest is scaled.
        let keep = vec![vec![-0.2e-6, 0.0, 0.0], Vec::new(), Vec::new()];
        let mut kept = CoilBook::new(AllocatorSpec::MinPower, &rig, dt, 2)
            .unwrap()
            .with_saturation_margin(0.8);
        let (a, achieved) = kept
            .allocate_keeping(&demands, &keep, 0.0, dt, h, &mut events)
            .unwrap();
        let AllocationOutcome::Scaled { alpha: s } = a.outcome else {
            panic!("{:?}", a.outcome);
        };
        let want = [
            (push + Vec2::new(-0.2e-6, 0.0)) * s - Vec2::new(-0.2e-6, 0.0),
            push * s,
            push * s,
        ];
        for (f, w) in achieved.iter().zip(want) {
            let f = f.unwrap();
            assert!((f - w).length() < 1e-3 * push.length(), "{f:?} vs {w:?}");
        }
        // A budget below that: the power meets it in one re-allocation, directions kept.
        let mut budget = CoilBook::new(AllocatorSpec::MinPower, &rig, dt, 2)
            .unwrap()
            .with_saturation_margin(0.8)
            .with_power_budget(10.0);
        let (limited, achieved) = budget.allocate(&demands, 0.0, dt, h, &mut events).unwrap();
        let AllocationOutcome::Scaled { alpha: s } = limited.outcome else {
            panic!("{:?}", limited.outcome);
        };
        assert_eq!(budget.power_limited, 1);
        assert!(power(&limited) <= 10.0 + 1e-9, "{} W", power(&limited));
        assert!(s < asked && s > 0.0);
        for f in achieved {
            let f = f.unwrap();
            assert!((f - push * s).length() < 1e-3 * push.length(), "{f:?}");
        }
        let (p_edge, p_margin) = (power(&at_edge), power(&backed));
        // Measured on this 8 x 8 array: alpha 0.70 with 52 of 64 coils at the limit, 80 W;
        // 0.8 alpha: 36 W, 12 coils.
        assert!(p_margin < 0.5 * p_edge, "{p_margin} W vs {p_edge} W");
        assert!(
            at_limit(&backed) < at_limit(&at_edge) / 2,
            "{} vs {} coils at the limit",
            at_limit(&backed),
            at_limit(&at_edge)
        );
    }
}
