//! The public entry points: validation, gate, linear step, refinement, uncertainty.

use fluxcal_model::linalg::norm;
use fluxcal_model::{ErrorModel, ParameterMatrix};

use crate::checked::CheckedFitOptions;
use crate::covariance::{std_and_correlation, uncertainty};
use crate::data::{Data, validate};
use crate::error::SolveError;
use crate::gate::{
    Identifiability, MIN_SAMPLES, MIN_SAMPLES_OFFSETS, RawPass, measure, measure_with, raw_pass,
};
use crate::gauss_newton::{Evaluation, evaluate, levenberg_marquardt};
use crate::kernel::{FULL, FullKernel, Kernel, OffsetsKernel};
use crate::linear::linear_step;
use crate::plausibility::{self, Outcome};
use crate::robust::huber;
use crate::types::{
    Convergence, Fit, FitOptions, LinearFit, ModelKind, Reference, ResidualStats, Robust,
    RobustReport, Samples, StopReason,
};

/// Calibrates one fluxgate: validates the input, runs the identifiability gate, the linear step
/// and (unless `options.refine` is false) the Gauss-Newton refinement, optionally robust, and
/// estimates the parameters' covariance.
///
/// The gate refuses, with the measured numbers and advice, attitudes that do not determine the
/// model (see [`assess`] and docs/solver.md).
///
/// The options are checked first ([`FitOptions::check`]); [`fit_checked`] takes options checked
/// once for many fits.
pub fn fit(samples: &Samples, options: &FitOptions) -> Result<Fit, SolveError> {
    fit_checked(samples, &options.check()?)
}

/// [`fit`] with options already checked.
pub fn fit_checked(samples: &Samples, options: &CheckedFitOptions) -> Result<Fit, SolveError> {
    let options = options.get();
    let data = validate(samples)?;
    let n = data.len();
    match options.model {
        ModelKind::Full => {
            if n < MIN_SAMPLES {
                return Err(SolveError::TooFewSamples {
                    n,
                    needed: MIN_SAMPLES,
                });
            }
            let raw = raw_pass(&data);
            // Only a start that Gauss-Newton refines may come from a subsample.
            let (ident, linear, at_start) = measure(&data, &raw, options.refine);
            if let Some(err) = ident.refusal(ModelKind::Full) {
                return Err(err);
            }
            let linear = linear.ok_or(SolveError::TooFewSamples {
                n,
                needed: MIN_SAMPLES,
            })??;
            finish_full(&data, linear.model, ident, options, at_start, &raw)
        }
        ModelKind::OffsetsOnly => {
            if n < MIN_SAMPLES_OFFSETS {
                return Err(SolveError::TooFewSamples {
                    n,
                    needed: MIN_SAMPLES_OFFSETS,
                });
            }
            let raw = raw_pass(&data);
            let (ident, _) = measure_with(&data, None, Vec::new(), &raw);
            if let Some(err) = ident.refusal(ModelKind::OffsetsOnly) {
                return Err(err);
            }
            // Start where the gate looked from: the sphere fit's centre (zero if it had none).
            let start = ident.centre_nt;
            finish_offsets(&data, start, ident, options, &raw)
        }
        ModelKind::Thermal | ModelKind::ThermalFull => Err(thermal_kind_refused(options.model)),
    }
}

/// The nine-parameter solver does not fit the thermal kinds: they need the temperatures
/// ([`crate::fit_thermal`]).
fn thermal_kind_refused(kind: ModelKind) -> SolveError {
    SolveError::InvalidOption {
        option: crate::checked::FitOption::Model,
        reason: format!(
            "--model {} needs each sample's probe temperature; the nine-parameter fit takes full or offsets",
            kind.flag_name()
        ),
    }
}

/// The linear step alone: the quadric regression on `B0²` with the constraint `c10 = |b|²`
/// fixing its weak direction (docs/solver.md). It refuses (`Unidentifiable`) only a design that
/// has lost more than the one direction; the direction gate of [`fit`] is not applied.
pub fn linear_fit(samples: &Samples) -> Result<LinearFit, SolveError> {
    let data = validate(samples)?;
    linear_step(&data)
}

/// Gauss-Newton refinement from a given model (for example a previous calibration), with the
/// same covariance and reports as [`fit`]. The direction gate is measured (centred on `start`)
/// and reported but not enforced; a singular problem still fails at the covariance.
pub fn refine(
    samples: &Samples,
    start: &ErrorModel,
    options: &FitOptions,
) -> Result<Fit, SolveError> {
    refine_checked(samples, start, &options.check()?)
}

/// [`refine`] with options already checked.
pub fn refine_checked(
    samples: &Samples,
    start: &ErrorModel,
    options: &CheckedFitOptions,
) -> Result<Fit, SolveError> {
    from_start(samples, start, options.get(), true)
}

