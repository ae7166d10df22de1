//! The joint gradiometer fit (`--alignment joint`): every probe's nine parameters and the rotations
//! of the probes into the reference probe's frame in one Gauss-Newton, started from the two-step
//! result (each probe's fit, then the aligner).
//!
//! The residuals are those two steps' own, each divided by its noise:
//!
//! ```text
//! scalar row  (probe i, fitted row k):  (|L_i Bm_ik − b_i| − B0_k) / σ_i            σ_i the fit's σ̂
//! vector row  (probe i ≠ ref, epoch k): (R_i c_i(Bm_ik) − c_ref(Bm_ref,k)) / σ_r,i   σ_r,i the aligner's
//! ```
//!
//! `c_i = L_i Bm − b_i` the calibrated vector, the epochs those the aligner saw (the plateau
//! means; a session fitted sample by sample is refused: its rows share the interpolated
//! reference's noise over time, which this covariance does not model). Each rotation is
//! `R_i = R0_i exp([ω_i]×)` about the current estimate (re-based after every step), so the
//! unknowns are the parameters and three small angles per probe; `∂(R_i c_i)/∂ω_i = −R_i [c_i]×`.
//! A rotation's covariance is mapped into the common frame (`δ = R_i ω_i`), the aligner's
//! convention.
//!
//! Every probe's scalar row k is against the same reference reading, so their noise is shared:
//! counted as independent, n probes average the reference noise n times over (`(JᵀJ)⁻¹` gave the
//! demo session's θ a σ half the two-step one, with 4 probes). The rows are weighted as
//! independent, and the covariance is the sandwich `N⁻¹ (Jᵀ C J) N⁻¹`, `N = JᵀJ`, `C` carrying
//! `Σ_ij = r_iᵀ r_j / (N − p)` of the two-step fits' residuals across probes between the scalar
//! rows of one plateau (where every probe's rows are the same plateaus; otherwise `C = I`).
//! Monte Carlo against two-step: docs/solvers.md.

use fluxcal_align::{Alignment, DifferenceStats, rotation_from_small_angles};
use fluxcal_model::linalg::{mat_mul, mat_vec, norm, transpose};
use fluxcal_model::{ErrorModel, Mat3, ParameterMatrix, ParameterSigma, Vec3};
use fluxcal_prep::{FitSamples, SampleMode};
use fluxcal_solve::{Fit, Reference, Samples, field_error};

use super::alignment_sigma::spd_inverse;

const P: usize = ErrorModel::N_PARAMETERS;
/// Gauss-Newton steps at most (the start is the two-step result, close to the solution).
const MAX_ITERATIONS: usize = 20;
/// Stop when no unknown moves by more than this fraction of its σ.
const STEP_OVER_SIGMA: f64 = 1e-6;

/// What the joint fit did.
#[derive(Clone, Debug, PartialEq)]
pub struct JointReport {
    /// Gauss-Newton steps taken.
    pub iterations: usize,
    /// Whether the last step was below the tolerance.
    pub converged: bool,
    /// `χ² / ν` of the weighted residuals at the solution (≈ 1 when the weights are right).
    pub chi2_per_dof: f64,
    /// Rows: scalar rows of every probe plus three per epoch and non-reference probe.
    pub rows: usize,
    /// Unknowns: every probe's estimated parameters plus three per non-reference probe.
    pub unknowns: usize,
}

/// Why the joint fit could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum JointError {
    /// A fit of a model other than the static one (the joint fit knows its nine parameters).
    #[error("--alignment joint fits the nine-parameter model only; use --alignment two-step")]
    Model,
    /// The session was not fitted on plateau means: its rows are correlated in time (the
    /// reference is interpolated between epochs), which the joint covariance does not model.
    #[error(
        "--alignment joint needs a session fitted on plateau means (mode plateaus); this one was \
         fitted sample by sample: use --alignment two-step, or --mode plateaus if it has 20 static \
         plateaus"
    )]
    NotPlateaus,
    /// The joint normal matrix is singular (or the residuals not finite).
    #[error(
        "the joint fit's normal matrix is singular: the data do not determine every probe's \
         parameters and rotation together; use --alignment two-step"
    )]
    Singular,
}

