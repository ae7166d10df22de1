//! The inputs, options and results of a fit.

pub use fluxcal_model::ModelKind;
use fluxcal_model::{ErrorModel, ParameterMatrix, ParameterSigma, Quadric};
use serde::{Deserialize, Serialize};

use crate::gate::Identifiability;

/// The known field magnitude `B0(n)` (nT, > 0) at each vector sample.
///
/// Serialize only: the borrowed slice cannot be deserialized.
#[derive(Clone, Copy, Debug, Serialize)]
pub enum Reference<'a> {
    /// One reference magnitude per vector sample (for example an Overhauser or helium magnetometer).
    PerSample(&'a [f64]),
    /// One field magnitude for the whole session (a stable, known field).
    Constant(f64),
}

/// The data of one fit: vector readings, the reference magnitude and optional clusters.
///
/// Serialize only: the borrowed slices cannot be deserialized.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Samples<'a> {
    /// The fluxgate's readings `Bm(n)` in nT.
    pub vector_nt: &'a [[f64; 3]],
    /// The reference magnitude `B0(n)`.
    pub reference: Reference<'a>,
    /// Optional group id per sample: samples sharing one reference epoch share its noise. When
    /// given, the covariance is cluster-robust (a sandwich that sums `J_gᵀ r_g` over each group,
    /// small-sample factor `G/(G−1)·(N−1)/(N−p)`), so the standard errors stay honest when many
    /// vector samples share one reference sample.
    pub cluster: Option<&'a [u32]>,
    /// Optional covariate per sample: the probe's own temperature, °C. The models of today do not
    /// use it; a temperature-dependent model does.
    pub temperature_c: Option<&'a [f64]>,
}

/// Robust re-weighting of the residuals.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Robust {
    /// Huber IRLS: residuals beyond `k` robust scales (1.4826·MAD) are down-weighted by
    /// `k·scale/|r|`. `k = 1.345` keeps 95 % efficiency for Gaussian noise.
    Huber {
        /// The threshold in units of the robust residual scale (> 0).
        k: f64,
    },
}

/// The linear algebra of each Gauss-Newton step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum GnSolver {
    /// Accumulate `JᵀJ` and `Jᵀr` in one pass without forming `J` (fast, no per-sample allocation;
    /// squares the condition number of the column-scaled Jacobian, harmless below the gate's limit).
    #[default]
    NormalEquations,
    /// Householder QR of `[√W J | √W r]` (blocked, `J` never formed whole; slower; for comparison
    /// and for nearly degenerate data).
    Qr,
}

/// The options of [`crate::fit`] and [`crate::refine`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// The maximum number of Gauss-Newton (Levenberg-Marquardt) iterations per stage (default 50).
    pub max_iterations: usize,
    /// Relative tolerance of the stopping tests (default 1e-10): stop when the column-scaled step
    /// is below `tolerance` times the column-scaled parameter vector, or when an accepted step
    /// lowers the cost by less than `tolerance` of itself.
    pub tolerance: f64,
    /// Refine the linear estimate by Gauss-Newton (default true). When false, the full model is
    /// the linear step's estimate and `robust` is ignored; the offsets-only model always iterates.
    pub refine: bool,
    /// Robust re-weighting (default none: plain least squares).
    pub robust: Option<Robust>,
    /// Which model to fit (default full).
    pub model: ModelKind,
    /// The linear algebra of the Gauss-Newton steps (default normal equations).
    pub gn_solver: GnSolver,
    /// The plausibility check of the result (default [`Plausibility::default`]); `None` turns it
    /// off and returns whatever the iteration reached. See [`Plausibility`].
    pub plausibility: Option<Plausibility>,
}

