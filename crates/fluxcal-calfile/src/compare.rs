//! Two calibrations of the same probes, parameter by parameter: the change, its σ, whether it is
//! significant, and the change per day when both files carry their session's date
//! (docs/formats.md, "Comparing calibrations").
//!
//! The two calibrations come from different sessions, so their errors are independent: the σ of
//! a change is `√(σ_old² + σ_new²)`, and a change is significant when it exceeds
//! [`SIGNIFICANT_SIGMAS`] of them. Probes are matched by name and parameters by the names the
//! files carry, so files of different model kinds compare over the parameters they share.

use std::path::Path;

use fluxcal_model::SessionDate;
use serde::Serialize;

use crate::error::{CalfileError, Result};
use crate::schema::{CalibrationFile, ParameterValue, SensorCalibration};

/// A change is significant when `|Δ| > SIGNIFICANT_SIGMAS · σ(Δ)`: by chance (Gaussian errors)
/// a parameter crosses it once in 370 comparisons.
pub const SIGNIFICANT_SIGMAS: f64 = 3.0;

/// What changed from one calibration file to another.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// The rule a change is called significant by: `|Δ| > significant_sigmas · σ(Δ)`.
    pub significant_sigmas: f64,
    /// The older file's `session_date`, if it has one.
    pub old_session_date: Option<SessionDate>,
    /// The newer file's `session_date`, if it has one.
    pub new_session_date: Option<SessionDate>,
    /// Days from the old session to the new one, when both are dated.
    pub days: Option<i64>,
    /// The probes both files calibrate, in the new file's order.
    pub probes: Vec<ProbeComparison>,
    /// Probes only the old file calibrates.
    pub only_in_old: Vec<String>,
    /// Probes only the new file calibrates.
    pub only_in_new: Vec<String>,
}

/// One probe's changes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProbeComparison {
    /// The probe's name.
    pub name: String,
    /// The old file's model (`full`, `offsets_only`, …).
    pub old_model: String,
    /// The new file's model.
    pub new_model: String,
    /// The parameters both entries carry, in order.
    pub parameters: Vec<ParameterChange>,
    /// Parameters only the old entry carries.
    pub only_in_old: Vec<String>,
    /// Parameters only the new entry carries.
    pub only_in_new: Vec<String>,
}

/// One parameter's change from the old file to the new one, in the parameter's unit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParameterChange {
    /// The parameter's name (`kx`, `θy`, `bz`, …).
    pub name: String,
    /// Its unit (empty for scale factors).
    pub unit: String,
    /// The old value.
    pub old: f64,
    /// The new value.
    pub new: f64,
    /// `new − old`.
    pub change: f64,
    /// The old file's standard error (`None`: the file holds none).
    pub old_sigma: Option<f64>,
    /// The new file's standard error.
    pub new_sigma: Option<f64>,
    /// `√(old_sigma² + new_sigma²)`, when both files have one.
    pub sigma: Option<f64>,
    /// `|change| > significant_sigmas · sigma`, when there is a σ.
    pub significant: Option<bool>,
    /// `change / days`, when both files are dated on different days.
    pub change_per_day: Option<f64>,
    /// `sigma / days`.
    pub sigma_per_day: Option<f64>,
}

impl ParameterChange {
    /// The change in units of its σ (`None` without a σ, or with σ 0).
    pub fn sigmas(&self) -> Option<f64> {
        self.sigma
            .filter(|&s| s > 0.0)
            .map(|s| self.change.abs() / s)
    }
}

impl Comparison {
    /// The changes called significant, with their probes.
    pub fn significant(&self) -> impl Iterator<Item = (&ProbeComparison, &ParameterChange)> {
        self.probes.iter().flat_map(|p| {
            p.parameters
                .iter()
                .filter(|c| c.significant == Some(true))
                .map(move |c| (p, c))
        })
    }
}

