//! The σ of the alignment rotations of a `Plateaus`-mode session, and a delete-one-plateau
//! jackknife to compare it with (docs/alignment.md, "The σ the pipeline reports").
//!
//! Each probe's calibration errors move its rotation without leaving a residual (a θ error turns
//! the calibrated frame), so the aligner's own σ is too small. A bootstrap that draws plateaus
//! with replacement refits every parameter of each probe on ~63 % distinct plateaus: at 20 plateaus
//! those refits are far less determined than the fit itself and the spread comes out ~4.5× too
//! large. [`propagated_rotation_sigma`] instead propagates the calibrations' covariances through
//! the linearised Procrustes fit (the planner's formula, docs/planning.md):
//!
//! ```text
//! δ_i = J⁻¹ Σ_k [c_k]×ᵀ (R_i G_ik δp_i − G_0k δp_0) + aligner noise,   J = Σ_k (|c_k|² I − c_k c_kᵀ)
//! cov δ_i = A_i C_ii A_iᵀ + A_0 C_00 A_0ᵀ − A_i C_i0 A_0ᵀ − (A_i C_i0 A_0ᵀ)ᵀ + cov_aligner
//! ```
//!
//! `c_k` the reference probe's calibrated plateau mean, `G_ik = ∂(L Bm − b)/∂p` at probe i's,
//! `A_i = J⁻¹ Σ_k [c_k]×ᵀ R_i G_ik`, `C_ii` the fit's covariance and `C_i0` the covariance of two
//! probes' estimates through the noise their rows share (the reference's). From the residual
//! scatter, with `x_ik` the row gradients, `P_i = (Σ_k x_ik x_ikᵀ)⁻¹` and the residuals `r_i`:
//! `C_ii = σ̂_i² P_i`, `C_i0 = ρ_i0 σ̂_i σ̂_0 P_i (Σ_k x_ik x_0kᵀ) P_0`, `ρ_i0 = s_i0 / (σ̂_i σ̂_0)`,
//! `s_i0 = r_iᵀ r_0 / tr(M_i M_0)` (`M = I − X P Xᵀ`; unbiased for row noise shared with a common
//! variance, as `σ̂² = rᵀr / (n − p)` is for a probe's own). `cov_aligner` is the aligner's own
//! (residual-scatter) covariance: the plateau means' noise.
//!
//! When every fit took its σ from the noise measured inside the plateaus (`Fit::sigma_source`,
//! docs/plateaus.md), the fits' part is computed a second time from the measured noise: `C_ii` the
//! fit's measured-noise sandwich (its covariance without the Birge factor) and
//! `C_i0 = P_i (Σ_k σ_ref²/m_k x_ik x_0kᵀ) P_0`, the reference's measured noise being what the rows
//! share. Scaling each probe's `C_ii` by its own Birge factor would break the cancellation of the
//! shared reference noise between `C_ii`, `C_00` and `C_i0` (a 5 % excess on one fit became a 3×
//! rotation σ on the planned sessions), so the Birge rule is applied to the rotation as a whole:
//! where the probe's or the reference probe's residuals fail the solver's consistency test (their
//! fit's σ was scaled up), the measured-noise rotation covariance is scaled by
//! `max(1, tr cov_scatter / tr cov_measured)`, `cov_scatter` the residual-scatter one above. The
//! rotation σ is then never below the residual-scatter one, as each such parameter's σ is never
//! below its σ̂; where both fits' residuals agree with the measured noise it is the measured one.

use fluxcal_align::{Alignment, rotation_vector};
use fluxcal_model::linalg::{mat_mul, norm, transpose};
use fluxcal_model::{ErrorModel, Mat3, Vec3};
use fluxcal_prep::{FitSamples, WithinPlateauNoise};
use fluxcal_solve::{BirgeRule, CheckedFitOptions, Fit, SigmaSource};
use rayon::prelude::*;

use super::SessionCalibration;

