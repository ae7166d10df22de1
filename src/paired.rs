//! One probe from paired samples, as `fluxcal fit` does it: the reference (a known field, or a
//! column that is one when constant), the check that undeclared units look like nT, and the
//! calibration file of the result. The CLI, the Python package and a Rust caller all go through
//! here, so the same input writes the same file.

use fluxcal_calfile::CalibrationFile;
use fluxcal_model::Units;
use fluxcal_solve::{CheckedFitOptions, Fit, FitOptions, Reference, Samples, SensorProfile};

use crate::correlated_rows::{RowCorrelation, with_honest_sigma};

/// The reference of a paired fit from a column of total fields, nT: a column whose every entry is
/// the same (bit for bit) is one known field and is fitted as [`Reference::Constant`]
/// (docs/mems.md, [`crate::constant_column`]).
pub fn column_reference(column_nt: &[f64]) -> Reference<'_> {
    match crate::constant_column(column_nt) {
        Some(c) => Reference::Constant(c),
        None => Reference::PerSample(column_nt),
    }
}

/// Where the value a units guess judged came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceOrigin {
    /// A known field given by the caller (`fluxcal fit --field`).
    Field,
    /// A reference column whose entries are all one value.
    ConstantColumn,
    /// A reference column: its median was judged.
    ColumnMedian,
}

/// Undeclared units that do not look like nT: the reference field lies outside
/// [`fluxcal_model::PLAUSIBLE_FIELD_NT`] and looks like `looks_like`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitsGuess {
    /// What was judged.
    pub origin: ReferenceOrigin,
    /// The value judged, in the data's (undeclared) units.
    pub value: f64,
    /// The unit that puts it inside the plausible range ([`Units::Counts`] when none does).
    pub looks_like: Units,
}

impl UnitsGuess {
    /// The unit in words: "µT", "gauss" or "raw counts (or another unit)".
    pub fn looks_like_words(&self) -> &'static str {
        match self.looks_like {
            Units::MicroTesla => "µT",
            Units::Gauss => "gauss",
            _ => "raw counts (or another unit)",
        }
    }
}

/// The guess of [`UnitsGuess`] for a fit whose units were not declared, `None` when the reference
/// looks like nT. `from_field`: the constant came from a known field, not from a column.
pub fn guess_reference_units(reference: &Reference, from_field: bool) -> Option<UnitsGuess> {
    let (origin, found) = match reference {
        Reference::Constant(c) if from_field => {
            (ReferenceOrigin::Field, Units::guess_from_series(&[*c]))
        }
        Reference::Constant(c) => (
            ReferenceOrigin::ConstantColumn,
            Units::guess_from_series(&[*c]),
        ),
        Reference::PerSample(r) => (ReferenceOrigin::ColumnMedian, Units::guess_from_series(r)),
    };
    found.map(|(value, looks_like)| UnitsGuess {
        origin,
        value,
        looks_like,
    })
}

/// The sensor profile whose limits `options` check ([`FitOptions::plausibility`]), as the
/// calibration file names it: `None` when the check is off or the limits are not a profile's.
pub fn checked_profile(options: &FitOptions) -> Option<SensorProfile> {
    let limits = options.plausibility?;
    SensorProfile::ALL
        .into_iter()
        .find(|p| p.plausibility() == limits)
}

/// Marks a calibration entry with what its fit assumed: the sensor profile checked (`sensor`)
/// and, for readings in raw counts, `units: counts` (absent means nT).
pub fn mark_entry(
    entry: &mut fluxcal_calfile::SensorCalibration,
    options: &FitOptions,
    units: Option<Units>,
) {
    entry.sensor = checked_profile(options).map(|p| p.name().to_string());
    entry.units = (units == Some(Units::Counts)).then_some(Units::Counts);
}

/// The calibration file of one probe `name` fitted from paired samples (what `fluxcal fit`
/// writes): its entry ([`crate::calibration_entry`]) marked with the profile of `options` and
/// the readings' `units` ([`mark_entry`]).
pub fn paired_calibration(
    name: impl Into<String>,
    fit: &Fit,
    options: &FitOptions,
    units: Option<Units>,
) -> CalibrationFile {
    let mut entry = crate::calibration_entry(name, fit);
    mark_entry(&mut entry, options, units);
    CalibrationFile {
        sensors: vec![entry],
        reference_sensor: None,
        session_date: None,
    }
}

/// A paired fit as [`fit_paired`] makes it: the estimate, and how its rows correlate where they
/// do (σ was then taken over blocks of rows; [`RowCorrelation::doubt`] says when even that may
/// be too small).
#[derive(Clone, Debug)]
pub struct PairedFit {
    /// The estimate, its σ and correlation.
    pub fit: Fit,
    /// The residuals' correlation from row to row, when it widened σ.
    pub correlation: Option<RowCorrelation>,
}

/// One probe `name` fitted from paired samples as `fluxcal fit` does it: the readings checked
/// (a dead axis, a corrupt value; `axis_names` name the x, y, z columns in its message), the fit,
/// σ widened where the rows are correlated, and, for the fluxgate profile on readings in nT, the
/// check that the three scale factors share no common factor (a units or field mistake).
pub fn fit_paired(
    name: &str,
    axis_names: [&str; 3],
    samples: &Samples,
    options: &CheckedFitOptions,
    units: Option<Units>,
) -> crate::Result<PairedFit> {
    paired_by(name, axis_names, samples, options, units, |s, o| {
        fluxcal_solve::fit_checked(s, o)
    })
}

