//! Interval estimates for sweep metrics: Wilson score intervals for success rates, percentile
//! bootstrap intervals for everything else.
//!
//! Every random draw comes from a `ChaCha8Rng` the caller seeds, with a fixed number of
//! resamples, so the same data always gives the same interval, on any machine and in any
//! thread: that is what lets merged shards reproduce a single-machine `summary.csv` exactly.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The standard normal quantile for a two-sided 95 % interval, `Phi^-1(0.975)`.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Bootstrap resamples per interval: enough that the 2.5 % and 97.5 % points rest on 50
/// resamples each.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// A closed interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// `hi - lo`.
    #[must_use]
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    /// True when `lo <= x <= hi`.
    #[must_use]
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}

/// A point estimate with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The statistic of the sample itself.
    pub value: f64,
    /// The 95 % interval.
    pub ci: Interval,
}

/// The Wilson score 95 % interval of a proportion `successes / n`; `None` when `n == 0` or
/// `successes > n`.
///
/// Unlike the normal ("Wald") interval it stays inside `[0, 1]` and does not collapse to a point
/// at 0 or `n` successes, which is where small sweeps usually are.
#[must_use]
pub fn wilson_interval(successes: u64, n: u64) -> Option<Interval> {
    wilson_interval_z(successes, n, Z95)
}

/// [`wilson_interval`] for any normal quantile `z` (1.645 for 90 %, 2.576 for 99 %).
#[must_use]
pub fn wilson_interval_z(successes: u64, n: u64, z: f64) -> Option<Interval> {
    if n == 0 || successes > n {
        return None;
    }
    let n_f = n as f64;
    let p = successes as f64 / n_f;
    let z2 = z * z;
    let denom = 1.0 + z2 / n_f;
    let center = (p + z2 / (2.0 * n_f)) / denom;
    let half = z / denom * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    // Rounding can push the ends a few ulps outside [0, 1] or past p-hat at the extremes.
    Some(Interval {
        lo: (center - half).clamp(0.0, p),
        hi: (center + half).clamp(p, 1.0),
    })
}

/// The `q` quantile (0..=1) of sorted data by linear interpolation between order statistics
/// (Hyndman and Fan type 7, the default of R and NumPy). `None` for empty data.
#[must_use]
pub fn quantile_sorted(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = q.clamp(0.0, 1.0) * last as f64;
    let below = h.floor() as usize;
    let above = (below + 1).min(last);
    let frac = h - below as f64;
    Some(sorted[below] + frac * (sorted[above] - sorted[below]))
}

/// The statistics the sweep summarises a metric with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Statistic {
    /// Arithmetic mean.
    Mean,
    /// 50th percentile.
    Median,
    /// 95th percentile.
    P95,
}

impl Statistic {
    /// The three, in the order `summary.csv` lists them.
    pub const ALL: [Statistic; 3] = [Statistic::Mean, Statistic::Median, Statistic::P95];

    /// Column-name fragment: `mean`, `median`, `p95`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Statistic::Mean => "mean",
            Statistic::Median => "median",
            Statistic::P95 => "p95",
        }
    }

    /// The statistic of `xs`, which it may reorder. `None` for empty data.
    #[must_use]
    pub fn of(self, xs: &mut [f64]) -> Option<f64> {
        if xs.is_empty() {
            return None;
        }
        match self {
            Statistic::Mean => Some(xs.iter().sum::<f64>() / xs.len() as f64),
            Statistic::Median => {
                xs.sort_by(f64::total_cmp);
                quantile_sorted(xs, 0.5)
            }
            Statistic::P95 => {
                xs.sort_by(f64::total_cmp);
                quantile_sorted(xs, 0.95)
            }
        }
    }
}

/// The statistic of `xs` with its percentile-bootstrap 95 % interval from `resamples`
/// resamples drawn with `rng`. `None` for empty data.
#[must_use]
pub fn bootstrap(
    xs: &[f64],
    statistic: Statistic,
    resamples: usize,
    rng: &mut ChaCha8Rng,
) -> Option<Estimate> {
    let value = statistic.of(&mut xs.to_vec())?;
    let n = xs.len();
    let mut resample = vec![0.0; n];
    let mut draws = Vec::with_capacity(resamples.max(1));
    for _ in 0..resamples.max(1) {
        for slot in &mut resample {
            *slot = xs[rng.random_range(0..n)];
        }
        draws.extend(statistic.of(&mut resample));
    }
    draws.sort_by(f64::total_cmp);
    Some(Estimate {
        value,
        ci: Interval {
            lo: quantile_sorted(&draws, 0.025)?,
            hi: quantile_sorted(&draws, 0.975)?,
        },
    })
}

/// The mean paired difference `after[i] - before[i]` with its percentile-bootstrap 95 %
/// interval (the pairs are resampled together, so what the two share, such as the seed's noise,
/// cancels). `None` when the slices are empty or of different lengths.
#[must_use]
pub fn paired_difference(
    before: &[f64],
    after: &[f64],
    resamples: usize,
    rng: &mut ChaCha8Rng,
) -> Option<Estimate> {
    if before.len() != after.len() {
        return None;
    }
    let diffs: Vec<f64> = before.iter().zip(after).map(|(b, a)| a - b).collect();
    bootstrap(&diffs, Statistic::Mean, resamples, rng)
}

/// A bootstrap generator for one `(setting, metric, statistic)` cell of a table: the stream
/// depends on nothing else, so adding a metric or a setting leaves the others' intervals as
/// they were.
#[must_use]
pub fn stream(setting: u64, metric: u64, statistic: u64) -> ChaCha8Rng {
    // splitmix64 steps: nearby cells get unrelated seeds.
    let mut x = 0x6d61_676e_6176_u64; // "magnav"
    for part in [setting, metric, statistic] {
        x = x.wrapping_add(part).wrapping_add(0x9e37_79b9_7f4a_7c15);
        x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        x ^= x >> 31;
    }
    ChaCha8Rng::seed_from_u64(x)
}