/// The report of [`fit`] for a model found elsewhere (another method, a previous calibration),
/// without iterating: σ̂ and the covariance `σ̂²(JᵀJ)⁻¹` evaluated at `model`, the residuals, the
/// gate's measurements (reported, not enforced) and the plausibility check of `options`. Always
/// the full model: `options.model` and `options.robust` are not used.
pub fn evaluate_at(
    samples: &Samples,
    model: &ErrorModel,
    options: &CheckedFitOptions,
) -> Result<Fit, SolveError> {
    let options = FitOptions {
        model: ModelKind::Full,
        robust: None,
        ..*options.get()
    };
    from_start(samples, model, &options, false)
}

/// [`refine_checked`] (`iterate`) or [`evaluate_at`] (not).
fn from_start(
    samples: &Samples,
    start: &ErrorModel,
    options: &FitOptions,
    iterate: bool,
) -> Result<Fit, SolveError> {
    start.validate().map_err(|e| SolveError::InvalidStart {
        reason: e.to_string(),
    })?;
    let data = validate(samples)?;
    let n = data.len();
    let raw = raw_pass(&data);
    let (ident, at_start) = measure_with(&data, Some(start), Vec::new(), &raw);
    match options.model {
        ModelKind::Full => {
            if n < MIN_SAMPLES {
                return Err(SolveError::TooFewSamples {
                    n,
                    needed: MIN_SAMPLES,
                });
            }
            let options = FitOptions {
                refine: iterate,
                ..*options
            };
            finish_full(&data, *start, ident, &options, at_start, &raw)
        }
        ModelKind::OffsetsOnly => {
            if n < MIN_SAMPLES_OFFSETS {
                return Err(SolveError::TooFewSamples {
                    n,
                    needed: MIN_SAMPLES_OFFSETS,
                });
            }
            finish_offsets(&data, start.offset, ident, options, &raw)
        }
        ModelKind::Thermal | ModelKind::ThermalFull => Err(thermal_kind_refused(options.model)),
    }
}

/// The gate's measurements for the full model, without refusing: direction spread, design
/// singular values, condition numbers and the verdicts the gate would give.
pub fn assess(samples: &Samples) -> Result<Identifiability, SolveError> {
    let data = validate(samples)?;
    Ok(measure(&data, &raw_pass(&data), false).0)
}

/// `| |L Bm − b| − B0 |` over the samples. NaN statistics for no samples or a per-sample reference
/// of the wrong length; non-finite inputs propagate.
pub fn field_error(model: &ErrorModel, samples: &Samples) -> ResidualStats {
    let l = model.correction_matrix();
    let b = model.offset;
    let corrected = |bm: &[f64; 3]| {
        let w = fluxcal_model::linalg::mat_vec(&l, bm);
        norm(&[w[0] - b[0], w[1] - b[1], w[2] - b[2]])
    };
    stats(samples, corrected)
}

fn stats(samples: &Samples, magnitude: impl Fn(&[f64; 3]) -> f64) -> ResidualStats {
    let n = samples.vector_nt.len();
    let nan = ResidualStats {
        rms_nt: f64::NAN,
        max_nt: f64::NAN,
    };
    let reference = |i: usize| -> Option<f64> {
        match samples.reference {
            Reference::Constant(c) => Some(c),
            Reference::PerSample(r) => r.get(i).copied(),
        }
    };
    if n == 0 {
        return nan;
    }
    if let Reference::PerSample(r) = samples.reference
        && r.len() != n
    {
        return nan;
    }
    let (mut ss, mut max) = (0.0, 0.0f64);
    for (i, bm) in samples.vector_nt.iter().enumerate() {
        let e = (magnitude(bm) - reference(i).unwrap_or(f64::NAN)).abs();
        ss += e * e;
        max = if e > max || e.is_nan() { e } else { max };
    }
    ResidualStats {
        rms_nt: (ss / n as f64).sqrt(),
        max_nt: max,
    }
}

fn finish_full(
    data: &Data,
    start: ErrorModel,
    ident: Identifiability,
    options: &FitOptions,
    at_start: Option<Evaluation<FULL>>,
    raw: &RawPass,
) -> Result<Fit, SolveError> {
    let solved =
        solve::<FullKernel, FULL>(data, start.to_params(), options, options.refine, at_start)?;
    let model = ErrorModel::from_params(&solved.params);
    check(data, &model, ModelKind::Full, &solved, options)?;
    let before = (raw.before, plausibility::robust_scale(data, &model));
    let covariance = ParameterMatrix::from_array(&solved.covariance);
    Ok(assemble(
        model,
        start,
        covariance,
        solved,
        ident,
        ModelKind::Full,
        before,
    ))
}

