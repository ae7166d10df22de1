//! Numbers the calibration report shows beyond what [`calibrate_session`] returns: the fitted
//! rows' residuals and times (for a thermal calibration also the residuals of the nine-parameter
//! fit it started from), the gradient along the bar before and after calibration, and the
//! test of whether the scalar reference's noise sets every probe's residual.
//!
//! The report crate only draws; the CLI only hands these numbers over. Both stay free of
//! numerics, so everything here is tested as numerics.
//!
//! [`calibrate_session`]: crate::pipeline::calibrate_session

use fluxcal_align::{AlignError, Baselines, rotate_into};
use fluxcal_model::linalg::norm;
use fluxcal_model::median;
use fluxcal_prep::{SampleMode, Session};

use crate::pipeline::SessionCalibration;

/// Smallest correlation between two probes' residuals for them to count as "the same curve": the
/// common part then carries at least 80 % of each residual's variance.
pub const MIN_CORRELATION: f64 = 0.8;

/// How far a probe's RMS residual may sit from the reference's noise (either way) and still be
/// said to be set by it. Linear interpolation and plateau lengths make the row-level noise
/// estimate uncertain by tens of percent, so a factor 2 tells "the reference's noise" from
/// "something common but larger" (a clock offset, a field the reference does not see).
pub const MAX_NOISE_RATIO: f64 = 2.0;

/// Fewest fitted rows for a correlation worth quoting.
const MIN_ROWS: usize = 8;

/// Each probe's fitted rows corrected by the calibration written, nT: by the thermal fit at the
/// row's temperature when the thermal model was fitted, else by the nine-parameter fit.
pub fn corrected_rows_nt(result: &SessionCalibration) -> Vec<Vec<[f64; 3]>> {
    match &result.thermal {
        Some(fits) => crate::pipeline::thermal::calibrated_samples(&result.samples, fits),
        None => crate::pipeline::synchronous::calibrated_samples(&result.samples, &result.fits),
    }
}

/// The total-field error after calibration, |Bt| − B0, of every probe at its fitted rows, nT
/// (the rows of [`corrected_rows_nt`]).
pub fn after_residuals_nt(result: &SessionCalibration) -> Vec<Vec<f64>> {
    corrected_rows_nt(result)
        .iter()
        .zip(&result.samples.probes)
        .map(|(bt, p)| scalar_residuals_nt(bt, &p.reference_nt))
        .collect()
}

/// For a thermal calibration, |Bt| − B0 of every probe at its fitted rows after the
/// nine-parameter fit its thermal fit started from (the same rows, fitted without the
/// temperature terms), nT; `None` when no thermal model was fitted.
pub fn nine_parameter_residuals_nt(result: &SessionCalibration) -> Option<Vec<Vec<f64>>> {
    let fits = result.thermal.as_ref()?;
    Some(
        result
            .samples
            .probes
            .iter()
            .zip(fits)
            .map(|(p, fit)| {
                let bt: Vec<[f64; 3]> = p
                    .vector_nt
                    .iter()
                    .map(fit.start.model.corrector())
                    .collect();
                scalar_residuals_nt(&bt, &p.reference_nt)
            })
            .collect(),
    )
}

/// `|Bt| − B0` row by row, nT.
fn scalar_residuals_nt(corrected_nt: &[[f64; 3]], reference_nt: &[f64]) -> Vec<f64> {
    corrected_nt
        .iter()
        .zip(reference_nt)
        .map(|(bt, b0)| norm(bt) - b0)
        .collect()
}

/// The first vector sample's time, s: the origin of the report's time axes.
pub fn session_start_s(session: &Session) -> f64 {
    session.vector.time_s.first().copied().unwrap_or(0.0)
}

/// The time of each fitted row (a plateau's mean time in plateau mode), s from `origin_s`.
pub fn row_times_s(result: &SessionCalibration, origin_s: f64) -> Vec<f64> {
    result.samples.time_s.iter().map(|t| t - origin_s).collect()
}

/// The time of each static plateau, s from `origin_s`: the epochs of
/// [`SessionCalibration::aligner_input_nt`] and of [`bar_gradients`].
pub fn plateau_times_s(result: &SessionCalibration, origin_s: f64) -> Vec<f64> {
    result
        .samples
        .plateau_means
        .iter()
        .map(|m| m.time_s - origin_s)
        .collect()
}

/// The gradient between probes `pair[0]` and `pair[1] = pair[0] + 1` at every static plateau.
#[derive(Clone, Debug, PartialEq)]
pub struct BarGradient {
    /// The probes, in session order.
    pub pair: [usize; 2],
    /// Their distance, m.
    pub baseline_m: f64,
    /// `|B_{i+1} − B_i| / L` from the raw plateau-mean readings, each probe in its own frame, nT/m.
    pub before_nt_per_m: Vec<f64>,
    /// The same from the calibrated readings, rotated into the common frame when the session was
    /// aligned, nT/m.
    pub after_nt_per_m: Vec<f64>,
}

