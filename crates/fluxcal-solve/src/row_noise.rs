//! The covariance of a fit from noise variances measured outside it, one per row (docs/solver.md,
//! "Uncertainty from measured row noise").
//!
//! A least-squares fit's `σ̂² (JᵀJ)⁻¹` takes its noise level from the `N − p` residuals: with 20
//! plateau rows that is 11 degrees of freedom and one fit's σ scatters ±21 %. When each row's
//! noise is known from elsewhere (the scatter inside the plateaus whose means the rows are), the
//! row variance follows from the noise of the values it pairs:
//!
//! ```text
//! σ_k² = var(B0_k) + Σ_c (Lᵀû_k)_c² var(Bm_k,c)          (δ|L Bm − b| = ûᵀ L δBm)
//! Σ    = S · P (Σ_k σ_k² x_k x_kᵀ) P,   P = (Σ_k x_k x_kᵀ)⁻¹,   x_k = ∂r_k/∂p
//! χ²   = Σ_k r_k² / σ_k²,               F = χ² / (N − p)
//! S    = 1 when the residuals are consistent with the measured noise (F test, below),
//!        F otherwise (the Birge ratio squared, the Particle Data Group's scale factor)
//! ```
//!
//! **The consistency test.** Were the measured noise the rows' whole noise, `F` would follow the
//! F distribution with `(N − p, ν)` degrees of freedom, `ν` the measured noise's own (its
//! reference and vector parts combined by Welch–Satterthwaite, weighted by the reference's mean
//! share of the row variances). The residuals are taken to show
//! more than that noise (model error, gradients, temperature, 1/f noise) when so large an `F` has
//! a probability below [`CONSISTENCY_LEVEL`] (1 %); only then does the covariance grow with them,
//! and then never below the residual σ̂'s (`S` is raised, where needed, so that no parameter's σ is
//! below its `σ̂ √P_jj`). Scaling every fit by `max(1, F)` instead would make one fit's σ as noisy
//! as σ̂ again: with 11 degrees of freedom, `F` exceeds 1.56 (σ × 1.25) in 10 % of fits that have
//! no model error at all. The price: a model error the test misses leaves the σ that much too
//! small, and at 20 plateaus it misses most small ones (a row variance raised 2× is caught in 28 %
//! of fits, 3.25× in 65 %, 5× in 93 %: docs/planning.md, "Model error").

use fluxcal_model::linalg::{mat_t_vec, norm};
use fluxcal_model::{ErrorModel, ParameterMatrix};
use serde::{Deserialize, Serialize};

use crate::covariance::std_and_correlation;
use crate::data::validate;
use crate::dense::spd_inverse;
use crate::error::SolveError;
use crate::types::{Fit, ModelKind, Samples};

/// Below this probability of a χ²/ν at least as large under the measured noise, a fit's residuals
/// are taken to show more than that noise and its σ is scaled by χ²/ν (module docs).
pub const CONSISTENCY_LEVEL: f64 = 0.01;

/// When a fit's measured-noise covariance is scaled by the Birge factor χ²/ν (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum BirgeRule {
    /// Only when the residuals fail the χ² test at [`CONSISTENCY_LEVEL`]: one fit's σ is then
    /// the measured noise's, as steady as that noise is well known.
    #[default]
    WhenInconsistent,
    /// Always by `max(1, χ²/ν)`: never below the residual σ̂, conservative on average, and one
    /// fit's σ scatters again as σ̂ does (±21 % at 20 plateaus).
    Always,
}

/// The noise of each row of a fit, measured outside it (for plateau rows: inside the plateaus).
#[derive(Clone, Copy, Debug)]
pub struct RowNoise<'a> {
    /// Per row, the variance of its reference value `B0`, nT².
    pub reference_variance_nt2: &'a [f64],
    /// Per row, the variance of each component of its vector reading `Bm`, nT² (components
    /// independent).
    pub vector_variance_nt2: &'a [[f64; 3]],
    /// Degrees of freedom of the noise level behind `reference_variance_nt2` (`f64::INFINITY`
    /// when it is known exactly).
    pub reference_dof: f64,
    /// Degrees of freedom of the noise level behind `vector_variance_nt2`, per component.
    pub vector_dof: f64,
}

