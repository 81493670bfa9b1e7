//! The sweep's statistics against closed forms and exact distributions.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use sim_runner::sweep::{
    BOOTSTRAP_RESAMPLES, Statistic, bootstrap, paired_difference, quantile_sorted, wilson_interval,
    wilson_interval_z,
};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn wilson_matches_the_closed_form_at_known_points() {
    // References from p = k/n, c = (p + z^2/2n)/(1 + z^2/n),
    // h = z/(1 + z^2/n) sqrt(p(1-p)/n + z^2/4n^2), z = 1.959963984540054, evaluated by hand
    // (Python, double precision).
    let cases = [
        (8, 10, 0.490_162_471_536_641_8, 0.943_317_848_545_624_8),
        (0, 10, 0.0, 0.277_532_799_862_889_2),
        (10, 10, 0.722_467_200_137_110_7, 1.0),
        (1, 2, 0.094_531_205_734_230_74, 0.905_468_794_265_769_3),
        (50, 100, 0.403_831_530_365_995_6, 0.596_168_469_634_004_4),
    ];
    for (k, n, lo, hi) in cases {
        let ci = wilson_interval(k, n).unwrap();
        assert!(close(ci.lo, lo, 1e-12), "{k}/{n}: lo {} vs {lo}", ci.lo);
        assert!(close(ci.hi, hi, 1e-12), "{k}/{n}: hi {} vs {hi}", ci.hi);
    }
    // The textbook rounding of the example in the brief.
    let ci = wilson_interval(8, 10).unwrap();
    assert_eq!(
        (format!("{:.3}", ci.lo), format!("{:.3}", ci.hi)),
        ("0.490".into(), "0.943".into())
    );
}

#[test]
fn wilson_is_undefined_without_runs() {
    assert!(wilson_interval(0, 0).is_none());
    assert!(wilson_interval(3, 2).is_none());
}

#[test]
fn wilson_with_z_zero_collapses_to_p_hat() {
    let ci = wilson_interval_z(3, 7, 0.0).unwrap();
    assert!(close(ci.lo, 3.0 / 7.0, 1e-15) && close(ci.hi, 3.0 / 7.0, 1e-15));
}

#[test]
fn type7_quantiles_match_numpy() {
    // numpy.quantile([1, 2, 3, 4, 10], [0, 0.25, 0.5, 0.95, 1]) = [1, 2, 3, 8.8, 10].
    let xs = [1.0, 2.0, 3.0, 4.0, 10.0];
    for (q, want) in [
        (0.0, 1.0),
        (0.25, 2.0),
        (0.5, 3.0),
        (0.95, 8.8),
        (1.0, 10.0),
    ] {
        assert!(
            close(quantile_sorted(&xs, q).unwrap(), want, 1e-12),
            "q {q}"
        );
    }
    assert!(quantile_sorted(&[], 0.5).is_none());
    let mut even = vec![4.0, 1.0, 3.0, 2.0];
    assert_eq!(Statistic::Median.of(&mut even), Some(2.5));
}

#[test]
fn bootstrap_of_a_constant_sample_is_a_point() {
    let xs = vec![0.25; 17];
    for stat in Statistic::ALL {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let e = bootstrap(&xs, stat, BOOTSTRAP_RESAMPLES, &mut rng).unwrap();
        assert_eq!((e.value, e.ci.lo, e.ci.hi), (0.25, 0.25, 0.25));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert!(bootstrap(&[], Statistic::Mean, 100, &mut rng).is_none());
}

/// `P[Binomial(n, p) <= k]`.
fn binomial_cdf(n: u64, p: f64, k: u64) -> f64 {
    let mut pmf = (1.0 - p).powi(n as i32);
    let mut cdf = pmf;
    for i in 1..=k {
        pmf *= (n - i + 1) as f64 / i as f64 * p / (1.0 - p);
        cdf += pmf;
    }
    cdf
}

/// The smallest `k` with `P[Binomial(n, p) <= k] >= q`.
fn binomial_quantile(n: u64, p: f64, q: f64) -> u64 {
    (0..=n).find(|&k| binomial_cdf(n, p, k) >= q).unwrap()
}

#[test]
fn bootstrap_mean_of_zero_one_data_follows_the_binomial() {
    // Resampling n values of which k are 1 makes the resample mean exactly Binomial(n, k/n)/n,
    // so the percentile interval's ends are the binomial's 2.5 % and 97.5 % quantiles (to within
    // one step of 1/n, which the resampling noise at 2000 draws may cross).
    for (k, n) in [(12u64, 40u64), (30, 40), (5, 25)] {
        let xs: Vec<f64> = (0..n).map(|i| if i < k { 1.0 } else { 0.0 }).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(k * 1000 + n);
        let e = bootstrap(&xs, Statistic::Mean, BOOTSTRAP_RESAMPLES, &mut rng).unwrap();
        let p = k as f64 / n as f64;
        let lo = binomial_quantile(n, p, 0.025) as f64 / n as f64;
        let hi = binomial_quantile(n, p, 0.975) as f64 / n as f64;
        let step = 1.0 / n as f64;
        assert!(close(e.value, p, 1e-12));
        assert!(
            close(e.ci.lo, lo, step + 1e-12),
            "{k}/{n}: lo {} vs {lo}",
            e.ci.lo
        );
        assert!(
            close(e.ci.hi, hi, step + 1e-12),
            "{k}/{n}: hi {} vs {hi}",
            e.ci.hi
        );
    }
}

#[test]
fn bootstrap_mean_of_normal_data_matches_the_standard_error() {
    // For n = 400 the bootstrap distribution of the mean is close to normal with standard
    // deviation s/sqrt(n) (s with the 1/n denominator): the interval is mean +- 1.96 s/sqrt(n).
    let mut data_rng = ChaCha8Rng::seed_from_u64(42);
    let normal = Normal::new(3.0, 2.0).unwrap();
    let xs: Vec<f64> = (0..400).map(|_| normal.sample(&mut data_rng)).collect();
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let s = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let half = 1.959_963_984_540_054 * s / n.sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let e = bootstrap(&xs, Statistic::Mean, BOOTSTRAP_RESAMPLES, &mut rng).unwrap();
    // Monte Carlo error of a 2000-draw 2.5 % quantile is about 4 % of the half-width.
    assert!(
        close(e.ci.lo, mean - half, 0.12 * half),
        "lo {} vs {}",
        e.ci.lo,
        mean - half
    );
    assert!(
        close(e.ci.hi, mean + half, 0.12 * half),
        "hi {} vs {}",
        e.ci.hi,
        mean + half
    );
}

#[test]
fn bootstrap_is_deterministic_for_a_seed() {
    let xs: Vec<f64> = (0..30).map(|i| f64::from(i).sin()).collect();
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        bootstrap(&xs, Statistic::Mean, BOOTSTRAP_RESAMPLES, &mut rng).unwrap()
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3).ci, run(4).ci);
}