/// The plausibility check after the fit (docs/solver.md, "Plausibility"): a result that a real
/// fluxgate cannot have, or that does not describe the data, is refused with the parameter, its
/// value, the accepted range and the likely causes, instead of being returned.
///
/// The defaults accept every real sensor in a few per cent of its ideal (fluxgates are trimmed to
/// parts in 1e3 of unit gain, axes to milliradians, offsets to tens or hundreds of nT) with a wide
/// margin, and refuse what the usual mistakes produce: a wrong `--field` or units (all scale
/// factors off by the same factor of 10 or 1000), vectors that are not paired with the reference,
/// a gross outlier in a small session. Widen them for an unusual sensor, or set
/// [`FitOptions::plausibility`] to `None`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plausibility {
    /// Refuse a fit whose Gauss-Newton iteration (its last stage, for robust fits) stopped at
    /// `max_iterations` without meeting its tolerances (default true).
    pub require_convergence: bool,
    /// The accepted scale factors `[min, max]` (default `[0.5, 2]`): a gain off by a factor of
    /// two is not a calibration error but a wrong range setting, wrong units or a broken axis.
    pub scale_range: [f64; 2],
    /// The largest accepted |θ| (rad, default 0.3 ≈ 17°): real non-orthogonality is milliradians;
    /// beyond 0.3 rad the axes are no longer a usable orthogonal-ish triad.
    pub max_abs_theta_rad: f64,
    /// The largest accepted offset magnitude |b| as a fraction of the median reference field
    /// (default 1): an offset as large as the field would put the field's zero outside the sphere
    /// of readings (the readings' centre would be a field magnitude away from zero).
    pub max_offset_over_field: f64,
    /// The largest accepted residual σ̂ as a fraction of the median reference field (default
    /// 0.01): a calibrated fluxgate matches the reference to nT (1e-4 of Earth's field); 1 % means
    /// the model does not describe the data (e.g. 500 nT at 50 000 nT). The real MagNav flight
    /// data, offsets-only with the aircraft's own field, give 41 nT = 0.08 %.
    pub max_residual_over_field: f64,
}

impl Default for Plausibility {
    /// The fluxgate profile's limits ([`SensorProfile::Fluxgate`]).
    fn default() -> Self {
        SensorProfile::Fluxgate.plausibility()
    }
}

/// The class of sensor being calibrated: it sets the plausibility limits (docs/solver.md,
/// "Sensor profiles"). The identifiability gate does not depend on it: geometry is geometry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorProfile {
    /// A laboratory or survey fluxgate: offsets below the field, σ̂ below 1 % of it.
    #[default]
    Fluxgate,
    /// A MEMS (magnetoresistive, Hall, magneto-inductive) or IMU magnetometer: offsets up to 20×
    /// the field (hard iron of the board), σ̂ up to 5 % of it (noise and quantisation).
    Mems,
}

impl SensorProfile {
    /// Every profile, narrowest limits first.
    pub const ALL: [SensorProfile; 2] = [SensorProfile::Fluxgate, SensorProfile::Mems];

    /// The profile's name as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            SensorProfile::Fluxgate => "fluxgate",
            SensorProfile::Mems => "mems",
        }
    }

    /// The plausibility limits of the profile (every threshold's physical reason: docs/solver.md).
    pub fn plausibility(self) -> Plausibility {
        match self {
            SensorProfile::Fluxgate => Plausibility {
                require_convergence: true,
                scale_range: [0.5, 2.0],
                max_abs_theta_rad: 0.3,
                max_offset_over_field: 1.0,
                max_residual_over_field: 0.01,
            },
            SensorProfile::Mems => Plausibility {
                require_convergence: true,
                scale_range: [0.5, 2.0],
                max_abs_theta_rad: 0.3,
                max_offset_over_field: 20.0,
                max_residual_over_field: 0.05,
            },
        }
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            max_iterations: 50,
            tolerance: 1e-10,
            refine: true,
            robust: None,
            model: ModelKind::Full,
            gn_solver: GnSolver::NormalEquations,
            plausibility: Some(Plausibility::default()),
        }
    }
}

/// Statistics of a total-field error `| |Bt| − B0 |` in nT.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResidualStats {
    /// Root mean square (NaN for no samples).
    pub rms_nt: f64,
    /// Maximum absolute value (NaN for no samples).
    pub max_nt: f64,
}

/// The result of the linear step alone (quadric regression plus the physical constraint).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearFit {
    /// The fitted quadric `|Bt|² = Σ cᵢ φᵢ(Bm)` in nT units.
    pub quadric: Quadric,
    /// The sensor model read off the quadric (Cholesky of its quadratic part).
    pub model: ErrorModel,
    /// Singular values of the scaled design (Bm divided by the median |Bm|, unit-norm columns),
    /// descending. With a constant reference the tenth is zero up to noise.
    pub singular_values: [f64; 10],
    /// True when the weakest singular direction was set by the constraint `c10 = |b|²` (the
    /// normal case); false when no admissible root existed and the plain least-squares solution
    /// was used.
    pub weak_direction_used: bool,
    /// The scale `s` (nT) the readings were divided by.
    pub scale_nt: f64,
    /// The rms of the linear equation's residual `q(Bm) − B0²`, in nT².
    pub residual_rms_nt2: f64,
}

