//! Gauss-Newton with Levenberg-Marquardt damping on the physical parameters, minimising
//! `Σ wₙ (|Bt(n)| − B0(n))²` (docs/solver.md, "Gauss-Newton").
//!
//! Each step solves the column-scaled damped problem `min |J S δ̃ + r|² + λ |δ̃|²`
//! (`S = diag(1/‖J_j‖)`, `δ = S δ̃`); a step that would raise the cost is rejected and λ grows
//! tenfold, so the cost never increases. Every evaluation is one pass over the samples, in
//! parallel over fixed chunks (`crate::par`) whose sums are added in chunk order: the results do
//! not depend on the number of threads.

use faer::Mat;

use crate::data::Data;
use crate::dense::{cholesky, cholesky_solve, qr_r, symmetrize, tall_r};
use crate::error::SolveError;
use crate::kernel::Kernel;
use crate::par::map_chunks;
use crate::types::{Convergence, FitOptions, GnSolver, StopReason};

/// The damping the iteration starts with (relative to the unit diagonal of the scaled `JᵀJ`):
/// small, because the linear step starts it close to the solution.
const INITIAL_DAMPING: f64 = 1e-6;
/// Above this damping the step is negligible: the iteration has stalled at a minimum.
const MAX_DAMPING: f64 = 1e16;

/// The cost and the normal equations at one parameter vector.
#[derive(Clone, Debug)]
pub(crate) struct Evaluation<const P: usize> {
    /// `Σ wₙ rₙ²` (nT²).
    pub cost: f64,
    /// `Σ wₙ gₙ gₙᵀ`, symmetric.
    pub jtj: [[f64; P]; P],
    /// `Σ wₙ gₙ rₙ`.
    pub jtr: [f64; P],
    /// `max |rₙ|` (unweighted; nT).
    pub max_abs_residual: f64,
    /// For the QR variant: `R` of `√W J` and the first `P` entries of `Qᵀ √W r`.
    pub qr: Option<([[f64; P]; P], [f64; P])>,
}

/// Calls `f(bm, b0, w)` for every sample, in order (`w = 1` without weights).
#[inline(always)]
pub(crate) fn for_each_sample(
    data: &Data,
    weights: Option<&[f64]>,
    mut f: impl FnMut(&[f64; 3], f64, f64),
) {
    match weights {
        None => {
            for (bm, &b0) in data.bm.iter().zip(data.b0.iter()) {
                f(bm, b0, 1.0);
            }
        }
        Some(w) => {
            for ((bm, &b0), &w) in data.bm.iter().zip(data.b0.iter()).zip(w) {
                f(bm, b0, w);
            }
        }
    }
}

/// Samples per block of the normal-equations kernel: their residuals and gradients are stored
/// column-wise, then each entry of `JᵀWJ` is a dot product over the block.
pub(crate) const BLOCK: usize = 64;
/// Independent partial sums per entry (SIMD lanes): the dot products vectorise without
/// reassociating a single sum. Part of the arithmetic's definition, like `par::CHUNK`.
const LANES: usize = 8;

/// `acc[l] += Σ_k a[k·LANES + l] b[k·LANES + l]`.
#[inline(always)]
fn dot_lanes(acc: &mut [f64; LANES], a: &[f64; BLOCK], b: &[f64; BLOCK]) {
    // A local copy stays in registers.
    let mut s = *acc;
    for (a8, b8) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)) {
        for l in 0..LANES {
            s[l] += a8[l] * b8[l];
        }
    }
    *acc = s;
}

/// The lanes summed in a fixed order.
#[inline(always)]
fn lane_sum(acc: &[f64; LANES]) -> f64 {
    let mut s = 0.0;
    for &x in acc {
        s += x;
    }
    s
}

