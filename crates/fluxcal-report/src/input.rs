//! The plain data a report is made of.

use std::path::PathBuf;

/// Everything a report shows. Each series is in sample (or epoch) order; lengths may differ between
/// series and NaN values are allowed (they are skipped when drawing).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReportInput {
    /// Heading of the index, e.g. "Calibration of gradiometer G3, session 2024-05-02".
    pub title: String,
    /// One row per probe for the summary table.
    pub summary: Vec<SummaryRow>,
    /// The per-sample series of each probe, for its two figures.
    pub probes: Vec<ProbeSeries>,
    /// Inter-probe differences before and after alignment; empty for a single probe.
    pub inter_probe: Vec<PairSeries>,
    /// Free lines for the index, e.g. samples read and dropped, plateaus found.
    pub notes: Vec<String>,
    /// Every probe's nine parameters ± σ, for the calibration table; empty: no table.
    pub parameters: Vec<ParameterRow>,
    /// The gradient along the bar before and after calibration, one entry per consecutive pair;
    /// empty: no gradient figure.
    pub gradients: Vec<GradientSeries>,
    /// Set when the caller found that the scalar reference's noise sets every probe's residual
    /// after calibration; the index then says so under the summary.
    pub reference_noise: Option<ReferenceNoiseLimit>,
    /// Every probe's temperature terms ± σ, for the temperature table; empty (a session
    /// calibrated without temperature terms): no table. When given, the summary rows and the
    /// residual series are the thermal fit's.
    pub thermal: Vec<ThermalRow>,
    /// Every probe's residual against its temperature for the nine-parameter and the thermal fit
    /// of the same rows; empty: no figure.
    pub temperature_residuals: Vec<TemperatureResiduals>,
}

/// One probe's temperature terms as estimated, in the units of the calibration file: the model
/// `K(T) = diag(kᵢ (1 + αᵢ ΔT))`, `b(T) = b + β ΔT`, `θ(T) = θ + γ ΔT` with `ΔT = T − T0`.
/// The table shows α in ppm/°C and γ in µrad/°C.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ThermalRow {
    /// Probe name.
    pub name: String,
    /// The reference temperature T0 the terms are relative to, °C.
    pub t0_c: f64,
    /// The lowest and highest probe temperature of the fitted rows, °C.
    pub span_c: [f64; 2],
    /// α: relative change of each scale factor, 1/°C.
    pub scale_per_c: [f64; 3],
    /// Its σ, 1/°C.
    pub scale_per_c_sigma: [f64; 3],
    /// β: change of each offset, nT/°C.
    pub offset_nt_per_c: [f64; 3],
    /// Its σ, nT/°C.
    pub offset_nt_per_c_sigma: [f64; 3],
    /// γ: change of each non-orthogonality angle, rad/°C, with its σ; `None` when the model has
    /// no angle terms.
    pub theta_rad_per_c: Option<([f64; 3], [f64; 3])>,
    /// RMS of |Bt| − B0 of the nine-parameter fit of the same rows, nT: what the temperature
    /// terms removed.
    pub nine_parameter_rms_nt: f64,
}

/// One probe's residual |Bt| − B0 at each fitted row against the probe's temperature there,
/// after the nine-parameter and after the thermal fit of the same rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TemperatureResiduals {
    /// Probe name.
    pub name: String,
    /// The probe's temperature at each row, °C.
    pub temperature_c: Vec<f64>,
    /// |Bt| − B0 after the nine-parameter fit, nT, row by row.
    pub nine_parameter_nt: Vec<f64>,
    /// |Bt| − B0 after the thermal fit, nT, row by row.
    pub thermal_nt: Vec<f64>,
}

/// One probe's calibration as estimated: the nine parameters of `Bm = A K (Bt + b)` with their
/// one-σ standard errors, in the units of the calibration file (k dimensionless, θ rad, b nT).
/// The table shows θ in mrad.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParameterRow {
    /// Probe name.
    pub name: String,
    /// Which parameters were estimated, in the words of `--model` (e.g. "full", "offsets").
    pub model: String,
    /// The sensor profile the fit used (e.g. "fluxgate", "mems"), when one was given.
    pub profile: Option<String>,
    /// Scale factors (kx, ky, kz), dimensionless.
    pub scale: [f64; 3],
    /// Their σ.
    pub scale_sigma: [f64; 3],
    /// Non-orthogonality angles (θx, θy, θz), rad.
    pub theta_rad: [f64; 3],
    /// Their σ, rad.
    pub theta_sigma_rad: [f64; 3],
    /// Offsets (bx, by, bz), nT.
    pub offset_nt: [f64; 3],
    /// Their σ, nT.
    pub offset_sigma_nt: [f64; 3],
}

