//! Number formatting for files people and programs read back.

/// The shortest decimal string that reads back to exactly `v` (like Python's `repr`).
///
/// Rust's `Display` and `LowerExp` both print the shortest round-trip digits; plain notation is
/// used where it is short, exponent notation for very large or small magnitudes.
#[must_use]
pub fn shortest(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A figure's axis label for the tick at `v` on the axis `range` (the one the chart is built
/// on): as many decimals as ticks about a tenth of its length apart need, no trailing zeros,
/// and never `-0`.
///
/// plotters' own labels read `2000.0` on a micrometre axis, `-0.0` where a tick meant to be zero
/// lands a rounding error below it, and `0.00004` on every tick of an axis from 38 to 57 um
/// written in metres. An axis of zero or not finite length gets four decimals.
#[must_use]
pub fn tick_label(v: f64, range: &std::ops::Range<f64>) -> String {
    let step = (range.end - range.start).abs() / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        // At most 12: f64 axes of physical quantities in readable units need far fewer.
        (-step.log10()).ceil().clamp(0.0, 12.0) as usize
    } else {
        4
    };
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::{shortest, tick_label};
    use proptest::prelude::*;

    #[test]
    fn tick_labels_never_read_minus_zero() {
        assert_eq!(tick_label(-0.0, &(0.0..1.0)), "0");
        assert_eq!(tick_label(-1e-17, &(-1.05..1.05)), "0");
        assert_eq!(tick_label(0.0, &(-2000.0..2000.0)), "0");
        assert_eq!(tick_label(2000.0, &(-2000.0..2000.0)), "2000");
        assert_eq!(tick_label(-1500.0, &(-2000.0..2000.0)), "-1500");
        assert_eq!(tick_label(-0.2, &(-1.05..1.05)), "-0.2");
        assert_eq!(tick_label(0.30000000000000004, &(-1.05..1.05)), "0.3");
        assert_eq!(tick_label(0.05, &(0.0..0.5)), "0.05");
        // Tracking errors in metres, 38-57 um: ticks 2 um apart stay apart.
        assert_eq!(tick_label(4.2e-5, &(3.8e-5..5.7e-5)), "0.000042");
        assert_eq!(tick_label(4.4e-5, &(3.8e-5..5.7e-5)), "0.000044");
        assert_eq!(tick_label(1.5, &(0.0..f64::NAN)), "1.5");
    }

    #[test]
    fn familiar_forms() {
        assert_eq!(shortest(0.0), "0");
        assert_eq!(shortest(0.001), "0.001");
        assert_eq!(shortest(5.619851784090576e-05), "5.619851784090576e-5");
        assert_eq!(shortest(-2.5e20), "-2.5e20");
    }

    proptest! {
        /// Ticks a tenth of the span apart get labels that tell them apart, within half a step.
        #[test]
        fn neighbouring_ticks_get_distinct_labels(k in -1000i64..1000, exp in -9i32..7, mantissa in 1.0f64..10.0) {
            let span = mantissa * 10f64.powi(exp);
            let step = span / 10.0;
            let (a, b) = (k as f64 * step, (k + 1) as f64 * step);
            let axis = 0.0..span;
            let (la, lb) = (tick_label(a, &axis), tick_label(b, &axis));
            prop_assert_ne!(&la, &lb);
            for (v, l) in [(a, &la), (b, &lb)] {
                let back: f64 = l.parse().map_err(|e| TestCaseError::fail(format!("{e}")))?;
                prop_assert!((back - v).abs() <= 0.5 * step, "{v} -> {l} (span {span})");
                prop_assert!(!(l.contains('.') && l.ends_with('0')) && l != "-0", "{l}");
            }
        }

        #[test]
        fn round_trips_exactly(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assume!(v.is_finite());
            let back: f64 = shortest(v).parse().map_err(|e| TestCaseError::fail(format!("{e}")))?;
            prop_assert_eq!(back.to_bits(), v.to_bits());
        }
    }
}
