//! The plausibility check after the fit (docs/solver.md, "Plausibility"): the gate asks whether
//! the attitudes *can* determine the model; this asks whether the answer is one a real fluxgate
//! can give. Data that do not follow the model (random vectors, a wrong reference, a gross
//! outlier in a small session, the wrong units) still produce *some* least-squares minimum; it is
//! refused here, with the parameter, its value, the accepted range and the likely causes.

use fluxcal_model::ErrorModel;
use fluxcal_model::linalg::{mat_vec, norm};

use crate::data::{Data, MEDIAN_SAMPLES, median, spaced_median};
use crate::error::SolveError;
use crate::par::map_chunks;
use crate::types::{ModelKind, Plausibility, SensorProfile, StopReason};

/// A robust residual scale (1.4826·MAD) below `σ̂ / HEAVY_TAIL_RATIO` marks the residuals as
/// heavy-tailed: for Gaussian residuals the two agree (ratio ≈ 1).
const HEAVY_TAIL_RATIO: f64 = 2.0;
/// Below this σ̂ (nT) the residuals are rounding, not noise, and their tails mean nothing: it is
/// a femtotesla, 10⁴ below the quietest fluxgate's noise (a few pT) and 10⁴ above the rounding of
/// a 10⁵ nT field in `f64` (about 2·10⁻¹¹ nT).
const ROUNDING_SIGMA_NT: f64 = 1e-6;
/// When the three scale factors agree within this ratio, a common factor far from 1 is a units
/// or `--field` mistake, not three broken axes.
const COMMON_SCALE_SPREAD: f64 = 1.2;

/// What the check looks at.
pub(crate) struct Outcome<'a> {
    pub model: &'a ErrorModel,
    pub kind: ModelKind,
    pub sigma_nt: f64,
    /// Whether σ̂ is Huber's (bounded by the threshold): then the advice is not to try Huber.
    pub robust: bool,
    pub stop: StopReason,
    pub iterations: usize,
    pub last_step: f64,
    pub last_cost_change_nt2: f64,
    pub final_cost_nt2: f64,
    pub tolerance: f64,
}

/// Refuses an implausible fit (`Ok` when `limits` is `None` or the fit passes). A refusal names
/// the sensor profile whose limits would accept the fit, when one would.
pub(crate) fn check(
    data: &Data,
    outcome: &Outcome,
    limits: Option<&Plausibility>,
) -> Result<(), SolveError> {
    let Some(limits) = limits else {
        return Ok(());
    };
    let Err(mut err) = check_limits(data, outcome, limits) else {
        return Ok(());
    };
    let accepting = SensorProfile::ALL.into_iter().find(|p| {
        let other = p.plausibility();
        other != *limits && check_limits(data, outcome, &other).is_ok()
    });
    if let SolveError::Implausible {
        accepting_profile, ..
    }
    | SolveError::PoorFit {
        accepting_profile, ..
    } = &mut err
    {
        *accepting_profile = accepting;
    }
    Err(err)
}