/// The gradient along the bar before and after calibration, per consecutive pair of probes, at
/// every static plateau (the epochs of [`plateau_times_s`]).
///
/// Empty for a single probe. Refused when the probes' positions give no baselines (two
/// consecutive probes at the same place, e.g. positions left at their default).
pub fn bar_gradients(result: &SessionCalibration) -> Result<Vec<BarGradient>, AlignError> {
    let probes = &result.samples.probes;
    if probes.len() < 2 {
        return Ok(Vec::new());
    }
    let positions: Vec<[f64; 3]> = probes.iter().map(|p| p.position_m).collect();
    let baselines = Baselines::new(&positions)?;
    let raw: Vec<Vec<[f64; 3]>> = (0..probes.len())
        .map(|i| {
            result
                .samples
                .plateau_means
                .iter()
                .map(|m| m.vector_nt.get(i).copied().unwrap_or([f64::NAN; 3]))
                .collect()
        })
        .collect();
    let corrected: Vec<Vec<[f64; 3]>> = result
        .aligner_input_nt
        .iter()
        .enumerate()
        .map(|(i, means)| match &result.alignment {
            Some(a) => {
                let mut common = vec![[0.0; 3]; means.len()];
                rotate_into(&a.rotations[i], means, &mut common);
                common
            }
            None => means.clone(),
        })
        .collect();
    let before = magnitudes(&baselines, &raw)?;
    let after = magnitudes(&baselines, &corrected)?;
    Ok(before
        .into_iter()
        .zip(after)
        .enumerate()
        .map(|(p, (before, after))| {
            let d = baselines.baselines_m()[p];
            BarGradient {
                pair: [p, p + 1],
                baseline_m: norm(&d),
                before_nt_per_m: before,
                after_nt_per_m: after,
            }
        })
        .collect())
}

/// `|g|` per pair and epoch, nT/m.
fn magnitudes(
    baselines: &Baselines,
    fields: &[Vec<[f64; 3]>],
) -> Result<Vec<Vec<f64>>, AlignError> {
    let n = fields.first().map_or(0, Vec::len);
    let slices: Vec<&[[f64; 3]]> = fields.iter().map(Vec::as_slice).collect();
    let mut out = vec![vec![[0.0; 3]; n]; baselines.pairs()];
    {
        let mut outs: Vec<&mut [[f64; 3]]> = out.iter_mut().map(Vec::as_mut_slice).collect();
        baselines.gradients_into(&slices, &mut outs)?;
    }
    Ok(out
        .iter()
        .map(|pair| pair.iter().map(norm).collect())
        .collect())
}

/// Whether the scalar reference's noise sets the residual after calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceNoiseCheck {
    /// The reference's noise at the fitted rows, nT: the white noise of one reference sample
    /// (from its second differences, robust to steps and spikes), reduced by the averaging of the
    /// rows (the reference samples of a plateau in plateau mode; linear interpolation otherwise).
    pub reference_noise_nt: f64,
    /// The smallest correlation between two probes' residuals after calibration.
    pub smallest_correlation: f64,
    /// The smallest and largest ratio of a probe's RMS residual to `reference_noise_nt`.
    pub ratio_range: (f64, f64),
}

impl ReferenceNoiseCheck {
    /// True when every pair of probes' residuals is correlated by at least [`MIN_CORRELATION`]
    /// and every probe's RMS residual is within a factor [`MAX_NOISE_RATIO`] of the reference's
    /// noise: the curves are one curve, and it is the reference's.
    pub fn sets_residual(&self) -> bool {
        self.smallest_correlation >= MIN_CORRELATION
            && self.ratio_range.0 >= 1.0 / MAX_NOISE_RATIO
            && self.ratio_range.1 <= MAX_NOISE_RATIO
    }
}

/// The numbers of the reference-noise test, or `None` when they cannot be had: fewer than two
/// probes, fewer than 8 fitted rows, no reference or one too short or too quiet to measure.
pub fn reference_noise_check(
    session: &Session,
    result: &SessionCalibration,
) -> Option<ReferenceNoiseCheck> {
    let residuals = after_residuals_nt(result);
    if residuals.len() < 2 || residuals[0].len() < MIN_ROWS {
        return None;
    }
    let sample_noise = white_noise_nt(&session.reference.as_ref()?.field_nt)?;
    let reference_noise_nt = sample_noise * row_noise_factor(result);
    let mut smallest_correlation = f64::INFINITY;
    for (i, a) in residuals.iter().enumerate() {
        for b in &residuals[i + 1..] {
            smallest_correlation = smallest_correlation.min(correlation(a, b)?);
        }
    }
    let ratios = residuals.iter().map(|r| rms(r) / reference_noise_nt);
    let ratio_range = ratios.fold((f64::INFINITY, 0.0_f64), |(lo, hi), q| {
        (lo.min(q), hi.max(q))
    });
    Some(ReferenceNoiseCheck {
        reference_noise_nt,
        smallest_correlation,
        ratio_range,
    })
}

