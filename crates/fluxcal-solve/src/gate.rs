//! The identifiability gate: does the session determine the model? (docs/solver.md, "Gate").
//!
//! Three measurements, each compared with a documented threshold:
//! - the spread of what the fit sees: the eigenvalues of the covariance of the offset-corrected
//!   directions `(Bm − centre)/|Bm − centre|` (centre from the linear step, whatever its size), and,
//!   as a guard that a wrong centre cannot invent spread, of the readings themselves relative to
//!   their squared distance from that centre (translation invariant: offsets cannot hide it).
//!   One near zero: one cone or plane; two near zero: one direction or one arc;
//! - `σ9/σ1` of the scaled quadric design (the attitudes must fix nine of its ten directions);
//! - `σ9/σ1` of the same design on the whitened directions `Bm/B0` (two cones: the directions lie
//!   on a second quadric, the product of two planes);
//! - the condition number of the column-scaled Jacobian at the linear estimate.

use faer::Mat;
use fluxcal_model::ErrorModel;
use fluxcal_model::linalg::norm;
use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use crate::data::{Data, median, spaced_median};
use crate::dense::{
    cholesky, cholesky_solve, scaled_condition, symmetric_eigenvalues3, tall_r, thin_svd,
};
use crate::error::{Degeneracy, SolveError};
use crate::gauss_newton::{Evaluation, evaluate_normal};
use crate::kernel::{FULL, FullKernel, Kernel};
use crate::linear::{Design, quadric_terms};
use crate::par::{CHUNK, map_chunks};
use crate::types::{LinearFit, ModelKind, ResidualStats};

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

/// The smallest `σ9/σ1` of the quadric design on the whitened directions (see
/// [`Identifiability::direction_design_ratio`]): below it the directions lie, besides the
/// ellipsoid, on a second quadric of rank ≤ 2 (two cones: the product of their two planes), and
/// the ellipsoid through them is not unique. Measured (test `gate_two_cones.rs`): noise-free
/// two-cone data give rounding (≤ 5e-16), 0.1 nT noise at 50 000 nT 3e-6 to 8e-6, 1 nT 3e-5
/// (the noise over the field); well-spread attitudes 0.12 to 0.5, about geometric mean apart.
pub const MIN_DIRECTION_DESIGN_RATIO: f64 = 1e-3;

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
    /// The same for the raw directions `Bm/|Bm|` (reported only: large offsets crowd them into one
    /// direction even when the field covers the sphere).
    pub raw_direction_eigenvalues: [f64; 3],
    /// Ascending eigenvalues of the covariance of the readings `Bm`, divided by their mean squared
    /// distance from `centre_nt` (isotropic full coverage gives about 1/3 each). Offsets do not
    /// change it; a centre far from the true one can only lower it.
    pub spread_eigenvalues: [f64; 3],
    /// The centre removed (nT): the linear fit's ellipsoid centre `U b` when it was available and
    /// finite (an algebraic sphere fit's centre for the offsets-only model), else zero.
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
    /// `σ9/σ1` of the column-scaled quadric design `φ(z)` on the whitened directions
    /// `z = W (Bm/B0 − mean)` (`W` makes their covariance the identity; an affine map, so the
    /// quadrics through the data stay quadrics). σ10 is the ellipsoid itself; a small σ9 is a
    /// second quadric through the directions: two cones (two tilts of a turntable axis). NaN when
    /// not measured (below ten samples, or the directions already refused).
    pub direction_design_ratio: f64,
    /// Why the full model would be refused, if it would.
    pub verdict: Option<Degeneracy>,
    /// Why the offsets-only model would be refused, if it would.
    pub offsets_verdict: Option<Degeneracy>,
}

