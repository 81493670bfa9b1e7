//! `ConstrainedAllocator`: min power with the issue's general constraints (total power, supply
//! current, field direction for soft-magnetic robots, friction-cone hold), backed by clarabel.

use clarabel::solver::SupportedConeT;
use magnav_core::{
    AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator, RobotDemand,
    RowKind, Vec3,
};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check_param};
use crate::min_power::{InfeasiblePolicy, MinPowerCore, solve_min_power};
use crate::oracle::{Conic, OracleAccuracy, OracleStatus};
use crate::problem::{StackedProblem, dot};
use crate::report::{AllocationReport, allocation_of, report_of};

/// Relative margin by which every inequality is tightened before clarabel sees it, so that its
/// feasibility tolerance (about 1e-9 relative at the tight setting) never shows as a violation.
const MARGIN: f64 = 1e-6;
/// Absolute margin on the unit-scaled field and hold rows (amperes of the scaled row): covers a
/// limit at zero (`B_min = 0`, a weightless held robot), where a relative margin is no margin.
const ABS_MARGIN: f64 = 1e-12;

/// Keep a soft-magnetic robot's field along its body axis (its moment must stay saturated there,
/// which is what keeps its force linear in the currents).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldDirection {
    /// Index of the robot in the request.
    pub robot: usize,
    /// The body axis, world frame (any length: it is normalised).
    pub heading_world: Vec3,
    /// Least field along the heading, T: `B . heading >= min_along_t`.
    pub min_along_t: f64,
    /// Also require `B . n_perp = 0` for every direction perpendicular to the heading that the
    /// robot's field rows can see (B exactly along the heading).
    pub aligned: bool,
}

/// A robot that must stay still: the coil force stays inside its friction cone,
/// `|F_xy| <= mu (W - F_z)` (W its apparent weight, F_z positive up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoldConstraint {
    /// Index of the robot in the request.
    pub robot: usize,
    /// Static friction coefficient mu.
    pub friction_coefficient: f64,
    /// Apparent weight (weight minus buoyancy), N.
    pub weight_n: f64,
}

/// The optional constraints of [`ConstrainedAllocator`]; the default has none (it is `MinPower`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ConstraintOptions {
    /// Total dissipated power `sum R I^2 <= max_power_w`, W.
    pub max_power_w: Option<f64>,
    /// Supply current `sum |I| <= max_supply_a`, A.
    pub max_supply_a: Option<f64>,
    /// Field-direction constraints.
    pub field_directions: Vec<FieldDirection>,
    /// Hold (friction-cone) constraints.
    pub holds: Vec<HoldConstraint>,
}

impl ConstraintOptions {
    /// Checks every parameter.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for a NaN, infinite or negative limit, coefficient or weight, or a
    /// zero heading.
    pub fn check(&self) -> Result<(), ConfigError> {
        if let Some(p) = self.max_power_w {
            check_param("max_power_w", p)?;
        }
        if let Some(s) = self.max_supply_a {
            check_param("max_supply_a", s)?;
        }
        for f in &self.field_directions {
            check_param("min_along_t", f.min_along_t)?;
            let len = f.heading_world.length();
            if !(len.is_finite() && len > 0.0) {
                return Err(ConfigError::Invalid {
                    name: "heading_world",
                    value: len,
                });
            }
        }
        for h in &self.holds {
            check_param("friction_coefficient", h.friction_coefficient)?;
            check_param("weight_n", h.weight_n)?;
        }
        Ok(())
    }
}

/// What the currents do to every extra constraint (measured with the unmodified limits).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ConstraintCheck {
    /// `sum R I^2`, W.
    pub power_w: f64,
    /// `sum |I|`, A.
    pub supply_a: f64,
    /// Per field-direction constraint, `B . heading`, T.
    pub field_along_t: Vec<f64>,
    /// Per field-direction constraint, the norm of B's measured perpendicular part, T.
    pub field_perpendicular_t: Vec<f64>,
    /// Per hold constraint, `|F_xy|`, N.
    pub hold_tangential_n: Vec<f64>,
    /// Per hold constraint, `mu (W - F_z)`, N (the tangential force it can take).
    pub hold_capacity_n: Vec<f64>,
}

