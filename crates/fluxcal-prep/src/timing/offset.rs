//! Estimate of the clock offset from the time variations of the field.
//!
//! Scalar calibration cannot see the offset by itself: the turntable changes the attitude, not the
//! magnitude. What both instruments share is the ambient field's own variation (drift, lab
//! disturbances). After a first fit, the calibrated modulus `|Bt|(t)` of one probe follows the
//! reference's `F(t)` up to noise and a constant; the offset is the shift that matches them best.
//!
//! For a candidate offset τ, reference epoch `j` (stamped `t_j`) is compared with the modulus at
//! vector time `t_j − τ`:
//!
//! ```text
//! r_j(τ) = F_j − M̄(t_j − τ),      S(τ) = Σ_j (r_j(τ) − mean_j r(τ))²
//! ```
//!
//! where `M̄` is the modulus smoothed by a triangular kernel (a centred box-car of one median
//! reference period, applied twice): it removes the fluxgate noise the reference cannot resolve
//! anyway, and its noise has a smooth derivative, so `S(τ)` is smooth in τ. (Raw 25 Hz samples make
//! `S` jagged on the scale of one vector sample; with a single box-car and without the noise
//! correction below, the quoted σ came out 1.6× too small in simulation, with both 1.06×.)
//! The epochs used are the same for every τ so that `S` values compare.
//!
//! τ̂ minimises `S` on a grid (step: one vector sample period) refined by golden-section search.
//! The standard error is the half-width of the profile interval `S(τ) ≤ S(τ̂) + s²`,
//! `s² = S(τ̂)/(n − 2)` (Δχ² = 1 with the noise variance estimated from the residuals), widened by
//! `√(G/(G − G_noise))`: `G` is the mean squared slope of `M̄` at the epochs and `G_noise` the part
//! the smoothed fluxgate noise alone would give (from the noise level of the raw modulus). That part
//! curves `S` without pinning τ. When it is not clearly below the field's own part, the field varies
//! too slowly for this session's noise and the estimate is refused ([`ClockOffsetError::NoiseDominated`]).
//!
//! Measured on simulated 16 min lab sessions (25 Hz, 0.2 nT fluxgate; 0.5 Hz, 0.3 nT reference;
//! a ±3 nT sine of 60 s period on the magnitude; `fluxcal-sim`): σ ≈ 0.059–0.069 s, and
//! rms((τ̂ − τ)/σ) = 0.97 over 12 seeds. With a 900 s sine alone the estimate is refused.

use super::{TimeAlignError, check_increasing_times, check_reference};
use crate::numbers::median_step;
use crate::session::ReferenceStream;

/// Fewest reference epochs an estimate is made from.
const MIN_EPOCHS: usize = 10;
/// The reference must vary at least this many times the residual rms to determine an offset.
const MIN_VARIATION_OVER_RESIDUAL: f64 = 2.0;
/// The field's rate of change must exceed the smoothed noise's (in mean square) this many times.
const MIN_SIGNAL_OVER_NOISE_SLOPE: f64 = 1.0;
/// Largest number of grid points of the coarse search.
const MAX_GRID_POINTS: usize = 20_000;

/// The clock offset that best matches the calibrated modulus with the reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockOffsetEstimate {
    /// The offset, s, with the convention of `TimingSpec::clock_offset_s`: a reference sample
    /// stamped `t_ref` was taken at vector time `t_ref − offset_s`.
    pub offset_s: f64,
    /// Its standard error, s (half-width of the Δχ² = 1 profile interval).
    pub std_error_s: f64,
    /// Reference epochs compared.
    pub epochs_used: usize,
    /// RMS of the residuals `F − M̄` after removing their mean, at the optimum, nT.
    pub rms_residual_nt: f64,
    /// Standard deviation of the reference over the epochs used, nT: the signal that sets the offset.
    pub reference_std_nt: f64,
    /// Half-width of the triangular kernel applied to the modulus (a box-car of this width applied
    /// twice), s: the median reference period.
    pub smoothing_window_s: f64,
    /// RMS rate of change of the smoothed modulus at the optimum attributed to the field, nT/s.
    pub field_slope_nt_per_s: f64,
    /// RMS rate of change of the smoothed modulus expected from the fluxgate noise alone, nT/s.
    pub noise_slope_nt_per_s: f64,
}