/// A covariance of every probe's rotation vector, rad², common frame, and its `√tr`, rad (zero for
/// the reference probe).
#[derive(Clone, Debug, PartialEq)]
pub struct RotationSigma {
    /// Per probe, the covariance of the rotation vector δ, rad².
    pub covariance: Vec<Mat3>,
    /// Per probe, `√tr covariance`, rad.
    pub sigma_rad: Vec<f64>,
}

impl RotationSigma {
    fn from_covariance(covariance: Vec<Mat3>) -> Self {
        let sigma_rad = covariance
            .iter()
            .map(|c| (c[0][0] + c[1][1] + c[2][2]).max(0.0).sqrt())
            .collect();
        RotationSigma {
            covariance,
            sigma_rad,
        }
    }
}

/// The aligner's own (noise-only) covariances of a calibration, whether or not the pipeline
/// replaced the alignment's σ.
fn noise_only(cal: &SessionCalibration) -> Option<&[Mat3]> {
    match &cal.alignment_uncertainty {
        Some(u) => Some(&u.noise_only_covariance),
        None => cal
            .alignment
            .as_ref()
            .map(|a| a.rotation_covariance.as_slice()),
    }
}

/// The propagated σ of a calibration's rotations (see the module docs); `None` without an
/// alignment, outside `Plateaus` mode, or when a design is singular.
pub fn propagated_rotation_sigma(cal: &SessionCalibration) -> Option<RotationSigma> {
    if cal.samples.report.mode != fluxcal_prep::SampleMode::Plateaus {
        return None;
    }
    propagate(
        &cal.samples,
        &cal.fits,
        cal.alignment.as_ref()?,
        noise_only(cal)?,
        cal.within_plateau_noise.as_ref().ok(),
    )
}

/// The pipeline's alignment uncertainty in `Plateaus` mode: the propagated σ, with the aligner's
/// own values kept as the noise-only ones. `None` when a design is singular.
pub(crate) fn propagated_uncertainty(
    samples: &FitSamples,
    fits: &[Fit],
    alignment: &Alignment,
    row_noise: Option<&WithinPlateauNoise>,
) -> Option<super::AlignmentUncertainty> {
    let s = propagate(
        samples,
        fits,
        alignment,
        &alignment.rotation_covariance,
        row_noise,
    )?;
    Some(super::AlignmentUncertainty {
        method: super::AlignmentSigmaMethod::Propagated,
        replicates: 0,
        replicates_failed: 0,
        sigma_rad: s.sigma_rad,
        covariance: s.covariance,
        noise_only_sigma_rad: alignment.sigma_rad.clone(),
        noise_only_covariance: alignment.rotation_covariance.clone(),
    })
}

/// The delete-one-plateau jackknife of fit and alignment: for every plateau k, every probe refitted
/// on the plateau-mean rows without it and the probes realigned on the other plateaus;
/// `cov = (n − 1)/n Σ_k (δ_k − δ̄)(δ_k − δ̄)ᵀ`, `δ_k = rotation_vector(R_(k) R̂ᵀ)`. Deterministic.
/// `None` without an alignment or when any refit fails.
pub fn jackknife_rotation_sigma(
    cal: &SessionCalibration,
    fit_options: &CheckedFitOptions,
) -> Option<RotationSigma> {
    let a = cal.alignment.as_ref()?;
    jackknife(&cal.samples, a, fit_options, None)
}