/// Where a fit's covariance took its noise level from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum SigmaSource {
    /// The scatter of the residuals: `σ̂² (JᵀJ)⁻¹` (or its sandwich). Every fit starts so.
    #[default]
    RowScatter,
    /// Each row's measured noise ([`with_row_noise`]), scaled up by the Birge factor when the
    /// residuals scatter significantly more than it explains.
    RowNoise {
        /// RMS over the rows of the measured row σ `σ_k`, nT: what σ̂ is expected to be.
        noise_sigma_nt: f64,
        /// `χ² / (N − p)`, `χ² = Σ r_k² / σ_k²` (near 1 when the noise explains the residuals).
        chi2_per_dof: f64,
        /// The probability of a `chi2_per_dof` at least this large were the measured noise the
        /// rows' whole noise (F distribution on `N − p` and the noise's degrees of freedom).
        p_value: f64,
        /// When the covariance is scaled.
        rule: BirgeRule,
        /// The factor applied to the covariance (the σ grow by its square root): with
        /// [`BirgeRule::WhenInconsistent`], 1 when `p_value` ≥ [`CONSISTENCY_LEVEL`]; otherwise
        /// (or always, with [`BirgeRule::Always`]) the Birge factor `max(1, chi2_per_dof)`,
        /// raised where needed so that no parameter's σ falls below its residual-scatter value
        /// `σ̂ √((JᵀJ)⁻¹)ⱼⱼ` (the same when the `σ_k` are equal, and within a few per cent of it
        /// otherwise).
        birge_factor: f64,
    },
}

/// `fit` with its covariance, standard errors and correlation recomputed from the measured row
/// noise (module docs), scaled by the Birge factor as `rule` says; everything else (estimate,
/// σ̂, residuals) unchanged. `samples` are the rows `fit` was fitted on.
///
/// Refused with the reason: a robust or clustered fit (its rows are not independent with
/// Gaussian noise), lengths that differ from the rows, a variance that is not positive and
/// finite, degrees of freedom that are not positive, or a singular design.
pub fn with_row_noise(
    fit: &Fit,
    samples: &Samples,
    noise: &RowNoise,
    rule: BirgeRule,
) -> Result<Fit, SolveError> {
    let invalid = |reason: String| SolveError::InvalidOption {
        option: crate::FitOption::RowNoise,
        reason,
    };
    if fit.robust.is_some() || samples.cluster.is_some() {
        return Err(invalid(
            "a robust or clustered fit keeps its own covariance; measured row noise applies to \
             independent rows of a least-squares fit"
                .into(),
        ));
    }
    let data = validate(samples)?;
    let n = data.len();
    for (what, found) in [
        ("row reference variance", noise.reference_variance_nt2.len()),
        ("row vector variance", noise.vector_variance_nt2.len()),
    ] {
        if found != n {
            return Err(SolveError::LengthMismatch {
                what: what.into(),
                expected: n,
                found,
            });
        }
    }
    let bad = |v: f64| !(v >= 0.0 && v.is_finite());
    if let Some(k) = (0..n).find(|&k| {
        bad(noise.reference_variance_nt2[k]) || noise.vector_variance_nt2[k].iter().any(|&v| bad(v))
    }) {
        return Err(invalid(format!(
            "row {k} (0-based): a noise variance is negative or not finite"
        )));
    }
    if !(noise.reference_dof > 0.0 && noise.vector_dof > 0.0) {
        return Err(invalid(format!(
            "the noise's degrees of freedom must be positive (reference {}, vector {})",
            noise.reference_dof, noise.vector_dof
        )));
    }
    let kind = fit.model_kind;
    let free = kind.estimated();
    let p = free.len();
    if n <= p {
        return Err(SolveError::TooFewSamples { n, needed: p + 1 });
    }
    let rows = row_terms(&fit.model, data.bm, &data.b0, noise);
    if let Some(k) = rows.iter().position(|r| !(r.variance > 0.0)) {
        return Err(invalid(format!(
            "row {k} (0-based): the noise variance is zero"
        )));
    }
    let (chi2, variance_sum) = rows.iter().fold((0.0, 0.0), |(c, v), row| {
        (
            c + row.residual * row.residual / row.variance,
            v + row.variance,
        )
    });
    let singular = || SolveError::Numerical {
        what: "the design of the rows is singular at the solution".into(),
    };
    let (inverse_diagonal, sandwich) = parts_of(&rows, kind).ok_or_else(singular)?;
    let chi2_per_dof = chi2 / (n - p) as f64;
    if !chi2_per_dof.is_finite() {
        return Err(SolveError::Numerical {
            what: "the residuals at the solution are not finite".into(),
        });
    }
    let reference_share = rows
        .iter()
        .map(|r| r.reference_variance / r.variance)
        .sum::<f64>()
        / n as f64;
    let noise_dof = combined_dof(reference_share, noise.reference_dof, noise.vector_dof);
    let p_value = excess_probability(chi2_per_dof, (n - p) as f64, noise_dof);
    let birge_factor = if rule == BirgeRule::WhenInconsistent && p_value >= CONSISTENCY_LEVEL {
        1.0
    } else {
        // With unequal σ_k the weighted χ² and the plain σ̂ differ a little: the factor is
        // raised where needed so that no parameter's σ falls below its residual-scatter σ̂ √P_jj.
        let sigma2 = fit.sigma_nt * fit.sigma_nt;
        (0..p)
            .map(|a| sigma2 * inverse_diagonal[a] / sandwich[a][a])
            .fold(chi2_per_dof.max(1.0), f64::max)
    };
    let mut covariance = ParameterMatrix::zeros(kind.count());
    for (a, ja) in free.clone().enumerate() {
        for (b, jb) in free.clone().enumerate() {
            covariance[ja][jb] = birge_factor * sandwich[a][b];
        }
    }
    for a in 0..kind.count() {
        for b in 0..a {
            let v = 0.5 * (covariance[a][b] + covariance[b][a]);
            covariance[a][b] = v;
            covariance[b][a] = v;
        }
    }
    let (std_error, correlation) = std_and_correlation(&covariance);
    Ok(Fit {
        std_error: fluxcal_model::ParameterSigma::from_slice(&std_error).unwrap_or_default(),
        covariance,
        correlation,
        sigma_source: SigmaSource::RowNoise {
            noise_sigma_nt: (variance_sum / n as f64).sqrt(),
            chi2_per_dof,
            p_value,
            rule,
            birge_factor,
        },
        ..fit.clone()
    })
}