/// An allocation with its diagnostics and the state of every extra constraint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstrainedReport {
    /// Allocation and the common diagnostics.
    pub report: AllocationReport,
    /// The extra constraints at the returned currents.
    pub check: ConstraintCheck,
}

/// One linear functional of the currents, raw units per ampere.
type Functional = Vec<f64>;

/// The extra constraints of one request as functionals of the currents.
#[derive(Debug, Clone, Default)]
struct Extras {
    /// Per field constraint: (along-heading functional, perpendicular functionals, B_min).
    field: Vec<(Functional, Vec<Functional>, f64)>,
    /// Per hold: (F_x, F_y, F_z functionals, mu, W).
    hold: Vec<([Functional; 3], f64, f64)>,
}

fn shape(what: String) -> AllocError {
    AllocError::Shape { what }
}

/// `sum_k c_k row_k` over the robot's rows of the given kinds; a missing row with a non-zero
/// coefficient is a shape error.
fn combine(
    robot: &RobotDemand,
    k: usize,
    kinds: [RowKind; 3],
    c: Vec3,
    n: usize,
) -> Result<Functional, AllocError> {
    let mut out = vec![0.0; n];
    for (kind, ck) in kinds.into_iter().zip([c.x, c.y, c.z]) {
        if ck == 0.0 {
            continue;
        }
        let row = robot
            .actuation
            .row_of(kind)
            .ok_or_else(|| shape(format!("robot {k}: constraint needs row {kind:?}")))?;
        for (o, a) in out.iter_mut().zip(row) {
            *o += ck * a;
        }
    }
    Ok(out)
}

const FIELD: [RowKind; 3] = [RowKind::FieldX, RowKind::FieldY, RowKind::FieldZ];
const FORCE: [RowKind; 3] = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];

impl Extras {
    fn build(
        options: &ConstraintOptions,
        request: &AllocationRequest<'_>,
    ) -> Result<Self, AllocError> {
        let n = request.limits.len();
        let robot_of = |k: usize| {
            request.robots.get(k).ok_or_else(|| {
                shape(format!(
                    "constraint names robot {k} of {}",
                    request.robots.len()
                ))
            })
        };
        let mut extras = Self::default();
        for f in &options.field_directions {
            let robot = robot_of(f.robot)?;
            let h = f.heading_world / f.heading_world.length();
            let along = combine(robot, f.robot, FIELD, h, n)?;
            let mut perps = Vec::new();
            if f.aligned {
                // Perpendicular directions the robot's field rows can measure: the available
                // axes with the heading projected out, orthonormalised.
                let mut basis: Vec<Vec3> = Vec::new();
                for (axis, kind) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().zip(FIELD) {
                    if robot.actuation.row_of(kind).is_none() {
                        continue;
                    }
                    let mut v = axis - h * h.dot(axis);
                    for b in &basis {
                        v -= *b * b.dot(v);
                    }
                    if v.length() > 1e-9 {
                        basis.push(v / v.length());
                    }
                }
                for b in basis {
                    perps.push(combine(robot, f.robot, FIELD, b, n)?);
                }
            }
            extras.field.push((along, perps, f.min_along_t));
        }
        for hold in &options.holds {
            let robot = robot_of(hold.robot)?;
            let fx = combine(robot, hold.robot, FORCE, Vec3::X, n)?;
            let fy = combine(robot, hold.robot, FORCE, Vec3::Y, n)?;
            let fz = combine(robot, hold.robot, FORCE, Vec3::Z, n)?;
            extras
                .hold
                .push(([fx, fy, fz], hold.friction_coefficient, hold.weight_n));
        }
        Ok(extras)
    }

    fn check(&self, problem: &StackedProblem, x: &[f64]) -> ConstraintCheck {
        let mut c = ConstraintCheck {
            power_w: problem.power_w(x),
            supply_a: x.iter().map(|i| i.abs()).sum(),
            ..ConstraintCheck::default()
        };
        for (along, perps, _) in &self.field {
            c.field_along_t.push(dot(along, x));
            c.field_perpendicular_t
                .push(perps.iter().map(|p| dot(p, x).powi(2)).sum::<f64>().sqrt());
        }
        for ([fx, fy, fz], mu, w) in &self.hold {
            c.hold_tangential_n.push(dot(fx, x).hypot(dot(fy, x)));
            c.hold_capacity_n.push(mu * (w - dot(fz, x)));
        }
        c
    }
}