/// The normal equations of the samples `range`: with AVX when the CPU has it. The AVX build is the
/// same source and the same IEEE operations in the same order (no FMA contraction), so both give
/// identical bits.
fn normal_chunk<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
    range: std::ops::Range<usize>,
) -> Evaluation<P> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU supports AVX (checked just above).
        return unsafe { normal_chunk_avx(kernel, data, weights, range) };
    }
    normal_chunk_body(kernel, data, weights, range)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn normal_chunk_avx<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
    range: std::ops::Range<usize>,
) -> Evaluation<P> {
    normal_chunk_body(kernel, data, weights, range)
}

/// The normal equations of the samples `range` (sequential, in sample order within lanes).
#[inline(always)]
fn normal_chunk_body<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
    range: std::ops::Range<usize>,
) -> Evaluation<P> {
    let bm = &data.bm[range.clone()];
    let b0 = &data.b0[range.clone()];
    let w = weights.map(|w| &w[range]);
    let mut acc_jtj = [[[0.0; LANES]; P]; P];
    let mut acc_jtr = [[0.0; LANES]; P];
    let mut acc_cost = [0.0; LANES];
    let mut max_abs_residual = 0.0f64;
    // Column-wise block: g[i][k] = ∂r_k/∂p_i, wg = w g, r, wr = w r.
    let mut g = [[0.0; BLOCK]; P];
    let mut wg = [[0.0; BLOCK]; P];
    let mut r = [0.0; BLOCK];
    let mut wr = [0.0; BLOCK];
    let mut start = 0;
    while start < bm.len() {
        let m = BLOCK.min(bm.len() - start);
        kernel.eval_block(&bm[start..start + m], &b0[start..start + m], &mut r, &mut g);
        // Weight 0 for the padding beyond m: it contributes exact zeros.
        let mut wk = [0.0; BLOCK];
        match w {
            Some(w) => wk[..m].copy_from_slice(&w[start..start + m]),
            None => wk[..m].fill(1.0),
        }
        for k in 0..m {
            max_abs_residual = max_abs_residual.max(r[k].abs());
        }
        for k in 0..BLOCK {
            wr[k] = wk[k] * r[k];
        }
        for i in 0..P {
            for k in 0..BLOCK {
                wg[i][k] = wk[k] * g[i][k];
            }
        }
        dot_lanes(&mut acc_cost, &wr, &r);
        for i in 0..P {
            dot_lanes(&mut acc_jtr[i], &wg[i], &r);
            for j in i..P {
                dot_lanes(&mut acc_jtj[i][j], &wg[i], &g[j]);
            }
        }
        start += m;
    }
    let mut jtj = [[0.0; P]; P];
    let mut jtr = [0.0; P];
    for i in 0..P {
        jtr[i] = lane_sum(&acc_jtr[i]);
        for j in i..P {
            jtj[i][j] = lane_sum(&acc_jtj[i][j]);
        }
    }
    Evaluation {
        cost: lane_sum(&acc_cost),
        jtj,
        jtr,
        max_abs_residual,
        qr: None,
    }
}

/// One pass: cost, `JᵀWJ` and `JᵀWr`, without forming `J`; in parallel over the fixed chunks of
/// `crate::par`, the chunks' sums added in chunk order.
pub(crate) fn evaluate_normal<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
) -> Evaluation<P> {
    let parts = map_chunks(data.len(), |range| {
        normal_chunk(kernel, data, weights, range)
    });
    let mut jtj = [[0.0; P]; P];
    let mut jtr = [0.0; P];
    let mut cost = 0.0;
    let mut max_abs_residual = 0.0f64;
    for part in &parts {
        cost += part.cost;
        max_abs_residual = max_abs_residual.max(part.max_abs_residual);
        for i in 0..P {
            jtr[i] += part.jtr[i];
            for j in i..P {
                jtj[i][j] += part.jtj[i][j];
            }
        }
    }
    symmetrize(&mut jtj);
    Evaluation {
        cost,
        jtj,
        jtr,
        max_abs_residual,
        qr: None,
    }
}

