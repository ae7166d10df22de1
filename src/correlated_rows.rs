//! σ that the rows support: a fit's standard errors assume independent rows, but rows whose
//! reference is interpolated from a slower magnetometer (25 Hz rows from a 0.5 Hz reference share
//! its noise over 50 rows), or whose known field (`--field`) drifts, have residuals correlated
//! from row to row, and the σ of independent rows is then an order of magnitude too small.
//!
//! The residuals' autocorrelation, in row order, is measured at lags 1, 2, 4, … until it is
//! indistinguishable from zero (within twice Bartlett's standard error,
//! `√((1 + 2 Σ_{j<k} ρ_j²) / n)`); that lag `K` is the length over which rows share their errors.
//! The fit is then refitted with blocks of `4K` consecutive rows as clusters, so the
//! solver's cluster-robust covariance (a sandwich over the blocks) gives σ from the blocks'
//! scatter: the effective number of independent rows is the number of blocks. When the
//! correlation reaches further than [`MIN_BLOCKS`] blocks allow, σ is taken over that many blocks
//! and a doubt is said: it may still be too small.

use fluxcal_prep::{plural, significant};
use fluxcal_solve::{CheckedFitOptions, Fit, Reference, Samples, SolveError, fit_checked};

/// A lag-1 autocorrelation above this many times 1/√n is correlation, not chance (white
/// residuals give ±1/√n; 4 of them happen by chance once in 30 000 fits).
pub const SIGNIFICANT_LAG1: f64 = 4.0;

/// Fewer blocks than this give a σ that scatters by more than ±25 % and is biased low.
pub const MIN_BLOCKS: usize = 10;

/// A block is this many times the lag from which the rows look independent: rows of adjacent
/// blocks still share errors near their boundary, a small part of a long block.
pub const BLOCK_LAGS: usize = 4;

/// Fewer rows are a few independent attitudes (one per plateau), not a stream of rows.
pub const MIN_ROWS: usize = 100;

/// A residual σ below this fraction of the field is rounding (noise-free data), whose
/// "correlation" is that of the arithmetic, not of the rows' errors.
pub const ROUNDING_FRACTION: f64 = 1e-9;

/// How the rows' errors are correlated, and what σ was taken from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowCorrelation {
    /// The residuals' lag-1 autocorrelation.
    pub lag1: f64,
    /// The lag (a power of two) from which the autocorrelation is indistinguishable from zero.
    pub correlated_over_rows: usize,
    /// Rows per block ([`BLOCK_LAGS`] × `correlated_over_rows`).
    pub block_rows: usize,
    /// Blocks: the effective number of independent rows.
    pub blocks: usize,
    /// Rows fitted.
    pub rows: usize,
    /// The autocorrelation was still above chance at the longest lag that leaves
    /// [`MIN_BLOCKS`] blocks: σ is taken over those, and may still be too small.
    pub reaches_further: bool,
}

impl RowCorrelation {
    /// For [`RowCorrelation::reaches_further`]: what may be wrong, in words.
    pub fn doubt(&self) -> Option<String> {
        self.reaches_further.then(|| {
            format!(
                "the residuals stay correlated beyond {} of the {} rows, so σ (from {}) may \
                 still be too small: does the reference (or --field) follow the field?",
                self.correlated_over_rows,
                self.rows,
                plural(self.blocks, "block")
            )
        })
    }
}

impl std::fmt::Display for RowCorrelation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the residuals are correlated from row to row (lag-1 autocorrelation {}, over about {}): \
             σ from {} of {} consecutive rows",
            significant(self.lag1, 2),
            plural(self.correlated_over_rows, "row"),
            plural(self.blocks, "block"),
            self.block_rows
        )
    }
}

/// Why a fit could not be given an honest σ.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CorrelatedRowsError {
    /// The refit with blocks failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// `|L Bm − b| − B0` of each row, in row order.
pub fn residuals(fit: &Fit, samples: &Samples) -> Vec<f64> {
    let correct = fit.model.corrector();
    samples
        .vector_nt
        .iter()
        .enumerate()
        .map(|(i, bm)| {
            let bt = correct(bm);
            let reference = match samples.reference {
                Reference::PerSample(r) => r[i],
                Reference::Constant(c) => c,
            };
            (bt[0] * bt[0] + bt[1] * bt[1] + bt[2] * bt[2]).sqrt() - reference
        })
        .collect()
}

/// The residuals' autocorrelation at `lag` (mean removed).
fn autocorrelation(r: &[f64], mean: f64, variance_sum: f64, lag: usize) -> f64 {
    let sum: f64 = r
        .iter()
        .zip(&r[lag..])
        .map(|(a, b)| (a - mean) * (b - mean))
        .sum();
    sum / variance_sum
}