impl Identifiability {
    /// The error the gate raises for `kind`, if it refuses.
    pub fn refusal(&self, kind: ModelKind) -> Option<SolveError> {
        let reason = match kind {
            // The thermal kinds start from the nine-parameter fit and its gate.
            ModelKind::Full | ModelKind::Thermal | ModelKind::ThermalFull => self.verdict?,
            ModelKind::OffsetsOnly => self.offsets_verdict?,
        };
        Some(SolveError::Unidentifiable {
            reason,
            model: kind,
            n_samples: self.n_samples,
            direction_eigenvalues: self.direction_eigenvalues,
            spread_eigenvalues: self.spread_eigenvalues,
            raw_direction_eigenvalues: self.raw_direction_eigenvalues,
            condition_number: self.condition_number,
            offsets_condition_number: self.offsets_condition_number,
            design_ratio: self.design_ratio(),
            direction_design_ratio: self.direction_design_ratio,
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

/// Sums over the unit directions `u` of `Bm − centre` (zero vectors skipped): count, `Σ u`,
/// `Σ u uᵀ` (which is also `JᵀJ` of the offsets-only model at `b = centre`).
#[derive(Clone, Copy, Default)]
struct Moments {
    count: usize,
    sum: [f64; 3],
    second: [[f64; 3]; 3],
}

impl Moments {
    #[inline(always)]
    fn add(&mut self, d: &[f64; 3], m: f64) {
        if !(m > 0.0) {
            return;
        }
        // One division, and the upper triangle only (`Σ u uᵀ` is symmetric): this runs for
        // every sample, twice per fit.
        let inv = 1.0 / m;
        let u = [d[0] * inv, d[1] * inv, d[2] * inv];
        self.count += 1;
        for i in 0..3 {
            self.sum[i] += u[i];
            for j in i..3 {
                self.second[i][j] += u[i] * u[j];
            }
        }
    }

    /// `second` with its lower triangle filled from the upper.
    fn symmetric(mut self) -> Self {
        for i in 0..3 {
            for j in 0..i {
                self.second[i][j] = self.second[j][i];
            }
        }
        self
    }

    fn merge(&mut self, other: &Moments) {
        self.count += other.count;
        for i in 0..3 {
            self.sum[i] += other.sum[i];
            for j in 0..3 {
                self.second[i][j] += other.second[i][j];
            }
        }
    }

    /// Eigenvalues of the covariance of the directions, ascending, clamped at 0.
    fn eigenvalues(&self) -> [f64; 3] {
        if self.count == 0 {
            return [0.0; 3];
        }
        let c = self.count as f64;
        let mut cov = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] = self.second[i][j] / c - self.sum[i] * self.sum[j] / (c * c);
            }
        }
        symmetric_eigenvalues3(&cov).map(|e| e.max(0.0))
    }
}

/// What one pass over the raw readings gives: the median `|Bm|`, the raw directions' moments and
/// the raw total-field error `| |Bm| − B0 |` (the fit's `before`).
pub(crate) struct RawPass {
    pub median_magnitude: f64,
    moments: Moments,
    pub before: ResidualStats,
}

pub(crate) fn raw_pass(data: &Data) -> RawPass {
    let n = data.len();
    let mut mags = vec![0.0; n];
    let parts: Vec<(Moments, f64, f64)> = mags
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, out)| {
            let start = c * CHUNK;
            let bm = &data.bm[start..start + out.len()];
            let b0 = &data.b0[start..start + out.len()];
            let mut moments = Moments::default();
            let (mut ss, mut max) = (0.0, 0.0f64);
            for ((m, bm), &b0) in out.iter_mut().zip(bm).zip(b0) {
                *m = norm(bm);
                moments.add(bm, *m);
                let e = (*m - b0).abs();
                ss += e * e;
                max = max.max(e);
            }
            (moments, ss, max)
        })
        .collect();
    let mut moments = Moments::default();
    let (mut ss, mut max) = (0.0, 0.0f64);
    for (m, s, x) in &parts {
        moments.merge(m);
        ss += s;
        max = max.max(*x);
    }
    let nan = n == 0;
    RawPass {
        median_magnitude: median(&mut mags),
        moments: moments.symmetric(),
        before: ResidualStats {
            rms_nt: if nan {
                f64::NAN
            } else {
                (ss / n as f64).sqrt()
            },
            max_nt: if nan { f64::NAN } else { max },
        },
    }
}