/// [`jackknife_rotation_sigma`] on `samples` and `a`, refitting the thermal model with `thermal`.
pub(crate) fn jackknife(
    samples: &FitSamples,
    a: &Alignment,
    fit_options: &CheckedFitOptions,
    thermal: Option<&fluxcal_solve::ThermalOptions>,
) -> Option<RotationSigma> {
    let n = samples.plateau_means.len();
    let deltas: Vec<Vec<Vec3>> = (0..n)
        .into_par_iter()
        .map(|k| {
            let rows: Vec<usize> = (0..n).filter(|&j| j != k).collect();
            let rotations =
                super::replicate_rotations(samples, &rows, a.reference, fit_options, thermal)?;
            Some(
                rotations
                    .iter()
                    .zip(&a.rotations)
                    .map(|(r, c)| rotation_vector(&mat_mul(r, &transpose(c))))
                    .collect(),
            )
        })
        .collect::<Option<_>>()?;
    let probes = a.rotations.len();
    let factor = (n as f64 - 1.0) / n as f64;
    let covariance = (0..probes)
        .map(|i| {
            let mean: Vec3 =
                std::array::from_fn(|c| deltas.iter().map(|d| d[i][c]).sum::<f64>() / n as f64);
            let mut cov = [[0.0; 3]; 3];
            for d in &deltas {
                for a in 0..3 {
                    for b in 0..3 {
                        cov[a][b] += factor * (d[i][a] - mean[a]) * (d[i][b] - mean[b]);
                    }
                }
            }
            cov
        })
        .collect();
    Some(RotationSigma::from_covariance(covariance))
}

/// The plateau bootstrap (plateaus drawn with replacement, every probe refitted and the probes
/// realigned, `replicates` replicates seeded by `(seed, b)`): what the pipeline reported in
/// `Plateaus` mode before the propagated σ, kept to compare with (docs/alignment.md) and used in
/// `StaticSamples` mode. `None` without an alignment.
pub fn bootstrap_rotation_sigma(
    cal: &SessionCalibration,
    options: &super::CheckedCalibrateOptions,
) -> Option<RotationSigma> {
    let a = cal.alignment.as_ref()?;
    let u = super::bootstrap_alignment(&cal.samples, a, a.reference, options);
    Some(RotationSigma {
        covariance: u.covariance,
        sigma_rad: u.sigma_rad,
    })
}

/// The parameters behind a rotation: the static model's, whose Jacobian
/// `ErrorModel::correct_with_jacobian` gives.
const P: usize = ErrorModel::N_PARAMETERS;
/// A `P × P` matrix over one probe's parameters.
type MatP = [[f64; P]; P];
/// A `3 × P` sensitivity of a rotation vector to one probe's parameters.
type Mat3P = [[f64; P]; 3];

/// One probe's fitted rows: the residual gradients, the residuals and `P = (XᵀX)⁻¹` over its free
/// parameters (zero rows and columns for the fixed ones, as in the fit's covariance).
struct FittedRows {
    x: Vec<[f64; P]>,
    residual: Vec<f64>,
    p: MatP,
    free: usize,
}

fn fitted_rows(samples: &FitSamples, fit: &Fit, probe: usize) -> Option<FittedRows> {
    let mut x = Vec::new();
    let mut residual = Vec::new();
    for m in &samples.plateau_means {
        let Some(reference) = m.reference else {
            continue;
        };
        let (c, g) = fit
            .model
            .correct_with_jacobian(m.matched_vector_nt.get(probe)?);
        let magnitude = norm(&c);
        let u = c.map(|v| v / magnitude);
        x.push(std::array::from_fn(|j| {
            (0..3).map(|a| u[a] * g[a][j]).sum()
        }));
        residual.push(magnitude - reference.field_nt);
    }
    if fit.model_kind.count() != P {
        return None;
    }
    let free: Vec<usize> = fit.model_kind.estimated().collect();
    let mut normal = vec![vec![0.0; free.len()]; free.len()];
    for row in &x {
        for (a, &ja) in free.iter().enumerate() {
            for (b, &jb) in free.iter().enumerate() {
                normal[a][b] += row[ja] * row[jb];
            }
        }
    }
    let inverse = spd_inverse(normal)?;
    let mut p = [[0.0; P]; P];
    for (a, &ja) in free.iter().enumerate() {
        for (b, &jb) in free.iter().enumerate() {
            p[ja][jb] = inverse[a][b];
        }
    }
    Some(FittedRows {
        x,
        residual,
        p,
        free: free.len(),
    })
}