/// One probe's rows: what its fit and the aligner used.
struct ProbeRows<'a> {
    fit_vector_nt: &'a [Vec3],
    fit_reference_nt: &'a [f64],
    epochs_nt: Vec<Vec3>,
    free: std::ops::Range<usize>,
    scalar_sigma_nt: f64,
    vector_sigma_nt: f64,
}

/// The vectors the aligner saw for `probe`: the plateau means.
fn epochs(samples: &FitSamples, probe: usize) -> Vec<Vec3> {
    samples
        .plateau_means
        .iter()
        .filter_map(|m| m.vector_nt.get(probe).copied())
        .collect()
}

/// Refines `fits` and `alignment` (the two-step result) in place by the joint fit; on an error
/// both are left as they were.
pub(crate) fn refine(
    samples: &FitSamples,
    fits: &mut [Fit],
    alignment: &mut Alignment,
) -> Result<JointReport, JointError> {
    if samples.report.mode != SampleMode::Plateaus {
        return Err(JointError::NotPlateaus);
    }
    let reference = alignment.reference;
    let rows: Vec<ProbeRows> = fits
        .iter()
        .enumerate()
        .map(|(i, f)| {
            if f.model_kind.count() != P {
                return Err(JointError::Model);
            }
            Ok(ProbeRows {
                fit_vector_nt: &samples.probes[i].vector_nt,
                fit_reference_nt: &samples.probes[i].reference_nt,
                epochs_nt: epochs(samples, i),
                free: f.model_kind.estimated(),
                scalar_sigma_nt: f.sigma_nt,
                vector_sigma_nt: alignment.residual_rms_nt[i],
            })
        })
        .collect::<Result<_, _>>()?;
    let usable = |s: f64| s.is_finite() && s > 0.0;
    if rows
        .iter()
        .enumerate()
        .any(|(i, r)| !usable(r.scalar_sigma_nt) || (i != reference && !usable(r.vector_sigma_nt)))
    {
        return Err(JointError::Singular);
    }
    let shared_noise = shared_scalar_noise(&rows, fits);
    let layout = Layout::new(&rows, reference);
    let mut params: Vec<[f64; P]> = fits.iter().map(|f| f.model.to_params()).collect();
    let mut rotations = alignment.rotations.clone();

    let mut iterations = 0;
    let mut converged = false;
    let mut system = normal_system(
        &rows,
        shared_noise.as_ref(),
        &layout,
        &params,
        &rotations,
        reference,
    );
    let mut inverse = spd_inverse(system.normal.clone()).ok_or(JointError::Singular)?;
    while iterations < MAX_ITERATIONS {
        let step: Vec<f64> = (0..layout.unknowns)
            .map(|a| {
                -(0..layout.unknowns)
                    .map(|b| inverse[a][b] * system.gradient[b])
                    .sum::<f64>()
            })
            .collect();
        iterations += 1;
        apply_step(
            &rows,
            &layout,
            &step,
            &mut params,
            &mut rotations,
            reference,
        );
        let largest = (0..layout.unknowns)
            .map(|a| step[a].abs() / inverse[a][a].sqrt())
            .fold(0.0f64, f64::max);
        system = normal_system(
            &rows,
            shared_noise.as_ref(),
            &layout,
            &params,
            &rotations,
            reference,
        );
        inverse = spd_inverse(system.normal.clone()).ok_or(JointError::Singular)?;
        if largest < STEP_OVER_SIGMA {
            converged = true;
            break;
        }
    }
    if !system.chi2.is_finite() {
        return Err(JointError::Singular);
    }
    // The sandwich N⁻¹ (Jᵀ C J) N⁻¹: the scalar rows are weighted as independent, their noise
    // shared through the reference is not.
    let n = layout.unknowns;
    let left: Vec<Vec<f64>> = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| (0..n).map(|c| inverse[a][c] * system.meat[c][b]).sum())
                .collect()
        })
        .collect();
    let inverse: Vec<Vec<f64>> = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| (0..n).map(|c| left[a][c] * inverse[c][b]).sum())
                .collect()
        })
        .collect();

    for (i, fit) in fits.iter_mut().enumerate() {
        let model = ErrorModel::from_params(&params[i]);
        let offset = layout.offsets[i];
        let cov = ParameterMatrix::from_fn(P, |a, b| {
            match (rows[i].free.contains(&a), rows[i].free.contains(&b)) {
                (true, true) => {
                    inverse[offset + a - rows[i].free.start][offset + b - rows[i].free.start]
                }
                _ => 0.0,
            }
        });
        let sigma: [f64; P] = std::array::from_fn(|a| cov[a][a].max(0.0).sqrt());
        fit.correlation = ParameterMatrix::from_fn(P, |a, b| {
            if sigma[a] > 0.0 && sigma[b] > 0.0 {
                cov[a][b] / (sigma[a] * sigma[b])
            } else {
                0.0
            }
        });
        fit.std_error = ParameterSigma::from_array(&sigma);
        fit.covariance = cov;
        let s = Samples {
            vector_nt: rows[i].fit_vector_nt,
            reference: Reference::PerSample(rows[i].fit_reference_nt),
            cluster: None,
            temperature_c: None,
        };
        fit.after = field_error(&model, &s);
        fit.model = model;
        fit.sigma_source = fluxcal_solve::SigmaSource::RowScatter;
    }
    let calibrated: Vec<Vec<Vec3>> = rows
        .iter()
        .zip(&params)
        .map(|(r, p)| {
            let m = ErrorModel::from_params(p);
            r.epochs_nt.iter().map(|bm| m.correct(bm)).collect()
        })
        .collect();
    for i in 0..fits.len() {
        if i == reference {
            continue;
        }
        let o = layout.rotation_offsets[i];
        let c_omega: Mat3 = std::array::from_fn(|a| std::array::from_fn(|b| inverse[o + a][o + b]));
        let r = rotations[i];
        let cov = mat_mul(&mat_mul(&r, &c_omega), &transpose(&r));
        alignment.sigma_rad[i] = (cov[0][0] + cov[1][1] + cov[2][2]).max(0.0).sqrt();
        alignment.rotation_covariance[i] = cov;
        alignment.rotations[i] = r;
        let rotated: Vec<Vec3> = calibrated[i].iter().map(|c| mat_vec(&r, c)).collect();
        alignment.before[i] =
            DifferenceStats::of_differences(&calibrated[i], &calibrated[reference]);
        alignment.after[i] = DifferenceStats::of_differences(&rotated, &calibrated[reference]);
    }
    let dof = system.rows.saturating_sub(layout.unknowns).max(1);
    Ok(JointReport {
        iterations,
        converged,
        chi2_per_dof: system.chi2 / dof as f64,
        rows: system.rows,
        unknowns: layout.unknowns,
    })
}