/// Sums over `d = Bm − centre`: the unit directions' moments, and `Σ d`, `Σ d dᵀ` (the readings'
/// own covariance, which no centre changes) with `Σ |d|²` to scale it.
#[derive(Clone, Copy, Default)]
struct Centred {
    directions: Moments,
    sum: [f64; 3],
    second: [[f64; 3]; 3],
    squared: f64,
}

impl Centred {
    fn merge(&mut self, other: &Centred) {
        self.directions.merge(&other.directions);
        self.squared += other.squared;
        for i in 0..3 {
            self.sum[i] += other.sum[i];
            for j in 0..3 {
                self.second[i][j] += other.second[i][j];
            }
        }
    }

    /// Eigenvalues of the readings' covariance over their mean squared distance from the centre,
    /// ascending, clamped at 0: the directions' spread as the readings themselves set it.
    fn spread_eigenvalues(&self) -> [f64; 3] {
        let c = self.directions.count as f64;
        self.covariance_eigenvalues(self.squared / c)
    }

    /// Eigenvalues of the readings' covariance over `scale²`, ascending, clamped at 0.
    fn covariance_eigenvalues(&self, mean_squared: f64) -> [f64; 3] {
        let c = self.directions.count as f64;
        if !(c > 0.0 && mean_squared > 0.0) {
            return [0.0; 3];
        }
        let cov: [[f64; 3]; 3] = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                (self.second[i][j] / c - self.sum[i] * self.sum[j] / (c * c)) / mean_squared
            })
        });
        symmetric_eigenvalues3(&cov).map(|e| e.max(0.0))
    }
}

/// One centre the gate looked from, with what it saw.
struct Candidate {
    centre: [f64; 3],
    from_linear: bool,
    lam: [f64; 3],
    spread: [f64; 3],
    moments: Centred,
}

impl Candidate {
    fn new(data: &Data, centre: [f64; 3], from_linear: bool) -> Candidate {
        let moments = centred_moments(data, &centre);
        Candidate {
            centre,
            from_linear,
            lam: moments.directions.eigenvalues(),
            spread: moments.spread_eigenvalues(),
            moments,
        }
    }

    /// The spread the verdict uses: the smaller of the directions' and the readings'.
    fn score(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.lam[i].min(self.spread[i]))
    }

    /// Whether this candidate sees more spread: the second eigenvalue first (one direction is the
    /// graver degeneracy), then the smallest.
    fn better_than(&self, other: &Candidate) -> bool {
        let (a, b) = (self.score(), other.score());
        (a[1].min(ONE_DIRECTION_EIGENVALUE), a[0]) > (b[1].min(ONE_DIRECTION_EIGENVALUE), b[0])
    }
}

/// The moments of `Bm − centre`.
fn centred_moments(data: &Data, centre: &[f64; 3]) -> Centred {
    let parts = map_chunks(data.len(), |range| {
        let mut m = Centred::default();
        for bm in &data.bm[range] {
            let d = [bm[0] - centre[0], bm[1] - centre[1], bm[2] - centre[2]];
            let r = norm(&d);
            m.directions.add(&d, r);
            m.squared += r * r;
            for i in 0..3 {
                m.sum[i] += d[i];
                for j in i..3 {
                    m.second[i][j] += d[i] * d[j];
                }
            }
        }
        m
    });
    let mut m = Centred::default();
    for p in &parts {
        m.merge(p);
    }
    m.directions = m.directions.symmetric();
    for i in 0..3 {
        for j in 0..i {
            m.second[i][j] = m.second[j][i];
        }
    }
    m
}