/// Compares the calibration `new` (read from `new_path`) with the older `old` (`old_path`).
/// Refused when they share no probe, or when a shared probe's readings were in different units
/// (raw counts in one, nT in the other).
pub fn compare(
    old: &CalibrationFile,
    old_path: &Path,
    new: &CalibrationFile,
    new_path: &Path,
) -> Result<Comparison> {
    let incomparable = |reason: String| CalfileError::Incomparable {
        old: old_path.to_path_buf(),
        new: new_path.to_path_buf(),
        reason,
    };
    let names = |file: &CalibrationFile| -> Vec<String> {
        file.sensors.iter().map(|s| s.name.clone()).collect()
    };
    let only_in = |a: &CalibrationFile, b: &CalibrationFile| -> Vec<String> {
        a.sensors
            .iter()
            .filter(|s| b.sensor(&s.name).is_none())
            .map(|s| s.name.clone())
            .collect()
    };
    let days = old
        .session_date
        .zip(new.session_date)
        .map(|(o, n)| n.days_since(o));
    let mut probes = Vec::new();
    for entry in &new.sensors {
        let Some(before) = old.sensor(&entry.name) else {
            continue;
        };
        if before.units.unwrap_or_default() != entry.units.unwrap_or_default() {
            return Err(incomparable(format!(
                "probe {:?} is in {} in the first and in {} in the second; compare \
                 calibrations in the same units",
                entry.name,
                before.units.unwrap_or_default(),
                entry.units.unwrap_or_default()
            )));
        }
        probes.push(compare_probe(before, entry, days));
    }
    if probes.is_empty() {
        return Err(incomparable(format!(
            "no probe in common ({} against {}); compare calibrations of the same probes",
            names(old).join(", "),
            names(new).join(", ")
        )));
    }
    Ok(Comparison {
        significant_sigmas: SIGNIFICANT_SIGMAS,
        old_session_date: old.session_date,
        new_session_date: new.session_date,
        days,
        probes,
        only_in_old: only_in(old, new),
        only_in_new: only_in(new, old),
    })
}

/// One probe's entries, parameter by parameter (matched by name).
fn compare_probe(
    old: &SensorCalibration,
    new: &SensorCalibration,
    days: Option<i64>,
) -> ProbeComparison {
    let old_values = old.parameter_values();
    let new_values = new.parameter_values();
    let find = |values: &[ParameterValue], name: &str| -> Option<ParameterValue> {
        values.iter().find(|v| v.parameter.name == name).copied()
    };
    let missing_from = |a: &[ParameterValue], b: &[ParameterValue]| -> Vec<String> {
        a.iter()
            .filter(|v| find(b, v.parameter.name).is_none())
            .map(|v| v.parameter.name.to_owned())
            .collect()
    };
    let parameters = new_values
        .iter()
        .filter_map(|n| find(&old_values, n.parameter.name).map(|o| change(&o, n, days)))
        .collect();
    ProbeComparison {
        name: new.name.clone(),
        old_model: old.model.as_str().to_owned(),
        new_model: new.model.as_str().to_owned(),
        parameters,
        only_in_old: missing_from(&old_values, &new_values),
        only_in_new: missing_from(&new_values, &old_values),
    }
}

