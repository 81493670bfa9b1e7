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

#[cfg(test)]
mod tests {
    use super::shortest;
    use proptest::prelude::*;

    #[test]
    fn familiar_forms() {
        assert_eq!(shortest(0.0), "0");
        assert_eq!(shortest(0.001), "0.001");
        assert_eq!(shortest(5.619851784090576e-05), "5.619851784090576e-5");
        assert_eq!(shortest(-2.5e20), "-2.5e20");
    }

    proptest! {
        #[test]
        fn round_trips_exactly(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assume!(v.is_finite());
            let back: f64 = shortest(v).parse().map_err(|e| TestCaseError::fail(format!("{e}")))?;
            prop_assert_eq!(back.to_bits(), v.to_bits());
        }
    }
}
