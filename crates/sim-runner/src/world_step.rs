//! Error-controlled steps of the simulated world.
//!
//! A robot in liquid is overdamped: its velocity is its load over its drag, `v = F(p) / c`, and
//! the world integrates that with forward Euler, the loads frozen at the start of a step. The
//! coils' force on a robot changes with its position, at a stiffness `k = dF/dp` of up to
//! 0.03 N/m on fig9 (1 % of robot-ticks; 9 % above 0.02 N/m), against a film drag of
//! 9.3e-5 N s/m: the force's time scale `c / k` is then 3 ms, shorter than a 5 ms substep. A frozen
//! load then throws a robot past where the true trajectory would have stopped, or into a region
//! of larger force where the next step throws it further (fig9 seed 1 at 10.9 s: a pusher moved
//! 526 um in one tick and came within 443 um of its neighbour).
//!
//! [`checked_step`] takes the step and re-evaluates, at its end, the load of every robot that
//! is more than [`CHECK_DISPLACEMENT_M`] from where its load was last evaluated. The local error
//! of an Euler step is `h |F(end) - F(start)| / (2 c)`. A step whose error exceeds
//! [`STEP_TOLERANCE_M`] for one of those robots is undone and retried shorter, and the rest of
//! the substep is taken in steps sized by the same estimate, down to `h / 2^MAX_HALVINGS`. A
//! robot within the check distance of its last evaluation cannot make a large error (`k h / c`
//! is at most about 2 here), so the world pays an extra load evaluation only for the robots
//! that moved noticeably: one robot in a stiff field costs its own wrenches, not the swarm's.

use magfield::Wrench;
use magnav_core::Vec2;

use crate::sim::SimError;

/// Steps in which no robot moved more than this are not checked, m.
pub const CHECK_DISPLACEMENT_M: f64 = 2e-6;
/// Largest accepted local position error of a step, m.
pub const STEP_TOLERANCE_M: f64 = 1e-6;
/// The shortest step is the substep over 2 to this power (a 5 ms substep: 78 us).
pub const MAX_HALVINGS: u32 = 6;

/// What the world integrator needs of a world state `S`.
pub trait SteppedWorld: Clone {
    /// The magnetic loads on every robot at this state.
    ///
    /// # Errors
    /// As the field evaluation.
    fn loads(&self) -> Result<Vec<Wrench>, SimError>;
    /// Re-evaluates the loads of the robots marked in `stale` into `loads`, leaving the others.
    /// The default evaluates every robot's and keeps the marked ones.
    ///
    /// # Errors
    /// As [`SteppedWorld::loads`].
    fn refresh_loads(&self, stale: &[bool], loads: &mut [Wrench]) -> Result<(), SimError> {
        for ((load, fresh), s) in loads.iter_mut().zip(self.loads()?).zip(stale) {
            if *s {
                *load = fresh;
            }
        }
        Ok(())
    }
    /// Advances the state by `h_s` under the frozen `loads` (anything the step reports is kept
    /// in the state, so an undone step's report goes with it).
    ///
    /// # Errors
    /// As the dynamics.
    fn advance(&mut self, loads: &[Wrench], h_s: f64) -> Result<(), SimError>;
    /// Every robot's position, world, m.
    fn robot_positions(&self) -> Vec<Vec2>;
    /// Every robot's translational drag, N s/m.
    fn robot_drag(&self) -> Vec<f64>;
}