fn change(old: &ParameterValue, new: &ParameterValue, days: Option<i64>) -> ParameterChange {
    let delta = new.value - old.value;
    let sigma = old.sigma.zip(new.sigma).map(|(a, b)| a.hypot(b));
    let per_day = days.filter(|&d| d != 0).map(|d| d as f64);
    ParameterChange {
        name: new.parameter.name.to_owned(),
        unit: new.parameter.unit.to_owned(),
        old: old.value,
        new: new.value,
        change: delta,
        old_sigma: old.sigma,
        new_sigma: new.sigma,
        sigma,
        significant: sigma.map(|s| delta.abs() > SIGNIFICANT_SIGMAS * s),
        change_per_day: per_day.map(|d| delta / d),
        sigma_per_day: per_day.zip(sigma).map(|(d, s)| s / d.abs()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::{ErrorStats, ModelName};
    use fluxcal_model::{ErrorModel, ParameterMatrix, ParameterSigma};

    fn entry(name: &str, offset_x_nt: f64, sigma_nt: f64) -> SensorCalibration {
        let model = ErrorModel {
            scale: [1.001, 0.999, 1.0],
            theta: [0.001, -0.002, 0.0005],
            offset: [offset_x_nt, -20.0, 5.0],
        };
        let sigma = ParameterSigma {
            scale: [1e-5; 3],
            theta: [1e-5; 3],
            offset: [sigma_nt; 3],
        };
        let stats = ErrorStats {
            rms_nt: 0.1,
            max_nt: 0.3,
        };
        SensorCalibration::new(
            name,
            &model,
            ModelName::Full,
            sigma,
            ParameterMatrix::from_fn(9, |i, j| f64::from(u8::from(i == j))),
            100,
            stats,
            stats,
        )
    }

    fn file(entries: Vec<SensorCalibration>, date: Option<&str>) -> CalibrationFile {
        CalibrationFile {
            sensors: entries,
            reference_sensor: None,
            session_date: date.map(|d| SessionDate::parse(d).unwrap()),
        }
    }

    fn run(old: &CalibrationFile, new: &CalibrationFile) -> Result<Comparison> {
        compare(old, Path::new("old.json"), new, Path::new("new.json"))
    }

    #[test]
    fn a_shift_beyond_three_sigma_is_significant_and_rated_per_day() {
        let old = file(vec![entry("p1", 10.0, 0.3)], Some("2026-03-01"));
        let new = file(vec![entry("p1", 11.0, 0.4)], Some("2026-03-11"));
        let c = run(&old, &new).unwrap();
        assert_eq!(c.days, Some(10));
        let bx = &c.probes[0].parameters[6];
        assert_eq!(bx.name, "bx");
        assert!((bx.change - 1.0).abs() < 1e-12);
        assert!((bx.sigma.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(bx.significant, Some(false)); // 2 σ
        assert!((bx.change_per_day.unwrap() - 0.1).abs() < 1e-12);
        assert!((bx.sigma_per_day.unwrap() - 0.05).abs() < 1e-12);
        let new = file(vec![entry("p1", 12.0, 0.4)], Some("2026-03-11"));
        let c = run(&old, &new).unwrap();
        let significant: Vec<_> = c
            .significant()
            .map(|(p, ch)| (&p.name[..], &ch.name[..]))
            .collect();
        assert_eq!(significant, [("p1", "bx")]); // 4 σ; every other change is 0
        assert!((c.probes[0].parameters[6].sigmas().unwrap() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn undated_files_have_no_rate_and_probes_match_by_name() {
        let old = file(vec![entry("p1", 10.0, 0.3), entry("p3", 0.0, 0.3)], None);
        let new = file(
            vec![entry("p2", 0.0, 0.3), entry("p1", 10.0, 0.3)],
            Some("2026-03-11"),
        );
        let c = run(&old, &new).unwrap();
        assert_eq!(c.days, None);
        assert_eq!(c.probes.len(), 1);
        assert_eq!(c.probes[0].name, "p1");
        assert_eq!(c.only_in_old, ["p3"]);
        assert_eq!(c.only_in_new, ["p2"]);
        assert!(
            c.probes[0]
                .parameters
                .iter()
                .all(|p| p.change_per_day.is_none())
        );
        assert_eq!(c.significant().count(), 0);
    }

    #[test]
    fn files_that_share_nothing_or_units_are_refused() {
        let old = file(vec![entry("a", 0.0, 0.3)], None);
        let new = file(vec![entry("b", 0.0, 0.3)], None);
        let err = run(&old, &new).unwrap_err().to_string();
        assert!(
            err.contains("no probe in common") && err.contains("old.json"),
            "{err}"
        );
        let mut counts = entry("a", 0.0, 0.3);
        counts.units = Some(fluxcal_model::Units::Counts);
        let err = run(&old, &file(vec![counts], None))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("counts") && err.contains("same units"),
            "{err}"
        );
    }
}
