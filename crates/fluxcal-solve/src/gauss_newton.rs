//! Gauss-Newton with Levenberg-Marquardt damping on the physical parameters, minimising
//! `Σ wₙ (|Bt(n)| − B0(n))²` (docs/solver.md, "Gauss-Newton").
//!
//! Each step solves the column-scaled damped problem `min |J S δ̃ + r|² + λ |δ̃|²`
//! (`S = diag(1/‖J_j‖)`, `δ = S δ̃`); a step that would raise the cost is rejected and λ grows
//! tenfold, so the cost never increases. Every evaluation is one pass over the samples in their
//! order, single-threaded: the sums, hence the results, are the same on every machine.

use faer::Mat;

use crate::data::Data;
use crate::dense::{cholesky, cholesky_solve, qr_r, symmetrize};
use crate::error::SolveError;
use crate::kernel::Kernel;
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

/// One pass: cost, `JᵀWJ` and `JᵀWr`, without forming `J`.
pub(crate) fn evaluate_normal<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
) -> Evaluation<P> {
    let mut jtj = [[0.0; P]; P];
    let mut jtr = [0.0; P];
    let mut cost = 0.0;
    for_each_sample(data, weights, |bm, b0, w| {
        let (r, g) = kernel.eval(bm, b0);
        cost += w * r * r;
        for i in 0..P {
            let wgi = w * g[i];
            jtr[i] += wgi * r;
            for j in i..P {
                jtj[i][j] += wgi * g[j];
            }
        }
    });
    symmetrize(&mut jtj);
    Evaluation {
        cost,
        jtj,
        jtr,
        qr: None,
    }
}

/// The QR variant: forms `[√W J | √W r]` (N × (P+1)) and factors it.
pub(crate) fn evaluate_qr<K: Kernel<P>, const P: usize>(
    kernel: &K,
    data: &Data,
    weights: Option<&[f64]>,
) -> Evaluation<P> {
    let n = data.len();
    let mut a = Mat::<f64>::zeros(n, P + 1);
    let mut cost = 0.0;
    let mut row = 0;
    for_each_sample(data, weights, |bm, b0, w| {
        let (r, g) = kernel.eval(bm, b0);
        let sw = w.sqrt();
        cost += w * r * r;
        for (j, gj) in g.iter().enumerate() {
            a[(row, j)] = sw * gj;
        }
        a[(row, P)] = sw * r;
        row += 1;
    });
    let r = qr_r(a);
    let size = r.nrows();
    let rj: [[f64; P]; P] =
        std::array::from_fn(|i| std::array::from_fn(|j| if i < size { r[(i, j)] } else { 0.0 }));
    let qtr: [f64; P] = std::array::from_fn(|i| if i < size { r[(i, P)] } else { 0.0 });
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
        GnSolver::Qr => evaluate_qr(kernel, data, weights),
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
) -> Result<GnOutcome<P>, SolveError> {
    let kernel = K::new(&start).ok_or_else(|| SolveError::InvalidStart {
        reason: format!("parameters {start:?} are not a valid sensor model"),
    })?;
    let solver = options.gn_solver;
    let tol = options.tolerance;
    let mut params = start;
    let mut current = evaluate(&kernel, data, weights, solver);
    if !current.cost.is_finite() {
        return Err(SolveError::Numerical {
            what: "the cost at the start is not finite".into(),
        });
    }
    let initial_cost = current.cost;
    let mut lambda = INITIAL_DAMPING;
    let mut iterations = 0;
    let mut stop = StopReason::MaxIterations;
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
        let trial: [f64; P] = std::array::from_fn(|j| params[j] + step[j] / d[j]);
        let evaluated = K::new(&trial)
            .map(|k| evaluate(&k, data, weights, solver))
            .filter(|e| e.cost.is_finite());
        match evaluated {
            Some(e) if e.cost <= current.cost => {
                let reduction = current.cost - e.cost;
                let old_cost = current.cost;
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
    })
}
