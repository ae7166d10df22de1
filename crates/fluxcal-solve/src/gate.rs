//! The identifiability gate: does the session determine the model? (docs/solver.md, "Gate").
//!
//! Three measurements, each compared with a documented threshold:
//! - the eigenvalues of the covariance of the unit field directions (one near zero: one cone or
//!   plane; two near zero: one direction or one arc);
//! - `σ9/σ1` of the scaled quadric design (the attitudes must fix nine of its ten directions);
//! - the condition number of the column-scaled Jacobian at the linear estimate.

use fluxcal_model::ErrorModel;
use fluxcal_model::linalg::norm;
use serde::{Deserialize, Serialize};

use crate::data::{Data, median};
use crate::dense::{scaled_condition, symmetric_eigenvalues3};
use crate::error::{Degeneracy, SolveError};
use crate::gauss_newton::evaluate_normal;
use crate::kernel::{FullKernel, Kernel, OffsetsKernel};
use crate::linear::Design;
use crate::types::{LinearFit, ModelKind};

/// Samples the full model needs at least (nine parameters, plus one to leave a residual).
pub const MIN_SAMPLES: usize = 10;
/// Samples the offsets-only model needs at least.
pub const MIN_SAMPLES_OFFSETS: usize = 4;
/// The smallest direction-covariance eigenvalue below which the directions lie on one cone or
/// plane: an rms spread of 0.03 rad (1.8°) out of that plane.
pub const CONE_EIGENVALUE: f64 = 1e-3;
/// The second-smallest direction-covariance eigenvalue below which the directions stay near one
/// direction or one arc: an rms spread of 0.1 rad (5.7°) across it.
pub const ONE_DIRECTION_EIGENVALUE: f64 = 1e-2;
/// The largest condition number of the column-scaled Jacobian accepted: the normal equations
/// square it (1e12 leaves four significant digits), and a parameter's error is the noise
/// amplified by up to this factor.
pub const MAX_CONDITION: f64 = 1e6;
/// The smallest `σ9/σ1` of the scaled quadric design: below it the design has lost a second
/// direction (the first, σ10, is lost by construction with a constant reference).
pub const MIN_DESIGN_RATIO: f64 = 1e-7;

/// What the condition number was computed from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ConditionSource {
    /// The column-scaled nine-parameter Jacobian at the linear estimate.
    Jacobian,
    /// `σ1/σ9` of the scaled quadric design (the linear estimate was not available).
    QuadricDesign,
    /// Nothing could be computed (too few samples).
    Unavailable,
}

/// The gate's measurements and verdicts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Identifiability {
    /// Samples.
    pub n_samples: usize,
    /// Ascending eigenvalues of the covariance of the unit directions `(Bm − centre)/|Bm − centre|`
    /// (isotropic directions give 1/3 each).
    pub direction_eigenvalues: [f64; 3],
    /// The same for the raw directions `Bm/|Bm|`.
    pub raw_direction_eigenvalues: [f64; 3],
    /// The centre removed (nT): the linear fit's ellipsoid centre `U b` when it was available and
    /// plausible (below half the median |Bm|), else zero.
    pub centre_nt: [f64; 3],
    /// Whether `centre_nt` came from the linear fit.
    pub centred_on_linear_fit: bool,
    /// Condition number of the column-scaled full problem (see `condition_source`).
    pub condition_number: f64,
    /// What `condition_number` was computed from.
    pub condition_source: ConditionSource,
    /// Condition number of the column-scaled offsets-only Jacobian at `b = centre`.
    pub offsets_condition_number: f64,
    /// Singular values of the scaled quadric design, descending (empty below ten samples).
    pub design_singular_values: Vec<f64>,
    /// Why the full model would be refused, if it would.
    pub verdict: Option<Degeneracy>,
    /// Why the offsets-only model would be refused, if it would.
    pub offsets_verdict: Option<Degeneracy>,
}