/// Where each probe's unknowns sit in the joint vector.
struct Layout {
    /// Start of probe i's estimated parameters.
    offsets: Vec<usize>,
    /// Start of probe i's three angles (unused for the reference probe).
    rotation_offsets: Vec<usize>,
    unknowns: usize,
}

impl Layout {
    fn new(rows: &[ProbeRows], reference: usize) -> Self {
        let mut next = 0;
        let offsets = rows
            .iter()
            .map(|r| {
                let o = next;
                next += r.free.len();
                o
            })
            .collect();
        let rotation_offsets = (0..rows.len())
            .map(|i| {
                let o = next;
                if i != reference {
                    next += 3;
                }
                o
            })
            .collect();
        Layout {
            offsets,
            rotation_offsets,
            unknowns: next,
        }
    }
}

/// `JᵀJ`, `Jᵀr` and `rᵀr` of the weighted residuals at the current estimate.
struct NormalSystem {
    normal: Vec<Vec<f64>>,
    /// `Jᵀ C J` with `C` the weighted residuals' covariance (the sandwich's middle).
    meat: Vec<Vec<f64>>,
    gradient: Vec<f64>,
    chi2: f64,
    rows: usize,
}

impl NormalSystem {
    /// Adds `covariance · dₐ d_bᵀ` to the sandwich's middle for two rows of shared noise
    /// (`dₐ ≠ d_b`, both orders).
    fn add_shared(&mut self, covariance: f64, da: &[(usize, f64)], db: &[(usize, f64)]) {
        for &(a, x) in da {
            for &(b, y) in db {
                self.meat[a][b] += covariance * x * y;
                self.meat[b][a] += covariance * x * y;
            }
        }
    }