/// Whether the currents meet every extra constraint of `options` (exactly, no tolerance, except
/// the equality `B . n_perp = 0`, held to `1e-9` of the field along the heading).
fn satisfied(options: &ConstraintOptions, extras: &Extras, check: &ConstraintCheck) -> bool {
    options.max_power_w.is_none_or(|p| check.power_w <= p)
        && options.max_supply_a.is_none_or(|s| check.supply_a <= s)
        && extras
            .field
            .iter()
            .enumerate()
            .all(|(j, (_, perps, b_min))| {
                let along = check.field_along_t[j];
                along >= *b_min
                    && (perps.is_empty() || check.field_perpendicular_t[j] <= 1e-9 * along.abs())
            })
        && (0..extras.hold.len()).all(|j| check.hold_tangential_n[j] <= check.hold_capacity_n[j])
}

/// Min power `sum R I^2  s.t.  A I = d`, box, and the extra constraints of [`ConstraintOptions`].
///
/// When `MinPower`'s optimum already meets every extra constraint it is returned unchanged (it is
/// then also the constrained optimum, at `MinPower`'s speed). Otherwise clarabel solves the conic
/// program (second-order cones for power and friction, linear rows for supply and field); if the
/// demand cannot be met under the constraints, the currents minimise the row-normalised residual
/// under all of them (`LeastSquares`); if the constraints alone admit no currents (`Infeasible`):
/// under a power or supply budget the box's point nearest zero (a slew-bounded box can exclude
/// zero, and then the budget), otherwise (e.g. a field minimum out of reach) the previous
/// currents clipped to the box.
///
/// ```
/// use current_opt::{ConstrainedAllocator, ConstraintOptions};
/// use magnav_core::{Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator,
///     RobotDemand, RowKind};
///
/// let mut a = Actuation::zeros(vec![RowKind::ForceX], 2);
/// a.set(RowKind::ForceX, 0, 1e-6);
/// a.set(RowKind::ForceX, 1, 1e-6);
/// let robots = [RobotDemand { actuation: a, targets: vec![(RowKind::ForceX, 1e-6)] }];
/// let limits = [CoilLimits::new(1.0, 2.0); 2];
/// let request = AllocationRequest { robots: &robots, limits: &limits, previous_a: &[0.0; 2], dt_s: 0.01 };
/// // Half an ampere in each coil dissipates 1 W: a 0.5 W budget makes 1 uN unreachable.
/// let options = ConstraintOptions { max_power_w: Some(0.5), ..ConstraintOptions::default() };
/// let out = ConstrainedAllocator::new(options).unwrap().allocate(&request).unwrap();
/// assert!(matches!(out.outcome, AllocationOutcome::LeastSquares { .. }));
/// let power: f64 = out.currents_a.iter().map(|i| 2.0 * i * i).sum();
/// assert!(power <= 0.5);
/// ```
#[derive(Debug, Clone, Default)]
pub struct ConstrainedAllocator {
    options: ConstraintOptions,
    problem: StackedProblem,
    core: MinPowerCore,
    extras: Extras,
    iterations: usize,
    /// Skip the MinPower shortcut (always solve the conic program).
    conic_only: bool,
}

impl ConstrainedAllocator {
    /// With the given constraints.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid parameter ([`ConstraintOptions::check`]).
    pub fn new(options: ConstraintOptions) -> Result<Self, ConfigError> {
        options.check()?;
        Ok(Self {
            options,
            ..Self::default()
        })
    }

    /// Whether `MinPower`'s optimum is tried first (default `true`); `false` always solves the
    /// conic program (for comparisons and benches).
    pub fn set_shortcut(&mut self, on: bool) {
        self.conic_only = !on;
    }

    /// The constraints.
    #[must_use]
    pub fn options(&self) -> &ConstraintOptions {
        &self.options
    }