/// Advances `world` by `h_s` from the `loads` at its present state, in as many forward Euler
/// steps as keep each step's local error within [`STEP_TOLERANCE_M`]. Returns the number of
/// extra steps: accepted steps beyond the first plus rejected tries.
///
/// Step control is the usual one for a first-order method: the error grows as the square of
/// the step, so a step with error `e` is followed (or, if rejected, retried) at
/// `0.9 sqrt(tol / e)` times its length, between a fifth and twice. The currents are frozen
/// over the substep, so the loads at the end of an accepted step are those at the start of the
/// next (one evaluation per step, of the robots that moved). Steps are not shortened below
/// `h_s / 2^MAX_HALVINGS`.
///
/// # Errors
/// As [`SteppedWorld::loads`] and [`SteppedWorld::advance`].
pub fn checked_step<W: SteppedWorld>(
    world: &mut W,
    loads: &[Wrench],
    h_s: f64,
) -> Result<u32, SimError> {
    let shortest = h_s / f64::from(1u32 << MAX_HALVINGS);
    let drag = world.robot_drag();
    let mut start_loads = loads.to_vec();
    // Where each robot's load in `start_loads` was evaluated.
    let mut anchors = world.robot_positions();
    let (mut left, mut step, mut extra) = (h_s, h_s, 0u32);
    loop {
        let trial = step.min(left);
        let last = left - trial <= 1e-9 * h_s;
        let before = world.clone();
        world.advance(&start_loads, trial)?;
        let positions = world.robot_positions();
        let stale: Vec<bool> = positions
            .iter()
            .zip(&anchors)
            .map(|(p, a)| (*p - *a).length() > CHECK_DISPLACEMENT_M)
            .collect();
        if !stale.contains(&true) {
            if last {
                return Ok(extra);
            }
            left -= trial;
            extra += 1;
            continue;
        }
        let mut end_loads = start_loads.clone();
        world.refresh_loads(&stale, &mut end_loads)?;
        let error = end_loads
            .iter()
            .zip(&start_loads)
            .zip(&drag)
            .zip(&stale)
            .filter(|(_, stale)| **stale)
            .map(|(((end, start), c), _)| local_error(end, start, trial, *c))
            .fold(0.0, f64::max);
        let factor = step_factor(error);
        if error > STEP_TOLERANCE_M && trial > shortest * (1.0 + 1e-9) {
            *world = before;
            step = (trial * factor).max(shortest);
            extra += 1;
            continue;
        }
        step = (trial * factor).max(shortest);
        if last {
            return Ok(extra);
        }
        for ((anchor, p), s) in anchors.iter_mut().zip(&positions).zip(&stale) {
            if *s {
                *anchor = *p;
            }
        }
        left -= trial;
        start_loads = end_loads;
        extra += 1;
    }
}

/// The local error of a forward Euler step of `h_s` from the `start` load to the `end` load,
/// for a robot of drag `drag_n_s_per_m`, m.
fn local_error(end: &Wrench, start: &Wrench, h_s: f64, drag_n_s_per_m: f64) -> f64 {
    (end.force_world_n - start.force_world_n)
        .truncate()
        .length()
        * h_s
        / (2.0 * drag_n_s_per_m)
}

/// The next step's length over this one's after a step of local error `error`: first-order
/// step control, between a fifth and twice.
fn step_factor(error: f64) -> f64 {
    if error > 0.0 {
        (0.9 * (STEP_TOLERANCE_M / error).sqrt()).clamp(0.2, 2.0)
    } else {
        2.0
    }
}

/// A world whose robots move independently within a step (given its loads, each robot's step
/// depends on its own state only: no contacts solved between them), so that each can be
/// stepped on its own ([`checked_step_each`]).
pub trait IndependentBodies: SteppedWorld {
    /// Advances robot k by `h_s[k]` under the frozen `loads[k]`; a robot with `h_s[k] == 0.0`
    /// is left exactly as it is.
    ///
    /// # Errors
    /// As the dynamics.
    fn advance_each(&mut self, loads: &[Wrench], h_s: &[f64]) -> Result<(), SimError>;
    /// Puts the robots marked in `which` back to their state in `from`.
    fn restore(&mut self, from: &Self, which: &[bool]);
}

