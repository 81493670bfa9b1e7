//! Properties of the actuation map: its finiteness checks agree with a value-by-value check,
//! `apply` is linear in the currents, and a reset map is the zero map of its new shape.

use magnav_core::{Actuation, RowKind};
use proptest::prelude::*;

const KINDS: [RowKind; 3] = [RowKind::ForceX, RowKind::ForceY, RowKind::FieldZ];

fn filled(values: &[f64], n_coils: usize) -> Actuation {
    let mut a = Actuation::zeros(KINDS.to_vec(), n_coils);
    for (r, kind) in KINDS.iter().enumerate() {
        for c in 0..n_coils {
            a.set(*kind, c, values[r * n_coils + c]);
        }
    }
    a
}

/// A finite value, or now and then an infinity or a NaN.
fn entry() -> impl Strategy<Value = f64> {
    prop_oneof![
        20 => -1e3..1e3f64,
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::NAN),
        1 => Just(f64::MAX),
        1 => Just(-0.0),
    ]
}

proptest! {
    /// The branch-free check says what `f64::is_finite` says of every entry, over the whole map
    /// and per row, for sizes on both sides of its eight lanes.
    #[test]
    fn finiteness_matches_a_value_by_value_check(
        (n_coils, values) in (1usize..40).prop_flat_map(|n| (Just(n), prop::collection::vec(entry(), 3 * n)))
    ) {
        let a = filled(&values, n_coils);
        prop_assert_eq!(a.is_finite(), values.iter().all(|v| v.is_finite()));
        for r in 0..KINDS.len() {
            let row = &values[r * n_coils..(r + 1) * n_coils];
            prop_assert_eq!(a.row_is_finite(r), row.iter().all(|v| v.is_finite()));
        }
    }

    /// `apply` is linear: the rows of `A (x + 2 y)` are those of `A x + 2 A y`.
    #[test]
    fn apply_is_linear(
        (n_coils, values, x, y) in (1usize..20).prop_flat_map(|n| (
            Just(n),
            prop::collection::vec(-1e3..1e3f64, 3 * n),
            prop::collection::vec(-2.0..2.0f64, n),
            prop::collection::vec(-2.0..2.0f64, n),
        ))
    ) {
        let a = filled(&values, n_coils);
        let sum: Vec<f64> = x.iter().zip(&y).map(|(p, q)| p + 2.0 * q).collect();
        let (ax, ay, asum) = (a.apply(&x), a.apply(&y), a.apply(&sum));
        for r in 0..KINDS.len() {
            let scale: f64 = values[r * n_coils..(r + 1) * n_coils].iter().map(|v| v.abs()).sum::<f64>() * 6.0;
            prop_assert!((asum[r] - (ax[r] + 2.0 * ay[r])).abs() <= 1e-12 * scale.max(1.0));
        }
    }
}

proptest! {
    /// Whatever it held, a reset map is the all-zero map of the shape it is given.
    #[test]
    fn a_reset_map_is_the_zero_map_of_its_shape(
        (n_coils, values) in (1usize..40).prop_flat_map(|n| (Just(n), prop::collection::vec(entry(), 3 * n))),
        rows in 0usize..=9, new_coils in 0usize..60,
    ) {
        let mut a = filled(&values, n_coils);
        a.reset(&RowKind::ALL[..rows], new_coils);
        prop_assert_eq!(a, Actuation::zeros(RowKind::ALL[..rows].to_vec(), new_coils));
    }
}

/// An infinity in the last, partial group of eight is seen too.
#[test]
fn an_infinity_after_the_last_full_lane_group_is_seen() {
    let mut values = vec![1.0; 3 * 9];
    values[3 * 9 - 1] = f64::INFINITY;
    let a = filled(&values, 9);
    assert!(!a.is_finite());
    assert!(a.row_is_finite(0));
    assert!(!a.row_is_finite(2));
}