    /// Allocates and returns the diagnostics and the state of every extra constraint.
    ///
    /// # Errors
    /// [`AllocError`] for non-finite or inconsistent input, or a constraint naming a robot or a
    /// row the request lacks.
    pub fn allocate_report(
        &mut self,
        request: &AllocationRequest<'_>,
    ) -> Result<ConstrainedReport, AllocError> {
        let allocation = self.allocate(request)?;
        let check = self.extras.check(&self.problem, &allocation.currents_a);
        Ok(ConstrainedReport {
            report: report_of(&self.problem, allocation, self.iterations),
            check,
        })
    }

    fn solve(&mut self) -> Allocation {
        let problem = &self.problem;
        let fast = solve_min_power(&mut self.core, problem, InfeasiblePolicy::Hold);
        self.iterations = self.core.kernel.iterations;
        if fast.outcome == AllocationOutcome::Exact && !self.conic_only {
            let check = self.extras.check(problem, &fast.currents_a);
            if satisfied(&self.options, &self.extras, &check) {
                return fast;
            }
        }
        for least_squares in [false, true] {
            let Ok((x, status, iterations)) =
                conic(problem, &self.options, &self.extras, least_squares)
            else {
                continue;
            };
            if status == OracleStatus::Infeasible {
                continue;
            }
            self.iterations = iterations as usize;
            let x: Vec<f64> = x
                .iter()
                .zip(problem.lower_a.iter().zip(&problem.upper_a))
                .map(|(i, (lo, hi))| i.clamp(*lo, *hi))
                .collect();
            let residual = problem.residual_norm(&x);
            let scale = problem.residual_scale(&x);
            let outcome = if !least_squares || residual <= 1e-9 * scale {
                AllocationOutcome::Exact
            } else {
                AllocationOutcome::LeastSquares { residual }
            };
            return allocation_of(problem, x, outcome);
        }
        // No currents meet the constraints. Under a power or supply budget the box's point of
        // least power and supply (every coil at the bound nearest zero) is the one that comes
        // closest: when it breaks a budget, every point of the box does.
        let fallback = if self.options.max_power_w.is_some() || self.options.max_supply_a.is_some()
        {
            least_power_currents(problem)
        } else {
            problem.hold_currents()
        };
        allocation_of(problem, fallback, AllocationOutcome::Infeasible)
    }
}

/// The point of the box nearest zero.
fn least_power_currents(problem: &StackedProblem) -> Vec<f64> {
    problem
        .lower_a
        .iter()
        .zip(&problem.upper_a)
        .map(|(lo, hi)| 0.0f64.clamp(*lo, *hi))
        .collect()
}

/// The conic program: min power subject to the rows (or, with `least_squares`, the row residual
/// plus a tiny power term), the box and every extra constraint (tightened by [`MARGIN`]).
fn conic(
    problem: &StackedProblem,
    options: &ConstraintOptions,
    extras: &Extras,
    least_squares: bool,
) -> Result<(Vec<f64>, OracleStatus, u32), crate::oracle::OracleError> {
    // Tight tolerances can stall clarabel on nearly dependent rows: then its defaults.
    let (mut x, status, iterations) = build_conic(problem, options, extras, least_squares)
        .solve(OracleAccuracy::Tight)
        .or_else(|_| {
            build_conic(problem, options, extras, least_squares).solve(OracleAccuracy::Default)
        })?;
    x.truncate(problem.n_coils);
    Ok((x, status, iterations))
}