/// Welch–Satterthwaite: the degrees of freedom of a noise level whose variance is the share
/// `reference_share` from one of `reference_dof` and the rest from one of `vector_dof`.
fn combined_dof(reference_share: f64, reference_dof: f64, vector_dof: f64) -> f64 {
    let vector_share = 1.0 - reference_share;
    1.0 / (reference_share * reference_share / reference_dof
        + vector_share * vector_share / vector_dof)
}

/// `P(F ≥ chi2_per_dof)` for `F` on `(dof, noise_dof)` degrees of freedom (χ²/dof when the noise
/// is known exactly). A distribution that cannot be formed, or a χ²/ν that is not finite, counts
/// as inconsistent: the σ is then scaled, the safe side.
fn excess_probability(chi2_per_dof: f64, dof: f64, noise_dof: f64) -> f64 {
    use statrs::distribution::{ChiSquared, ContinuousCDF, FisherSnedecor};
    // statrs panics on a NaN argument.
    if !chi2_per_dof.is_finite() {
        return 0.0;
    }
    // Beyond this the F distribution is the χ² one to far better than the test needs.
    const EXACT_NOISE_DOF: f64 = 1e7;
    if noise_dof >= EXACT_NOISE_DOF {
        ChiSquared::new(dof).map_or(0.0, |d| d.sf(chi2_per_dof * dof))
    } else {
        FisherSnedecor::new(dof, noise_dof).map_or(0.0, |d| d.sf(chi2_per_dof))
    }
}

/// One row at the solution: residual, gradient `∂r/∂p`, noise variance `σ_k²` and its
/// reference part.
struct RowTerm {
    residual: f64,
    gradient: [f64; ErrorModel::N_PARAMETERS],
    variance: f64,
    reference_variance: f64,
}

fn row_terms(model: &ErrorModel, bm: &[[f64; 3]], b0: &[f64], noise: &RowNoise) -> Vec<RowTerm> {
    let l = model.correction_matrix();
    bm.iter()
        .zip(b0)
        .enumerate()
        .map(|(k, (bm, &b0))| {
            let (c, g) = model.correct_with_jacobian(bm);
            let size = norm(&c);
            let u = c.map(|v| v / size);
            let ltu = mat_t_vec(&l, &u);
            let vector: f64 = (0..3)
                .map(|a| ltu[a] * ltu[a] * noise.vector_variance_nt2[k][a])
                .sum();
            RowTerm {
                residual: size - b0,
                gradient: std::array::from_fn(|j| (0..3).map(|a| u[a] * g[a][j]).sum()),
                variance: noise.reference_variance_nt2[k] + vector,
                reference_variance: noise.reference_variance_nt2[k],
            }
        })
        .collect()
}