/// The centre of the algebraic sphere fit `|Bm − c|² = B0²`, linear in `(c, |c|²)`: where the
/// offsets-only model's gate looks from (and its iteration starts) when there is no linear step.
/// `None` when the 4×4 normal equations are singular.
pub(crate) fn sphere_centre(data: &Data, scale: f64) -> Option<[f64; 3]> {
    if !(scale > 0.0) {
        return None;
    }
    // Rows [2 Bm/s, −1] · [c/s, |c|²/s²] = (|Bm|² − B0²)/s², accumulated as normal equations.
    let parts = map_chunks(data.len(), |range| {
        let mut ata = [[0.0; 4]; 4];
        let mut atb = [0.0; 4];
        for i in range {
            let bm = &data.bm[i];
            let x = [bm[0] / scale, bm[1] / scale, bm[2] / scale];
            let row = [2.0 * x[0], 2.0 * x[1], 2.0 * x[2], -1.0];
            let f = data.b0[i] / scale;
            let rhs = x[0] * x[0] + x[1] * x[1] + x[2] * x[2] - f * f;
            for a in 0..4 {
                atb[a] += row[a] * rhs;
                for b in 0..4 {
                    ata[a][b] += row[a] * row[b];
                }
            }
        }
        (ata, atb)
    });
    let mut ata = [[0.0; 4]; 4];
    let mut atb = [0.0; 4];
    for (a, b) in &parts {
        for i in 0..4 {
            atb[i] += b[i];
            for j in 0..4 {
                ata[i][j] += a[i][j];
            }
        }
    }
    let r = cholesky(&ata)?;
    let x = cholesky_solve(&r, &atb);
    let c = [x[0] * scale, x[1] * scale, x[2] * scale];
    c.iter().all(|v| v.is_finite()).then_some(c)
}

/// The gate's full-model result: the measurements, the linear fit it computed and the
/// normal-equations evaluation at the linear estimate (the start of Gauss-Newton).
pub(crate) type Measured = (
    Identifiability,
    Option<Result<LinearFit, SolveError>>,
    Option<Evaluation<FULL>>,
);

/// Above this many samples, the linear step that starts Gauss-Newton may run on a subsample
/// (docs/solver.md, "Subsampled start").
pub const SUBSAMPLED_START_ABOVE: usize = 32_768;
/// About how many evenly spaced samples that subsample keeps.
pub const SUBSAMPLED_START_ROWS: usize = 8_192;
/// How far the subsample's `σ9/σ1` must clear [`MIN_DESIGN_RATIO`] for it to be used: a design
/// nearer the limit is decided on every sample.
const SUBSAMPLED_START_MARGIN: f64 = 100.0;

/// The gate's measurements on validated data; also returns the linear fit it computed.
///
/// With `subsampled_start` and more than [`SUBSAMPLED_START_ABOVE`] samples, the linear step
/// (an N × 11 QR, the costliest pass of a fit) runs on every k-th sample, about
/// [`SUBSAMPLED_START_ROWS`] of them, when that design clears the gate's limit by a wide margin;
/// the linear estimate is then only Gauss-Newton's start, and Gauss-Newton on every sample
/// decides the estimate and its covariance. The direction spread and the Jacobian's condition
/// are measured on every sample either way; the design's singular values are the subsample's
/// (unit-norm columns: they do not grow with N). A design near the limit, or one the subsample
/// cannot solve, is factored whole, so every refusal is decided on all samples.
pub(crate) fn measure(data: &Data, raw: &RawPass, subsampled_start: bool) -> Measured {
    let n = data.len();
    let (linear, sv) = if n < MIN_SAMPLES {
        (None, Vec::new())
    } else {
        let (linear, sv) = subsampled_start
            .then(|| subsampled_linear(data, raw.median_magnitude))
            .flatten()
            .unwrap_or_else(|| match Design::new(data, raw.median_magnitude) {
                Ok(d) => (d.solve(data), d.sv.to_vec()),
                Err(e) => (Err(e), Vec::new()),
            });
        (Some(linear), sv)
    };
    let start = linear
        .as_ref()
        .and_then(|l| l.as_ref().ok())
        .map(|l| l.model);
    let (ident, eval) = measure_with(data, start.as_ref(), sv, raw);
    (ident, linear, eval)
}

/// The linear step on every k-th sample and that design's singular values, when there are more
/// than [`SUBSAMPLED_START_ABOVE`] samples and the design is far from the gate's limit.
fn subsampled_linear(
    data: &Data,
    median_magnitude: f64,
) -> Option<(Result<LinearFit, SolveError>, Vec<f64>)> {
    let n = data.len();
    if n <= SUBSAMPLED_START_ABOVE {
        return None;
    }
    let subsample = Subsample::of(data);
    let sub = subsample.data();
    let design = Design::new(&sub, median_magnitude).ok()?;
    if !(design.ratio() >= SUBSAMPLED_START_MARGIN * MIN_DESIGN_RATIO) {
        return None;
    }
    let linear = design.solve(&sub).ok()?;
    Some((Ok(linear), design.sv.to_vec()))
}