/// `None` when the residuals are independent from row to row (lag-1 autocorrelation within
/// chance), else the blocks σ is to be taken over (at least [`MIN_BLOCKS`] of them).
pub fn row_correlation(r: &[f64]) -> Option<RowCorrelation> {
    let n = r.len();
    if n < 2 * MIN_BLOCKS {
        return None;
    }
    let mean = r.iter().sum::<f64>() / n as f64;
    let variance_sum: f64 = r.iter().map(|x| (x - mean).powi(2)).sum();
    if !(variance_sum > 0.0 && variance_sum.is_finite()) {
        return None;
    }
    let chance = 1.0 / (n as f64).sqrt();
    let lag1 = autocorrelation(r, mean, variance_sum, 1);
    if lag1 <= SIGNIFICANT_LAG1 * chance {
        return None;
    }
    // Bartlett's variance of an autocorrelation estimate at lag k, (1 + 2 Σ_{j<k} ρ_j²) / n: the
    // sum is bounded from above by the last lag's ρ² over each gap of the power-of-two grid.
    let mut squares = lag1 * lag1;
    let (mut previous, mut previous_rho) = (1, lag1);
    let mut lag = 2;
    while lag * BLOCK_LAGS * MIN_BLOCKS <= n {
        squares += (lag - previous - 1) as f64 * previous_rho * previous_rho;
        let rho = autocorrelation(r, mean, variance_sum, lag);
        let band = 2.0 * ((1.0 + 2.0 * squares) / n as f64).sqrt();
        if rho <= band {
            return Some(blocks_of(lag1, lag, n, false));
        }
        squares += rho * rho;
        (previous, previous_rho) = (lag, rho);
        lag *= 2;
    }
    // The longest blocks that leave MIN_BLOCKS of them.
    Some(blocks_of(lag1, (lag / 2).max(1), n, true))
}

fn blocks_of(lag1: f64, lag: usize, n: usize, reaches_further: bool) -> RowCorrelation {
    let block_rows = if reaches_further {
        n / MIN_BLOCKS
    } else {
        BLOCK_LAGS * lag
    };
    RowCorrelation {
        lag1,
        correlated_over_rows: lag,
        block_rows,
        blocks: n.div_ceil(block_rows),
        rows: n,
        reaches_further,
    }
}

/// `fit` (of `samples` with `options`) with σ the rows support: unchanged when its residuals are
/// independent row to row, else refitted with blocks of correlated rows as clusters (see the
/// module doc). Samples that already carry clusters are left as they are.
pub fn with_honest_sigma(
    fit: Fit,
    samples: &Samples,
    options: &CheckedFitOptions,
) -> Result<(Fit, Option<RowCorrelation>), CorrelatedRowsError> {
    let field_nt = match samples.reference {
        Reference::Constant(c) => c,
        Reference::PerSample(r) => fluxcal_model::median(&mut r.to_vec()),
    };
    if samples.cluster.is_some()
        || samples.vector_nt.len() < MIN_ROWS
        || fit.sigma_nt.is_nan()
        || fit.sigma_nt <= ROUNDING_FRACTION * field_nt.abs()
    {
        return Ok((fit, None));
    }
    let Some(correlation) = row_correlation(&residuals(&fit, samples)) else {
        return Ok((fit, None));
    };
    let blocks: Vec<u32> = (0..samples.vector_nt.len())
        .map(|i| u32::try_from(i / correlation.block_rows).unwrap_or(u32::MAX))
        .collect();
    let blocked = Samples {
        vector_nt: samples.vector_nt,
        reference: samples.reference,
        cluster: Some(&blocks),
        temperature_c: samples.temperature_c,
    };
    Ok((fit_checked(&blocked, options)?, Some(correlation)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible uniform in (−0.5, 0.5).
    fn noise(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn white_residuals_are_left_alone_and_interpolated_ones_are_blocked() {
        let mut s = 7;
        let white: Vec<f64> = (0..5000).map(|_| noise(&mut s)).collect();
        assert_eq!(row_correlation(&white), None);
        // A reference sampled every 50 rows and interpolated linearly.
        let knots: Vec<f64> = (0..=100).map(|_| noise(&mut s)).collect();
        let interpolated: Vec<f64> = (0..5000)
            .map(|i| {
                let (k, u) = (i / 50, (i % 50) as f64 / 50.0);
                (1.0 - u) * knots[k] + u * knots[k + 1]
            })
            .collect();
        let c = row_correlation(&interpolated).unwrap();
        assert!((64..=128).contains(&c.correlated_over_rows), "{c:?}");
        assert!(!c.reaches_further);
        // A drift over the whole record: the longest blocks that leave ten, and a doubt.
        let drift: Vec<f64> = (0..5000).map(|i| f64::from(i) * 1e-3).collect();
        let c = row_correlation(&drift).unwrap();
        assert_eq!((c.blocks, c.block_rows), (10, 500));
        assert!(c.doubt().is_some());
    }
}