    /// Adds one residual `r` whose non-zero derivatives are `(index, value)` pairs.
    fn add(&mut self, r: f64, derivatives: &[(usize, f64)]) {
        for &(a, da) in derivatives {
            self.gradient[a] += da * r;
            for &(b, db) in derivatives {
                self.normal[a][b] += da * db;
                self.meat[a][b] += da * db;
            }
        }
        self.chi2 += r * r;
        self.rows += 1;
    }
}

fn normal_system(
    rows: &[ProbeRows],
    shared_noise: Option<&Vec<Vec<f64>>>,
    layout: &Layout,
    params: &[[f64; P]],
    rotations: &[Mat3],
    reference: usize,
) -> NormalSystem {
    let n = layout.unknowns;
    let mut s = NormalSystem {
        normal: vec![vec![0.0; n]; n],
        meat: vec![vec![0.0; n]; n],
        gradient: vec![0.0; n],
        chi2: 0.0,
        rows: 0,
    };
    let models: Vec<ErrorModel> = params.iter().map(ErrorModel::from_params).collect();
    let mut derivatives = Vec::with_capacity(rows.len() * P + 3);
    let epochs = rows[0].fit_vector_nt.len();
    let shared = match shared_noise {
        Some(c) if rows.iter().all(|r| r.fit_vector_nt.len() == epochs) => Some(c),
        _ => None,
    };
    let mut weighted: Vec<Vec<(usize, f64)>> = vec![Vec::new(); rows.len()];
    for k in 0..rows
        .iter()
        .map(|r| r.fit_vector_nt.len())
        .max()
        .unwrap_or(0)
    {
        for (i, r) in rows.iter().enumerate() {
            if k >= r.fit_vector_nt.len() {
                continue;
            }
            let w = 1.0 / r.scalar_sigma_nt;
            let (residual, d) = scalar_row(r, &models[i], layout.offsets[i], k);
            weighted[i] = d.iter().map(|&(j, v)| (j, v * w)).collect();
            s.add(residual * w, &weighted[i]);
        }
        if let Some(c) = shared {
            for i in 0..rows.len() {
                for j in 0..i {
                    let w = c[i][j] / (rows[i].scalar_sigma_nt * rows[j].scalar_sigma_nt);
                    s.add_shared(w, &weighted[i], &weighted[j]);
                }
            }
        }
    }
    let base = &rows[reference];
    for (i, r) in rows.iter().enumerate() {
        if i == reference {
            continue;
        }
        let w = 1.0 / r.vector_sigma_nt;
        let rot = &rotations[i];
        for (bm_i, bm_0) in r.epochs_nt.iter().zip(&base.epochs_nt) {
            let (c_i, g_i) = models[i].correct_with_jacobian(bm_i);
            let (c_0, g_0) = models[reference].correct_with_jacobian(bm_0);
            let rc = mat_vec(rot, &c_i);
            // −R [c]×: column m of [c]× is c × e_m.
            let cross: Mat3 = [
                [0.0, -c_i[2], c_i[1]],
                [c_i[2], 0.0, -c_i[0]],
                [-c_i[1], c_i[0], 0.0],
            ];
            let d_omega = mat_mul(rot, &cross);
            for a in 0..3 {
                derivatives.clear();
                for j in r.free.clone() {
                    let d: f64 = (0..3).map(|b| rot[a][b] * g_i[b][j]).sum();
                    derivatives.push((layout.offsets[i] + j - r.free.start, d * w));
                }
                for j in base.free.clone() {
                    derivatives.push((
                        layout.offsets[reference] + j - base.free.start,
                        -g_0[a][j] * w,
                    ));
                }
                for (m, d) in d_omega[a].iter().enumerate() {
                    derivatives.push((layout.rotation_offsets[i] + m, -d * w));
                }
                s.add((rc[a] - c_0[a]) * w, &derivatives);
            }
        }
    }
    s
}