/// Why no clock offset was estimated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ClockOffsetError {
    /// The inputs are malformed.
    #[error(transparent)]
    Input(#[from] TimeAlignError),
    /// The search interval is empty or not finite.
    #[error(
        "the search interval ({} s, {} s) is empty; set timing.clock_offset_search_s \
         to a positive number of seconds",
        crate::significant(*min_s, 6), crate::significant(*max_s, 6)
    )]
    InvalidSearch {
        /// Lower end, s.
        min_s: f64,
        /// Upper end, s.
        max_s: f64,
    },
    /// Too few reference epochs lie inside the vector stream for every offset of the search.
    #[error(
        "only {found} reference epochs overlap the vector stream for every offset searched \
         (need {needed}); narrow timing.clock_offset_search_s or record longer"
    )]
    TooFewEpochs {
        /// Epochs usable.
        found: usize,
        /// Epochs needed.
        needed: usize,
    },
    /// The field does not vary enough over the session to determine the offset.
    #[error(
        "the reference varies by only {reference_std_nt:.3} nT (std) against a residual of \
         {rms_residual_nt:.3} nT: the field is too quiet to determine the clock offset; give \
         `clock_offset_s` instead"
    )]
    FieldTooQuiet {
        /// Standard deviation of the reference, nT.
        reference_std_nt: f64,
        /// RMS residual at the best offset, nT.
        rms_residual_nt: f64,
    },
    /// The best match is at an end of the search interval.
    #[error(
        "the best clock offset, {} s, is at an end of the search interval; widen it with \
         timing.clock_offset_search_s",
        crate::significant(*offset_s, 6)
    )]
    AtSearchBoundary {
        /// The best offset on the grid, s.
        offset_s: f64,
    },
    /// The field changes so slowly that the fluxgate noise sets the match, not the field.
    #[error(
        "the field changes by {field_slope_nt_per_s:.4} nT/s (rms) near the best offset {} s, \
         not clearly more than the fluxgate noise's {noise_slope_nt_per_s:.4} nT/s after smoothing: \
         the clock offset is not determined; give `clock_offset_s`",
        crate::significant(*offset_s, 6)
    )]
    NoiseDominated {
        /// The best offset, s.
        offset_s: f64,
        /// RMS rate of change attributed to the field, nT/s.
        field_slope_nt_per_s: f64,
        /// RMS rate of change expected from the noise, nT/s.
        noise_slope_nt_per_s: f64,
    },
    /// The uncertainty interval is not closed inside the search interval.
    #[error(
        "the clock offset near {} s is not determined within the search interval (its \
         one-sigma interval reaches an end); the field varies too slowly, give `clock_offset_s`",
        crate::significant(*offset_s, 6)
    )]
    Undetermined {
        /// The best offset, s.
        offset_s: f64,
    },
}