/// [`checked_step`] with a step size per robot: each robot's steps are accepted, rejected and
/// sized by its own error alone, so a robot in a smooth field takes the substep in one step
/// while its neighbour in a stiff one takes many (with one step size for all, 100 robots would
/// always have one in a stiff field, and every moving robot would be re-evaluated at its
/// steps). Returns the extra steps summed over the robots.
///
/// The robots step in rounds: each round, every robot with time left takes its next trial step,
/// and the loads of those that moved are evaluated together (one parallel evaluation). A
/// robot's load includes the other robots' pull at their poses of that round, which may lie at
/// other times within the substep (the pull changes by a part in 10^4 of itself over a
/// substep's micrometres). A world of one robot, or of robots that do not act on each other,
/// moves each robot bit for bit as [`checked_step`] moves it alone.
///
/// # Errors
/// As [`SteppedWorld::loads`] and [`IndependentBodies::advance_each`].
pub fn checked_step_each<W: IndependentBodies>(
    world: &mut W,
    loads: &[Wrench],
    h_s: f64,
) -> Result<u32, SimError> {
    let shortest = h_s / f64::from(1u32 << MAX_HALVINGS);
    let drag = world.robot_drag();
    let n = loads.len();
    let mut start_loads = loads.to_vec();
    let mut anchors = world.robot_positions();
    let (mut left, mut step) = (vec![h_s; n], vec![h_s; n]);
    let mut done = vec![false; n];
    let mut extra = 0u32;
    while done.contains(&false) {
        let trial: Vec<f64> = (0..n)
            .map(|k| if done[k] { 0.0 } else { step[k].min(left[k]) })
            .collect();
        let before = world.clone();
        world.advance_each(&start_loads, &trial)?;
        let positions = world.robot_positions();
        let stale: Vec<bool> = (0..n)
            .map(|k| !done[k] && (positions[k] - anchors[k]).length() > CHECK_DISPLACEMENT_M)
            .collect();
        let mut end_loads = start_loads.clone();
        if stale.contains(&true) {
            world.refresh_loads(&stale, &mut end_loads)?;
        }
        let mut rejected = vec![false; n];
        for k in 0..n {
            if done[k] {
                continue;
            }
            let last = left[k] - trial[k] <= 1e-9 * h_s;
            if !stale[k] {
                if last {
                    done[k] = true;
                } else {
                    left[k] -= trial[k];
                    extra += 1;
                }
                continue;
            }
            let error = local_error(&end_loads[k], &start_loads[k], trial[k], drag[k]);
            step[k] = (trial[k] * step_factor(error)).max(shortest);
            if error > STEP_TOLERANCE_M && trial[k] > shortest * (1.0 + 1e-9) {
                rejected[k] = true;
                extra += 1;
                continue;
            }
            if last {
                done[k] = true;
                continue;
            }
            anchors[k] = positions[k];
            left[k] -= trial[k];
            start_loads[k] = end_loads[k];
            extra += 1;
        }
        if rejected.contains(&true) {
            world.restore(&before, &rejected);
        }
    }
    Ok(extra)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use magnav_core::Vec3;

    /// One robot on a line in a linear force field `F = k (x - x0)`, drag `c`.
    #[derive(Clone)]
    struct Line {
        x: f64,
        k: f64,
        c: f64,
        evaluations: std::rc::Rc<std::cell::Cell<u32>>,
    }

    impl SteppedWorld for Line {
        fn loads(&self) -> Result<Vec<Wrench>, SimError> {
            self.evaluations.set(self.evaluations.get() + 1);
            Ok(vec![Wrench {
                force_world_n: Vec3::new(self.k * (self.x - 1e-4), 0.0, 0.0),
                ..Wrench::default()
            }])
        }
        fn advance(&mut self, loads: &[Wrench], h_s: f64) -> Result<(), SimError> {
            self.x += loads[0].force_world_n.x / self.c * h_s;
            Ok(())
        }
        fn robot_positions(&self) -> Vec<Vec2> {
            vec![Vec2::new(self.x, 0.0)]
        }
        fn robot_drag(&self) -> Vec<f64> {
            vec![self.c]
        }
    }

    fn run(k: f64, checked: bool) -> (f64, u32) {
        let mut w = Line {
            x: 0.0,
            k,
            c: 9.3e-5,
            evaluations: std::rc::Rc::default(),
        };
        let h = 5e-3;
        for _ in 0..20 {
            let loads = w.loads().unwrap();
            if checked {
                checked_step(&mut w, &loads, h).unwrap();
            } else {
                w.advance(&loads, h).unwrap();
            }
        }
        (w.x, w.evaluations.get())
    }

    /// A restoring field four times stiffer than forward Euler's stability limit at this step
    /// (`k h / c` = 8): the frozen load overshoots and diverges, the checked step settles on
    /// the equilibrium at 100 um, as the exact solution does.
    #[test]
    fn a_stiff_restoring_field_settles_instead_of_throwing() {
        let (x_plain, _) = run(-0.15, false);
        assert!(
            (x_plain - 1e-4).abs() > 1e-2,
            "plain Euler diverges: {x_plain}"
        );
        let (x, evaluations) = run(-0.15, true);
        assert!((x - 1e-4).abs() < 1e-6, "{x}");
        // Only the first steps, which move, are refined.
        assert!(evaluations < 20 * 40, "{evaluations}");
    }

    /// An anti-restoring field: the robot leaves the unstable point as the exact solution
    /// `x(t) = x0 + (x(0) - x0) e^{k t / c}` says. The tolerance is local (1 um a step), and
    /// this flow amplifies every local error (2.15 e-folds here), so the checked run keeps
    /// within a quarter of the exact travel, where forward Euler at the substep falls short by
    /// twice as much.
    #[test]
    fn an_unstable_field_is_left_near_the_exact_rate() {
        let (k, c) = (0.01, 9.3e-5);
        let (h, steps) = (5e-3, 4);
        let x_start = 0.9e-4;
        let mut errors = [0.0; 2];
        let exact = 1e-4 + (x_start - 1e-4) * (k * h * f64::from(steps) / c).exp();
        for (checked, error) in [false, true].into_iter().zip(&mut errors) {
            let mut w = Line {
                x: x_start,
                k,
                c,
                evaluations: std::rc::Rc::default(),
            };
            for _ in 0..steps {
                let loads = w.loads().unwrap();
                if checked {
                    checked_step(&mut w, &loads, h).unwrap();
                } else {
                    w.advance(&loads, h).unwrap();
                }
            }
            *error = (w.x - exact).abs();
        }
        let travelled = (exact - x_start).abs();
        assert!(errors[1] < 0.25 * travelled, "{errors:?} of {travelled}");
        assert!(errors[1] < 0.6 * errors[0], "{errors:?}");
    }

    proptest::proptest! {
        /// On any restoring field, however stiff against the substep, the checked world never
        /// throws: the robot never ends a substep further from the equilibrium than it started
        /// (plus the check distance, the largest move taken unchecked), and it ends where the
        /// exact decay says, to within the same margin.
        #[test]
        fn a_restoring_field_never_throws(
            k in -0.3f64..-1e-4,
            d0_um in -300.0f64..300.0,
        ) {
            let c = 9.3e-5;
            let x0 = 1e-4;
            let mut w = Line {
                x: x0 + d0_um * 1e-6,
                k,
                c,
                evaluations: std::rc::Rc::default(),
            };
            let (h, steps) = (5e-3, 20);
            let margin = CHECK_DISPLACEMENT_M + 1e-9;
            let mut farthest = (w.x - x0).abs();
            for _ in 0..steps {
                let loads = w.loads().unwrap();
                checked_step(&mut w, &loads, h).unwrap();
                let d = (w.x - x0).abs();
                proptest::prop_assert!(d <= farthest + margin, "{d} after {farthest}");
                farthest = farthest.max(d);
            }
            let exact = (d0_um * 1e-6).abs() * (k * h * f64::from(steps) / c).exp();
            proptest::prop_assert!(
                (w.x - x0).abs() <= exact + margin,
                "{} vs {exact}",
                (w.x - x0).abs()
            );
        }
    }

    /// Two robots on lines, each in its own linear field; counts each robot's load evaluations.
    #[derive(Clone)]
    struct Lines {
        x: [f64; 2],
        k: [f64; 2],
        c: f64,
        evaluations: std::rc::Rc<std::cell::Cell<[u32; 2]>>,
    }

    impl Lines {
        fn load(&self, r: usize) -> Wrench {
            let mut e = self.evaluations.get();
            e[r] += 1;
            self.evaluations.set(e);
            Wrench {
                force_world_n: Vec3::new(self.k[r] * (self.x[r] - 1e-4), 0.0, 0.0),
                ..Wrench::default()
            }
        }
    }

    impl SteppedWorld for Lines {
        fn loads(&self) -> Result<Vec<Wrench>, SimError> {
            Ok(vec![self.load(0), self.load(1)])
        }
        fn refresh_loads(&self, stale: &[bool], loads: &mut [Wrench]) -> Result<(), SimError> {
            for r in 0..2 {
                if stale[r] {
                    loads[r] = self.load(r);
                }
            }
            Ok(())
        }
        fn advance(&mut self, loads: &[Wrench], h_s: f64) -> Result<(), SimError> {
            for (x, load) in self.x.iter_mut().zip(loads) {
                *x += load.force_world_n.x / self.c * h_s;
            }
            Ok(())
        }
        fn robot_positions(&self) -> Vec<Vec2> {
            self.x.iter().map(|x| Vec2::new(*x, 0.0)).collect()
        }
        fn robot_drag(&self) -> Vec<f64> {
            vec![self.c; 2]
        }
    }

    /// A robot in a stiff field is refined; a still robot beside it is evaluated only at the
    /// substeps (by the caller), not at its neighbour's refinements, and both end where they
    /// would alone.
    #[test]
    fn a_still_robot_is_not_evaluated_beside_a_moving_one() {
        let mut w = Lines {
            x: [0.0, 0.0],
            k: [-0.15, -1e-6],
            c: 9.3e-5,
            evaluations: std::rc::Rc::default(),
        };
        for _ in 0..20 {
            let loads = w.loads().unwrap();
            checked_step(&mut w, &loads, 5e-3).unwrap();
        }
        let [moving, still] = w.evaluations.get();
        assert_eq!(still, 20, "the still robot: {still}");
        assert!(moving > 20, "the moving robot was refined: {moving}");
        let (alone, _) = run(-0.15, true);
        assert!((w.x[0] - alone).abs() < 1e-12, "{} vs {alone}", w.x[0]);
        assert!((w.x[0] - 1e-4).abs() < 1e-6, "{}", w.x[0]);
    }

    impl IndependentBodies for Lines {
        fn advance_each(&mut self, loads: &[Wrench], h_s: &[f64]) -> Result<(), SimError> {
            for ((x, load), h) in self.x.iter_mut().zip(loads).zip(h_s) {
                if *h != 0.0 {
                    *x += load.force_world_n.x / self.c * h;
                }
            }
            Ok(())
        }
        fn restore(&mut self, from: &Self, which: &[bool]) {
            for ((x, old), w) in self.x.iter_mut().zip(from.x).zip(which) {
                if *w {
                    *x = old;
                }
            }
        }
    }

    proptest::proptest! {
        /// Stepped each on its own, two robots in fields of any stiffness (restoring or not)
        /// end every substep bit for bit where [`checked_step`] takes each alone, at the cost of
        /// each one's own evaluations: a robot in a smooth field is not refined for its
        /// neighbour.
        #[test]
        fn robots_stepped_each_move_as_they_would_alone(
            k0 in -0.3f64..0.01,
            k1 in -0.3f64..0.01,
            x0_um in -300.0f64..300.0,
            x1_um in -300.0f64..300.0,
        ) {
            let c = 9.3e-5;
            let mut both = Lines {
                x: [x0_um * 1e-6, x1_um * 1e-6],
                k: [k0, k1],
                c,
                evaluations: std::rc::Rc::default(),
            };
            let mut alone: Vec<Line> = [(x0_um, k0), (x1_um, k1)]
                .iter()
                .map(|(x, k)| Line { x: x * 1e-6, k: *k, c, evaluations: std::rc::Rc::default() })
                .collect();
            for _ in 0..10 {
                let loads = both.loads().unwrap();
                checked_step_each(&mut both, &loads, 5e-3).unwrap();
                for w in &mut alone {
                    let loads = w.loads().unwrap();
                    checked_step(w, &loads, 5e-3).unwrap();
                }
                for (r, (x, w)) in both.x.iter().zip(&alone).enumerate() {
                    proptest::prop_assert_eq!(x.to_bits(), w.x.to_bits(), "robot {}", r);
                }
            }
            for (r, (count, w)) in both.evaluations.get().iter().zip(&alone).enumerate() {
                proptest::prop_assert_eq!(*count, w.evaluations.get(), "robot {}", r);
            }
        }
    }

    /// A robot that barely moves costs no extra evaluation.
    #[test]
    fn a_still_robot_is_not_checked() {
        let (_, evaluations) = run(-1e-6, true);
        assert_eq!(evaluations, 20);
    }
}