fn build_conic(
    problem: &StackedProblem,
    options: &ConstraintOptions,
    extras: &Extras,
    least_squares: bool,
) -> Conic {
    let n = problem.n_coils;
    let m = problem.n_rows();
    let (mut scale, mut a_n, mut d_n) = (Vec::new(), Vec::new(), Vec::new());
    problem.normalised_into(&mut scale, &mut a_n, &mut d_n);
    let supply = options.max_supply_a.is_some();
    let mut c = Conic::new(if supply { 2 * n } else { n });
    if least_squares {
        // 1/2 |A_n I - d_n|^2 + 1/2 w sum 2 R I^2, w eight orders below the unit rows.
        let mean_r = problem.resistance_ohm.iter().sum::<f64>() / n.max(1) as f64;
        let w = 1e-8 * (m.max(1) as f64 / n.max(1) as f64) / mean_r;
        for i in 0..n {
            for j in 0..=i {
                let mut v: f64 = (0..m).map(|r| a_n[r * n + i] * a_n[r * n + j]).sum();
                if i == j {
                    v += 2.0 * w * problem.resistance_ohm[i];
                }
                if v != 0.0 {
                    // clarabel reads the upper triangle.
                    c.p.push((j, i, v));
                }
            }
            c.q[i] = -(0..m).map(|r| a_n[r * n + i] * d_n[r]).sum::<f64>();
        }
    } else {
        c.p = (0..n)
            .map(|l| (l, l, 2.0 * problem.resistance_ohm[l]))
            .collect();
        c.push_equalities(problem, &a_n, &d_n, None);
    }
    // Nonnegative block: box, supply, field minima.
    let mut nonneg = 0usize;
    for l in 0..n {
        c.push_row(&[(l, 1.0)], problem.upper_a[l]);
        c.push_row(&[(l, -1.0)], -problem.lower_a[l]);
        nonneg += 2;
    }
    if let Some(s) = options.max_supply_a {
        for l in 0..n {
            c.push_row(&[(l, 1.0), (n + l, -1.0)], 0.0);
            c.push_row(&[(l, -1.0), (n + l, -1.0)], 0.0);
        }
        let all: Vec<(usize, f64)> = (0..n).map(|l| (n + l, 1.0)).collect();
        c.push_row(&all, s * (1.0 - MARGIN));
        nonneg += 2 * n + 1;
    }
    for (along, _, b_min) in &extras.field {
        // B . h >= B_min  <=>  -(along / s) I <= -B_min / s (rows scaled to unit norm).
        let s = norm_or_one(along);
        let coeffs: Vec<(usize, f64)> =
            along.iter().enumerate().map(|(l, v)| (l, -v / s)).collect();
        // Plus an absolute margin of ABS_MARGIN amperes' worth of field, for B_min = 0.
        c.push_row(&coeffs, -(b_min * (1.0 + MARGIN)) / s - ABS_MARGIN);
        nonneg += 1;
    }
    c.cones.push(SupportedConeT::NonnegativeConeT(nonneg));
    // Zero block: exact alignment.
    let mut zeros = 0usize;
    for (_, perps, _) in &extras.field {
        for p in perps {
            let s = norm_or_one(p);
            let coeffs: Vec<(usize, f64)> = p.iter().enumerate().map(|(l, v)| (l, v / s)).collect();
            c.push_row(&coeffs, 0.0);
            zeros += 1;
        }
    }
    if zeros > 0 {
        c.cones.push(SupportedConeT::ZeroConeT(zeros));
    }
    // Power: (sqrt(Pmax), sqrt(R) I) in the second-order cone.
    if let Some(p_max) = options.max_power_w {
        c.push_row(&[], (p_max * (1.0 - MARGIN)).sqrt());
        for l in 0..n {
            c.push_row(&[(l, -problem.resistance_ohm[l].sqrt())], 0.0);
        }
        c.cones.push(SupportedConeT::SecondOrderConeT(n + 1));
    }
    // Hold: (mu (W - F_z), F_x, F_y) in the second-order cone, in units of the cone's scale.
    for ([fx, fy, fz], mu, w) in &extras.hold {
        let mu = mu * (1.0 - MARGIN);
        let s = norm_or_one(fx)
            .max(norm_or_one(fy))
            .max(mu * norm_or_one(fz));
        let t: Vec<(usize, f64)> = fz
            .iter()
            .enumerate()
            .map(|(l, v)| (l, mu * v / s))
            .collect();
        // The absolute margin keeps the apex (W = 0) strict as well.
        c.push_row(&t, mu * w / s - ABS_MARGIN);
        for f in [fx, fy] {
            let coeffs: Vec<(usize, f64)> =
                f.iter().enumerate().map(|(l, v)| (l, -v / s)).collect();
            c.push_row(&coeffs, 0.0);
        }
        c.cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    c
}

fn norm_or_one(v: &[f64]) -> f64 {
    let s = dot(v, v).sqrt();
    if s > 0.0 { s } else { 1.0 }
}

impl CurrentAllocator for ConstrainedAllocator {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        self.extras = Extras::build(&self.options, request)?;
        Ok(self.solve())
    }
}