/// Estimates the clock offset between the vector logger and the reference from the time
/// variations of `modulus_nt`, the calibrated total field of one probe at `vector_time_s`.
///
/// `search_s = (min_s, max_s)` bounds the offsets tried, s. Refuses (with the reason) when fewer
/// than 10 reference epochs overlap, when the reference varies less than twice the residual rms,
/// when the best offset is at an end of the interval, or when its one-sigma interval is not closed
/// inside it. See the module doc for the method.
pub fn estimate_clock_offset(
    vector_time_s: &[f64],
    modulus_nt: &[f64],
    reference: &ReferenceStream,
    search_s: (f64, f64),
) -> Result<ClockOffsetEstimate, ClockOffsetError> {
    let (min_s, max_s) = search_s;
    if !(min_s.is_finite() && max_s.is_finite() && min_s < max_s) {
        return Err(ClockOffsetError::InvalidSearch { min_s, max_s });
    }
    check_inputs(vector_time_s, modulus_nt, reference)?;
    if vector_time_s.len() < 2 || reference.time_s.len() < 2 {
        return Err(ClockOffsetError::TooFewEpochs {
            found: 0,
            needed: MIN_EPOCHS,
        });
    }

    let vector_dt_s = median_step(vector_time_s);
    let window_s = median_step(&reference.time_s).max(vector_dt_s);
    // Triangular kernel (box-car applied twice): its smoothed noise has a smooth derivative, so
    // S(τ) is smooth on the scale of one vector sample.
    let smoothed = boxcar(
        vector_time_s,
        &boxcar(vector_time_s, modulus_nt, window_s),
        window_s,
    );
    let epochs = usable_epochs(vector_time_s, reference, search_s, window_s, vector_dt_s);
    if epochs.len() < MIN_EPOCHS {
        return Err(ClockOffsetError::TooFewEpochs {
            found: epochs.len(),
            needed: MIN_EPOCHS,
        });
    }
    let misfit = Misfit {
        vector_time_s,
        smoothed: &smoothed,
        reference,
        epochs: &epochs,
    };

    // Coarse grid, one vector sample period apart (coarser if that would be too many points).
    let step_s = vector_dt_s.max((max_s - min_s) / MAX_GRID_POINTS as f64);
    let n_grid = ((max_s - min_s) / step_s).ceil() as usize + 1;
    let grid_tau = |i: usize| (min_s + i as f64 * step_s).min(max_s);
    let (best_i, _) = (0..n_grid)
        .map(|i| (i, misfit.sum_of_squares(grid_tau(i))))
        .fold(
            (0, f64::INFINITY),
            |best, (i, s)| if s < best.1 { (i, s) } else { best },
        );
    if best_i == 0 || best_i == n_grid - 1 {
        return Err(ClockOffsetError::AtSearchBoundary {
            offset_s: grid_tau(best_i),
        });
    }
    let offset_s = golden_minimum(
        |t| misfit.sum_of_squares(t),
        grid_tau(best_i - 1),
        grid_tau(best_i + 1),
    );
    let s_min = misfit.sum_of_squares(offset_s);

    let n = epochs.len();
    let residual_variance = s_min / (n - 2) as f64;
    let rms_residual_nt = residual_variance.sqrt();
    let reference_std_nt = misfit.reference_std_nt();
    if !exceeds(
        reference_std_nt,
        MIN_VARIATION_OVER_RESIDUAL * rms_residual_nt,
    ) {
        return Err(ClockOffsetError::FieldTooQuiet {
            reference_std_nt,
            rms_residual_nt,
        });
    }

    // Part of the curvature of S comes from the derivative of the smoothed fluxgate noise, not
    // from the field: it would shrink σ without pinning τ. Estimate both parts and keep the field's.
    let slope_sq = misfit.mean_squared_slope(offset_s, vector_dt_s);
    let noise_slope_sq = smoothed_noise_slope_variance(modulus_nt, window_s, vector_dt_s);
    let signal_slope_sq = slope_sq - noise_slope_sq;
    if !exceeds(
        signal_slope_sq,
        MIN_SIGNAL_OVER_NOISE_SLOPE * noise_slope_sq,
    ) {
        return Err(ClockOffsetError::NoiseDominated {
            offset_s,
            field_slope_nt_per_s: signal_slope_sq.max(0.0).sqrt(),
            noise_slope_nt_per_s: noise_slope_sq.sqrt(),
        });
    }
    let noise_inflation = (slope_sq / signal_slope_sq).sqrt();

    // Profile interval: where S rises by one residual variance on each side.
    let target = s_min + residual_variance;
    let crossing = |direction: f64, limit: f64| -> Option<f64> {
        let mut inner = offset_s;
        loop {
            let stepped = inner + direction * step_s;
            let (outer, reached) = if direction > 0.0 {
                (stepped.min(limit), stepped >= limit)
            } else {
                (stepped.max(limit), stepped <= limit)
            };
            if misfit.sum_of_squares(outer) > target {
                return Some(bisect_crossing(
                    |t| misfit.sum_of_squares(t) - target,
                    inner,
                    outer,
                ));
            }
            if reached {
                return None;
            }
            inner = outer;
        }
    };
    let (Some(upper), Some(lower)) = (crossing(1.0, max_s), crossing(-1.0, min_s)) else {
        return Err(ClockOffsetError::Undetermined { offset_s });
    };

    Ok(ClockOffsetEstimate {
        offset_s,
        std_error_s: 0.5 * (upper - lower) * noise_inflation,
        epochs_used: n,
        rms_residual_nt,
        reference_std_nt,
        smoothing_window_s: window_s,
        field_slope_nt_per_s: signal_slope_sq.sqrt(),
        noise_slope_nt_per_s: noise_slope_sq.sqrt(),
    })
}

