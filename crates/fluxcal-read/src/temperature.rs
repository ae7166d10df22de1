//! The probes' own temperatures: columns of the vector file, or of a separate logger's file on
//! the vector clock, interpolated linearly onto the vector time stamps.

use std::path::{Path, PathBuf};

use fluxcal_prep::SessionSpec;

use crate::error::{Result, SessionError};
use crate::read::{ColumnPlan, ColumnRole, read_table};

/// Where a session's temperatures come from.
pub(crate) enum TemperatureColumns {
    /// The session names none.
    None,
    /// One column per probe in the vector file, after the components ([`crate::load`]'s plan).
    InVector,
    /// A separate logger's record, read whole (loggers are slow: small files).
    Logger(TemperatureLog),
}

/// A temperature logger's record: its time stamps and one column per probe, °C.
pub(crate) struct TemperatureLog {
    file: PathBuf,
    time_s: Vec<f64>,
    per_probe_c: Vec<Vec<f64>>,
}

/// The temperature columns the description names, one per sensor (all or none, checked by
/// [`check_temperature_spec`]).
fn named_columns(spec: &SessionSpec) -> Option<Vec<String>> {
    spec.sensors
        .iter()
        .map(|s| s.temperature.clone())
        .collect::<Option<Vec<_>>>()
}

/// Every sensor names a temperature column, or none does; a `temperatures` file needs them.
pub(crate) fn check_temperature_spec(spec: &SessionSpec) -> std::result::Result<(), String> {
    let with: Vec<&str> = spec
        .sensors
        .iter()
        .filter(|s| s.temperature.is_some())
        .map(|s| s.name.as_str())
        .collect();
    if let Some(without) = spec.sensors.iter().find(|s| s.temperature.is_none())
        && (!with.is_empty() || spec.temperatures.is_some())
    {
        return Err(format!(
            "sensor '{}' has no temperature column; name one for every sensor (temperature: \"…\"), or for none",
            without.name
        ));
    }
    if let Some(t) = &spec.temperatures
        && t.path.is_empty()
    {
        return Err("temperatures.path is empty; name the temperature logger's file".into());
    }
    if let Some(t0) = spec.thermal.as_ref().and_then(|t| t.t0_c)
        && !crate::read::plausible_temperature(t0)
    {
        return Err(format!(
            "thermal.t0_c = {t0} °C is not a probe temperature (−80…150 °C)"
        ));
    }
    Ok(())
}

impl TemperatureColumns {
    /// The session's temperature columns; a logger's file is read here, whole.
    pub(crate) fn of(spec: &SessionSpec, base_dir: &Path) -> Result<TemperatureColumns> {
        let Some(columns) = named_columns(spec) else {
            return Ok(TemperatureColumns::None);
        };
        let Some(source) = &spec.temperatures else {
            return Ok(TemperatureColumns::InVector);
        };
        let path = base_dir.join(&source.path);
        let mut names = vec![source.time.clone()];
        names.extend(columns.iter().cloned());
        let mut roles = vec![ColumnRole::Time];
        roles.extend(columns.iter().map(|_| ColumnRole::Temperature));
        let table = read_table(
            &path,
            ColumnPlan { names, roles },
            spec.skip_invalid,
            &mut |_, _| {},
        )?;
        let mut columns = table.columns.into_iter();
        Ok(TemperatureColumns::Logger(TemperatureLog {
            file: path,
            time_s: columns.next().unwrap_or_default(),
            per_probe_c: columns.collect(),
        }))
    }

    /// Each probe's temperature at the vector times `time_s`, from the vector file's own
    /// temperature columns `in_vector` (when the session has them there) or the logger.
    pub(crate) fn per_probe(
        &self,
        time_s: &[f64],
        in_vector: Vec<Vec<f64>>,
    ) -> Result<Option<Vec<Vec<f64>>>> {
        match self {
            TemperatureColumns::None => Ok(None),
            TemperatureColumns::InVector => Ok(Some(in_vector)),
            TemperatureColumns::Logger(log) => log.at(time_s).map(Some),
        }
    }
}

impl TemperatureLog {
    /// Each probe's temperature interpolated linearly at `time_s` (vector clock). A time stamp
    /// up to one logger period outside the record takes the nearest value; further out is an
    /// error.
    fn at(&self, time_s: &[f64]) -> Result<Vec<Vec<f64>>> {
        let t = &self.time_s;
        let (Some(&start), Some(&end)) = (t.first(), t.last()) else {
            return Err(self.span_error(time_s));
        };
        let period = fluxcal_prep::median_step(t);
        let slack = if period.is_finite() { period } else { 0.0 };
        if let (Some(&first), Some(&last)) = (time_s.first(), time_s.last())
            && (first < start - slack || last > end + slack)
        {
            return Err(self.span_error(time_s));
        }
        Ok(self
            .per_probe_c
            .iter()
            .map(|values| time_s.iter().map(|&x| interpolate(t, values, x)).collect())
            .collect())
    }

    fn span_error(&self, time_s: &[f64]) -> SessionError {
        let end = |v: &[f64], last: bool| {
            (if last { v.last() } else { v.first() })
                .copied()
                .unwrap_or(f64::NAN)
        };
        SessionError::TemperatureSpan {
            file: self.file.clone(),
            start_s: end(&self.time_s, false),
            end_s: end(&self.time_s, true),
            vector_start_s: end(time_s, false),
            vector_end_s: end(time_s, true),
        }
    }
}

/// `values` (at the increasing times `t`) linearly interpolated at `x`, held at the ends.
fn interpolate(t: &[f64], values: &[f64], x: f64) -> f64 {
    let i = t.partition_point(|&ti| ti <= x);
    match i {
        0 => values.first().copied().unwrap_or(f64::NAN),
        i if i >= t.len() => values.last().copied().unwrap_or(f64::NAN),
        i => {
            let (t0, t1, v0, v1) = (t[i - 1], t[i], values[i - 1], values[i]);
            v0 + (v1 - v0) * (x - t0) / (t1 - t0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_between_samples_and_held_at_the_ends() {
        let t = [0.0, 10.0, 20.0];
        let v = [5.0, 15.0, 10.0];
        let at = |x| interpolate(&t, &v, x);
        assert!((at(2.5) - 7.5).abs() < 1e-12);
        assert!((at(10.0) - 15.0).abs() < 1e-12);
        assert!((at(15.0) - 12.5).abs() < 1e-12);
        assert!((at(-1.0) - 5.0).abs() < 1e-12 && (at(25.0) - 10.0).abs() < 1e-12);
    }
}
