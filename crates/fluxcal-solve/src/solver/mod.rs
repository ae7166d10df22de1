//! Calibration methods behind one interface, and a registry of them by name.
//!
//! A method takes a [`Problem`] (the samples, their reference, optional weights and the caller's
//! options) and returns an [`Estimate`] (the nine parameters, σ where the method has one, how it
//! converged) or a [`Refusal`] with the reason. The built-in methods ([`Registry::builtin`]) are
//! fluxcal's own pipeline in its variants and the literature's methods it is compared with
//! (docs/solvers.md); a user's method implements [`Solver`] and is [`Registry::register`]ed
//! beside them.

mod builtin;
mod ellipsoid;
mod paper;

use fluxcal_model::{ErrorModel, ParameterSigma};

use crate::checked::CheckedFitOptions;
use crate::error::SolveError;
use crate::types::{Fit, FitOptions, Samples, StopReason};

pub use builtin::{GaussNewton, Huber, LevenbergMarquardt, QuadricOnly};
pub use ellipsoid::Ellipsoid;
pub use paper::PaperLinear;

/// The name of the method `fluxcal fit` uses when `--solver` is not given.
pub const DEFAULT_SOLVER: &str = "gauss-newton";

/// The input of a method: the samples with their reference, optional weights, and the caller's
/// options (plausibility limits, iteration limit, tolerance). Each method says which options it
/// honours; the built-in Gauss-Newton variants set the ones that define them (`gn_solver`,
/// `robust`, `refine`) and take the rest from here.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a> {
    /// The readings, the reference magnitude and optional clusters.
    pub samples: Samples<'a>,
    /// Optional weight per sample (≥ 0, finite, one per vector sample); `None` weighs every sample
    /// alike. A method that cannot use weights refuses a problem that has them.
    pub weights: Option<&'a [f64]>,
    /// The caller's options.
    pub options: FitOptions,
}

impl<'a> Problem<'a> {
    /// Unweighted samples with the default options.
    pub fn new(samples: Samples<'a>) -> Self {
        Problem {
            samples,
            weights: None,
            options: FitOptions::default(),
        }
    }

    /// The weights, checked: `Ok(None)` when there are none, a refusal naming the first bad one.
    pub fn checked_weights(&self) -> Result<Option<&'a [f64]>, Refusal> {
        let Some(w) = self.weights else {
            return Ok(None);
        };
        let n = self.samples.vector_nt.len();
        if w.len() != n {
            return Err(Refusal::new(format!(
                "{} weights for {n} samples: give one weight per sample",
                w.len()
            )));
        }
        if let Some(i) = w.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(Refusal::new(format!(
                "weight {i} (0-based) is {}: weights must be finite and not negative",
                w[i]
            )));
        }
        Ok(Some(w))
    }

    /// Refuses weights, for a method that has no use for them.
    pub fn refuse_weights(&self, method: &str) -> Result<(), Refusal> {
        match self.checked_weights()? {
            // Identical weights (bit for bit) weigh nothing: accepted.
            Some(w) if w.iter().any(|x| x.to_bits() != w[0].to_bits()) => {
                Err(Refusal::new(format!(
                    "{method} takes no per-sample weights: drop them, or use a method that takes them (paper, ellipsoid)"
                )))
            }
            _ => Ok(()),
        }
    }
}

/// What a method returns.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// The estimated sensor model.
    pub model: ErrorModel,
    /// One-σ standard errors, when the method has its own (none for the algebraic fits).
    pub std_error: Option<ParameterSigma>,
    /// Iterations the method ran (0 for a closed-form method).
    pub iterations: usize,
    /// Why it stopped ([`StopReason::LinearOnly`] for a closed-form method).
    pub stop: StopReason,
    /// The full report, for the methods built on fluxcal's own fit.
    pub report: Option<Fit>,
}

impl Estimate {
    /// A closed-form estimate without σ or report.
    pub fn closed_form(model: ErrorModel) -> Self {
        Estimate {
            model,
            std_error: None,
            iterations: 0,
            stop: StopReason::LinearOnly,
            report: None,
        }
    }

    /// The estimate of one of fluxcal's fits, with its σ and report.
    pub fn from_fit(fit: Fit) -> Self {
        Estimate {
            model: fit.model,
            std_error: Some(fit.std_error),
            iterations: fit.convergence.iterations,
            stop: fit.convergence.stop,
            report: Some(fit),
        }
    }