/// The QR variant: the triangle of `[√W J | √W r]` (N × (P+1)) by the blocked QR
/// (`dense::tall_r`; the matrix is never formed), plus the cost.
pub(crate) fn evaluate_qr<K: Kernel<P>, const P: usize, const C: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
) -> Evaluation<P> {
    debug_assert_eq!(C, P + 1);
    let r = tall_r::<C>(data.len(), |start, cols| {
        let rows = cols[0].len();
        for k in 0..rows {
            let n = start + k;
            let (r, g) = kernel.eval(&data.bm[n], data.b0[n]);
            let sw = weights.map_or(1.0, |w| w[n].sqrt());
            for j in 0..P {
                cols[j][k] = sw * g[j];
            }
            cols[P][k] = sw * r;
        }
    });
    let stats = map_chunks(data.len(), |range| {
        let (mut cost, mut max) = (0.0, 0.0f64);
        for n in range {
            let r = kernel.residual(&data.bm[n], data.b0[n]);
            cost += weights.map_or(1.0, |w| w[n]) * r * r;
            max = max.max(r.abs());
        }
        (cost, max)
    });
    let (mut cost, mut max_abs_residual) = (0.0, 0.0f64);
    for (c, m) in stats {
        cost += c;
        max_abs_residual = max_abs_residual.max(m);
    }
    let rj: [[f64; P]; P] = std::array::from_fn(|i| std::array::from_fn(|j| r[i][j]));
    let qtr: [f64; P] = std::array::from_fn(|i| r[i][P]);
    let mut jtj = [[0.0; P]; P];
    let mut jtr = [0.0; P];
    for i in 0..P {
        for j in 0..P {
            jtj[i][j] = (0..P).map(|k| rj[k][i] * rj[k][j]).sum();
        }
        jtr[i] = (0..P).map(|k| rj[k][i] * qtr[k]).sum();
    }
    Evaluation {
        cost,
        jtj,
        jtr,
        max_abs_residual,
        qr: Some((rj, qtr)),
    }
}

pub(crate) fn evaluate<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
    solver: GnSolver,
) -> Evaluation<P> {
    match solver {
        GnSolver::NormalEquations => evaluate_normal(kernel, data, weights),
        GnSolver::Qr => K::evaluate_qr(kernel, data, weights),
    }
}

/// The column scales `‖J_j‖` (1 for an all-zero column).
fn column_scales<const P: usize>(jtj: &[[f64; P]; P]) -> [f64; P] {
    std::array::from_fn(|j| {
        let d = jtj[j][j].sqrt();
        if d > 0.0 && d.is_finite() { d } else { 1.0 }
    })
}

/// The scaled damped step `δ̃` minimising `|J S δ̃ + r|² + λ|δ̃|²`, or `None` if singular.
fn damped_step<const P: usize>(e: &Evaluation<P>, d: &[f64; P], lambda: f64) -> Option<[f64; P]> {
    match &e.qr {
        None => {
            let mut a = [[0.0; P]; P];
            for i in 0..P {
                for j in 0..P {
                    a[i][j] = e.jtj[i][j] / (d[i] * d[j]);
                }
                a[i][i] += lambda;
            }
            let rhs: [f64; P] = std::array::from_fn(|i| -e.jtr[i] / d[i]);
            let r = cholesky(&a)?;
            Some(cholesky_solve(&r, &rhs))
        }
        Some((rj, qtr)) => {
            // QR of [R S; √λ I | Qᵀr; 0], then back substitution.
            let sl = lambda.sqrt();
            let m = Mat::<f64>::from_fn(2 * P, P + 1, |i, j| match (i < P, j < P) {
                (true, true) => rj[i][j] / d[j],
                (true, false) => qtr[i],
                (false, true) => {
                    if i - P == j {
                        sl
                    } else {
                        0.0
                    }
                }
                (false, false) => 0.0,
            });
            let r2 = qr_r(m);
            let mut x = [0.0; P];
            for i in (0..P).rev() {
                let s: f64 = (i + 1..P).map(|k| r2[(i, k)] * x[k]).sum();
                let piv = r2[(i, i)];
                if !(piv != 0.0) {
                    return None;
                }
                x[i] = (-r2[(i, P)] - s) / piv;
            }
            Some(x)
        }
    }
}

