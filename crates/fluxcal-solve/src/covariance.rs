//! The parameters' covariance at the solution (docs/solver.md, "Uncertainty").
//!
//! - Least squares: `Σ = σ̂² (JᵀJ)⁻¹`, `σ̂² = Σ rₙ² / (N − p)`.
//! - With clusters or Huber weights, a sandwich `Σ = A⁻¹ B A⁻¹ · f`, with `A = Σ ψ′(rₙ) gₙ gₙᵀ`
//!   (`ψ′ = 1` for least squares) and `B = Σ_g s_g s_gᵀ`, `s_g = Σ_{n∈g} ψ(rₙ) gₙ` (one sample
//!   per group without clusters). `f = G/(G−1)·(N−1)/(N−p)` for G clusters, `N/(N−p)` otherwise.

use std::collections::HashMap;

use fluxcal_model::ParameterMatrix;

use crate::data::Data;
use crate::dense::{spd_inverse, symmetrize};
use crate::error::{Degeneracy, SolveError};
use crate::gauss_newton::{Evaluation, for_each_sample};
use crate::kernel::Kernel;
use crate::types::ResidualStats;

/// The covariance of the fitted parameters and the residual scale.
pub(crate) struct Uncertainty<const P: usize> {
    pub covariance: [[f64; P]; P],
    /// `sqrt(Σ ψ(rₙ)² / (N − p))` (nT); ψ(r) = r for least squares.
    pub sigma_nt: f64,
    /// `|rₙ|` at the solution (the fit's `after`).
    pub after: ResidualStats,
}

/// Huber's ψ and ψ′ with threshold `c` (`None`: least squares).
#[inline(always)]
fn psi(r: f64, c: Option<f64>) -> (f64, f64) {
    match c {
        Some(c) if r.abs() > c => (c * r.signum(), 0.0),
        _ => (r, 1.0),
    }
}

/// The covariance at the solution. `at_solution`, the unweighted evaluation at the same
/// parameters, saves the pass over the data for the classical covariance (no clusters, no Huber).
pub(crate) fn uncertainty<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    huber_threshold: Option<f64>,
    at_solution: Option<&Evaluation<P>>,
) -> Result<Uncertainty<P>, SolveError> {
    let n = data.len();
    if n <= P {
        return Err(SolveError::TooFewSamples { n, needed: P + 1 });
    }
    let dof = (n - P) as f64;
    if data.cluster.is_none()
        && huber_threshold.is_none()
        && let Some(e) = at_solution
    {
        let a_inv = spd_inverse(&e.jtj).ok_or_else(|| singular(n, P))?;
        let sigma2 = e.cost / dof;
        return Ok(Uncertainty {
            covariance: a_inv.map(|row| row.map(|x| x * sigma2)),
            sigma_nt: sigma2.sqrt(),
            after: ResidualStats {
                rms_nt: (e.cost / n as f64).sqrt(),
                max_nt: e.max_abs_residual,
            },
        });
    }
    let mut a = [[0.0; P]; P];
    let mut b = [[0.0; P]; P];
    let mut sum_psi2 = 0.0;
    // Per-cluster score sums, in order of first appearance (deterministic).
    let mut index: HashMap<u32, usize> = HashMap::new();
    let mut scores: Vec<[f64; P]> = Vec::new();
    let clusters = data.cluster;
    let mut sample = 0usize;
    let (mut ss, mut max) = (0.0, 0.0f64);
    for_each_sample(data, None, |bm, b0, _| {
        let (r, g) = kernel.eval(bm, b0);
        ss += r * r;
        max = max.max(r.abs());
        let (p, dp) = psi(r, huber_threshold);
        sum_psi2 += p * p;
        for i in 0..P {
            for j in i..P {
                a[i][j] += dp * g[i] * g[j];
            }
        }
        match clusters.and_then(|c| c.get(sample)) {
            Some(&id) => {
                let k = *index.entry(id).or_insert_with(|| {
                    scores.push([0.0; P]);
                    scores.len() - 1
                });
                if let Some(s) = scores.get_mut(k) {
                    for (si, gi) in s.iter_mut().zip(g) {
                        *si += p * gi;
                    }
                }
            }
            None if huber_threshold.is_some() => {
                for i in 0..P {
                    for j in i..P {
                        b[i][j] += p * p * g[i] * g[j];
                    }
                }
            }
            None => {}
        }
        sample += 1;
    });
    symmetrize(&mut a);
    let sigma2 = sum_psi2 / dof;
    let a_inv = spd_inverse(&a).ok_or_else(|| singular(n, P))?;
    let factor = if clusters.is_some() {
        let groups = scores.len();
        if groups < 2 {
            return Err(SolveError::InvalidOption {
                option: crate::FitOption::Cluster,
                reason: "all samples share one group; the cluster-robust covariance needs at least two (and should have many more than the parameters)".into(),
            });
        }
        for s in &scores {
            for i in 0..P {
                for j in i..P {
                    b[i][j] += s[i] * s[j];
                }
            }
        }
        let g = groups as f64;
        g / (g - 1.0) * (n as f64 - 1.0) / dof
    } else {
        n as f64 / dof
    };
    let covariance = if clusters.is_none() && huber_threshold.is_none() {
        let mut c = a_inv;
        for row in c.iter_mut() {
            for x in row.iter_mut() {
                *x *= sigma2;
            }
        }
        c
    } else {
        symmetrize(&mut b);
        sandwich(&a_inv, &b, factor)
    };
    Ok(Uncertainty {
        covariance,
        sigma_nt: sigma2.sqrt(),
        after: ResidualStats {
            rms_nt: (ss / n as f64).sqrt(),
            max_nt: max,
        },
    })
}