/// The misfit `S(τ)` over a fixed set of reference epochs.
struct Misfit<'a> {
    vector_time_s: &'a [f64],
    smoothed: &'a [f64],
    reference: &'a ReferenceStream,
    epochs: &'a [usize],
}

impl Misfit<'_> {
    fn sum_of_squares(&self, offset_s: f64) -> f64 {
        let residual = |j: usize| {
            let t = self.reference.time_s[j] - offset_s;
            self.reference.field_nt[j] - interpolate_series(self.vector_time_s, self.smoothed, t)
        };
        // Two passes: the mean first, so the squares are of small numbers.
        let mean = self.epochs.iter().map(|&j| residual(j)).sum::<f64>() / self.epochs.len() as f64;
        self.epochs
            .iter()
            .map(|&j| (residual(j) - mean).powi(2))
            .sum()
    }

    /// Mean of (dM̄/dt)² at the epochs' comparison times, by central differences of step `h_s`.
    fn mean_squared_slope(&self, offset_s: f64, h_s: f64) -> f64 {
        let at = |t: f64| interpolate_series(self.vector_time_s, self.smoothed, t);
        let sum: f64 = self
            .epochs
            .iter()
            .map(|&j| {
                let t = self.reference.time_s[j] - offset_s;
                ((at(t + h_s) - at(t - h_s)) / (2.0 * h_s)).powi(2)
            })
            .sum();
        sum / self.epochs.len() as f64
    }

    fn reference_std_nt(&self) -> f64 {
        let n = self.epochs.len() as f64;
        let field = |j: usize| self.reference.field_nt[j];
        let mean = self.epochs.iter().map(|&j| field(j)).sum::<f64>() / n;
        let ss: f64 = self.epochs.iter().map(|&j| (field(j) - mean).powi(2)).sum();
        (ss / (n - 1.0)).sqrt()
    }
}

/// Reference epochs whose comparison interval `[t_j − max − w, t_j − min + w]` lies inside
/// the vector stream and crosses no vector gap (longer than five sample periods or one window).
fn usable_epochs(
    vector_time_s: &[f64],
    reference: &ReferenceStream,
    (min_s, max_s): (f64, f64),
    window_s: f64,
    vector_dt_s: f64,
) -> Vec<usize> {
    let first = vector_time_s[0];
    let last = vector_time_s[vector_time_s.len() - 1];
    let gap_s = (5.0 * vector_dt_s).max(window_s);
    // Index i of every gap between samples i-1 and i.
    let gaps: Vec<usize> = (1..vector_time_s.len())
        .filter(|&i| vector_time_s[i] - vector_time_s[i - 1] > gap_s)
        .collect();
    (0..reference.time_s.len())
        .filter(|&j| {
            // The triangular kernel reaches one window either side (+ one sample for the slope).
            let lo = reference.time_s[j] - max_s - window_s - vector_dt_s;
            let hi = reference.time_s[j] - min_s + window_s + vector_dt_s;
            if lo < first || hi > last {
                return false;
            }
            let i_lo = vector_time_s.partition_point(|&t| t < lo);
            let i_hi = vector_time_s.partition_point(|&t| t <= hi);
            // Any gap whose right sample lies in (i_lo, i_hi] spans part of the interval.
            let g = gaps.partition_point(|&g| g <= i_lo);
            !(g < gaps.len() && gaps[g] <= i_hi)
        })
        .collect()
}