/// The gradient between two consecutive probes on the bar, per epoch, before and after
/// calibration (magnitudes, nT/m).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GradientSeries {
    /// Pair name, e.g. "p2 − p1".
    pub name: String,
    /// Distance between the two probes, m.
    pub baseline_m: f64,
    /// Time of each epoch, s from the session's first vector sample; when its length differs from
    /// the series', epochs are drawn against their number instead.
    pub time_s: Vec<f64>,
    /// |B_{i+1} − B_i| / L from the raw readings, nT/m.
    pub before_nt_per_m: Vec<f64>,
    /// |B_{i+1} − B_i| / L from the calibrated (and aligned) readings, nT/m.
    pub after_nt_per_m: Vec<f64>,
    /// Whether `after_nt_per_m` comes from aligned readings (false for a `--no-align` calibration).
    pub aligned: bool,
}

/// Why every probe's residual after calibration looks the same: the reference's noise sets it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReferenceNoiseLimit {
    /// The scalar reference's noise at the fitted rows, nT (one σ).
    pub reference_noise_nt: f64,
    /// The smallest correlation between two probes' residuals after calibration.
    pub smallest_correlation: f64,
    /// The smallest ratio of a probe's RMS residual after calibration to the reference noise.
    pub smallest_ratio: f64,
    /// The largest such ratio.
    pub largest_ratio: f64,
}

/// One probe's line in the summary table. All field values are in nT, angles in radians (the
/// table shows them in mrad).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SummaryRow {
    /// Probe name, e.g. "P1".
    pub name: String,
    /// Number of samples the fit used.
    pub n_samples: usize,
    /// RMS of the total-field error |Bm| − B0 before calibration, nT.
    pub before_rms_nt: f64,
    /// Largest absolute total-field error before calibration, nT.
    pub before_max_nt: f64,
    /// RMS of the total-field error |Bt| − B0 after calibration, nT.
    pub after_rms_nt: f64,
    /// Largest absolute total-field error after calibration, nT.
    pub after_max_nt: f64,
    /// Estimated noise standard deviation of the fit, nT.
    pub sigma_nt: f64,
    /// Rotation angle that aligns this probe to the reference probe, rad (`None` for the reference
    /// or a single probe).
    pub alignment_angle_rad: Option<f64>,
    /// Standard deviation of that angle, rad.
    pub alignment_sigma_rad: Option<f64>,
    /// Further columns as (header, value), shown after the fixed ones in order of first appearance.
    pub extra: Vec<(String, String)>,
}

/// The per-sample series of one probe.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProbeSeries {
    /// Probe name, used in figure titles and file names.
    pub name: String,
    /// Time of each fitted row, s from the session's first vector sample (a plateau's mean time in
    /// plateau mode); when its length differs from the error series', rows are drawn against their
    /// number instead.
    pub time_s: Vec<f64>,
    /// |Bm| − B0 per fitted sample, nT, in sample order.
    pub before_error_nt: Vec<f64>,
    /// |Bt| − B0 per fitted sample, nT, in sample order.
    pub after_error_nt: Vec<f64>,
    /// Azimuth of the corrected field in the probe frame per sample, degrees.
    pub direction_azimuth_deg: Vec<f64>,
    /// Elevation of the corrected field in the probe frame per sample, degrees.
    pub direction_elevation_deg: Vec<f64>,
}

/// The difference between one probe and the reference probe, per epoch.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairSeries {
    /// Pair name, e.g. "P2 − P1".
    pub name: String,
    /// Time of each epoch, s from the session's first vector sample (as [`ProbeSeries::time_s`]).
    pub time_s: Vec<f64>,
    /// |B_i − B_ref| per epoch before alignment, nT.
    pub before_nt: Vec<f64>,
    /// |B_i − B_ref| per epoch after alignment, nT.
    pub after_nt: Vec<f64>,
}

/// The files a report consists of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFiles {
    /// `index.html`; `index.md` lies beside it.
    pub index: PathBuf,
    /// Every figure, SVG and PNG, in the order the index shows them.
    pub figures: Vec<PathBuf>,
}
