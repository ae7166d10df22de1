//! The calibration report of `fluxcal calibrate … --report DIR`: figures (SVG and PNG) and an index
//! (`index.md` and `index.html`) built from plain numbers.
//!
//! It is handed finished series — the total-field error before and after calibration per fitted
//! sample, the direction of the corrected field, the inter-probe differences before and after
//! alignment, the gradient along the bar before and after calibration — a summary row and the
//! nine parameters ± σ per probe; for a thermal calibration also the temperature terms ± σ and
//! each probe's residual against temperature after the nine-parameter and the thermal fit — and
//! it only draws and writes them. It must not know the solver, sessions, calibration files or
//! polars: the facade computes every number (`fluxcal::report_data`) and this crate stays an
//! independent leaf that depends on no other fluxcal crate.
//!
//! Text is rendered with the bundled DejaVu Sans through plotters' `ab_glyph` backend, so no
//! system font library is needed. Series are decimated for drawing (min/max per bucket, at most
//! [`MAX_DRAWN_POINTS`] points per series), NaN and infinite values are skipped, and empty or
//! constant series still get a readable axis.
//!
//! ```no_run
//! use fluxcal_report::{write_report, ProbeSeries, ReportInput, SummaryRow};
//! # fn main() -> Result<(), fluxcal_report::ReportError> {
//! let input = ReportInput {
//!     title: "Calibration of P1".into(),
//!     summary: vec![SummaryRow {
//!         name: "P1".into(),
//!         n_samples: 3,
//!         before_rms_nt: 250.0,
//!         before_max_nt: 410.0,
//!         after_rms_nt: 1.2,
//!         after_max_nt: 2.9,
//!         sigma_nt: 1.1,
//!         alignment_angle_rad: None,
//!         alignment_sigma_rad: None,
//!         extra: vec![],
//!     }],
//!     probes: vec![ProbeSeries {
//!         name: "P1".into(),
//!         time_s: vec![0.0, 30.0, 60.0],
//!         before_error_nt: vec![200.0, -300.0, 410.0],
//!         after_error_nt: vec![1.0, -2.9, 0.4],
//!         direction_azimuth_deg: vec![10.0, 120.0, -45.0],
//!         direction_elevation_deg: vec![60.0, 5.0, -30.0],
//!     }],
//!     inter_probe: vec![],
//!     notes: vec!["3 samples read, 0 dropped".into()],
//!     ..ReportInput::default()
//! };
//! let files = write_report(std::path::Path::new("report"), &input)?;
//! println!("{}", files.index.display());
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

mod decimate;
mod error;
mod figures;
mod font;
mod index;
mod input;
mod text;

pub use decimate::MAX_DRAWN_POINTS;
pub use error::{ReportError, Result};
pub use input::{
    GradientSeries, PairSeries, ParameterRow, ProbeSeries, ReferenceNoiseLimit, ReportFiles,
    ReportInput, SummaryRow, TemperatureResiduals, ThermalRow,
};

use std::path::Path;

/// Writes the report into `dir` (created if missing): every figure as SVG and PNG, then
/// `index.md` and `index.html` that show the title, the summary table, the notes and the figures.
///
/// Existing files of the same names are overwritten; other files in `dir` are left alone.
pub fn write_report(dir: &Path, input: &ReportInput) -> Result<ReportFiles> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;
    font::register_bundled_font()?;
    let figures = figures::write_all(dir, input)?;
    let index = index::write_index(dir, input, &figures)?;
    Ok(ReportFiles {
        index,
        figures: figures
            .iter()
            .flat_map(|f| [dir.join(&f.svg), dir.join(&f.png)])
            .collect(),
    })
}