/// Every k-th sample, about [`SUBSAMPLED_START_ROWS`] of them: what the subsampled start and the
/// two-cone measure decide on when it clears their limit by a wide margin.
struct Subsample {
    bm: Vec<[f64; 3]>,
    b0: Vec<f64>,
}

impl Subsample {
    fn of(data: &Data) -> Subsample {
        let step = data.len().div_ceil(SUBSAMPLED_START_ROWS);
        Subsample {
            bm: data.bm.iter().step_by(step).copied().collect(),
            b0: data.b0.iter().step_by(step).copied().collect(),
        }
    }

    fn data(&self) -> Data<'_> {
        Data {
            bm: &self.bm,
            b0: std::borrow::Cow::Borrowed(&self.b0),
            cluster: None,
            temperature_c: None,
        }
    }
}

/// The measurements with the centre and Jacobian taken from `start` (when given); also returns
/// the normal-equations evaluation of the full model at `start`. In steps: the centre the
/// directions are taken about ([`best_centre`]), the condition numbers, then the verdicts.
pub(crate) fn measure_with(
    data: &Data,
    start: Option<&ErrorModel>,
    design_singular_values: Vec<f64>,
    raw: &RawPass,
) -> (Identifiability, Option<Evaluation<FULL>>) {
    let n = data.len();
    let field = spaced_median(&data.b0);
    let best = best_centre(data, start, raw, field);
    let evaluation = start
        .and_then(|m| FullKernel::new(&m.to_params()))
        .map(|k| evaluate_normal::<FullKernel, FULL>(&k, data, None));
    let mut ident = Identifiability {
        n_samples: n,
        direction_eigenvalues: best.lam,
        raw_direction_eigenvalues: raw.moments.eigenvalues(),
        spread_eigenvalues: best.spread,
        centre_nt: best.centre,
        centred_on_linear_fit: best.from_linear,
        condition_number: f64::INFINITY,
        condition_source: ConditionSource::Unavailable,
        offsets_condition_number: f64::INFINITY,
        design_singular_values,
        direction_design_ratio: f64::NAN,
        verdict: None,
        offsets_verdict: None,
    };
    set_condition_numbers(
        &mut ident,
        evaluation.as_ref(),
        &best.moments.directions.second,
    );

    // Decide on the smaller of the corrected directions' and the readings' spreads: a wrong centre
    // can invent direction spread, but it only lowers the readings' spread relative to it.
    let lam: [f64; 3] = std::array::from_fn(|i| best.lam[i].min(best.spread[i]));
    let directions_spread = lam[1] >= ONE_DIRECTION_EIGENVALUE && lam[0] >= CONE_EIGENVALUE;
    if n >= MIN_SAMPLES && directions_spread {
        ident.direction_design_ratio = direction_design_ratio(data);
    }
    // The readings' own extent in units of the field, for telling the degeneracies apart.
    let extent = || best.moments.covariance_eigenvalues(field * field);
    ident.verdict = full_model_verdict(&ident, lam, extent);
    ident.offsets_verdict = if n < MIN_SAMPLES_OFFSETS {
        Some(Degeneracy::TooFewSamples)
    } else if !(ident.offsets_condition_number <= MAX_CONDITION) {
        Some(Degeneracy::IllConditioned)
    } else {
        None
    };
    (ident, evaluation)
}