fn finish_offsets(
    data: &Data,
    start: [f64; 3],
    ident: Identifiability,
    options: &FitOptions,
    raw: &RawPass,
) -> Result<Fit, SolveError> {
    let solved = solve::<OffsetsKernel, 3>(data, start, options, true, None)?;
    let model = ErrorModel {
        offset: solved.params,
        ..ErrorModel::IDEAL
    };
    check(data, &model, ModelKind::OffsetsOnly, &solved, options)?;
    let before = (raw.before, plausibility::robust_scale(data, &model));
    // K and θ are held fixed: their rows and columns stay zero.
    let kind = ModelKind::OffsetsOnly;
    let mut covariance = ParameterMatrix::zeros(kind.count());
    for (i, pi) in kind.estimated().enumerate() {
        for (j, pj) in kind.estimated().enumerate() {
            covariance[pi][pj] = solved.covariance[i][j];
        }
    }
    let linear = ErrorModel {
        offset: start,
        ..ErrorModel::IDEAL
    };
    Ok(assemble(
        model,
        linear,
        covariance,
        solved,
        ident,
        ModelKind::OffsetsOnly,
        before,
    ))
}

/// The plausibility check of a solved fit (`options.plausibility`).
fn check<const P: usize>(
    data: &Data,
    model: &ErrorModel,
    kind: ModelKind,
    solved: &Solved<P>,
    options: &FitOptions,
) -> Result<(), SolveError> {
    let outcome = Outcome {
        model,
        kind,
        sigma_nt: solved.sigma_nt,
        robust: solved.robust.is_some(),
        stop: solved.convergence.stop,
        iterations: solved.convergence.iterations,
        last_step: solved.last_step,
        last_cost_change_nt2: solved.last_cost_change,
        final_cost_nt2: solved.convergence.final_cost_nt2,
        tolerance: options.tolerance,
    };
    plausibility::check(data, &outcome, options.plausibility.as_ref())
}

/// What `solve` returns, before it is dressed as a [`Fit`].
struct Solved<const P: usize> {
    params: [f64; P],
    covariance: [[f64; P]; P],
    sigma_nt: f64,
    after: ResidualStats,
    convergence: Convergence,
    robust: Option<RobustReport>,
    /// The last Gauss-Newton step (relative, column-scaled) and cost reduction (nT²).
    last_step: f64,
    last_cost_change: f64,
}

fn solve<K: Kernel<P>, const P: usize>(
    data: &Data,
    start: [f64; P],
    options: &FitOptions,
    iterate: bool,
    at_start: Option<Evaluation<P>>,
) -> Result<Solved<P>, SolveError> {
    // `at_final`: the unweighted evaluation at the returned parameters, when there is one; the
    // classical covariance and the `after` statistics are read off it without another pass.
    let (params, convergence, threshold, robust, at_final, last) = match (iterate, options.robust) {
        (false, _) => {
            let kernel = K::new(&start).ok_or_else(|| SolveError::InvalidStart {
                reason: "the linear estimate is not a valid sensor model".into(),
            })?;
            let e = match at_start {
                Some(e) => e,
                None => evaluate::<K, P>(&kernel, data, None, options.gn_solver),
            };
            let cost = e.cost;
            let convergence = Convergence {
                iterations: 0,
                initial_cost_nt2: cost,
                final_cost_nt2: cost,
                stop: StopReason::LinearOnly,
            };
            (start, convergence, None, None, Some(e), (0.0, 0.0))
        }
        (true, None) => {
            let out = levenberg_marquardt::<K, P>(data, None, start, options, at_start)?;
            let last = (out.last_step, out.last_cost_change);
            (
                out.params,
                out.convergence,
                None,
                None,
                Some(out.eval),
                last,
            )
        }
        (true, Some(Robust::Huber { k })) => {
            let out = huber::<K, P>(data, start, k, options, at_start)?;
            (
                out.stage.params,
                out.stage.convergence,
                Some(out.threshold_nt),
                Some(out.report),
                None,
                (out.stage.last_step, out.stage.last_cost_change),
            )
        }
    };
    let kernel = K::new(&params).ok_or_else(|| SolveError::Numerical {
        what: "the refined parameters are not a valid sensor model".into(),
    })?;
    let u = uncertainty::<K, P>(&kernel, data, threshold, at_final.as_ref())?;
    Ok(Solved {
        params,
        covariance: u.covariance,
        sigma_nt: u.sigma_nt,
        after: u.after,
        convergence,
        robust,
        last_step: last.0,
        last_cost_change: last.1,
    })
}

fn assemble<const P: usize>(
    model: ErrorModel,
    linear: ErrorModel,
    covariance: ParameterMatrix,
    solved: Solved<P>,
    identifiability: Identifiability,
    model_kind: ModelKind,
    (before, residual_scale_nt): (ResidualStats, f64),
) -> Fit {
    let (std_error, correlation) = std_and_correlation(&covariance);
    Fit {
        model,
        linear,
        std_error: fluxcal_model::ParameterSigma::from_slice(&std_error).unwrap_or_default(),
        covariance,
        correlation,
        sigma_nt: solved.sigma_nt,
        residual_scale_nt,
        before,
        after: solved.after,
        n_samples: identifiability.n_samples,
        convergence: solved.convergence,
        identifiability,
        robust: solved.robust,
        model_kind,
        sigma_source: crate::SigmaSource::RowScatter,
    }
}
