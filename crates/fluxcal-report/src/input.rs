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
}

/// One probe's line in the summary table. All field values are in nT, angles in radians.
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