impl Fit {
    /// Whether a few outliers dominate the residuals: σ̂ more than twice their robust scale
    /// ([`Fit::residual_scale_nt`]; Gaussian residuals give a ratio near 1) in a fit that was not
    /// robust. A robust (Huber) fit would then describe the bulk of the samples better.
    pub fn heavy_tailed(&self) -> bool {
        crate::plausibility::heavy_tailed(
            self.sigma_nt,
            self.residual_scale_nt,
            self.robust.is_some(),
        )
    }
}

/// Why the Gauss-Newton iteration stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// The column-scaled step fell below the tolerance.
    StepTolerance,
    /// An accepted step lowered the cost by less than the tolerance.
    CostTolerance,
    /// `max_iterations` reached.
    MaxIterations,
    /// No iteration was asked for (`refine = false`): the linear estimate is the result.
    LinearOnly,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::StepTolerance => "converged (step below the tolerance)",
            StopReason::CostTolerance => "converged (cost change below the tolerance)",
            StopReason::MaxIterations => "stopped at the iteration limit without converging",
            StopReason::LinearOnly => "linear estimate only (no iteration asked for)",
        })
    }
}

/// How the Gauss-Newton iteration went.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    /// Iterations (Jacobian evaluations), summed over the robust stages.
    pub iterations: usize,
    /// `Σ wₙ rₙ²` (nT²) at the start of the last stage.
    pub initial_cost_nt2: f64,
    /// `Σ wₙ rₙ²` (nT²) at the end of the last stage (never above the initial cost).
    pub final_cost_nt2: f64,
    /// Why the last stage stopped.
    pub stop: StopReason,
}

/// What the robust re-weighting did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustReport {
    /// Fraction of samples with weight below one (residual beyond `k` robust scales).
    pub downweighted_fraction: f64,
    /// The robust residual scale 1.4826·MAD (nT) at the solution.
    pub scale_nt: f64,
    /// Re-weighting stages run.
    pub irls_iterations: usize,
}

/// A calibration: the estimate, its uncertainty and how it was obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// The estimate (refined, unless `refine = false`).
    pub model: ErrorModel,
    /// The linear step's estimate (for the offsets-only model: the ideal sensor it starts from).
    /// Above `SUBSAMPLED_START_ABOVE` samples, when Gauss-Newton refines, it may be the linear
    /// step on an evenly spaced subsample of about `SUBSAMPLED_START_ROWS` (docs/solver.md).
    pub linear: ErrorModel,
    /// One-σ standard errors of the parameters (units 1, rad, nT; `to_array()` gives them in the
    /// order of `fluxcal_model::STATIC_PARAMETERS`). For the offsets-only model those of K and θ are
    /// 0: they are held fixed.
    pub std_error: ParameterSigma,
    /// Covariance of the parameters of `model_kind` ([`ModelKind::parameters`], in that order);
    /// rows and columns of held-fixed parameters are 0.
    pub covariance: ParameterMatrix,
    /// Correlation matrix of the parameters of `model_kind`; rows and columns of held-fixed
    /// parameters are 0.
    pub correlation: ParameterMatrix,
    /// Residual standard deviation σ̂ (nT): `sqrt(Σ r²/(N − p))`, with Huber's ψ(r) for robust fits.
    pub sigma_nt: f64,
    /// The robust scale 1.4826·MAD (nT) of the residuals `|L Bm − b| − B0` at the estimate
    /// (over at most 8191 evenly spaced samples). Far below `sigma_nt`, the residuals are
    /// heavy-tailed ([`Fit::heavy_tailed`]).
    pub residual_scale_nt: f64,
    /// `| |Bm| − B0 |` of the raw readings.
    pub before: ResidualStats,
    /// `| |L Bm − b| − B0 |` after correction with `model`.
    pub after: ResidualStats,
    /// Samples used.
    pub n_samples: usize,
    /// How the iteration went.
    pub convergence: Convergence,
    /// The gate's measurements.
    pub identifiability: Identifiability,
    /// What the robust re-weighting did, when asked for.
    pub robust: Option<RobustReport>,
    /// Which model was fitted.
    pub model_kind: ModelKind,
    /// Where `covariance` took its noise level from: the residuals' scatter σ̂ (what [`crate::fit`]
    /// gives), or each row's measured noise ([`crate::with_row_noise`]).
    #[serde(default)]
    pub sigma_source: crate::SigmaSource,
}