impl Identifiability {
    /// The error the gate raises for `kind`, if it refuses.
    pub fn refusal(&self, kind: ModelKind) -> Option<SolveError> {
        let [l1, l2, l3] = self.direction_eigenvalues;
        let [r1, r2, r3] = self.raw_direction_eigenvalues;
        let eig = format!(
            "direction-covariance eigenvalues {l1:.2e}, {l2:.2e}, {l3:.2e} (raw {r1:.2e}, {r2:.2e}, {r3:.2e})"
        );
        let (reason, measured, advice) = match kind {
            ModelKind::Full => {
                let reason = self.verdict?;
                match reason {
                    Degeneracy::TooFewSamples => (
                        reason,
                        format!("{} samples, at least {MIN_SAMPLES} needed", self.n_samples),
                        "record more attitudes (a few dozen, spread over the sphere)".to_string(),
                    ),
                    Degeneracy::OneDirection => (
                        reason,
                        format!("{eig}; the second is below {ONE_DIRECTION_EIGENVALUE:.0e}"),
                        "scale factors and angles cannot be separated from the offsets; the data support only the offsets-only model (--model offsets, ModelKind::OffsetsOnly), or fly/rotate through more headings and tilts".to_string(),
                    ),
                    Degeneracy::SingleCone => (
                        reason,
                        format!("{eig}; the smallest is below {CONE_EIGENVALUE:.0e}"),
                        "tilt the turntable axis and add attitudes about a second axis".to_string(),
                    ),
                    Degeneracy::IllConditioned => (
                        reason,
                        format!(
                            "condition number {:.3e} ({:?}, limit {MAX_CONDITION:.0e}), design σ9/σ1 {:.3e} (limit {MIN_DESIGN_RATIO:.0e}); {eig}",
                            self.condition_number,
                            self.condition_source,
                            self.design_ratio()
                        ),
                        "add attitudes that spread the field over the sphere, or fit the offsets-only model (--model offsets)".to_string(),
                    ),
                }
            }
            ModelKind::OffsetsOnly => {
                let reason = self.offsets_verdict?;
                match reason {
                    Degeneracy::TooFewSamples => (
                        reason,
                        format!("{} samples, at least {MIN_SAMPLES_OFFSETS} needed", self.n_samples),
                        "record more samples".to_string(),
                    ),
                    _ => (
                        reason,
                        format!(
                            "offsets-only condition number {:.3e} (limit {MAX_CONDITION:.0e}); {eig}",
                            self.offsets_condition_number
                        ),
                        "the field directions do not vary enough to fix even the three offsets: record samples at other headings".to_string(),
                    ),
                }
            }
        };
        Some(SolveError::Unidentifiable {
            reason,
            measured,
            advice,
        })
    }

    /// `σ9/σ1` of the scaled design (NaN when not computed).
    pub fn design_ratio(&self) -> f64 {
        match (
            self.design_singular_values.first(),
            self.design_singular_values.get(8),
        ) {
            (Some(&s1), Some(&s9)) if s1 > 0.0 => s9 / s1,
            (Some(_), Some(_)) => 0.0,
            _ => f64::NAN,
        }
    }
}

/// Eigenvalues of the covariance of the unit directions of `Bm − centre` (zero vectors skipped).
fn direction_eigenvalues(data: &Data, centre: &[f64; 3]) -> [f64; 3] {
    let mut mean = [0.0; 3];
    let mut second = [[0.0; 3]; 3];
    let mut count = 0usize;
    for bm in data.bm {
        let d = [bm[0] - centre[0], bm[1] - centre[1], bm[2] - centre[2]];
        let m = norm(&d);
        if !(m > 0.0) {
            continue;
        }
        let u = [d[0] / m, d[1] / m, d[2] / m];
        count += 1;
        for i in 0..3 {
            mean[i] += u[i];
            for j in 0..3 {
                second[i][j] += u[i] * u[j];
            }
        }
    }
    if count == 0 {
        return [0.0; 3];
    }
    let c = count as f64;
    let mut cov = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            cov[i][j] = second[i][j] / c - mean[i] * mean[j] / (c * c);
        }
    }
    symmetric_eigenvalues3(&cov).map(|e| e.max(0.0))
}