fn check_limits(data: &Data, outcome: &Outcome, limits: &Plausibility) -> Result<(), SolveError> {
    if limits.require_convergence && outcome.stop == StopReason::MaxIterations {
        return Err(SolveError::NotConverged {
            iterations: outcome.iterations,
            last_step: outcome.last_step,
            tolerance: outcome.tolerance,
            last_cost_change_nt2: outcome.last_cost_change_nt2,
            final_cost_nt2: outcome.final_cost_nt2,
        });
    }
    let field = spaced_median(&data.b0);
    let model = outcome.model;
    let median_magnitude_nt = centred_median(data, model);

    let max_sigma = limits.max_residual_over_field * field;
    if !(outcome.sigma_nt <= max_sigma) {
        let scale = robust_scale(data, model);
        let robust_scale_nt =
            heavy_tailed(outcome.sigma_nt, scale, outcome.robust).then_some(scale);
        return Err(SolveError::PoorFit {
            sigma_nt: outcome.sigma_nt,
            limit_nt: max_sigma,
            percent: 100.0 * limits.max_residual_over_field,
            field_nt: field,
            median_magnitude_nt,
            robust_scale_nt,
            accepting_profile: None,
        });
    }
    let implausible = |parameter: &str, value: f64, lower: f64, upper: f64, common: bool| {
        SolveError::Implausible {
            parameter: parameter.into(),
            value,
            lower,
            upper,
            common_scale: if common { common_scale(model) } else { None },
            median_magnitude_nt,
            field_nt: field,
            accepting_profile: None,
        }
    };
    if outcome.kind == ModelKind::Full {
        let [lo, hi] = limits.scale_range;
        for (i, &k) in model.scale.iter().enumerate() {
            if !(k >= lo && k <= hi) {
                return Err(implausible(["kx", "ky", "kz"][i], k, lo, hi, true));
            }
        }
        for (i, &t) in model.theta.iter().enumerate() {
            if !(t.abs() <= limits.max_abs_theta_rad) {
                let max = limits.max_abs_theta_rad;
                return Err(implausible(["θx", "θy", "θz"][i], t, -max, max, false));
            }
        }
    }
    let b = norm(&model.offset);
    let max_b = limits.max_offset_over_field * field;
    if !(b <= max_b) {
        return Err(implausible("|b|", b, 0.0, max_b, false));
    }
    Ok(())
}

/// The scale factor all three axes share, when they agree within [`COMMON_SCALE_SPREAD`] (a
/// units or wrong-field mistake).
fn common_scale(model: &ErrorModel) -> Option<f64> {
    let k = model.scale;
    let (lo, hi) = (
        k.iter().copied().fold(f64::INFINITY, f64::min),
        k.iter().copied().fold(0.0, f64::max),
    );
    (lo > 0.0 && hi / lo <= COMMON_SCALE_SPREAD).then(|| (k[0] * k[1] * k[2]).cbrt())
}

/// Whether the residuals of a fit are heavy-tailed: σ̂ more than [`HEAVY_TAIL_RATIO`] times the
/// robust scale `robust_scale_nt` (1.4826·MAD). A robust fit's σ̂ is bounded, so it never is;
/// nor is a noise-free fit's (σ̂ below [`ROUNDING_SIGMA_NT`]).
pub(crate) fn heavy_tailed(sigma_nt: f64, robust_scale_nt: f64, robust: bool) -> bool {
    !robust && sigma_nt > ROUNDING_SIGMA_NT && sigma_nt > HEAVY_TAIL_RATIO * robust_scale_nt
}

/// The robust scale 1.4826·MAD (nT) of the residuals `|L Bm − b| − B0`, over at most
/// [`MEDIAN_SAMPLES`] evenly spaced samples (the scale, not its last digit, is what is compared).
pub(crate) fn robust_scale(data: &Data, model: &ErrorModel) -> f64 {
    let l = model.correction_matrix();
    let b = model.offset;
    let step = data.len().div_ceil(MEDIAN_SAMPLES).max(1);
    let residuals: Vec<f64> = map_chunks(data.len(), |range| {
        range
            .filter(|i| i % step == 0)
            .map(|i| {
                let w = mat_vec(&l, &data.bm[i]);
                norm(&[w[0] - b[0], w[1] - b[1], w[2] - b[2]]) - data.b0[i]
            })
            .collect::<Vec<_>>()
    })
    .concat();
    let mut work = residuals.clone();
    let centre = median(&mut work);
    for (w, r) in work.iter_mut().zip(&residuals) {
        *w = (r - centre).abs();
    }
    1.4826 * median(&mut work)
}

/// The median of `|Bm − c|` over spaced samples, `c` the fitted model's centre in the measured
/// frame: the readings' size without their offsets (raw magnitudes mislead when offsets are
/// comparable to the field), still in the readings' own units (K not applied).
fn centred_median(data: &Data, model: &ErrorModel) -> f64 {
    let c = model.measured_centre();
    let step = data.len().div_ceil(MEDIAN_SAMPLES).max(1);
    let mut picked: Vec<f64> = data
        .bm
        .iter()
        .step_by(step)
        .map(|bm| norm(&[bm[0] - c[0], bm[1] - c[1], bm[2] - c[2]]))
        .collect();
    median(&mut picked)
}