/// The centre the fit sees, and the directions' moments about it: the linear step's (or, for the
/// offsets-only model, the sphere fit's), however far from zero. Large offsets are normal for
/// MEMS sensors; a wrong centre is caught by the reading spread, which no centre can raise.
///
/// Candidate centres, most informed first: the linear step's (or, for the offsets-only model, the
/// sphere fit's), the sphere fit's, and zero (the raw view). A candidate is admissible when the
/// readings lie about a field's distance (`field`, nT) from it (within a factor 2: gains beyond
/// that are implausible); zero always is. The first whose spread passes is used; if none passes,
/// the best of them decides. The reading spread keeps a wrong centre from inventing spread.
fn best_centre(data: &Data, start: Option<&ErrorModel>, raw: &RawPass, field: f64) -> Candidate {
    let linear = start.map(ErrorModel::measured_centre);
    let sphere = || sphere_centre(data, raw.median_magnitude);
    let mut best: Option<Candidate> = None;
    let mut tried_sphere = false;
    for k in 0..3 {
        let centre = match k {
            0 => linear.or_else(|| {
                tried_sphere = true;
                sphere()
            }),
            1 if !tried_sphere => sphere(),
            1 => None,
            _ => Some([0.0; 3]),
        };
        let Some(centre) = centre.filter(|c| c.iter().all(|x| x.is_finite())) else {
            continue;
        };
        let candidate = Candidate::new(data, centre, k == 0 && linear.is_some());
        let admissible = k == 2 || {
            let m = &candidate.moments;
            let typical = (m.squared / m.directions.count.max(1) as f64).sqrt();
            typical >= 0.5 * field && typical <= 2.0 * field
        };
        if !admissible {
            continue;
        }
        let passes = candidate.score()[1] >= ONE_DIRECTION_EIGENVALUE
            && candidate.score()[0] >= CONE_EIGENVALUE;
        if best.as_ref().is_none_or(|b| candidate.better_than(b)) {
            best = Some(candidate);
        }
        if passes {
            break;
        }
    }
    // Zero is always admissible, so `best` is set; the fallback only keeps this panic-free.
    best.unwrap_or_else(|| Candidate::new(data, [0.0; 3], false))
}

/// The full model's condition number (the Jacobian's at the start, else the quadric design's)
/// and the offsets-only model's: `JᵀJ` at `b = centre` is `Σ u uᵀ` over the centred directions,
/// `centred_second`.
fn set_condition_numbers(
    ident: &mut Identifiability,
    evaluation: Option<&Evaluation<FULL>>,
    centred_second: &[[f64; 3]; 3],
) {
    if let Some(e) = evaluation {
        ident.condition_number = scaled_condition(&e.jtj);
        ident.condition_source = ConditionSource::Jacobian;
    } else if ident.design_singular_values.len() == 10 {
        let r = ident.design_ratio();
        ident.condition_number = if r > 0.0 { 1.0 / r } else { f64::INFINITY };
        ident.condition_source = ConditionSource::QuadricDesign;
    }
    if ident.n_samples > 0 && ident.centre_nt.iter().all(|x| x.is_finite()) {
        ident.offsets_condition_number = scaled_condition(centred_second);
    }
}

/// Why the full model is refused, if it is: too few samples, directions in one cone or one
/// direction (`lam`, the smaller of the two spreads' eigenvalues), two cones, or an
/// ill-conditioned design. `extent` gives the readings' own extent in units of the field.
fn full_model_verdict(
    ident: &Identifiability,
    lam: [f64; 3],
    extent: impl FnOnce() -> [f64; 3],
) -> Option<Degeneracy> {
    if ident.n_samples < MIN_SAMPLES {
        Some(Degeneracy::TooFewSamples)
    } else if lam[1] < ONE_DIRECTION_EIGENVALUE || lam[0] < CONE_EIGENVALUE {
        // Which degeneracy: the readings' extent tells a circle (one rotation axis: a
        // field-sized extent in two directions) from a patch or an arc, even when a degenerate
        // linear fit put the centre far away.
        Some(
            if lam[1] >= ONE_DIRECTION_EIGENVALUE || extent()[1] >= ONE_DIRECTION_EIGENVALUE {
                Degeneracy::SingleCone
            } else {
                Degeneracy::OneDirection
            },
        )
    } else if !(ident.direction_design_ratio >= MIN_DIRECTION_DESIGN_RATIO) {
        Some(Degeneracy::TwoCones)
    } else if !(ident.design_ratio().is_nan() || ident.design_ratio() >= MIN_DESIGN_RATIO)
        || !(ident.condition_number <= MAX_CONDITION)
    {
        Some(Degeneracy::IllConditioned)
    } else {
        None
    }
}

