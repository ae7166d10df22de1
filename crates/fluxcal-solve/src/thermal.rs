//! The temperature-dependent fit (docs/model.md, "Temperature"): the thermal terms `α`, `β`
//! (and `γ`) by Gauss-Newton with the analytic Jacobian of [`ThermalModel::correct_with_jacobian`],
//! started from the nine-parameter fit, and the gate that refuses the thermal model when the
//! temperatures cannot determine it.
//!
//! The gate measures, before fitting, what the temperatures can tell apart:
//! - the span: below [`MIN_SPAN_C`] the terms' effect is too small against the noise of a
//!   session (and at one temperature there is nothing to see);
//! - the share of each thermal term's information that the constant parameters cannot absorb,
//!   `1 / (C⁻¹)_jj` with `C` the column-scaled `JᵀJ` at the start (`1 − R²` of the term's column
//!   regressed on all the others): when the temperature follows the attitude (each attitude seen
//!   at one temperature only), a thermal term looks like a constant one and the share falls
//!   toward zero; below [`MIN_THERMAL_SHARE`] the fit is refused.

use fluxcal_model::linalg::norm;
use fluxcal_model::{ParameterMatrix, ThermalModel, median};
use serde::{Deserialize, Serialize};

use crate::checked::FitOption;
use crate::covariance::std_and_correlation;
use crate::data::{Data, validate};
use crate::dense::{cholesky, cholesky_solve, spd_inverse};
use crate::error::SolveError;
use crate::types::{Fit, FitOptions, ModelKind, ResidualStats, Samples};

/// The narrowest temperature span the thermal model accepts, °C: attitudes must be repeated at
/// temperatures at least this far apart.
pub const MIN_SPAN_C: f64 = 10.0;
/// The smallest share of a thermal term's information that the constant parameters may leave
/// (`1/VIF`): below it the term is confounded with them (its σ inflated more than ~30×).
pub const MIN_THERMAL_SHARE: f64 = 1e-3;
/// The temperatures a probe's thermometer can plausibly report, °C.
pub const TEMPERATURE_RANGE_C: [f64; 2] = [-80.0, 150.0];

/// What the thermal fit is asked for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalOptions {
    /// Which thermal model ([`ModelKind::Thermal`] or [`ModelKind::ThermalFull`]; a static
    /// kind is refused).
    pub kind: ModelKind,
    /// The reference temperature T0, °C (default: the median of the samples' temperatures).
    pub t0_c: Option<f64>,
    /// The options of the nine-parameter fit it starts from; `max_iterations` and `tolerance`
    /// also bound the thermal iteration. Robust re-weighting is not offered for the thermal
    /// model.
    pub fit: FitOptions,
}

impl Default for ThermalOptions {
    fn default() -> Self {
        ThermalOptions {
            kind: ModelKind::Thermal,
            t0_c: None,
            fit: FitOptions::default(),
        }
    }
}

/// The gate's measurements on the session's temperatures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalGate {
    /// The lowest and highest sample temperature, °C.
    pub span_c: [f64; 2],
    /// Per thermal term (`α, β, γ` order), the share of its information the constant parameters
    /// cannot absorb (1: independent of them, 0: confounded).
    pub thermal_share: Vec<f64>,
}