    /// Whether the method met its own convergence test (closed-form methods always do).
    pub fn converged(&self) -> bool {
        self.stop != StopReason::MaxIterations
    }
}

/// Why a method gave no estimate, in the user's words.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{reason}")]
pub struct Refusal {
    /// The reason and, where there is one, what to do.
    pub reason: String,
}

impl Refusal {
    /// A refusal with this reason.
    pub fn new(reason: impl Into<String>) -> Self {
        Refusal {
            reason: reason.into(),
        }
    }
}

impl From<SolveError> for Refusal {
    fn from(e: SolveError) -> Self {
        Refusal::new(e.to_string())
    }
}

/// A calibration method. Object safe: the registry holds `Box<dyn Solver>`.
pub trait Solver: Send + Sync {
    /// The name the command line and the tables use (lower case, words joined by `-`).
    fn name(&self) -> &str;
    /// One line: what the method does and where it comes from.
    fn summary(&self) -> &str;
    /// Estimates the model, or refuses with the reason.
    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal>;
}

/// The methods by name: the built-in ones, and any a user registers.
pub struct Registry {
    solvers: Vec<Box<dyn Solver>>,
}

impl Registry {
    /// fluxcal's methods and the literature's it is compared with, default first.
    pub fn builtin() -> Self {
        Registry {
            solvers: vec![
                Box::new(GaussNewton::normal_equations()),
                Box::new(GaussNewton::qr()),
                Box::new(LevenbergMarquardt),
                Box::new(Huber::default()),
                Box::new(QuadricOnly),
                Box::new(Ellipsoid),
                Box::new(PaperLinear),
            ],
        }
    }

    /// Adds a method; refuses a name already taken.
    pub fn register(&mut self, solver: Box<dyn Solver>) -> Result<(), Refusal> {
        if self.get(solver.name()).is_some() {
            return Err(Refusal::new(format!(
                "a solver named {} is already registered: choose another name",
                solver.name()
            )));
        }
        self.solvers.push(solver);
        Ok(())
    }

    /// The method of that name.
    pub fn get(&self, name: &str) -> Option<&dyn Solver> {
        self.solvers
            .iter()
            .find(|s| s.name() == name)
            .map(|s| s.as_ref())
    }

    /// The method of that name, or an error listing the names there are.
    pub fn require(&self, name: &str) -> Result<&dyn Solver, Refusal> {
        self.get(name).ok_or_else(|| {
            Refusal::new(format!(
                "no solver named {name}; the solvers are: {}",
                self.names().join(", ")
            ))
        })
    }

    /// The names, in registration order.
    pub fn names(&self) -> Vec<&str> {
        self.solvers.iter().map(|s| s.name()).collect()
    }

    /// Every method, in registration order.
    pub fn iter(&self) -> impl Iterator<Item = &dyn Solver> {
        self.solvers.iter().map(|s| s.as_ref())
    }
}

impl Default for Registry {
    fn default() -> Self {
        Self::builtin()
    }
}

/// The validated samples and weights of a closed-form method with ten coefficients, or the
/// refusal of too few samples.
pub(crate) fn ten_coefficient_data<'a>(
    problem: &Problem<'a>,
) -> Result<(crate::data::Data<'a>, Option<&'a [f64]>), Refusal> {
    let data = crate::data::validate(&problem.samples)?;
    let weights = problem.checked_weights()?;
    if data.len() < 10 {
        return Err(Refusal::new(format!(
            "{} samples; the ten coefficients of the quadric need at least 10",
            data.len()
        )));
    }
    Ok((data, weights))
}

/// Runs `solver` on unweighted samples and dresses its estimate as a [`Fit`] for a calibration
/// file: the method's own report when it has one, else [`crate::evaluate_at`] its estimate (σ
/// from the Gauss-Newton covariance at that model, and the plausibility check of `options`).
pub fn fit_with(
    solver: &dyn Solver,
    samples: &Samples,
    options: &CheckedFitOptions,
) -> Result<Fit, SolveError> {
    let problem = Problem {
        samples: *samples,
        weights: None,
        options: *options.get(),
    };
    let estimate = solver
        .solve(&problem)
        .map_err(|r| SolveError::MethodRefused {
            method: solver.name().to_string(),
            reason: r.reason,
        })?;
    match estimate.report {
        Some(fit) => Ok(fit),
        None => {
            let mut fit = crate::evaluate_at(samples, &estimate.model, options)?;
            fit.convergence.iterations = estimate.iterations;
            fit.convergence.stop = estimate.stop;
            Ok(fit)
        }
    }
}
