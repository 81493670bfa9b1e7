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