/// The gate's measurements on validated data; also returns the linear fit it computed.
pub(crate) fn measure(data: &Data) -> (Identifiability, Option<Result<LinearFit, SolveError>>) {
    let n = data.len();
    let design = (n >= MIN_SAMPLES).then(|| Design::new(data));
    let linear = match &design {
        Some(Ok(d)) => Some(d.solve(data)),
        Some(Err(e)) => Some(Err(e.clone())),
        None => None,
    };
    let start = linear
        .as_ref()
        .and_then(|l| l.as_ref().ok())
        .map(|l| l.model);
    let sv = match &design {
        Some(Ok(d)) => d.sv.to_vec(),
        _ => Vec::new(),
    };
    let ident = measure_with(data, start.as_ref(), sv);
    (ident, linear)
}

/// The measurements with the centre and Jacobian taken from `start` (when given).
pub(crate) fn measure_with(
    data: &Data,
    start: Option<&ErrorModel>,
    design_singular_values: Vec<f64>,
) -> Identifiability {
    let n = data.len();
    let mut mags: Vec<f64> = data.bm.iter().map(norm).collect();
    let typical = median(&mut mags);
    let centre = start
        .map(ErrorModel::measured_centre)
        .filter(|c| norm(c) <= 0.5 * typical);
    let centred_on_linear_fit = centre.is_some();
    let centre_nt = centre.unwrap_or([0.0; 3]);
    let raw = direction_eigenvalues(data, &[0.0; 3]);
    let centred = if centred_on_linear_fit {
        direction_eigenvalues(data, &centre_nt)
    } else {
        raw
    };

    let jacobian_condition = start
        .and_then(|m| FullKernel::new(&m.to_params()))
        .map(|k| {
            let e = evaluate_normal::<FullKernel, 9>(&k, data, None);
            scaled_condition(&e.jtj)
        });
    let mut ident = Identifiability {
        n_samples: n,
        direction_eigenvalues: centred,
        raw_direction_eigenvalues: raw,
        centre_nt,
        centred_on_linear_fit,
        condition_number: f64::INFINITY,
        condition_source: ConditionSource::Unavailable,
        offsets_condition_number: f64::INFINITY,
        design_singular_values,
        verdict: None,
        offsets_verdict: None,
    };
    if let Some(c) = jacobian_condition {
        ident.condition_number = c;
        ident.condition_source = ConditionSource::Jacobian;
    } else if ident.design_singular_values.len() == 10 {
        let r = ident.design_ratio();
        ident.condition_number = if r > 0.0 { 1.0 / r } else { f64::INFINITY };
        ident.condition_source = ConditionSource::QuadricDesign;
    }
    if n > 0
        && let Some(k) = OffsetsKernel::new(&centre_nt)
    {
        let e = evaluate_normal::<OffsetsKernel, 3>(&k, data, None);
        ident.offsets_condition_number = scaled_condition(&e.jtj);
    }

    // Decide on the smaller of the centred and raw spreads: a wrong centre can only invent spread.
    let lam: [f64; 3] = std::array::from_fn(|i| centred[i].min(raw[i]));
    ident.verdict = if n < MIN_SAMPLES {
        Some(Degeneracy::TooFewSamples)
    } else if lam[1] < ONE_DIRECTION_EIGENVALUE {
        Some(Degeneracy::OneDirection)
    } else if lam[0] < CONE_EIGENVALUE {
        Some(Degeneracy::SingleCone)
    } else if !(ident.design_ratio().is_nan() || ident.design_ratio() >= MIN_DESIGN_RATIO)
        || !(ident.condition_number <= MAX_CONDITION)
    {
        Some(Degeneracy::IllConditioned)
    } else {
        None
    };
    ident.offsets_verdict = if n < MIN_SAMPLES_OFFSETS {
        Some(Degeneracy::TooFewSamples)
    } else if !(ident.offsets_condition_number <= MAX_CONDITION) {
        Some(Degeneracy::IllConditioned)
    } else {
        None
    };
    ident
}