impl ThermalGate {
    /// The smallest share over the thermal terms.
    pub fn min_share(&self) -> f64 {
        self.thermal_share
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

/// A temperature-dependent calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalFit {
    /// Which thermal model.
    pub kind: ModelKind,
    /// The estimate: the static model at `t0_c` and the temperature coefficients.
    pub model: ThermalModel,
    /// The nine-parameter fit it started from.
    pub start: Fit,
    /// One-σ standard errors, in the kind's order (`k, θ, b, α, β`, then `γ`).
    pub std_error: Vec<f64>,
    /// Covariance of the parameters, in the kind's order.
    pub covariance: ParameterMatrix,
    /// Their correlation matrix.
    pub correlation: ParameterMatrix,
    /// Residual standard deviation `sqrt(Σ r² / (N − p))`, nT.
    pub sigma_nt: f64,
    /// `| |Bt(T)| − B0 |` after correction with `model`.
    pub after: ResidualStats,
    /// Gauss-Newton iterations taken.
    pub iterations: usize,
    /// The gate's measurements.
    pub gate: ThermalGate,
}

/// Calibrates one fluxgate with temperature terms: validates the samples and their temperatures
/// (`samples.temperature_c`, °C), fits the nine-parameter model (its gate applies), measures
/// whether the temperatures determine the thermal terms (refusing with the reason and the fix
/// when they do not), then refines all the kind's parameters by Levenberg-Marquardt.
pub fn fit_thermal(samples: &Samples, options: &ThermalOptions) -> Result<ThermalFit, SolveError> {
    if !options.kind.is_thermal() {
        return Err(SolveError::InvalidOption {
            option: FitOption::Model,
            reason: format!(
                "the thermal fit takes --model thermal or thermal-full, not {}",
                options.kind.flag_name()
            ),
        });
    }
    let temperatures = samples
        .temperature_c
        .ok_or_else(|| SolveError::InvalidOption {
            option: FitOption::Temperature,
            reason: "the thermal model needs each sample's probe temperature (°C)".into(),
        })?;
    if options.fit.robust.is_some() || samples.cluster.is_some() {
        return Err(SolveError::InvalidOption {
            option: FitOption::Robust,
            reason: "the thermal model is fitted by plain least squares with independent rows; \
                     drop the robust weighting and the clusters"
                .into(),
        });
    }
    let data = validate(samples)?;
    check_temperatures(temperatures)?;
    let start = crate::fit(
        samples,
        &FitOptions {
            model: ModelKind::Full,
            ..options.fit
        },
    )?;
    let t0_c = options
        .t0_c
        .unwrap_or_else(|| median(&mut temperatures.to_vec()));
    let first = ThermalModel::constant(start.model, t0_c);
    match options.kind {
        ModelKind::Thermal => {
            solve::<{ ModelKind::Thermal.count() }>(&data, temperatures, first, start, options)
        }
        ModelKind::ThermalFull | ModelKind::Full | ModelKind::OffsetsOnly => {
            solve::<{ ModelKind::ThermalFull.count() }>(&data, temperatures, first, start, options)
        }
    }
}

fn check_temperatures(t: &[f64]) -> Result<(), SolveError> {
    let [lo, hi] = TEMPERATURE_RANGE_C;
    match t.iter().position(|x| !(lo..=hi).contains(x)) {
        Some(index) if !t[index].is_finite() => Err(SolveError::NonFiniteSample {
            index,
            what: "temperature".into(),
        }),
        Some(index) => Err(SolveError::InvalidTemperature {
            index,
            value_c: t[index],
        }),
        None => Ok(()),
    }
}

/// The residuals' gradient `ûᵀ ∂Bt/∂p` over the first `P` parameters, and the residual.
fn row<const P: usize>(model: &ThermalModel, bm: &[f64; 3], b0: f64, t_c: f64) -> (f64, [f64; P]) {
    let (bt, jac) = model.correct_with_jacobian(bm, t_c);
    let magnitude = norm(&bt);
    let inv = if magnitude > 0.0 {
        1.0 / magnitude
    } else {
        0.0
    };
    let u = bt.map(|v| v * inv);
    let g = std::array::from_fn(|j| (0..3).map(|i| u[i] * jac[i][j]).sum());
    (magnitude - b0, g)
}

/// `JᵀJ`, `Jᵀr`, `Σ r²` and `max |r|` at `model`.
struct Normal<const P: usize> {
    jtj: [[f64; P]; P],
    jtr: [f64; P],
    cost: f64,
    max_abs: f64,
}

fn normal<const P: usize>(data: &Data, t: &[f64], model: &ThermalModel) -> Normal<P> {
    let mut e = Normal {
        jtj: [[0.0; P]; P],
        jtr: [0.0; P],
        cost: 0.0,
        max_abs: 0.0,
    };
    for ((bm, &b0), &t_c) in data.bm.iter().zip(data.b0.iter()).zip(t) {
        let (r, g) = row::<P>(model, bm, b0, t_c);
        e.cost += r * r;
        e.max_abs = e.max_abs.max(r.abs());
        for i in 0..P {
            e.jtr[i] += g[i] * r;
            for j in i..P {
                e.jtj[i][j] += g[i] * g[j];
            }
        }
    }
    for i in 0..P {
        for j in 0..i {
            e.jtj[i][j] = e.jtj[j][i];
        }
    }
    e
}

fn cost(data: &Data, t: &[f64], model: &ThermalModel) -> f64 {
    data.bm
        .iter()
        .zip(data.b0.iter())
        .zip(t)
        .map(|((bm, &b0), &t_c)| (norm(&model.correct(bm, t_c)) - b0).powi(2))
        .sum()
}

/// The gate (module docs) at the start `model`: `Err` with the reason and the fix when the
/// temperatures cannot determine the thermal terms.
fn gate<const P: usize>(jtj: &[[f64; P]; P], t: &[f64]) -> Result<ThermalGate, SolveError> {
    let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let refuse = |why: String| SolveError::ThermalUndetermined {
        reason: format!(
            "{why}: the temperature terms need attitudes repeated at temperatures ≥ {MIN_SPAN_C:.0} °C apart; fit with --model full"
        ),
    };
    if hi - lo < MIN_SPAN_C {
        return Err(refuse(if hi - lo < 0.05 {
            format!("the session is at one temperature ({lo:.1} °C)")
        } else {
            format!("the session covers {lo:.1}–{hi:.1} °C")
        }));
    }
    let statics = fluxcal_model::ErrorModel::N_PARAMETERS;
    let thermal_share: Vec<f64> = match spd_inverse(jtj) {
        // (C⁻¹)_jj of the column-scaled matrix is (A⁻¹)_jj A_jj.
        Some(inv) => (statics..P)
            .map(|j| 1.0 / (inv[j][j] * jtj[j][j]))
            .collect(),
        None => vec![0.0; P - statics],
    };
    let gate = ThermalGate {
        span_c: [lo, hi],
        thermal_share,
    };
    let share = gate.min_share();
    if !(share >= MIN_THERMAL_SHARE) {
        return Err(refuse(format!(
            "the session covers {lo:.1}–{hi:.1} °C, but the temperature follows the attitude \
             (each attitude seen at about one temperature: the constant parameters absorb all \
             but {share:.1e} of a temperature term, {MIN_THERMAL_SHARE:e} needed)"
        )));
    }
    Ok(gate)
}

fn solve<const P: usize>(
    data: &Data,
    t: &[f64],
    first: ThermalModel,
    start: Fit,
    options: &ThermalOptions,
) -> Result<ThermalFit, SolveError> {
    let kind = options.kind;
    let n = data.len();
    if n <= P {
        return Err(SolveError::TooFewSamples { n, needed: P + 1 });
    }
    let mut params: [f64; P] = first
        .to_params(kind)
        .try_into()
        .map_err(|_| numerical("the parameter count does not match the kind"))?;
    let model_of = |p: &[f64; P]| ThermalModel::from_params(kind, p, first.t0_c);
    let mut current = normal::<P>(data, t, &first);
    let gate = gate(&current.jtj, t)?;
    let tolerance = options.fit.tolerance;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < options.fit.max_iterations {
        iterations += 1;
        let mut damped = current.jtj;
        for (i, row) in damped.iter_mut().enumerate() {
            row[i] *= 1.0 + lambda;
        }
        let Some(r) = cholesky(&damped) else {
            lambda *= 10.0;
            continue;
        };
        let step = cholesky_solve(&r, &current.jtr.map(|g| -g));
        let trial: [f64; P] = std::array::from_fn(|j| params[j] + step[j]);
        let model = model_of(&trial).ok_or_else(|| numerical("a step left the model"))?;
        let valid = model.at_t0.validate().is_ok();
        let trial_cost = if valid {
            cost(data, t, &model)
        } else {
            f64::INFINITY
        };
        if trial_cost <= current.cost {
            let change = current.cost - trial_cost;
            // The step relative to the parameters, each scaled by its column of J.
            let scaled = |v: &[f64; P]| -> f64 {
                (0..P)
                    .map(|j| (v[j] * current.jtj[j][j].sqrt()).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            let small_step = scaled(&step) <= tolerance * scaled(&params).max(f64::MIN_POSITIVE);
            params = trial;
            current = normal::<P>(data, t, &model);
            lambda = (lambda / 10.0).max(1e-12);
            if small_step || change <= tolerance * trial_cost {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    let model = model_of(&params).ok_or_else(|| numerical("the result is not a model"))?;
    let inverse = spd_inverse(&current.jtj)
        .ok_or_else(|| numerical("the thermal design is singular at the solution"))?;
    let sigma2 = current.cost / (n - P) as f64;
    let covariance =
        ParameterMatrix::from_fn(P, |i, j| 0.5 * (inverse[i][j] + inverse[j][i]) * sigma2);
    let (std_error, correlation) = std_and_correlation(&covariance);
    Ok(ThermalFit {
        kind,
        model,
        start,
        std_error,
        covariance,
        correlation,
        sigma_nt: sigma2.sqrt(),
        after: ResidualStats {
            rms_nt: (current.cost / n as f64).sqrt(),
            max_nt: current.max_abs,
        },
        iterations,
        gate,
    })
}

fn numerical(what: &str) -> SolveError {
    SolveError::Numerical {
        what: format!("thermal fit: {what}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_model::ErrorModel;

    #[test]
    fn the_row_gradient_matches_finite_differences() {
        let model = ThermalModel {
            at_t0: ErrorModel {
                scale: [1.00566, 0.999516, 1.002954],
                theta: [0.026, -0.0014, 0.0035],
                offset: [130.242, 45.845, 20.39],
            },
            t0_c: 18.0,
            scale_per_c: [28e-6, -12e-6, 35e-6],
            offset_nt_per_c: [0.3, -0.05, 0.45],
            theta_rad_per_c: [2e-6, -1e-6, 3e-6],
        };
        let kind = ModelKind::ThermalFull;
        let p = model.to_params(kind);
        let bm = [31_000.0, -12_000.0, 27_500.0];
        for t_c in [-4.0, 37.0] {
            let (_, g) = row::<18>(&model, &bm, 49_000.0, t_c);
            for j in 0..18 {
                let h = [1e-7, 1e-7, 1e-3, 1e-9, 1e-4, 1e-9][j / 3];
                let r = |d: f64| {
                    let mut q = p.clone();
                    q[j] += d;
                    let m = ThermalModel::from_params(kind, &q, model.t0_c).unwrap();
                    row::<18>(&m, &bm, 49_000.0, t_c).0
                };
                let fd = (r(h) - r(-h)) / (2.0 * h);
                assert!(
                    (fd - g[j]).abs() < 1e-5 * fd.abs().max(1.0),
                    "T {t_c}, {}: {} vs {fd}",
                    kind.parameters()[j].name,
                    g[j]
                );
            }
        }
    }
}