/// `a > b`, false when either is NaN (a NaN statistic must refuse, not pass).
fn exceeds(a: f64, b: f64) -> bool {
    a.partial_cmp(&b) == Some(std::cmp::Ordering::Greater)
}

/// Variance of the central-difference slope (step one sample) of white noise smoothed by the
/// triangular kernel, nT²/s², with the noise level estimated from first differences of the raw
/// modulus (median absolute difference, robust to the odd jump).
///
/// Two box-cars of K samples make weights that change by 1/K² per sample over 2K samples, so a
/// central difference over ±1 sample has variance σ² · 8/K³ / (2 dt)² = 2σ²/(K³ dt²).
fn smoothed_noise_slope_variance(modulus_nt: &[f64], window_s: f64, dt_s: f64) -> f64 {
    let mut differences: Vec<f64> = modulus_nt.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let mid = differences.len() / 2;
    let median = *differences.select_nth_unstable_by(mid, f64::total_cmp).1;
    // For Gaussian noise, the median |difference| is 0.6745 · √2 · σ.
    let sigma = median / (0.674_489_75 * std::f64::consts::SQRT_2);
    let k = (window_s / dt_s).max(1.0);
    2.0 * sigma * sigma / (k.powi(3) * dt_s * dt_s)
}

/// Centred box-car mean of `values` over `window_s`, at every sample (running sums, O(N)).
fn boxcar(time_s: &[f64], values: &[f64], window_s: f64) -> Vec<f64> {
    // Subtracting the overall mean keeps the running sums small (no cancellation).
    let centre = values.iter().sum::<f64>() / values.len() as f64;
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0f64);
    time_s
        .iter()
        .map(|&t| {
            while hi < time_s.len() && time_s[hi] <= t + 0.5 * window_s {
                sum += values[hi] - centre;
                hi += 1;
            }
            while time_s[lo] < t - 0.5 * window_s {
                sum -= values[lo] - centre;
                lo += 1;
            }
            centre + sum / (hi - lo) as f64
        })
        .collect()
}

/// Linear interpolation of a series at `t`, clamped at the ends (callers stay inside).
fn interpolate_series(time_s: &[f64], values: &[f64], t: f64) -> f64 {
    let n = time_s.len();
    let k = time_s.partition_point(|&x| x <= t).clamp(1, n - 1) - 1;
    let fraction = ((t - time_s[k]) / (time_s[k + 1] - time_s[k])).clamp(0.0, 1.0);
    values[k] + fraction * (values[k + 1] - values[k])
}