/// The normal matrix at the solution is singular: not every parameter is determined.
fn singular(n: usize, p: usize) -> SolveError {
    SolveError::Unidentifiable {
        reason: Degeneracy::IllConditioned,
        model: if p == 3 {
            crate::ModelKind::OffsetsOnly
        } else {
            crate::ModelKind::Full
        },
        n_samples: n,
        direction_eigenvalues: [f64::NAN; 3],
        spread_eigenvalues: [f64::NAN; 3],
        raw_direction_eigenvalues: [f64::NAN; 3],
        condition_number: f64::NAN,
        offsets_condition_number: f64::NAN,
        design_ratio: f64::NAN,
        direction_design_ratio: f64::NAN,
    }
}

/// `f · A⁻¹ B A⁻¹`, symmetrised.
fn sandwich<const P: usize>(a_inv: &[[f64; P]; P], b: &[[f64; P]; P], f: f64) -> [[f64; P]; P] {
    let mut tmp = [[0.0; P]; P];
    for i in 0..P {
        for j in 0..P {
            tmp[i][j] = (0..P).map(|k| a_inv[i][k] * b[k][j]).sum();
        }
    }
    let mut out = [[0.0; P]; P];
    for i in 0..P {
        for j in i..P {
            let v: f64 = (0..P).map(|k| tmp[i][k] * a_inv[k][j]).sum::<f64>() * f;
            out[i][j] = v;
            out[j][i] = v;
        }
    }
    out
}

/// Standard errors and correlations of a covariance (zero rows stay zero).
pub(crate) fn std_and_correlation(cov: &ParameterMatrix) -> (Vec<f64>, ParameterMatrix) {
    let std: Vec<f64> = cov.diagonal().iter().map(|v| v.max(0.0).sqrt()).collect();
    let corr = ParameterMatrix::from_fn(cov.dim(), |i, j| {
        if std[i] > 0.0 && std[j] > 0.0 {
            cov[i][j] / (std[i] * std[j])
        } else {
            0.0
        }
    });
    (std, corr)
}