/// Inverse of a small symmetric positive-definite matrix by Cholesky; `None` when it is not.
// Index loops mirror the triangular solves' equations.
#[allow(clippy::needless_range_loop)]
pub(super) fn spd_inverse(m: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s = m[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if !s.is_finite() || s <= 1e-300 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    // Columns of L⁻¹, then M⁻¹ = L⁻ᵀ L⁻¹.
    let mut li = vec![vec![0.0; n]; n];
    for c in 0..n {
        for i in c..n {
            let s =
                if i == c { 1.0 } else { 0.0 } - (c..i).map(|k| l[i][k] * li[k][c]).sum::<f64>();
            li[i][c] = s / l[i][i];
        }
    }
    Some(
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (i.max(j)..n).map(|k| li[k][i] * li[k][j]).sum())
                    .collect()
            })
            .collect(),
    )
}

fn mul_p(a: &MatP, b: &MatP) -> MatP {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..P).map(|k| a[i][k] * b[k][j]).sum()))
}

/// `A C Bᵀ` for 3×P `A`, `B` and P×P `C`.
fn sandwich(a: &Mat3P, c: &MatP, b: &Mat3P) -> Mat3 {
    std::array::from_fn(|r| {
        std::array::from_fn(|s| {
            let mut sum = 0.0;
            for i in 0..P {
                for j in 0..P {
                    sum += a[r][i] * c[i][j] * b[s][j];
                }
            }
            sum
        })
    })
}

/// `C_ij = ρ_ij σ_i σ_j P_i (X_iᵀ X_j) P_j` (module docs).
fn cross_covariance(i: &FittedRows, j: &FittedRows, sigma_i: f64, sigma_j: f64) -> MatP {
    let (pi_s, s_ij) = shared_row_variance(i, j);
    let own = |f: &FittedRows| {
        f.residual.iter().map(|r| r * r).sum::<f64>() / (f.x.len() - f.free) as f64
    };
    let denominator = (own(i) * own(j)).sqrt();
    let rho = match s_ij {
        Some(s) if denominator > 0.0 => (s / denominator).clamp(-1.0, 1.0),
        _ => 0.0,
    };
    let scale = rho * sigma_i * sigma_j;
    mul_p(&pi_s, &j.p).map(|row| row.map(|v| v * scale))
}

/// `P_i X_iᵀ X_j` and the row variance the two fits' residuals share,
/// `s_ij = r_iᵀ r_j / tr(M_i M_j)` (`None` when the trace is not positive).
fn shared_row_variance(i: &FittedRows, j: &FittedRows) -> (MatP, Option<f64>) {
    let n = i.x.len() as f64;
    let mut s_ij = [[0.0; P]; P];
    for (xi, xj) in i.x.iter().zip(&j.x) {
        for a in 0..P {
            for b in 0..P {
                s_ij[a][b] += xi[a] * xj[b];
            }
        }
    }
    // tr(M_i M_j) = n − p_i − p_j + tr(P_i S_ij P_j S_ji).
    let pi_s = mul_p(&i.p, &s_ij);
    let pj_st = mul_p(&j.p, &transpose_p(&s_ij));
    let trace_hh: f64 = (0..P)
        .map(|a| (0..P).map(|b| pi_s[a][b] * pj_st[b][a]).sum::<f64>())
        .sum();
    let trace_mm = n - (i.free + j.free) as f64 + trace_hh;
    let rr: f64 = i.residual.iter().zip(&j.residual).map(|(a, b)| a * b).sum();
    (pi_s, (trace_mm > 0.0).then(|| rr / trace_mm))
}

/// `C_ij = P_i (Σ_k v_k x_ik x_jkᵀ) P_j` with `v_k` the row noise both fits share, measured (the
/// reference's, module docs).
fn measured_cross_covariance(i: &FittedRows, j: &FittedRows, shared_nt2: &[f64]) -> MatP {
    let mut s_v = [[0.0; P]; P];
    for ((xi, xj), v) in i.x.iter().zip(&j.x).zip(shared_nt2) {
        for a in 0..P {
            for b in 0..P {
                s_v[a][b] += v * xi[a] * xj[b];
            }
        }
    }
    mul_p(&mul_p(&i.p, &s_v), &j.p)
}