/// Minimum of a unimodal `f` on `[a, b]` by golden-section search (to 1e-9 of the bracket).
pub fn golden_minimum(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let tolerance = 1e-9 * (b - a).abs().max(1e-12);
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while (b - a).abs() > tolerance {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

/// The root of `g` between `inside` (g ≤ 0) and `outside` (g > 0), by bisection.
fn bisect_crossing(g: impl Fn(f64) -> f64, mut inside: f64, mut outside: f64) -> f64 {
    for _ in 0..60 {
        let mid = 0.5 * (inside + outside);
        if g(mid) > 0.0 {
            outside = mid;
        } else {
            inside = mid;
        }
    }
    0.5 * (inside + outside)
}

fn check_inputs(
    vector_time_s: &[f64],
    modulus_nt: &[f64],
    reference: &ReferenceStream,
) -> Result<(), TimeAlignError> {
    if vector_time_s.len() != modulus_nt.len() {
        return Err(TimeAlignError::LengthMismatch {
            stream: "modulus",
            times: vector_time_s.len(),
            values: modulus_nt.len(),
        });
    }
    check_increasing_times("vector", vector_time_s)?;
    if let Some(index) = modulus_nt.iter().position(|m| !m.is_finite()) {
        return Err(TimeAlignError::NonFiniteValue {
            stream: "modulus",
            index,
        });
    }
    check_reference(reference)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let x = golden_minimum(|t| (t - 0.4).powi(2), -2.0, 2.0);
        assert!((x - 0.4).abs() < 1e-8);
    }

    /// A field with a 40 s and a 13 s oscillation, sampled on both clocks, noise-free.
    fn pair(offset_s: f64, amplitude_nt: f64) -> (Vec<f64>, Vec<f64>, ReferenceStream) {
        let field = |t: f64| {
            50_000.0
                + amplitude_nt * ((t / 40.0 * std::f64::consts::TAU).sin() + 0.5 * (t / 13.0).cos())
        };
        let vector_time_s: Vec<f64> = (0..10_000).map(|i| 0.04 * i as f64).collect();
        let modulus = vector_time_s.iter().map(|&t| field(t)).collect();
        // Reference stamped t_ref, taken at vector time t_ref - offset.
        let time_s: Vec<f64> = (0..200).map(|j| 2.0 * j as f64).collect();
        let field_nt = time_s.iter().map(|&t| field(t - offset_s)).collect();
        (vector_time_s, modulus, ReferenceStream { time_s, field_nt })
    }

    #[test]
    fn recovers_an_offset_without_noise() {
        let (t, m, reference) = pair(1.37, 3.0);
        let estimate = estimate_clock_offset(&t, &m, &reference, (-5.0, 5.0)).unwrap();
        // The box-car smooths the modulus slightly; with no noise the error stays tiny.
        assert!((estimate.offset_s - 1.37).abs() < 0.02, "{estimate:?}");
        assert!(estimate.epochs_used > 150);
    }

    #[test]
    fn refuses_a_constant_field() {
        let (t, m, reference) = pair(1.0, 0.0);
        let result = estimate_clock_offset(&t, &m, &reference, (-5.0, 5.0));
        assert!(result.is_err(), "{result:?}");
    }

    #[test]
    fn refuses_bad_inputs() {
        let (t, m, reference) = pair(0.0, 3.0);
        assert!(matches!(
            estimate_clock_offset(&t, &m, &reference, (5.0, -5.0)),
            Err(ClockOffsetError::InvalidSearch { .. })
        ));
        assert!(matches!(
            estimate_clock_offset(&t, &m[1..], &reference, (-5.0, 5.0)),
            Err(ClockOffsetError::Input(
                TimeAlignError::LengthMismatch { .. }
            ))
        ));
        assert!(matches!(
            estimate_clock_offset(&t[..100], &m[..100], &reference, (-5.0, 5.0)),
            Err(ClockOffsetError::TooFewEpochs { .. })
        ));
        assert!(matches!(
            estimate_clock_offset(&[], &[], &reference, (-5.0, 5.0)),
            Err(ClockOffsetError::TooFewEpochs { .. })
        ));
        // True offset outside the searched interval.
        let (t, m, reference) = pair(4.0, 3.0);
        assert!(estimate_clock_offset(&t, &m, &reference, (-2.0, 2.0)).is_err());
    }

    #[test]
    fn boxcar_of_a_constant_is_the_constant() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let smoothed = boxcar(&t, &[49_999.5; 50], 1.0);
        assert!(smoothed.iter().all(|s| (s - 49_999.5).abs() < 1e-9));
    }
}