/// [`fit_paired`] with another method of the solver registry (`fluxcal fit --solver NAME`): its
/// estimate dressed as a fit by [`fluxcal_solve::solver::fit_with`], then the same checks.
pub fn fit_paired_with(
    solver: &dyn fluxcal_solve::solver::Solver,
    name: &str,
    axis_names: [&str; 3],
    samples: &Samples,
    options: &CheckedFitOptions,
    units: Option<Units>,
) -> crate::Result<PairedFit> {
    paired_by(name, axis_names, samples, options, units, |s, o| {
        fluxcal_solve::solver::fit_with(solver, s, o)
    })
}

fn paired_by(
    name: &str,
    axis_names: [&str; 3],
    samples: &Samples,
    options: &CheckedFitOptions,
    units: Option<Units>,
    fit_by: impl FnOnce(&Samples, &CheckedFitOptions) -> Result<Fit, fluxcal_solve::SolveError>,
) -> crate::Result<PairedFit> {
    crate::check_readings(axis_names, samples.vector_nt)?;
    let fit = fit_by(samples, options)?;
    let (fit, correlation) = with_honest_sigma(fit, samples, options)?;
    if checked_profile(options.get()) == Some(SensorProfile::Fluxgate)
        && units != Some(Units::Counts)
    {
        crate::check_common_scale(name, fit.model.scale)?;
    }
    Ok(PairedFit { fit, correlation })
}

/// The calibration file of one probe fitted with temperature terms from paired samples (what
/// `fluxcal fit --temperature COLUMN` writes): the entry of the nine-parameter fit it started
/// from ([`paired_calibration`]) turned into the thermal fit's ([`crate::thermal_entry`]).
pub fn thermal_paired_calibration(
    name: impl Into<String>,
    fit: &fluxcal_solve::ThermalFit,
    options: &FitOptions,
    units: Option<Units>,
) -> CalibrationFile {
    let mut file = paired_calibration(name, &fit.start, options, units);
    for entry in &mut file.sensors {
        crate::thermal_entry(entry, fit);
    }
    file
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_model::ErrorModel;
    use fluxcal_solve::{Samples, fit};

    #[test]
    fn a_constant_column_is_one_known_field() {
        assert!(matches!(
            column_reference(&[5e4, 5e4, 5e4]),
            Reference::Constant(c) if c == 5e4
        ));
        assert!(matches!(
            column_reference(&[5e4, 5e4 + 1e-9]),
            Reference::PerSample(_)
        ));
    }

    #[test]
    fn undeclared_units_are_guessed_from_the_reference() {
        let guess = guess_reference_units(&Reference::PerSample(&[48.0, 49.0, 50.0]), false);
        assert_eq!(
            guess,
            Some(UnitsGuess {
                origin: ReferenceOrigin::ColumnMedian,
                value: 49.0,
                looks_like: Units::MicroTesla
            })
        );
        assert_eq!(guess.unwrap().looks_like_words(), "µT");
        let field = guess_reference_units(&Reference::Constant(0.5), true).unwrap();
        assert_eq!(
            (field.origin, field.looks_like),
            (ReferenceOrigin::Field, Units::Gauss)
        );
        assert_eq!(
            guess_reference_units(&Reference::Constant(5e4), false),
            None
        );
    }

    #[test]
    fn the_file_names_the_profile_checked_and_counts() {
        let truth = ErrorModel {
            scale: [1.004, 0.998, 1.002],
            theta: [0.01, -0.002, 0.004],
            offset: [120.0, -40.0, 25.0],
        };
        let mut readings = Vec::new();
        for i in 0..4 {
            for j in 0..8 {
                let (a1, a2) = (
                    (-60.0 + 40.0 * i as f64).to_radians(),
                    (45.0 * j as f64).to_radians(),
                );
                readings.push(truth.measure(&[
                    5e4 * a1.cos() * a2.cos(),
                    5e4 * a1.cos() * a2.sin(),
                    5e4 * a1.sin(),
                ]));
            }
        }
        let samples = Samples {
            vector_nt: &readings,
            reference: Reference::Constant(5e4),
            cluster: None,
            temperature_c: None,
        };
        let options = FitOptions::default();
        let result = fit(&samples, &options).unwrap();
        let file = paired_calibration("s", &result, &options, None);
        assert_eq!(file.sensors[0].sensor.as_deref(), Some("fluxgate"));
        assert_eq!(file.sensors[0].units, None);
        let mems = FitOptions {
            plausibility: Some(SensorProfile::Mems.plausibility()),
            ..FitOptions::default()
        };
        let counts = paired_calibration("s", &result, &mems, Some(Units::Counts));
        assert_eq!(counts.sensors[0].sensor.as_deref(), Some("mems"));
        assert_eq!(counts.sensors[0].units, Some(Units::Counts));
        let unchecked = FitOptions {
            plausibility: None,
            ..FitOptions::default()
        };
        let plain = paired_calibration("s", &result, &unchecked, Some(Units::MicroTesla));
        assert_eq!(
            (plain.sensors[0].sensor.as_deref(), plain.sensors[0].units),
            (None, None)
        );
    }
}
