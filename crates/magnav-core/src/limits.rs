//! Per-coil electrical limits the allocator and the safety guard respect.

use serde::{Deserialize, Serialize};

/// Limits of one coil channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CoilLimits {
    /// Largest current magnitude, A: every current satisfies `|I| <= max_current_a`.
    pub max_current_a: f64,
    /// DC resistance, ohm (weights the power `sum R I^2`).
    pub resistance_ohm: f64,
    /// Largest change of the commanded current per second, A/s (`None`: unlimited).
    pub max_slew_a_per_s: Option<f64>,
}

impl CoilLimits {
    /// Symmetric limits with a resistance and no slew bound.
    #[must_use]
    pub fn new(max_current_a: f64, resistance_ohm: f64) -> Self {
        Self {
            max_current_a,
            resistance_ohm,
            max_slew_a_per_s: None,
        }
    }

    /// The interval a current may take at the next tick of length `dt_s`, given the current now.
    ///
    /// Never leaves `[-max, max]`. If `previous_a` is more than one slew step outside that box
    /// (it should never be), the magnitude bound wins over the slew bound and the interval is
    /// the nearest end of the box.
    #[must_use]
    pub fn interval(&self, previous_a: f64, dt_s: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (-self.max_current_a, self.max_current_a);
        if let Some(rate) = self.max_slew_a_per_s {
            let step = rate * dt_s;
            lo = lo.max(previous_a - step);
            hi = hi.min(previous_a + step);
            if lo > hi {
                // A current above its limit is never acceptable, a slew violation is.
                let p = if previous_a > 0.0 {
                    self.max_current_a
                } else {
                    -self.max_current_a
                };
                return (p, p);
            }
        }
        (lo, hi)
    }
}
