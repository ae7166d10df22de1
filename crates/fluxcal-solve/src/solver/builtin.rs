//! fluxcal's own fit in its variants, behind [`Solver`]: each sets the options that define it and
//! calls [`crate::fit`] or [`crate::refine`], so the registry and the pipeline share one solver.

use fluxcal_model::ErrorModel;

use super::{Estimate, Problem, Refusal, Solver};
use crate::types::{FitOptions, GnSolver, Robust};

/// The Huber threshold of the built-in robust method (95 % efficiency for Gaussian noise).
pub const DEFAULT_HUBER_K: f64 = 1.345;

fn fit_with_options(
    problem: &Problem,
    name: &str,
    options: FitOptions,
) -> Result<Estimate, Refusal> {
    problem.refuse_weights(name)?;
    Ok(Estimate::from_fit(crate::fit(&problem.samples, &options)?))
}

/// `gauss-newton` and `gauss-newton-qr`: the identifiability gate, the rank-safe quadric start
/// (regression on `B0²` with `c10 = |b|²`) and Levenberg-Marquardt-damped Gauss-Newton on the nine
/// parameters, σ from `σ̂²(JᵀJ)⁻¹` (docs/solver.md). Right when the residuals `|L Bm − b| − B0`
/// are independent with one variance; the plausibility limits are the caller's.
#[derive(Clone, Copy, Debug)]
pub struct GaussNewton {
    solver: GnSolver,
}

impl GaussNewton {
    /// Each step from the normal equations (the default method).
    pub fn normal_equations() -> Self {
        GaussNewton {
            solver: GnSolver::NormalEquations,
        }
    }

    /// Each step from a Householder QR of the weighted Jacobian (for nearly degenerate data).
    pub fn qr() -> Self {
        GaussNewton {
            solver: GnSolver::Qr,
        }
    }
}

impl Solver for GaussNewton {
    fn name(&self) -> &str {
        match self.solver {
            GnSolver::NormalEquations => "gauss-newton",
            GnSolver::Qr => "gauss-newton-qr",
        }
    }

    fn summary(&self) -> &str {
        match self.solver {
            GnSolver::NormalEquations => {
                "fluxcal's fit: gate, quadric start, damped Gauss-Newton by normal equations"
            }
            GnSolver::Qr => "fluxcal's fit with each Gauss-Newton step by Householder QR",
        }
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        let options = FitOptions {
            gn_solver: self.solver,
            robust: None,
            refine: true,
            ..problem.options
        };
        fit_with_options(problem, self.name(), options)
    }
}

/// `huber`: fluxcal's fit with Huber IRLS (residuals beyond `k` robust scales down-weighted by
/// `k·scale/|r|`). Right when a few samples are outliers (spikes, a disturbed reference); σ is the
/// Huber sandwich's.
#[derive(Clone, Copy, Debug)]
pub struct Huber {
    /// The threshold in robust scales (1.4826·MAD).
    pub k: f64,
}

impl Default for Huber {
    fn default() -> Self {
        Huber { k: DEFAULT_HUBER_K }
    }
}

impl Solver for Huber {
    fn name(&self) -> &str {
        "huber"
    }

    fn summary(&self) -> &str {
        "fluxcal's fit with Huber re-weighting (k = 1.345) against outliers"
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        let options = FitOptions {
            robust: Some(Robust::Huber { k: self.k }),
            refine: true,
            ..problem.options
        };
        fit_with_options(problem, self.name(), options)
    }
}

/// `quadric`: the rank-safe linear step alone (the quadric regressed on `B0²` by QR and SVD, its
/// weak direction fixed by `c10 = |b|²`), behind the gate. Exact on noise-free data; on noisy data
/// it minimises an algebraic residual (in nT²), not the field error, so it is a start, not an
/// estimate with a σ of its own.
#[derive(Clone, Copy, Debug)]
pub struct QuadricOnly;

impl Solver for QuadricOnly {
    fn name(&self) -> &str {
        "quadric"
    }

    fn summary(&self) -> &str {
        "fluxcal's linear step alone: quadric on B0² with c10 = |b|², no iteration"
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        let options = FitOptions {
            refine: false,
            robust: None,
            ..problem.options
        };
        let mut estimate = fit_with_options(problem, self.name(), options)?;
        // The report's covariance is Gauss-Newton's at this point, not the linear step's.
        estimate.std_error = None;
        Ok(estimate)
    }
}

/// `levenberg-marquardt`: what a user of scipy's `least_squares(method="lm")` gets on the
/// nine-parameter residual `|L Bm − b| − B0`: started from the ideal sensor (K = 1, θ = 0, b = 0)
/// instead of the quadric, no identifiability gate, scipy's tolerances (`xtol = ftol = 1e-8`) and
/// evaluation budget (100 per parameter). The damped iteration is fluxcal's (column-scaled
/// Marquardt, like MINPACK's `lmder`). Right when the start is in the basin of the minimum: offsets
/// and gain errors small against the field.
#[derive(Clone, Copy, Debug)]
pub struct LevenbergMarquardt;

/// scipy's default `xtol`/`ftol` of `least_squares`.
const SCIPY_TOLERANCE: f64 = 1e-8;
/// scipy's default `max_nfev` for `method="lm"` with a Jacobian: 100 per parameter.
const SCIPY_MAX_ITERATIONS: usize = 100 * 9;

impl Solver for LevenbergMarquardt {
    fn name(&self) -> &str {
        "levenberg-marquardt"
    }

    fn summary(&self) -> &str {
        "scipy least_squares(method=\"lm\")-like: from the ideal sensor, no gate, tolerances 1e-8"
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        problem.refuse_weights(self.name())?;
        let options = FitOptions {
            max_iterations: SCIPY_MAX_ITERATIONS,
            tolerance: SCIPY_TOLERANCE,
            refine: true,
            robust: None,
            gn_solver: GnSolver::NormalEquations,
            ..problem.options
        };
        let fit = crate::refine(&problem.samples, &ErrorModel::IDEAL, &options)?;
        Ok(Estimate::from_fit(fit))
    }
}
