//! The coils' side of every tick of the closed loop: ONE joint allocation within the limits the
//! guarded driver allows for the next tick, the hardware clamp, the slew-limited command at each
//! substep through [`HardwareLoop`], and the books (energy, peak current, clamps, saturation,
//! the current log, the guard's events). `sim::run` and `push::run_push` share it.

use magnav_core::{AllocationOutcome, AllocationRequest, CurrentAllocator, RobotDemand, Vec2};

use crate::build::CoilRig;
use crate::hardware::HardwareLoop;
use crate::scenario::AllocatorSpec;
use crate::sim::{Event, SimError, allocate_joint, make_allocator};

/// The allocator, the guarded driver and their books for one run.
pub struct CoilBook {
    allocator: Box<dyn CurrentAllocator>,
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
            hardware,
            rig_limits: rig.limits.clone(),
            commanded_a: vec![0.0; n],
            flowing_a: vec![0.0; n],
            energy_j: 0.0,
            max_current_a: 0.0,
            clamps: 0,
            not_exact: 0,
            log: Vec::new(),
        })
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
        let previous = self.commanded_a.clone();
        let tick_limits = self.hardware.limits_for_next_tick(dt, h);
        let request = AllocationRequest {
            robots: demands,
            limits: &tick_limits,
            previous_a: &previous,
            dt_s: dt,
        };
        let (allocation, dropped) =
            allocate_joint(self.allocator.as_mut(), &request).map_err(|e| SimError::Runtime {
                t_s: t,
                what: e.to_string(),
            })?;
        for k in dropped {
            events.push(Event {
                t_s: t,
                kind: "unservable".into(),
                robot: k as i64,
                detail: "demand scaled to what the coils can make for this robot alone, or freed"
                    .into(),
            });
        }
        if allocation.outcome != AllocationOutcome::Exact {
            self.not_exact += 1;
        }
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
        self.flowing_a = self
            .hardware
            .apply(t + f64::from(s) * h, &ramp)
            .map_err(|what| SimError::Runtime { t_s: t, what })?;
        self.energy_j += self
            .flowing_a
            .iter()
            .zip(&self.rig_limits)
            .map(|(i, l)| l.resistance_ohm * i * i)
            .sum::<f64>()
            * h;
        self.max_current_a = self
            .flowing_a
            .iter()
            .fold(self.max_current_a, |m, i| m.max(i.abs()));
        if self
            .flowing_a
            .iter()
            .zip(&self.rig_limits)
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
