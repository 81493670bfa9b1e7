//! `current-opt`: coil current allocation for magnetic microrobots.
//!
//! Every robot k has actuation rows `A_k` (force, field or torque per ampere of each coil) and a
//! demand `d_k`; all robots share one coil set. The allocators here turn the stacked demand into
//! one vector of coil currents that respects each coil's magnitude and slew bounds, and say how
//! well they met it (core's [`magnav_core::AllocationOutcome`]):
//!
//! * [`MinPower`] (default): `min sum R I^2  s.t.  A I = d`, box; exact, by a dual semismooth
//!   Newton method on the m x m dual (closed form when no bound is active). All robots' rows
//!   are one problem, so it is also the joint multi-robot allocator; known robot-robot forces
//!   enter through [`subtract_feed_forward`].
//! * [`Regularised`]: `min |W(A I - d)|^2 + lambda sum R I^2 + mu |I - I_prev|^2`, box; always
//!   answers, reports the residual.
//! * [`DirectionPreserving`]: the largest `alpha <= 1` with `A I = alpha d` reachable, then min
//!   power at that alpha: a saturated robot slows down instead of drifting sideways.
//! * [`RobotScales`]: one such scale per robot, `A_k I = s_k d_k`, at min power plus a cost
//!   per unit of shortfall: in a swarm one crowded robot slows only itself and its neighbours.
//! * [`SparseL1`]: `min sum |I|` (the seed's Eq. 11 posed properly), an LP with clarabel.
//! * [`ConstrainedAllocator`]: min power with the optional constraints of
//!   [`ConstraintOptions`] (total power, supply current, field direction for soft-magnetic
//!   robots, friction-cone hold), through clarabel when `MinPower`'s optimum breaks one.
//! * [`FourAdjacent`]: the seed's heuristic (nearest four coils per robot, the rest off), kept
//!   for comparison.
//!
//! All allocators implement [`magnav_core::CurrentAllocator`] and share one matrix builder,
//! [`StackedProblem`]. [`min_power_clarabel`] solves the identical QP with clarabel (the test
//! oracle and bench baseline). The mathematics is in `docs/allocation.md`.
//!
//! ```
//! use current_opt::MinPower;
//! use magnav_core::{Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator,
//!     RobotDemand, RowKind};
//!
//! // The 4-coil system: coils 1 and 3 on the x axis push +x with +I1 and with -I3.
//! let mut a = Actuation::zeros(vec![RowKind::ForceX, RowKind::ForceY], 4);
//! a.set(RowKind::ForceX, 0, 1.2e-6);
//! a.set(RowKind::ForceX, 2, -1.2e-6);
//! a.set(RowKind::ForceY, 1, 1.2e-6);
//! a.set(RowKind::ForceY, 3, -1.2e-6);
//! let robots = [RobotDemand {
//!     actuation: a,
//!     targets: vec![(RowKind::ForceX, 0.9e-6), (RowKind::ForceY, 0.0)],
//! }];
//! let limits = [CoilLimits::new(1.0, 3.0); 4];
//! let request = AllocationRequest { robots: &robots, limits: &limits, previous_a: &[0.0; 4], dt_s: 0.01 };
//! let out = MinPower::new().allocate(&request).unwrap();
//! assert_eq!(out.outcome, AllocationOutcome::Exact);
//! // Equal and opposite currents on the x pair, nothing on the y pair.
//! assert!((out.currents_a[0] - 0.375).abs() < 1e-12);
//! assert!((out.currents_a[2] + 0.375).abs() < 1e-12);
//! assert!(out.currents_a[1].abs() < 1e-15 && out.currents_a[3].abs() < 1e-15);
//! ```

mod block_cg;
mod by_coil;
mod cholesky;
mod config;
mod constrained;
mod dense;
mod direction;
mod dual_newton;
mod feed_forward;
mod four_adjacent;
mod min_power;
mod oracle;
mod problem;
mod regularised;
mod report;
mod robot_scales;
mod row_nonzeros;
mod sparse_l1;

pub use config::{ConfigError, RowWeights};
pub use constrained::{
    ConstrainedAllocator, ConstrainedReport, ConstraintCheck, ConstraintOptions, FieldDirection,
    HoldConstraint,
};
pub use direction::DirectionPreserving;
pub use feed_forward::subtract_feed_forward;
pub use four_adjacent::FourAdjacent;
pub use regularised::Regularised;
pub use robot_scales::{
    CROWDED_STREAK_SCALE, DEFAULT_SHORTFALL_COST_W, FALLBACK_SCALE_TOLERANCE,
    MAX_RESIDUAL_TOLERANCE, MIN_RESIDUAL_TOLERANCE, RobotScales, SPECULATIVE_ENTRIES,
};
pub use sparse_l1::SparseL1;

pub use min_power::{InfeasiblePolicy, MinPower};
pub use oracle::{
    OracleAccuracy, OracleError, OracleSolution, OracleStatus, max_scale_clarabel, min_l1_clarabel,
    min_power_clarabel,
};
pub use problem::StackedProblem;
pub use report::{AllocationReport, BoundState};
