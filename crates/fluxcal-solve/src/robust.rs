//! Huber M-estimation by iteratively re-weighted least squares (docs/solver.md, "Robust").
//!
//! Start from the least-squares fit; then repeat: residual scale `s = 1.4826·MAD(r)`, threshold
//! `c = k·s`, weights `wₙ = min(1, c/|rₙ|)`, weighted Levenberg-Marquardt from the current
//! estimate; stop when a stage moves the fitted residuals by less than 1e-6 of their norm.

use crate::data::{Data, median};
use crate::error::SolveError;
use crate::gauss_newton::{Evaluation, GnOutcome, levenberg_marquardt};
use crate::kernel::Kernel;
use crate::types::{FitOptions, RobustReport};

/// 1/Φ⁻¹(3/4): makes the MAD a consistent estimate of σ for Gaussian noise.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Re-weighting stages at most.
const MAX_STAGES: usize = 50;
/// A stage that moves the column-scaled parameters by less than this fraction of the weighted
/// residual norm ends the iteration.
const STAGE_TOLERANCE: f64 = 1e-6;

/// The robust fit: the last stage, its threshold and the report.
pub(crate) struct RobustOutcome<const P: usize> {
    pub stage: GnOutcome<P>,
    pub threshold_nt: f64,
    pub report: RobustReport,
}

/// The robust residual scale and the Huber threshold at parameters `p`, plus the weights.
fn weights_at<K: Kernel<P>, const P: usize>(
    data: &Data,
    params: &[f64; P],
    k: f64,
) -> Result<(f64, f64, Vec<f64>), SolveError> {
    let kernel = K::new(params).ok_or_else(|| SolveError::Numerical {
        what: "the robust iteration left the valid parameter range".into(),
    })?;
    let residuals: Vec<f64> = data
        .bm
        .iter()
        .zip(data.b0.iter())
        .map(|(bm, &b0)| kernel.residual(bm, b0))
        .collect();
    let mut work = residuals.clone();
    let centre = median(&mut work);
    for (w, r) in work.iter_mut().zip(&residuals) {
        *w = (r - centre).abs();
    }
    let mut b0 = data.b0.to_vec();
    // A floor keeps noise-free data (MAD = 0) from dividing by zero: 1e-12 of the field.
    let floor = 1e-12 * median(&mut b0);
    let scale = (MAD_TO_SIGMA * median(&mut work)).max(floor);
    let threshold = k * scale;
    let weights = residuals
        .iter()
        .map(|r| {
            if r.abs() > threshold {
                threshold / r.abs()
            } else {
                1.0
            }
        })
        .collect();
    Ok((scale, threshold, weights))
}

pub(crate) fn huber<K: Kernel<P>, const P: usize>(
    data: &Data,
    start: [f64; P],
    k: f64,
    options: &FitOptions,
    initial: Option<Evaluation<P>>,
) -> Result<RobustOutcome<P>, SolveError> {
    let mut stage = levenberg_marquardt::<K, P>(data, None, start, options, initial)?;
    let mut iterations = stage.convergence.iterations;
    let mut stages = 0;
    while stages < MAX_STAGES {
        stages += 1;
        let (_, _, weights) = weights_at::<K, P>(data, &stage.params, k)?;
        let next = levenberg_marquardt::<K, P>(data, Some(&weights), stage.params, options, None)?;
        iterations += next.convergence.iterations;
        let moved: f64 = (0..P)
            .map(|j| (next.eval.jtj[j][j].sqrt() * (next.params[j] - stage.params[j])).powi(2))
            .sum::<f64>()
            .sqrt();
        let limit = STAGE_TOLERANCE * next.eval.cost.sqrt();
        stage = next;
        if !(moved > limit) {
            break;
        }
    }
    let (scale, threshold, weights) = weights_at::<K, P>(data, &stage.params, k)?;
    let down = weights.iter().filter(|&&w| w < 1.0).count();
    stage.convergence.iterations = iterations;
    Ok(RobustOutcome {
        stage,
        threshold_nt: threshold,
        report: RobustReport {
            downweighted_fraction: down as f64 / data.len().max(1) as f64,
            scale_nt: scale,
            irls_iterations: stages,
        },
    })
}