fn transpose_p(m: &MatP) -> MatP {
    std::array::from_fn(|i| std::array::from_fn(|j| m[j][i]))
}

/// The sensitivities `A_i = J⁻¹ Σ_k [c_k]×ᵀ R_i G_ik` of every probe's rotation to its parameters
/// (`A_0` for the reference probe, with `R_0 = I`), over every plateau mean.
pub(crate) fn sensitivities(
    samples: &FitSamples,
    fits: &[Fit],
    alignment: &Alignment,
) -> Option<Vec<Mat3P>> {
    let reference = alignment.reference;
    let means = &samples.plateau_means;
    let c: Vec<Vec3> = means
        .iter()
        .map(|m| Some(fits[reference].model.correct(m.vector_nt.get(reference)?)))
        .collect::<Option<_>>()?;
    let mut j = [[0.0; 3]; 3];
    for ck in &c {
        let c2: f64 = ck.iter().map(|v| v * v).sum();
        for a in 0..3 {
            for b in 0..3 {
                j[a][b] += if a == b { c2 } else { 0.0 } - ck[a] * ck[b];
            }
        }
    }
    let j_inverse = spd_inverse(j.iter().map(|r| r.to_vec()).collect())?;
    fits.iter()
        .enumerate()
        .map(|(i, fit)| {
            let r_i = alignment.rotations.get(i)?;
            let mut sum = [[0.0; P]; 3];
            for (m, ck) in means.iter().zip(&c) {
                let (_, g) = fit.model.correct_with_jacobian(m.vector_nt.get(i)?);
                // [c]×ᵀ = −[c]×: row a of −[c]× R_i G.
                let rg: Mat3P = std::array::from_fn(|a| {
                    std::array::from_fn(|p| (0..3).map(|b| r_i[a][b] * g[b][p]).sum())
                });
                for p in 0..P {
                    let v = [rg[0][p], rg[1][p], rg[2][p]];
                    // −c × v
                    sum[0][p] -= ck[1] * v[2] - ck[2] * v[1];
                    sum[1][p] -= ck[2] * v[0] - ck[0] * v[2];
                    sum[2][p] -= ck[0] * v[1] - ck[1] * v[0];
                }
            }
            Some(std::array::from_fn(|a| {
                std::array::from_fn(|p| (0..3).map(|b| j_inverse[a][b] * sum[b][p]).sum())
            }))
        })
        .collect()
}