/// The noise of one fitted row's reference value relative to one reference sample's.
///
/// Plateau mode: a plateau's value is the mean of its `n` raw reference samples, noise / √n,
/// averaged in variance over the plateaus (one with an interpolated value counts as n = 1).
/// Sample modes: a linear interpolation between two samples at a uniform position has variance
/// ∫ (u² + (1 − u)²) du = 2/3 of a sample's.
fn row_noise_factor(result: &SessionCalibration) -> f64 {
    if result.prepare.mode != SampleMode::Plateaus {
        return (2.0_f64 / 3.0).sqrt();
    }
    let inverse_counts: Vec<f64> = result
        .samples
        .plateau_means
        .iter()
        .filter_map(|m| m.reference)
        .map(|r| {
            if r.raw {
                1.0 / r.count.max(1) as f64
            } else {
                1.0
            }
        })
        .collect();
    if inverse_counts.is_empty() {
        return 1.0;
    }
    (inverse_counts.iter().sum::<f64>() / inverse_counts.len() as f64).sqrt()
}

/// White noise σ of a series, nT, from its second differences: `x[k+1] − 2x[k] + x[k−1]` has
/// variance 6σ² for white noise and removes a linear drift; the median absolute deviation
/// (× 1.4826) makes it robust to steps and spikes. `None` for fewer than 8 values or σ = 0.
fn white_noise_nt(values: &[f64]) -> Option<f64> {
    let mut d2: Vec<f64> = values
        .windows(3)
        .map(|w| w[2] - 2.0 * w[1] + w[0])
        .filter(|d| d.is_finite())
        .collect();
    if d2.len() < 6 {
        return None;
    }
    let centre = median(&mut d2);
    let mut deviations: Vec<f64> = d2.iter().map(|d| (d - centre).abs()).collect();
    let sigma = 1.4826 * median(&mut deviations) / 6.0_f64.sqrt();
    (sigma > 0.0).then_some(sigma)
}

fn rms(values: &[f64]) -> f64 {
    (values.iter().map(|v| v * v).sum::<f64>() / values.len().max(1) as f64).sqrt()
}

/// Pearson correlation; `None` when either series is constant or the lengths differ.
fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (dx, dy) = (x - ma, y - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fixed-seed normal deviates (Box–Muller on SplitMix64), so the tests need no rand.
    fn gauss(seed: u64, n: usize) -> Vec<f64> {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let (u, v) = (next().max(1e-300), next());
                (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect()
    }

    #[test]
    fn white_noise_is_measured_through_a_drift_and_spikes() {
        // 0.3 nT white noise on a 0.4 nT/sample drift, with 1 % spikes of 500 nT.
        let noise = gauss(1, 4000);
        let mut field: Vec<f64> = noise
            .iter()
            .enumerate()
            .map(|(k, e)| 50_000.0 + 0.4 * k as f64 + 0.3 * e)
            .collect();
        for k in (0..4000).step_by(100) {
            field[k] += 500.0;
        }
        let sigma = white_noise_nt(&field).unwrap();
        // 1 % spikes touch 3 % of the second differences and raise the MAD by ~5 %.
        assert!((sigma / 0.3 - 1.0).abs() < 0.1, "σ = {sigma}");
        assert_eq!(white_noise_nt(&[50_000.0; 100]), None);
        assert_eq!(white_noise_nt(&field[..5]), None);
    }

    #[test]
    fn correlation_of_shared_and_independent_noise() {
        let (common, own1, own2) = (gauss(2, 2000), gauss(3, 2000), gauss(4, 2000));
        let shared = |own: &[f64], w: f64| -> Vec<f64> {
            common.iter().zip(own).map(|(c, o)| c + w * o).collect()
        };
        // corr = 1 / (1 + w²) for unit common and own variances.
        let r = correlation(&shared(&own1, 0.2), &shared(&own2, 0.2)).unwrap();
        assert!((r - 1.0 / 1.04).abs() < 0.01, "{r}");
        let r = correlation(&shared(&own1, 3.0), &shared(&own2, 3.0)).unwrap();
        assert!((r - 0.1).abs() < 0.05, "{r}");
        assert_eq!(correlation(&[1.0, 1.0], &[0.0, 2.0]), None);
        assert_eq!(correlation(&[1.0], &[0.0, 2.0]), None);
    }

    fn check(correlation: f64, lo: f64, hi: f64) -> ReferenceNoiseCheck {
        ReferenceNoiseCheck {
            reference_noise_nt: 0.1,
            smallest_correlation: correlation,
            ratio_range: (lo, hi),
        }
    }

    #[test]
    fn the_test_needs_both_correlation_and_size() {
        assert!(check(0.95, 0.9, 1.2).sets_residual());
        assert!(!check(0.5, 0.9, 1.2).sets_residual(), "probes' own noise");
        assert!(
            !check(0.99, 3.0, 3.5).sets_residual(),
            "a common error above the reference's"
        );
        assert!(
            !check(0.99, 0.3, 1.0).sets_residual(),
            "reference noise overestimated"
        );
    }
}
