//! The plausibility check after the fit (docs/solver.md, "Plausibility"): the gate asks whether
//! the attitudes *can* determine the model; this asks whether the answer is one a real fluxgate
//! can give. Data that do not follow the model (random vectors, a wrong reference, a gross
//! outlier in a small session, the wrong units) still produce *some* least-squares minimum; it is
//! refused here, with the parameter, its value, the accepted range and the likely causes.

use fluxcal_model::ErrorModel;
use fluxcal_model::linalg::{mat_vec, norm};

use crate::data::{Data, median};
use crate::error::SolveError;
use crate::par::map_chunks;
use crate::types::{ModelKind, Plausibility, SensorProfile, StopReason};

/// A robust residual scale (1.4826·MAD) below `σ̂ / HEAVY_TAIL_RATIO` marks the residuals as
/// heavy-tailed: for Gaussian residuals the two agree (ratio ≈ 1).
const HEAVY_TAIL_RATIO: f64 = 2.0;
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
    if let Some(p) = accepting
        && let SolveError::Implausible { advice, .. } | SolveError::PoorFit { advice, .. } =
            &mut err
    {
        let name = p.name();
        *advice = format!(
            "the {name} profile accepts this fit: if the sensor is one, add --sensor {name}; {advice}"
        );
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
    let causes = causes(data, outcome, field);

    let max_sigma = limits.max_residual_over_field * field;
    if !(outcome.sigma_nt <= max_sigma) {
        let advice = if !outcome.robust && heavy_tailed(data, model, outcome.sigma_nt) {
            format!(
                "the residuals are heavy-tailed (σ̂ is more than {HEAVY_TAIL_RATIO} times their robust scale 1.4826·MAD): a few outliers dominate; try --robust huber, or remove them; {causes}"
            )
        } else {
            causes.clone()
        };
        return Err(SolveError::PoorFit {
            sigma_nt: outcome.sigma_nt,
            limit_nt: max_sigma,
            percent: 100.0 * limits.max_residual_over_field,
            field_nt: field,
            advice,
        });
    }
    if outcome.kind == ModelKind::Full {
        let [lo, hi] = limits.scale_range;
        for (i, &k) in model.scale.iter().enumerate() {
            if !(k >= lo && k <= hi) {
                return Err(SolveError::Implausible {
                    parameter: ["kx", "ky", "kz"][i].into(),
                    value: k,
                    accepted: format!("[{lo}, {hi}]"),
                    advice: format!("{}{causes}", common_scale(model)),
                });
            }
        }
        for (i, &t) in model.theta.iter().enumerate() {
            if !(t.abs() <= limits.max_abs_theta_rad) {
                return Err(SolveError::Implausible {
                    parameter: ["θx", "θy", "θz"][i].into(),
                    value: t,
                    accepted: format!("|θ| ≤ {} rad", limits.max_abs_theta_rad),
                    advice: causes,
                });
            }
        }
    }
    let b = norm(&model.offset);
    let max_b = limits.max_offset_over_field * field;
    if !(b <= max_b) {
        let [bx, by, bz] = model.offset;
        return Err(SolveError::Implausible {
            parameter: "|b|".into(),
            value: b,
            accepted: format!(
                "|b| ≤ {max_b:.6e} nT ({} × the median reference field)",
                limits.max_offset_over_field
            ),
            advice: format!("b = ({bx:.1}, {by:.1}, {bz:.1}) nT; {causes}"),
        });
    }
    Ok(())
}

/// The likely causes, in the order of how often they happen.
fn causes(data: &Data, outcome: &Outcome, field: f64) -> String {
    let magnitude = centred_median(data, outcome.model);
    let ratio = magnitude / field;
    let units = if (0.5..=2.0).contains(&ratio) {
        "a wrong --field or units".to_string()
    } else {
        format!(
            "the readings' median magnitude about their fitted centre is {magnitude:.4e} nT but the reference's is {field:.4e} nT (ratio {ratio:.3e}): probably a wrong --field or the vectors and reference in different units (--units)"
        )
    };
    let huber = if outcome.robust {
        ""
    } else {
        ", outliers (try --robust huber)"
    };
    format!(
        "likely causes: {units}, vectors and reference that do not belong together or do not follow the model{huber}; --no-plausibility-check accepts it for an unusual sensor"
    )
}

/// A remark when all three scale factors share one factor (a units or `--field` mistake).
fn common_scale(model: &ErrorModel) -> String {
    let k = model.scale;
    let (lo, hi) = (
        k.iter().copied().fold(f64::INFINITY, f64::min),
        k.iter().copied().fold(0.0, f64::max),
    );
    if lo > 0.0 && hi / lo <= COMMON_SCALE_SPREAD {
        let g = (k[0] * k[1] * k[2]).cbrt();
        format!(
            "all three scale factors are about {g:.4}: the reference field is {:.4} times what the readings say; ",
            1.0 / g
        )
    } else {
        String::new()
    }
}

/// Whether σ̂ is well above the robust scale of the residuals `|L Bm − b| − B0`.
fn heavy_tailed(data: &Data, model: &ErrorModel, sigma: f64) -> bool {
    let l = model.correction_matrix();
    let b = model.offset;
    let residuals: Vec<f64> = map_chunks(data.len(), |range| {
        range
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
    let scale = 1.4826 * median(&mut work);
    sigma > HEAVY_TAIL_RATIO * scale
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

/// Most values a plausibility median looks at: the thresholds need the field's scale, not its
/// exact median, and a full copy and selection would cost ~0.5 ms per 10⁵ samples.
const MEDIAN_SAMPLES: usize = 8191;

/// The median of at most [`MEDIAN_SAMPLES`] evenly spaced values (all of them when fewer).
fn spaced_median(values: &[f64]) -> f64 {
    let step = values.len().div_ceil(MEDIAN_SAMPLES).max(1);
    let mut picked: Vec<f64> = values.iter().step_by(step).copied().collect();
    median(&mut picked)
}