/// [`parts`] over the parameters `kind` estimates (the dense algebra is sized at compile time:
/// one arm per kind).
fn parts_of(rows: &[RowTerm], kind: ModelKind) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    const FULL: usize = ModelKind::Full.estimated_count();
    const OFFSETS: usize = ModelKind::OffsetsOnly.estimated_count();
    let first = kind.estimated().start;
    match kind {
        ModelKind::Full => parts::<FULL>(rows, &std::array::from_fn(|a| first + a)),
        ModelKind::OffsetsOnly => parts::<OFFSETS>(rows, &std::array::from_fn(|a| first + a)),
        // The rows' terms are the nine-parameter model's; a thermal fit keeps its own σ.
        ModelKind::Thermal | ModelKind::ThermalFull => None,
    }
}

/// Over the free parameters `free`: the diagonal of `P = (Σ x xᵀ)⁻¹` and the sandwich
/// `P (Σ σ_k² x xᵀ) P`; `None` when the design is singular.
fn parts<const P: usize>(rows: &[RowTerm], free: &[usize; P]) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let mut normal = [[0.0; P]; P];
    let mut meat = [[0.0; P]; P];
    for row in rows {
        for (a, &ja) in free.iter().enumerate() {
            for (b, &jb) in free.iter().enumerate() {
                let xx = row.gradient[ja] * row.gradient[jb];
                normal[a][b] += xx;
                meat[a][b] += row.variance * xx;
            }
        }
    }
    let inverse = spd_inverse(&normal)?;
    let sandwich = (0..P)
        .map(|a| {
            (0..P)
                .map(|b| {
                    (0..P)
                        .map(|c| {
                            (0..P)
                                .map(|d| inverse[a][c] * meat[c][d] * inverse[d][b])
                                .sum::<f64>()
                        })
                        .sum()
                })
                .collect()
        })
        .collect();
    Some(((0..P).map(|a| inverse[a][a]).collect(), sandwich))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{FitOptions, Reference};
    use fluxcal_model::linalg::mat_vec;

    /// Readings of `model` at 24 well-spread attitudes of a 50 000 nT field, the reference
    /// perturbed by `noise_nt[k]` (deterministic).
    fn rows(model: &ErrorModel, noise_nt: impl Fn(usize) -> f64) -> (Vec<[f64; 3]>, Vec<f64>) {
        let u = model.sensitivity_matrix();
        (0..24)
            .map(|k| {
                let z = -1.0 + (2 * k + 1) as f64 / 24.0;
                let a = 2.399_963 * k as f64;
                let r = (1.0 - z * z).sqrt();
                let bt = [50_000.0 * r * a.cos(), 50_000.0 * r * a.sin(), 50_000.0 * z];
                let w: [f64; 3] = std::array::from_fn(|c| bt[c] + model.offset[c]);
                (mat_vec(&u, &w), 50_000.0 + noise_nt(k))
            })
            .unzip()
    }

    fn truth() -> ErrorModel {
        ErrorModel::from_params(&[1.01, 0.99, 1.002, 1e-3, -2e-3, 5e-4, 30.0, -12.0, 7.0])
    }

    /// Equal row variances far from the residuals' (χ²/ν 11 and 0.16, 15 degrees of freedom):
    /// the covariance is `max(s², σ̂²) (JᵀJ)⁻¹`, the solver's own scaled.
    #[test]
    fn equal_variances_far_from_the_residuals_give_the_larger_of_the_two_sigmas() {
        let model = truth();
        let (bm, b0) = rows(&model, |k| 0.3 * ((k * 7919) % 13) as f64 / 13.0 - 0.15);
        let samples = Samples {
            vector_nt: &bm,
            reference: Reference::PerSample(&b0),
            cluster: None,
            temperature_c: None,
        };
        let fit = crate::fit(&samples, &FitOptions::default()).unwrap();
        assert_eq!(fit.sigma_source, SigmaSource::RowScatter);
        for s in [0.3 * fit.sigma_nt, 2.5 * fit.sigma_nt] {
            let reference = vec![s * s; bm.len()];
            let vector = vec![[0.0; 3]; bm.len()];
            let noise = RowNoise {
                reference_variance_nt2: &reference,
                vector_variance_nt2: &vector,
                reference_dof: f64::INFINITY,
                vector_dof: f64::INFINITY,
            };
            let got = with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent).unwrap();
            let ratio = s.max(fit.sigma_nt) / fit.sigma_nt;
            for (a, b) in got
                .std_error
                .to_array()
                .iter()
                .zip(fit.std_error.to_array())
            {
                assert!((a / b / ratio - 1.0).abs() < 1e-6, "{a} {b} {ratio}");
            }
            let SigmaSource::RowNoise {
                noise_sigma_nt,
                chi2_per_dof,
                birge_factor,
                ..
            } = got.sigma_source
            else {
                panic!("{:?}", got.sigma_source)
            };
            assert!((noise_sigma_nt / s - 1.0).abs() < 1e-12);
            let want = (fit.sigma_nt / s).powi(2);
            assert!(
                (chi2_per_dof / want - 1.0).abs() < 1e-6,
                "{chi2_per_dof} {want}"
            );
            assert!((birge_factor - want.max(1.0)).abs() < 1e-6);
            assert_eq!(got.model, fit.model);
            assert_eq!(got.sigma_nt.to_bits(), fit.sigma_nt.to_bits());
        }
    }

    /// A χ²/ν of 1.44 on 15 degrees of freedom (p ≈ 0.12) is what noise alone gives often: the σ
    /// stays the measured noise's, below the residual σ̂'s; the same χ²/ν against a noise level
    /// known from only 2 degrees of freedom is further from significant still.
    #[test]
    fn a_chi2_within_what_the_noise_gives_keeps_the_measured_sigma() {
        let model = truth();
        let (bm, b0) = rows(&model, |k| 0.3 * ((k * 7919) % 13) as f64 / 13.0 - 0.15);
        let samples = Samples {
            vector_nt: &bm,
            reference: Reference::PerSample(&b0),
            cluster: None,
            temperature_c: None,
        };
        let fit = crate::fit(&samples, &FitOptions::default()).unwrap();
        let s = fit.sigma_nt / 1.2;
        let reference = vec![s * s; bm.len()];
        let vector = vec![[0.0; 3]; bm.len()];
        let mut last_p = 0.0;
        for dof in [f64::INFINITY, 2.0] {
            let noise = RowNoise {
                reference_variance_nt2: &reference,
                vector_variance_nt2: &vector,
                reference_dof: dof,
                vector_dof: 100.0,
            };
            let got = with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent).unwrap();
            let SigmaSource::RowNoise {
                chi2_per_dof,
                p_value,
                birge_factor,
                ..
            } = got.sigma_source
            else {
                panic!("{:?}", got.sigma_source)
            };
            assert!((chi2_per_dof - 1.44).abs() < 1e-6, "{chi2_per_dof}");
            assert!(p_value > last_p && p_value > CONSISTENCY_LEVEL, "{p_value}");
            last_p = p_value;
            assert_eq!(birge_factor.to_bits(), 1.0f64.to_bits(), "exactly unscaled");
            for (a, b) in got
                .std_error
                .to_array()
                .iter()
                .zip(fit.std_error.to_array())
            {
                assert!((a / b - 1.0 / 1.2).abs() < 1e-6, "{a} {b}");
            }
        }
        // Scaled whatever the test says: the residual σ̂'s again.
        let noise = RowNoise {
            reference_variance_nt2: &reference,
            vector_variance_nt2: &vector,
            reference_dof: f64::INFINITY,
            vector_dof: 100.0,
        };
        let always = with_row_noise(&fit, &samples, &noise, BirgeRule::Always).unwrap();
        let SigmaSource::RowNoise { birge_factor, .. } = always.sigma_source else {
            panic!("{:?}", always.sigma_source)
        };
        assert!((birge_factor - 1.44).abs() < 1e-6, "{birge_factor}");
        for (a, b) in always
            .std_error
            .to_array()
            .iter()
            .zip(fit.std_error.to_array())
        {
            assert!((a / b - 1.0).abs() < 1e-6, "{a} {b}");
        }
    }

    /// The test's tails against printed tables: F₀.₉₉(10, 60) = 2.632, χ²₀.₉₉(15) = 30.578.
    #[test]
    fn the_excess_probability_matches_the_tables() {
        assert!((excess_probability(2.632, 10.0, 60.0) - 0.01).abs() < 2e-4);
        assert!((excess_probability(30.578 / 15.0, 15.0, f64::INFINITY) - 0.01).abs() < 2e-5);
        // Not finite: inconsistent (statrs itself would panic on NaN).
        assert!(excess_probability(f64::NAN, 10.0, 60.0) <= 0.0);
        assert!(excess_probability(f64::INFINITY, 10.0, f64::INFINITY) <= 0.0);
        assert!((combined_dof(1.0, 60.0, 4000.0) - 60.0).abs() < 1e-9);
        // Half from each of two equally known levels: twice the degrees of freedom.
        assert!((combined_dof(0.5, 60.0, 60.0) - 120.0).abs() < 1e-9);
    }

    /// Vector noise enters through `|Lᵀû|²`: isotropic component variance v gives
    /// `σ_k² = v |Lᵀû_k|²`, about `v / k²` for scale factors near `k`.
    #[test]
    fn vector_variance_is_carried_through_the_correction() {
        let model = truth();
        let (bm, b0) = rows(&model, |k| if k % 2 == 0 { 0.2 } else { -0.2 });
        let samples = Samples {
            vector_nt: &bm,
            reference: Reference::PerSample(&b0),
            cluster: None,
            temperature_c: None,
        };
        let fit = crate::fit(&samples, &FitOptions::default()).unwrap();
        let reference = vec![0.0; bm.len()];
        let vector = vec![[1.0; 3]; bm.len()];
        let noise = RowNoise {
            reference_variance_nt2: &reference,
            vector_variance_nt2: &vector,
            reference_dof: f64::INFINITY,
            vector_dof: f64::INFINITY,
        };
        let got = with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent).unwrap();
        let SigmaSource::RowNoise { noise_sigma_nt, .. } = got.sigma_source else {
            panic!()
        };
        // |Lᵀû| lies between 1/1.01 and 1/0.99.
        assert!(
            (1.0 / 1.011..=1.0 / 0.989).contains(&noise_sigma_nt),
            "{noise_sigma_nt}"
        );
    }

    #[test]
    fn bad_noise_and_robust_fits_are_refused() {
        let model = truth();
        let (bm, b0) = rows(&model, |k| 0.1 * (k % 3) as f64);
        let samples = Samples {
            vector_nt: &bm,
            reference: Reference::PerSample(&b0),
            cluster: None,
            temperature_c: None,
        };
        let fit = crate::fit(&samples, &FitOptions::default()).unwrap();
        let vector = vec![[0.0; 3]; bm.len()];
        let short = vec![1.0; 3];
        let noise = RowNoise {
            reference_variance_nt2: &short,
            vector_variance_nt2: &vector,
            reference_dof: f64::INFINITY,
            vector_dof: f64::INFINITY,
        };
        assert!(matches!(
            with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent),
            Err(SolveError::LengthMismatch { .. })
        ));
        let mut zero = vec![1.0; bm.len()];
        zero[4] = 0.0;
        let noise = RowNoise {
            reference_variance_nt2: &zero,
            vector_variance_nt2: &vector,
            reference_dof: f64::INFINITY,
            vector_dof: f64::INFINITY,
        };
        let err = with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent).unwrap_err();
        assert!(err.to_string().contains("row 4"), "{err}");
        let mut nan = vec![1.0; bm.len()];
        nan[2] = f64::NAN;
        let noise = RowNoise {
            reference_variance_nt2: &nan,
            vector_variance_nt2: &vector,
            reference_dof: f64::INFINITY,
            vector_dof: f64::INFINITY,
        };
        assert!(with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent).is_err());
        let ones = vec![1.0; bm.len()];
        let noise = RowNoise {
            reference_variance_nt2: &ones,
            vector_variance_nt2: &vector,
            reference_dof: 0.0,
            vector_dof: f64::NAN,
        };
        let err = with_row_noise(&fit, &samples, &noise, BirgeRule::WhenInconsistent).unwrap_err();
        assert!(err.to_string().contains("degrees of freedom"), "{err}");
        let robust = crate::fit(
            &samples,
            &FitOptions {
                robust: Some(crate::Robust::Huber { k: 1.345 }),
                ..FitOptions::default()
            },
        )
        .unwrap();
        let ones = vec![1.0; bm.len()];
        let noise = RowNoise {
            reference_variance_nt2: &ones,
            vector_variance_nt2: &vector,
            reference_dof: f64::INFINITY,
            vector_dof: f64::INFINITY,
        };
        assert!(with_row_noise(&robust, &samples, &noise, BirgeRule::WhenInconsistent).is_err());
    }
}