#[test]
fn paired_difference_cancels_what_pairs_share() {
    // A large per-seed spread shared by both settings and a constant shift of 0.5: the paired
    // interval is the shift alone, where unpaired intervals would be dominated by the spread.
    let before: Vec<f64> = (0..20).map(|i| 100.0 * f64::from(i).cos()).collect();
    let after: Vec<f64> = before.iter().map(|b| b + 0.5).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let e = paired_difference(&before, &after, BOOTSTRAP_RESAMPLES, &mut rng).unwrap();
    assert!(close(e.value, 0.5, 1e-12));
    assert!(
        close(e.ci.lo, 0.5, 1e-12) && close(e.ci.hi, 0.5, 1e-12),
        "{e:?}"
    );
    assert!(paired_difference(&before, &after[1..], 10, &mut rng).is_none());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn wilson_contains_p_hat_inside_unit_interval(n in 1u64..5000, frac in 0.0f64..=1.0) {
        let k = ((n as f64) * frac).floor() as u64;
        let ci = wilson_interval(k, n).unwrap();
        let p = k as f64 / n as f64;
        prop_assert!(0.0 <= ci.lo && ci.lo <= p && p <= ci.hi && ci.hi <= 1.0, "{ci:?} p {p}");
        prop_assert!(ci.width() > 0.0);
    }

    #[test]
    fn wilson_narrows_with_more_runs(n in 1u64..500, frac in 0.0f64..=1.0, m in 2u64..20) {
        // Same p-hat, m times the runs.
        let k = ((n as f64) * frac).floor() as u64;
        let small = wilson_interval(k, n).unwrap();
        let large = wilson_interval(k * m, n * m).unwrap();
        prop_assert!(large.width() < small.width(), "{small:?} vs {large:?}");
    }

    #[test]
    fn wilson_is_symmetric_in_success_and_failure(n in 1u64..1000, frac in 0.0f64..=1.0) {
        let k = ((n as f64) * frac).floor() as u64;
        let a = wilson_interval(k, n).unwrap();
        let b = wilson_interval(n - k, n).unwrap();
        prop_assert!(close(a.lo, 1.0 - b.hi, 1e-12) && close(a.hi, 1.0 - b.lo, 1e-12));
    }

    #[test]
    fn bootstrap_interval_is_ordered_and_within_the_data(
        xs in prop::collection::vec(-1e3f64..1e3, 1..40),
        seed in any::<u64>(),
    ) {
        let (min, max) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        for stat in Statistic::ALL {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let e = bootstrap(&xs, stat, 200, &mut rng).unwrap();
            prop_assert!(e.ci.lo <= e.ci.hi);
            prop_assert!(min - 1e-9 <= e.ci.lo && e.ci.hi <= max + 1e-9);
            prop_assert!(min - 1e-9 <= e.value && e.value <= max + 1e-9);
        }
    }

    #[test]
    fn quantiles_are_monotone(mut xs in prop::collection::vec(-1e6f64..1e6, 1..50), a in 0.0f64..=1.0, b in 0.0f64..=1.0) {
        xs.sort_by(f64::total_cmp);
        let (q1, q2) = if a <= b { (a, b) } else { (b, a) };
        prop_assert!(quantile_sorted(&xs, q1).unwrap() <= quantile_sorted(&xs, q2).unwrap());
    }
}