/// `σ9/σ1` of the quadric design on the whitened directions, on every sample, or on about
/// [`SUBSAMPLED_START_ROWS`] evenly spaced ones above [`SUBSAMPLED_START_ABOVE`] samples when
/// that subsample clears [`MIN_DIRECTION_DESIGN_RATIO`] by the subsampled start's margin (a
/// refusal is always decided on every sample). 0 when the directions' covariance is singular.
fn direction_design_ratio(data: &Data) -> f64 {
    let n = data.len();
    if n > SUBSAMPLED_START_ABOVE {
        let r = whitened_design_ratio(&Subsample::of(data).data());
        if r >= SUBSAMPLED_START_MARGIN * MIN_DIRECTION_DESIGN_RATIO {
            return r;
        }
    }
    whitened_design_ratio(data)
}

/// `σ9/σ1` of the column-scaled `[φ(z)]`, `z = Rᵀ⁻¹ (x − x̄)` with `x = Bm/B0` and `RᵀR` the
/// covariance of `x`: offsets, gains and the field's size drop out (an affine map sends the
/// ellipsoid to a sphere-like quadric and two planes to two planes), so the number is geometry.
fn whitened_design_ratio(data: &Data) -> f64 {
    let n = data.len();
    if n < MIN_SAMPLES {
        return f64::NAN;
    }
    let x = |i: usize| {
        let (bm, b0) = (&data.bm[i], data.b0[i]);
        [bm[0] / b0, bm[1] / b0, bm[2] / b0]
    };
    // The mean first, then the covariance about it (no cancellation with large offsets).
    let sums = map_chunks(n, |range| {
        let mut s = [0.0; 3];
        for i in range {
            let v = x(i);
            for k in 0..3 {
                s[k] += v[k];
            }
        }
        s
    });
    let mean: [f64; 3] = std::array::from_fn(|k| sums.iter().map(|s| s[k]).sum::<f64>() / n as f64);
    let seconds = map_chunks(n, |range| {
        let mut c = [[0.0; 3]; 3];
        for i in range {
            let v = x(i);
            let d = [v[0] - mean[0], v[1] - mean[1], v[2] - mean[2]];
            for a in 0..3 {
                for b in a..3 {
                    c[a][b] += d[a] * d[b];
                }
            }
        }
        c
    });
    let cov: [[f64; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            let (a, b) = (a.min(b), a.max(b));
            seconds.iter().map(|c| c[a][b]).sum::<f64>() / n as f64
        })
    });
    let Some(r) = cholesky(&cov) else {
        return 0.0;
    };
    // z = R⁻ᵀ d by forward substitution (R upper triangular).
    let whiten = |d: [f64; 3]| {
        let z0 = d[0] / r[0][0];
        let z1 = (d[1] - r[0][1] * z0) / r[1][1];
        let z2 = (d[2] - r[0][2] * z0 - r[1][2] * z1) / r[2][2];
        [z0, z1, z2]
    };
    let tri = tall_r::<10>(n, |start, cols| {
        let rows = cols[0].len();
        for k in 0..rows {
            let v = x(start + k);
            let z = whiten([v[0] - mean[0], v[1] - mean[1], v[2] - mean[2]]);
            for (col, value) in cols.iter_mut().zip(quadric_terms(z)) {
                col[k] = value;
            }
        }
    });
    let scaled = Mat::<f64>::from_fn(10, 10, |i, j| {
        let norm = (0..=j).map(|k| tri[k][j] * tri[k][j]).sum::<f64>().sqrt();
        if norm > 0.0 && norm.is_finite() {
            tri[i][j] / norm
        } else {
            0.0
        }
    });
    match thin_svd(scaled.as_ref()) {
        Some(svd) if svd.s[0] > 0.0 => svd.s[8] / svd.s[0],
        Some(_) => 0.0,
        None => f64::NAN,
    }
}