/// [`propagated_rotation_sigma`] on the pipeline's pieces.
pub(crate) fn propagate(
    samples: &FitSamples,
    fits: &[Fit],
    alignment: &Alignment,
    noise_only: &[Mat3],
    row_noise: Option<&WithinPlateauNoise>,
) -> Option<RotationSigma> {
    let reference = alignment.reference;
    let rows: Vec<FittedRows> = fits
        .iter()
        .enumerate()
        .map(|(i, f)| fitted_rows(samples, f, i))
        .collect::<Option<_>>()?;
    let a = sensitivities(samples, fits, alignment)?;
    // The residual-scatter covariance of every fit, `σ̂² P`, and, when every fit took its σ from
    // the within-plateau noise, the measured one, `P (Σ σ_k² x xᵀ) P` (the fit's without its
    // Birge factor).
    let scatter: Vec<MatP> = fits
        .iter()
        .zip(&rows)
        .map(|(f, r)| r.p.map(|row| row.map(|v| v * f.sigma_nt * f.sigma_nt)))
        .collect();
    let measured: Option<Vec<MatP>> = row_noise.and_then(|_| {
        fits.iter()
            .map(|f| match f.sigma_source {
                SigmaSource::RowNoise { birge_factor, .. } => Some(
                    f.covariance
                        .to_array::<P>()?
                        .map(|row| row.map(|v| v / birge_factor)),
                ),
                SigmaSource::RowScatter => None,
            })
            .collect()
    });
    let rotation = |i: usize, own: &[MatP], c_i0: &MatP| -> Mat3 {
        let a0 = &a[reference];
        let mine = sandwich(&a[i], &own[i], &a[i]);
        let theirs = sandwich(a0, &own[reference], a0);
        let cross = sandwich(&a[i], c_i0, a0);
        std::array::from_fn(|r| {
            std::array::from_fn(|s| mine[r][s] + theirs[r][s] - cross[r][s] - cross[s][r])
        })
    };
    let covariance = (0..fits.len())
        .map(|i| {
            if i == reference {
                return Some([[0.0; 3]; 3]);
            }
            let c_i0 = cross_covariance(
                &rows[i],
                &rows[reference],
                fits[i].sigma_nt,
                fits[reference].sigma_nt,
            );
            let from_scatter = rotation(i, &scatter, &c_i0);
            let fits_part = match (&measured, row_noise) {
                (Some(own), Some(noise)) => {
                    let c_i0 = measured_cross_covariance(
                        &rows[i],
                        &rows[reference],
                        &noise.row_reference_variance_nt2,
                    );
                    let from_noise = rotation(i, own, &c_i0);
                    // The rotation's own Birge factor, where either fit's residuals showed more
                    // than the measured noise: never below the residual-scatter σ then.
                    let factor = if takes_birge_rule(&fits[i]) || takes_birge_rule(&fits[reference])
                    {
                        (trace(&from_scatter) / trace(&from_noise)).max(1.0)
                    } else {
                        1.0
                    };
                    if factor.is_finite() {
                        from_noise.map(|row| row.map(|v| v * factor))
                    } else {
                        from_scatter
                    }
                }
                _ => from_scatter,
            };
            let noise = noise_only.get(i)?;
            Some(std::array::from_fn(|r| {
                std::array::from_fn(|s| fits_part[r][s] + noise[r][s])
            }))
        })
        .collect::<Option<_>>()?;
    Some(RotationSigma::from_covariance(covariance))
}

/// Whether the rotations that involve `fit` take the Birge rule: its σ is scaled always, or was
/// scaled up because its residuals scatter more than the measured noise.
fn takes_birge_rule(fit: &Fit) -> bool {
    match fit.sigma_source {
        SigmaSource::RowNoise {
            rule: BirgeRule::Always,
            ..
        } => true,
        SigmaSource::RowNoise { birge_factor, .. } => birge_factor > 1.0,
        SigmaSource::RowScatter => false,
    }
}

