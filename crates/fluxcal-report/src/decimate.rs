//! Thinning long series for drawing, and axis ranges that are never empty.

use std::ops::Range;

/// At most this many points of one series are drawn. A survey can hold millions of samples; an SVG
/// with all of them is unusable and a 1000 px wide plot cannot show more anyway.
pub const MAX_DRAWN_POINTS: usize = 5000;

/// Indices of the finite values of `values` worth drawing, in sample order.
///
/// Up to `max_points` finite values are all kept. Beyond that the index range is cut into
/// `max_points / 2` buckets and each keeps its smallest and largest value, so a single spike
/// survives decimation (an every-n-th pick would drop it).
pub(crate) fn min_max_indices(values: &[f64], max_points: usize) -> Vec<usize> {
    let finite = || (0..values.len()).filter(|&i| values[i].is_finite());
    if finite().count() <= max_points {
        return finite().collect();
    }
    let buckets = (max_points / 2).max(1);
    let n = values.len();
    let mut kept = Vec::with_capacity(2 * buckets);
    for b in 0..buckets {
        let (start, end) = (b * n / buckets, (b + 1) * n / buckets);
        let mut lowest: Option<usize> = None;
        let mut highest: Option<usize> = None;
        for i in (start..end).filter(|&i| values[i].is_finite()) {
            if lowest.is_none_or(|l| values[i] < values[l]) {
                lowest = Some(i);
            }
            if highest.is_none_or(|h| values[i] > values[h]) {
                highest = Some(i);
            }
        }
        match (lowest, highest) {
            (Some(l), Some(h)) if l == h => kept.push(l),
            (Some(l), Some(h)) => kept.extend([l.min(h), l.max(h)]),
            _ => {}
        }
    }
    kept
}

/// Indices for a scatter plot of `values`, in sample order: half of `max_points` spread evenly over
/// the samples (so the bulk of the distribution shows) and half by [`min_max_indices`] (so the
/// extremes do). Extremes alone would draw only the envelope of the cloud.
pub(crate) fn scatter_indices(values: &[f64], max_points: usize) -> Vec<usize> {
    let finite: Vec<usize> = (0..values.len())
        .filter(|&i| values[i].is_finite())
        .collect();
    if finite.len() <= max_points {
        return finite;
    }
    let half = (max_points / 2).max(1);
    let stride = finite.len().div_ceil(half);
    let mut kept: Vec<usize> = finite.iter().copied().step_by(stride).collect();
    kept.extend(min_max_indices(
        values,
        max_points - kept.len().min(max_points),
    ));
    kept.sort_unstable();
    kept.dedup();
    kept
}

/// Smallest and largest finite value, or `None` when there is none.
pub(crate) fn finite_min_max(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// An axis range covering the finite `values` with 5 % padding. Without finite values it is
/// −1..1; for a constant series it is widened around the value, because plotters cannot place
/// ticks on an empty range.
pub(crate) fn padded_range(values: impl IntoIterator<Item = f64>) -> Range<f64> {
    let Some((lo, hi)) = finite_min_max(values) else {
        return -1.0..1.0;
    };
    let span = hi - lo;
    let magnitude = lo.abs().max(hi.abs());
    if span <= 1e-9 * magnitude {
        let half = (0.01 * magnitude).max(1.0);
        let centre = 0.5 * (lo + hi);
        return (centre - half)..(centre + half);
    }
    (lo - 0.05 * span)..(hi + 0.05 * span)
}

/// RMS and largest absolute value of the finite `values`, or `None` when there is none.
pub(crate) fn rms_and_max_abs(values: &[f64]) -> Option<(f64, f64)> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return None;
    }
    let mean_square = finite.iter().map(|v| v * v).sum::<f64>() / finite.len() as f64;
    let max_abs = finite.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    Some((mean_square.sqrt(), max_abs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_series_keeps_every_finite_value() {
        let v = [1.0, f64::NAN, 3.0, f64::INFINITY, 5.0];
        assert_eq!(min_max_indices(&v, 10), vec![0, 2, 4]);
    }

    #[test]
    fn long_series_is_bounded_and_keeps_the_spike() {
        let mut v: Vec<f64> = (0..1_000_000).map(|i| (i as f64 * 0.01).sin()).collect();
        v[654_321] = 1e6;
        v[123_456] = -1e6;
        v[777] = f64::NAN;
        let kept = min_max_indices(&v, MAX_DRAWN_POINTS);
        assert!(kept.len() <= MAX_DRAWN_POINTS);
        assert!(kept.contains(&654_321) && kept.contains(&123_456));
        assert!(kept.windows(2).all(|w| w[0] < w[1]), "sample order");
        assert!(!kept.contains(&777));
    }

    #[test]
    fn scatter_keeps_the_bulk_and_the_extremes() {
        let mut v: Vec<f64> = (0..200_000).map(|i| ((i * 7919) % 1000) as f64).collect();
        v[4242] = 1e9;
        let kept = scatter_indices(&v, 1000);
        assert!(kept.len() <= 1000 && kept.len() > 500);
        assert!(kept.contains(&4242));
        let middling = kept
            .iter()
            .filter(|&&i| (100.0..900.0).contains(&v[i]))
            .count();
        assert!(middling > 300, "only {middling} points from the bulk");
    }

    #[test]
    fn all_nan_series_keeps_nothing() {
        assert!(min_max_indices(&[f64::NAN; 20_000], 100).is_empty());
        assert!(min_max_indices(&[], 100).is_empty());
    }

    #[test]
    fn ranges_are_never_empty() {
        for r in [
            padded_range([]),
            padded_range([f64::NAN]),
            padded_range([0.0, 0.0]),
            padded_range([50_000.0; 3]),
            padded_range([-3.0, 7.0]),
        ] {
            assert!(r.end - r.start > 0.0, "{r:?}");
        }
        let r = padded_range([50_000.0; 3]);
        assert!(r.start < 50_000.0 && r.end > 50_000.0);
    }

    #[test]
    fn rms_skips_nan() {
        let (rms, max) = rms_and_max_abs(&[3.0, f64::NAN, -4.0]).unwrap();
        assert!((rms - 12.5_f64.sqrt()).abs() < 1e-12);
        assert!((max - 4.0).abs() < 1e-12);
        assert!(rms_and_max_abs(&[f64::NAN]).is_none());
    }
}
