//! The median of many values on every core, the same value as [`crate::data::median`].
//!
//! `select_nth` is one sequential pass over all samples that leaves the other cores idle;
//! here a histogram of the values, counted in parallel, finds the bins that hold the middle ranks
//! and only their values are selected from. Counts are integers, so the chunking does not change
//! anything; values that are not spread over the bins fall back to selecting from all of them.

use rayon::prelude::*;

use crate::data::median;

/// Bins of the histogram.
const BINS: usize = 4096;
/// Values per parallel task.
const TASK: usize = 1 << 16;
/// Below this, the sequential selection is faster.
const MIN_PARALLEL: usize = 1 << 15;

/// The median of `values` (NaN for none); `work` is scratch space.
pub(crate) fn parallel_median(values: &[f64], work: &mut Vec<f64>) -> f64 {
    let n = values.len();
    let (lo, hi) = values
        .par_chunks(TASK)
        .map(|c| {
            c.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                })
        })
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    let scale = BINS as f64 / (hi - lo);
    let finite = values.par_iter().all(|x| x.is_finite());
    if n < MIN_PARALLEL || !finite || !(scale.is_finite() && scale > 0.0) {
        work.clear();
        work.extend_from_slice(values);
        return median(work);
    }
    // Monotone in the value, so the bins are in the values' order.
    let bin = |x: f64| (((x - lo) * scale) as usize).min(BINS - 1);
    let counts = values
        .par_chunks(TASK)
        .map(|c| {
            let mut h = vec![0u32; BINS];
            for &x in c {
                if let Some(slot) = h.get_mut(bin(x)) {
                    *slot += 1;
                }
            }
            h
        })
        .reduce(
            || vec![0u32; BINS],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(&b) {
                    *x += y;
                }
                a
            },
        );
    // The bins of ranks mid − 1 (even n) and mid, and how many values lie below them.
    let mid = n / 2;
    let first_rank = if n.is_multiple_of(2) { mid - 1 } else { mid };
    let (mut below, mut first_bin, mut last_bin) = (0usize, None, BINS - 1);
    let mut seen = 0usize;
    for (b, &c) in counts.iter().enumerate() {
        let next = seen + c as usize;
        if first_bin.is_none() && first_rank < next {
            first_bin = Some(b);
            below = seen;
        }
        if mid < next {
            last_bin = b;
            break;
        }
        seen = next;
    }
    let first_bin = first_bin.unwrap_or(0);
    work.clear();
    work.par_extend(
        values
            .par_iter()
            .copied()
            .filter(|&x| (first_bin..=last_bin).contains(&bin(x))),
    );
    // The gathered values are ranks below.. of all: the same selection as `median`.
    let k = mid - below;
    if k >= work.len() {
        work.clear();
        work.extend_from_slice(values);
        return median(work);
    }
    let (lower, upper, _) = work.select_nth_unstable_by(k, f64::total_cmp);
    let upper = *upper;
    if n % 2 == 1 {
        upper
    } else {
        let lower_max = lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        0.5 * (lower_max + upper)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_value_as_the_sequential_median() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut work = Vec::new();
        for n in [
            0,
            1,
            2,
            3,
            1000,
            MIN_PARALLEL,
            MIN_PARALLEL + 1,
            100_001,
            200_000,
        ] {
            let spread: Vec<f64> = (0..n).map(|_| 5e4 + 10.0 * uniform()).collect();
            // Nearly all in one bin, and a far outlier: the bins are useless, the value is not.
            let clumped: Vec<f64> = (0..n)
                .map(|i| if i == 7 { 1e12 } else { 5e4 + 1e-9 * uniform() })
                .collect();
            let ties: Vec<f64> = (0..n).map(|i| (i % 5) as f64).collect();
            for values in [spread, clumped, ties] {
                let want = median(&mut values.clone());
                let got = parallel_median(&values, &mut work);
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "n {n}: {got} vs {want}"
                );
            }
        }
    }
}