/// The result of one Gauss-Newton stage.
pub(crate) struct GnOutcome<const P: usize> {
    pub params: [f64; P],
    pub eval: Evaluation<P>,
    pub convergence: Convergence,
    /// The last step tried, column-scaled, relative to the column-scaled parameters (0 if none).
    pub last_step: f64,
    /// The cost reduction of the last accepted step (nT², 0 if none was accepted).
    pub last_cost_change: f64,
}

fn norm<const P: usize>(v: &[f64; P]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Levenberg-Marquardt from `start`.
pub(crate) fn levenberg_marquardt<K: Kernel<P>, const P: usize>(
    data: &Data,
    weights: Option<&[f64]>,
    start: [f64; P],
    options: &FitOptions,
    initial: Option<Evaluation<P>>,
) -> Result<GnOutcome<P>, SolveError> {
    let kernel = K::new(&start).ok_or_else(|| SolveError::InvalidStart {
        reason: format!("parameters {start:?} are not a valid sensor model"),
    })?;
    let solver = options.gn_solver;
    let tol = options.tolerance;
    let mut params = start;
    // `initial` (the gate's evaluation at `start`) is used only where it is the same pass.
    let mut current = match initial {
        Some(e) if weights.is_none() && solver == GnSolver::NormalEquations => e,
        _ => evaluate(&kernel, data, weights, solver),
    };
    if !current.cost.is_finite() {
        return Err(SolveError::Numerical {
            what: "the cost at the start is not finite".into(),
        });
    }
    let initial_cost = current.cost;
    let mut lambda = INITIAL_DAMPING;
    let mut iterations = 0;
    let mut stop = StopReason::MaxIterations;
    let (mut last_step, mut last_cost_change) = (0.0, 0.0);
    while iterations < options.max_iterations {
        if current.cost == 0.0 {
            stop = StopReason::CostTolerance;
            break;
        }
        iterations += 1;
        let d = column_scales(&current.jtj);
        let scaled_params: [f64; P] = std::array::from_fn(|j| d[j] * params[j]);
        let step_limit = tol * (norm(&scaled_params) + tol);
        let Some(step) = damped_step(&current, &d, lambda) else {
            lambda *= 10.0;
            if lambda > MAX_DAMPING {
                stop = StopReason::StepTolerance;
                break;
            }
            continue;
        };
        let step_size = norm(&step);
        last_step = step_size / norm(&scaled_params).max(f64::MIN_POSITIVE);
        let trial: [f64; P] = std::array::from_fn(|j| params[j] + step[j] / d[j]);
        let evaluated = K::new(&trial)
            .map(|k| evaluate(&k, data, weights, solver))
            .filter(|e| e.cost.is_finite());
        match evaluated {
            Some(e) if e.cost <= current.cost => {
                let reduction = current.cost - e.cost;
                let old_cost = current.cost;
                last_cost_change = reduction;
                params = trial;
                current = e;
                lambda = (lambda * 0.1).max(1e-12);
                if step_size <= step_limit {
                    stop = StopReason::StepTolerance;
                    break;
                }
                if reduction <= tol * old_cost {
                    stop = StopReason::CostTolerance;
                    break;
                }
            }
            _ => {
                if step_size <= step_limit {
                    stop = StopReason::StepTolerance;
                    break;
                }
                lambda *= 10.0;
                if lambda > MAX_DAMPING {
                    stop = StopReason::StepTolerance;
                    break;
                }
            }
        }
    }
    Ok(GnOutcome {
        params,
        convergence: Convergence {
            iterations,
            initial_cost_nt2: initial_cost,
            final_cost_nt2: current.cost,
            stop,
        },
        eval: current,
        last_step,
        last_cost_change,
    })
}
