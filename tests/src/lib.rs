//! Cross-crate end-to-end tests of magnav live in `tests/tests/`; this library holds what they
//! share.

/// The smallest centre distance between two robots over a run's trace (one row per robot per
/// tick, in robot order) and the time it happened, m and s.
#[must_use]
pub fn closest_robots(trace: &[sim_runner::sim::TraceRow], robots: usize) -> (f64, f64) {
    let mut closest = (f64::INFINITY, 0.0);
    for tick in trace.chunks(robots.max(1)) {
        for (i, a) in tick.iter().enumerate() {
            for b in &tick[i + 1..] {
                let d = (a.x_m - b.x_m).hypot(a.y_m - b.y_m);
                if d < closest.0 {
                    closest = (d, a.t_s);
                }
            }
        }
    }
    closest
}

/// The largest step any robot's reference (`wp_x_m`, `wp_y_m`) took from one tick to the next
/// away from its robot (ending farther from the robot's position at the later tick than it
/// started) in `trace` (rows tick by tick, `robots` to a tick), m, and the time it did. Steps
/// towards the robot are left out: a reference more than its lead ahead of a robot thrown back
/// is pulled back to it, by design.
#[must_use]
pub fn largest_reference_step_away(
    trace: &[sim_runner::sim::TraceRow],
    robots: usize,
) -> (f64, f64) {
    let ticks: Vec<&[sim_runner::sim::TraceRow]> = trace.chunks(robots.max(1)).collect();
    let mut largest = (0.0, 0.0);
    for pair in ticks.windows(2) {
        for (a, b) in pair[0].iter().zip(pair[1]) {
            let from_robot = |x: f64, y: f64| (x - b.x_m).hypot(y - b.y_m);
            if from_robot(b.wp_x_m, b.wp_y_m) <= from_robot(a.wp_x_m, a.wp_y_m) {
                continue;
            }
            let d = (b.wp_x_m - a.wp_x_m).hypot(b.wp_y_m - a.wp_y_m);
            if d > largest.0 {
                largest = (d, b.t_s);
            }
        }
    }
    largest
}
