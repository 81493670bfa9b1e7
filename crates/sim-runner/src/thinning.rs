//! Thinning long series for the figures, invisibly at the figure's resolution.
//!
//! A run's figures draw every tick: 64 coils over 2000 ticks on fig8, but 1024 coils over 30000
//! ticks on the 300 s swarm, where `currents.svg` grew to a quarter of a gigabyte that no viewer
//! opens. A line drawn a few hundred pixels wide cannot show more than its pixels, so:
//!
//! * a time series keeps, per pixel column, its first, lowest, highest and last point, in time
//!   order ([`envelope`]): the drawn line covers the same values in every column and joins the
//!   columns as before;
//! * a path keeps a point only once it is `min_step` from the last one kept ([`thin_path`]):
//!   every point dropped lies within `min_step` of one kept, and the drawn polyline within
//!   `min_step` of the true one (half a pixel is invisible).
//!
//! The CSV files keep every tick; only the figures are thinned.

/// The points of `points` (in ascending `t`) that draw the same line over `[t0, t1]` split into
/// `columns` pixel columns: per column the first, lowest, highest and last point, in their
/// order. Points outside the span fall into the first or last column; a series without
/// `columns` or with an empty span is returned whole.
pub fn envelope(
    points: impl IntoIterator<Item = (f64, f64)>,
    (t0, t1): (f64, f64),
    columns: usize,
) -> Vec<(f64, f64)> {
    let points: Vec<(f64, f64)> = points.into_iter().collect();
    let span = t1 - t0;
    if columns == 0 || span.is_nan() || span <= 0.0 {
        return points;
    }
    let column_of = |t: f64| -> usize {
        // Saturating float-to-int casts: NaN and anything left of t0 to 0.
        ((((t - t0) / span) * columns as f64) as usize).min(columns - 1)
    };
    let mut out = Vec::with_capacity(points.len().min(4 * columns));
    let mut start = 0;
    while start < points.len() {
        let column = column_of(points[start].0);
        let mut end = start + 1;
        while end < points.len() && column_of(points[end].0) == column {
            end += 1;
        }
        let run = &points[start..end];
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in run.iter().enumerate() {
            if p.1 < run[lo].1 {
                lo = i;
            }
            if p.1 > run[hi].1 {
                hi = i;
            }
        }
        let mut keep = [0, lo.min(hi), lo.max(hi), run.len() - 1];
        keep.sort_unstable();
        let mut last = None;
        for i in keep {
            if last != Some(i) {
                out.push(run[i]);
                last = Some(i);
            }
        }
        start = end;
    }
    out
}

/// The points of the path `points` that draw it to within `min_step` (same units): the first,
/// every point at least `min_step` from the last one kept, and the last.
pub fn thin_path(points: impl IntoIterator<Item = (f64, f64)>, min_step: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut dropped = None;
    for p in points {
        match out.last() {
            Some(&(x, y)) if (p.0 - x).hypot(p.1 - y) < min_step => dropped = Some(p),
            _ => {
                out.push(p);
                dropped = None;
            }
        }
    }
    out.extend(dropped);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A time series: ascending times with random gaps, random values.
    fn series() -> impl Strategy<Value = Vec<(f64, f64)>> {
        prop::collection::vec((0.0..1.0f64, -5.0..5.0f64), 0..400).prop_map(|v| {
            let mut t = 0.0;
            v.into_iter()
                .map(|(dt, y)| {
                    t += dt;
                    (t, y)
                })
                .collect()
        })
    }

    /// Whether `sub` is a subsequence of `all`.
    fn is_subsequence(sub: &[(f64, f64)], all: &[(f64, f64)]) -> bool {
        let mut it = all.iter();
        sub.iter().all(|s| it.any(|a| a == s))
    }

    proptest! {
        /// Every pixel column keeps its extremes, the series its ends, and at most four points
        /// a column survive, in their order.
        #[test]
        fn the_envelope_keeps_every_columns_extremes(
            points in series(),
            columns in 1usize..50,
        ) {
            let t1 = points.last().map_or(1.0, |p| p.0);
            let kept = envelope(points.clone(), (0.0, t1), columns);
            prop_assert!(is_subsequence(&kept, &points));
            prop_assert!(kept.len() <= 4 * columns);
            prop_assert_eq!(kept.first(), points.first());
            prop_assert_eq!(kept.last(), points.last());
            let column = |t: f64| (((t / t1) * columns as f64) as usize).min(columns - 1);
            for c in 0..columns {
                let range = |v: &[(f64, f64)]| {
                    v.iter()
                        .filter(|p| column(p.0) == c)
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                            (lo.min(p.1), hi.max(p.1))
                        })
                };
                prop_assert_eq!(range(&kept), range(&points), "column {}", c);
            }
        }

        /// Every point of the path lies within the step of a kept one, the ends are kept, and
        /// the kept points but the last are a step apart.
        #[test]
        fn a_thinned_path_stays_within_its_step(
            steps in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 0..300),
            min_step in 0.01..2.0f64,
        ) {
            let mut p = (0.0, 0.0);
            let path: Vec<(f64, f64)> = steps
                .into_iter()
                .map(|(dx, dy)| {
                    p = (p.0 + dx, p.1 + dy);
                    p
                })
                .collect();
            let kept = thin_path(path.clone(), min_step);
            prop_assert!(is_subsequence(&kept, &path));
            prop_assert_eq!(kept.first(), path.first());
            prop_assert_eq!(kept.last(), path.last());
            let dist = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
            for q in &path {
                let nearest = kept.iter().map(|k| dist(*k, *q)).fold(f64::INFINITY, f64::min);
                prop_assert!(nearest < min_step, "{q:?} is {nearest} from the kept points");
            }
            if kept.len() > 2 {
                for w in kept[..kept.len() - 1].windows(2) {
                    prop_assert!(dist(w[0], w[1]) >= min_step);
                }
            }
        }
    }

    #[test]
    fn a_long_series_shrinks_to_its_pixels() {
        let points: Vec<(f64, f64)> = (0..30_000)
            .map(|k| (f64::from(k) * 0.01, (f64::from(k) * 0.1).sin()))
            .collect();
        let kept = envelope(points, (0.0, 300.0), 900);
        assert!(kept.len() <= 3600, "{}", kept.len());
        assert!(kept.len() >= 1800, "{}", kept.len());
    }
}