/// Probe `r`'s scalar row `k`: `|c| − B0` and its derivatives (joint indices from `offset`).
fn scalar_row(
    r: &ProbeRows,
    model: &ErrorModel,
    offset: usize,
    k: usize,
) -> (f64, Vec<(usize, f64)>) {
    let (c, g) = model.correct_with_jacobian(&r.fit_vector_nt[k]);
    let m = norm(&c);
    let d = r
        .free
        .clone()
        .map(|j| {
            let d: f64 = (0..3).map(|a| c[a] * g[a][j]).sum::<f64>() / m;
            (offset + j - r.free.start, d)
        })
        .collect();
    (m - r.fit_reference_nt[k], d)
}

/// `Σ_ij = r_iᵀ r_j / (N − p)` of the two-step residuals across probes, when every probe's rows
/// are the same epochs (same reference values).
fn shared_scalar_noise(rows: &[ProbeRows], fits: &[Fit]) -> Option<Vec<Vec<f64>>> {
    let epochs = rows[0].fit_reference_nt.len();
    let same_epochs = rows.iter().all(|r| {
        r.fit_reference_nt.len() == epochs
            && r.fit_reference_nt
                .iter()
                .zip(rows[0].fit_reference_nt)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    });
    let dof = epochs.saturating_sub(P);
    if rows.len() < 2 || !same_epochs || dof == 0 {
        return None;
    }
    let residuals: Vec<Vec<f64>> = rows
        .iter()
        .zip(fits)
        .map(|(r, f)| {
            (0..epochs)
                .map(|k| scalar_row(r, &f.model, 0, k).0)
                .collect()
        })
        .collect();
    Some(
        residuals
            .iter()
            .map(|a| {
                residuals
                    .iter()
                    .map(|b| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / dof as f64)
                    .collect()
            })
            .collect(),
    )
}

fn apply_step(
    rows: &[ProbeRows],
    layout: &Layout,
    step: &[f64],
    params: &mut [[f64; P]],
    rotations: &mut [Mat3],
    reference: usize,
) {
    for (i, r) in rows.iter().enumerate() {
        let o = layout.offsets[i];
        for (k, j) in r.free.clone().enumerate() {
            params[i][j] += step[o + k];
        }
        if i != reference {
            let o = layout.rotation_offsets[i];
            let omega = [step[o], step[o + 1], step[o + 2]];
            rotations[i] = mat_mul(&rotations[i], &rotation_from_small_angles(&omega));
        }
    }
}

/// How the probes of a gradiometer are calibrated and aligned (`fluxcal calibrate --alignment`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AlignmentMethod {
    /// Each probe's fit, then the rotations from the calibrated vectors (default).
    #[default]
    TwoStep,
    /// The two-step result refined by one Gauss-Newton over every probe's parameters and the
    /// rotations together (docs/solvers.md, "Joint against two-step").
    Joint,
}

/// The pipeline's step after the two-step alignment and its σ: with [`AlignmentMethod::Joint`]
/// the fits and the alignment are refined together and the uncertainty is the joint fit's;
/// otherwise (or without an alignment) nothing changes.
pub(crate) fn after_two_step(
    method: AlignmentMethod,
    samples: &FitSamples,
    fits: &mut [Fit],
    alignment: Option<&mut Alignment>,
    uncertainty: Option<super::AlignmentUncertainty>,
    warnings: &mut Vec<String>,
) -> Result<Option<super::AlignmentUncertainty>, JointError> {
    let (AlignmentMethod::Joint, Some(alignment)) = (method, alignment) else {
        return Ok(uncertainty);
    };
    let (noise_only_sigma_rad, noise_only_covariance) = match uncertainty {
        Some(u) => (u.noise_only_sigma_rad, u.noise_only_covariance),
        None => (
            alignment.sigma_rad.clone(),
            alignment.rotation_covariance.clone(),
        ),
    };
    let report = refine(samples, fits, alignment)?;
    if !report.converged {
        warnings.push(format!(
            "the joint fit did not converge in {} steps; its result may be off (--alignment two-step gives the separate fits)",
            report.iterations
        ));
    }
    Ok(Some(super::AlignmentUncertainty {
        method: super::AlignmentSigmaMethod::Joint,
        replicates: 0,
        replicates_failed: 0,
        sigma_rad: alignment.sigma_rad.clone(),
        covariance: alignment.rotation_covariance.clone(),
        noise_only_sigma_rad,
        noise_only_covariance,
    }))
}