fn trace(m: &Mat3) -> f64 {
    m[0][0] + m[1][1] + m[2][2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{CalibrateOptions, calibrate_session};
    use fluxcal_align::{AlignOptions, align};
    use fluxcal_sim::{LabConfig, simulate_lab};

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn small_inverse_is_an_inverse() {
        let m = vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, -0.2],
            vec![0.5, -0.2, 2.0],
        ];
        let inv = spd_inverse(m.clone()).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| m[i][k] * inv[k][j]).sum();
                assert!((p - f64::from(u8::from(i == j))).abs() < 1e-14, "{p}");
            }
        }
        assert!(spd_inverse(vec![vec![1.0, 1.0], vec![1.0, 1.0]]).is_none());
    }

    /// With the within-plateau noise scaled always (`--sigma-scaling always`), every rotation σ
    /// is at least its residual-scatter value; by default, where both fits pass the χ² test, it
    /// is the measured-noise one, which may be below (seeds 3 and 4, 20 attitudes).
    #[test]
    fn the_rotation_sigma_is_below_the_residual_scatter_one_only_where_the_fits_pass() {
        for seed in [3, 4] {
            let config = LabConfig::default_gradiometer()
                .with_attitude_count(20)
                .with_seed(seed);
            let sim = simulate_lab(&config).unwrap();
            for rule in [BirgeRule::Always, BirgeRule::WhenInconsistent] {
                let options = CalibrateOptions {
                    bootstrap_replicates: 0,
                    birge_rule: rule,
                    ..CalibrateOptions::default()
                };
                let cal = calibrate_session(&sim.session, &options).unwrap();
                let noise = cal.within_plateau_noise.as_ref().expect("measured");
                let a = cal.alignment.as_ref().unwrap();
                let zero = vec![[[0.0; 3]; 3]; a.rotations.len()];
                let with = propagate(&cal.samples, &cal.fits, a, &zero, Some(noise)).unwrap();
                let without = propagate(&cal.samples, &cal.fits, a, &zero, None).unwrap();
                for i in 1..a.rotations.len() {
                    let (w, s) = (with.sigma_rad[i], without.sigma_rad[i]);
                    let scaled = takes_birge_rule(&cal.fits[i]) || takes_birge_rule(&cal.fits[0]);
                    assert_eq!(scaled, rule == BirgeRule::Always, "seed {seed} probe {i}");
                    if scaled {
                        assert!(
                            w >= s * (1.0 - 1e-12),
                            "seed {seed} probe {i}: {w:e} < {s:e}"
                        );
                    }
                    assert!(
                        (0.5 * s..2.0 * s).contains(&w),
                        "seed {seed} probe {i}: {w:e} against {s:e}"
                    );
                }
            }
        }
    }

    /// The sensitivity `A_i` against a realignment after a small change of one probe's
    /// parameters: first order, so the two agree to the change's square.
    #[test]
    fn sensitivities_predict_the_rotation_change() {
        let config = LabConfig::default_gradiometer()
            .with_attitude_count(20)
            .with_seed(3);
        let sim = simulate_lab(&config).unwrap();
        let options = CalibrateOptions {
            bootstrap_replicates: 0,
            ..CalibrateOptions::default()
        };
        let cal = calibrate_session(&sim.session, &options).unwrap();
        let a = cal.alignment.as_ref().unwrap();
        let sens = sensitivities(&cal.samples, &cal.fits, a).unwrap();
        let realign = |probe: usize, dp: &[f64; P]| -> Vec<Mat3> {
            let means: Vec<Vec<Vec3>> = cal
                .fits
                .iter()
                .enumerate()
                .map(|(i, f)| {
                    let mut p = f.model.to_params();
                    if i == probe {
                        for (x, d) in p.iter_mut().zip(dp) {
                            *x += d;
                        }
                    }
                    let model = ErrorModel::from_params(&p);
                    cal.samples
                        .plateau_means
                        .iter()
                        .map(|m| model.correct(&m.vector_nt[i]))
                        .collect()
                })
                .collect();
            let slices: Vec<&[Vec3]> = means.iter().map(Vec::as_slice).collect();
            align(&slices, a.reference, &AlignOptions::default())
                .unwrap()
                .rotations
        };
        for probe in [0, 2] {
            for parameter in [0, 4, 5, 7] {
                let mut dp = [0.0; P];
                dp[parameter] = if parameter < 6 { 1e-5 } else { 0.5 };
                let moved = realign(probe, &dp);
                let other = if probe == 0 { 1 } else { probe };
                let got = rotation_vector(&mat_mul(&moved[other], &transpose(&a.rotations[other])));
                // Probe i's rotation moves by A_i δp_i; the reference's parameters move every
                // other probe's rotation by −A_0 δp_0.
                let sign = if probe == 0 { -1.0 } else { 1.0 };
                let want: Vec3 =
                    std::array::from_fn(|c| sign * sens[probe][c][parameter] * dp[parameter]);
                let size = norm(&want);
                assert!(size > 1e-9, "probe {probe} p{parameter}: {want:?}");
                let miss = norm(&std::array::from_fn(|c| got[c] - want[c]));
                assert!(
                    miss < 1e-3 * size,
                    "probe {probe} p{parameter}: {got:?} vs {want:?}"
                );
            }
        }
    }
}
