//! What every format shares once a row's fields are found: turning them into values, checking
//! them, dropping or refusing bad rows, and keeping the time column strictly increasing.

use std::path::{Path, PathBuf};

use crate::error::{Place, Result, SessionError, excerpt};
use crate::read::skip::{SkipReason, SkipReport};
use crate::read::time::{FieldError, parse_number, parse_time};
use fluxcal_model::MAX_READING_NT;

/// What a column holds, and so how it is parsed and checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ColumnRole {
    /// A finite number.
    Number,
    /// A field component, nT: finite and within ±`MAX_READING_NT`.
    Reading,
    /// A finite, strictly positive number (a total field).
    Positive,
    /// Seconds or an ISO-8601 date-time; strictly increasing down the file.
    Time,
    /// A probe temperature, °C: finite and within [`TEMPERATURE_RANGE_C`].
    Temperature,
}

/// The temperatures a probe's thermometer can plausibly report, °C.
pub(crate) const TEMPERATURE_RANGE_C: [f64; 2] = [-80.0, 150.0];

/// Whether `v` is a temperature a thermometer can report.
pub(crate) fn plausible_temperature(v: f64) -> bool {
    (TEMPERATURE_RANGE_C[0]..=TEMPERATURE_RANGE_C[1]).contains(&v)
}

impl ColumnRole {
    /// Whether values are magnetometer readings, nT (and so bounded by `MAX_READING_NT`).
    pub(crate) fn is_reading(self) -> bool {
        matches!(self, ColumnRole::Reading | ColumnRole::Positive)
    }
}

/// The columns to read, in output order, with their roles.
#[derive(Clone, Debug)]
pub(crate) struct ColumnPlan {
    pub names: Vec<String>,
    pub roles: Vec<ColumnRole>,
}

impl ColumnPlan {
    fn time_index(&self) -> Option<usize> {
        self.roles.iter().position(|r| *r == ColumnRole::Time)
    }
}

/// Why one row is not usable.
#[derive(Clone, Debug)]
pub(crate) enum RowProblem {
    /// A needed field is the format's missing-value marker.
    Missing,
    /// A field count other than the header's.
    FieldCount { expected: usize, found: usize },
    /// A field that is not UTF-8 and so cannot be a number.
    NotText,
    /// Not a number (or date-time).
    Unparsable { column: usize, text: String },
    /// NaN or infinite.
    NonFinite { column: usize, text: String },
    /// A total field ≤ 0.
    NotPositive { column: usize, value: f64 },
    /// A field value beyond ±`MAX_READING_NT`.
    OutOfRange { column: usize, value: f64 },
    /// A temperature outside [`TEMPERATURE_RANGE_C`].
    TemperatureOutOfRange { column: usize, value: f64 },
}

/// A field's text, parsed for its column's role.
pub(crate) fn parse_field(
    role: ColumnRole,
    column: usize,
    field: &[u8],
) -> std::result::Result<f64, RowProblem> {
    let parsed = match role {
        ColumnRole::Time => parse_time(field),
        ColumnRole::Number
        | ColumnRole::Reading
        | ColumnRole::Positive
        | ColumnRole::Temperature => parse_number(field),
    };
    parsed.map_err(|e| {
        if std::str::from_utf8(field).is_err() {
            return RowProblem::NotText;
        }
        let text = excerpt(field.trim_ascii());
        match e {
            FieldError::Unparsable => RowProblem::Unparsable { column, text },
            FieldError::NonFinite => RowProblem::NonFinite { column, text },
        }
    })
}

/// Collects accepted rows column-wise; owns the skip report and the time-order check, which
/// carry over from one chunk to the next.
pub(crate) struct Accumulator {
    file: PathBuf,
    plan: ColumnPlan,
    time_index: Option<usize>,
    skip_invalid: bool,
    columns: Vec<Vec<f64>>,
    row: Vec<f64>,
    last_time: Option<(f64, Place)>,
    skipped: SkipReport,
    /// Data rows seen, accepted or not (tells "header only" from "all dropped").
    rows_seen: u64,
}

impl Accumulator {
    pub fn new(file: &Path, plan: ColumnPlan, skip_invalid: bool) -> Self {
        let width = plan.names.len();
        Accumulator {
            file: file.to_path_buf(),
            time_index: plan.time_index(),
            plan,
            skip_invalid,
            columns: vec![Vec::new(); width],
            row: Vec::with_capacity(width),
            last_time: None,
            skipped: SkipReport::default(),
            rows_seen: 0,
        }
    }

    pub fn plan(&self) -> &ColumnPlan {
        &self.plan
    }

    pub fn file(&self) -> &Path {
        &self.file
    }

    /// Rows accepted since the last [`Accumulator::take_columns`].
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Offers one data row: `value(i, role)` gives the i-th planned column's value. A bad row is
    /// dropped and counted, or turned into an error, as the options say.
    pub fn push_row<F>(&mut self, at: Place, mut value: F) -> Result<()>
    where
        F: FnMut(usize, ColumnRole) -> std::result::Result<f64, RowProblem>,
    {
        self.rows_seen += 1;
        self.row.clear();
        for (i, &role) in self.plan.roles.iter().enumerate() {
            let checked = value(i, role).and_then(|v| {
                if role == ColumnRole::Positive && v <= 0.0 {
                    Err(RowProblem::NotPositive {
                        column: i,
                        value: v,
                    })
                } else if role == ColumnRole::Temperature && !plausible_temperature(v) {
                    Err(RowProblem::TemperatureOutOfRange {
                        column: i,
                        value: v,
                    })
                } else if role.is_reading() && v.abs() > MAX_READING_NT {
                    Err(RowProblem::OutOfRange {
                        column: i,
                        value: v,
                    })
                } else {
                    Ok(v)
                }
            });
            match checked {
                Ok(v) => self.row.push(v),
                Err(problem) => return self.drop_row(at, problem),
            }
        }
        if let Some(ti) = self.time_index {
            let time = self.row.get(ti).copied().unwrap_or(f64::NAN);
            self.check_time_order(at, time)?;
        }
        for (column, &v) in self.columns.iter_mut().zip(&self.row) {
            column.push(v);
        }
        Ok(())
    }

    /// The time of the last accepted row, if any.
    pub fn last_time(&self) -> Option<f64> {
        self.last_time.map(|(t, _)| t)
    }

    /// Appends rows already checked column-wise (every value valid for its role, times strictly
    /// increasing and after [`Accumulator::last_time`]), one slice per planned column, all of one
    /// length; `last_at` is the place of the last of them.
    pub fn push_checked_columns(&mut self, columns: &[&[f64]], last_at: Place) {
        let rows = columns.first().map_or(0, |c| c.len());
        self.rows_seen += rows as u64;
        for (column, values) in self.columns.iter_mut().zip(columns) {
            column.extend_from_slice(values);
        }
        if let Some(&t) = self
            .time_index
            .and_then(|ti| columns.get(ti))
            .and_then(|c| c.last())
        {
            self.last_time = Some((t, last_at));
        }
    }

    /// Offers a row that is bad as a whole (e.g. its field count).
    pub fn push_bad_row(&mut self, at: Place, problem: RowProblem) -> Result<()> {
        self.rows_seen += 1;
        self.drop_row(at, problem)
    }

    fn drop_row(&mut self, at: Place, problem: RowProblem) -> Result<()> {
        let reason = match &problem {
            RowProblem::Missing => SkipReason::MissingValue,
            RowProblem::FieldCount { .. } => SkipReason::WrongFieldCount,
            RowProblem::NotText | RowProblem::Unparsable { .. } => SkipReason::Unparsable,
            RowProblem::NonFinite { .. } => SkipReason::NonFinite,
            RowProblem::NotPositive { .. } => SkipReason::NotPositive,
            RowProblem::OutOfRange { .. } | RowProblem::TemperatureOutOfRange { .. } => {
                SkipReason::OutOfRange
            }
        };
        // Missing-value markers are the file saying "no reading here": always dropped.
        if reason == SkipReason::MissingValue || self.skip_invalid {
            self.skipped.add(reason, at.number());
            return Ok(());
        }
        Err(self.problem_error(at, problem))
    }

    fn column_name(&self, i: usize) -> String {
        self.plan.names.get(i).cloned().unwrap_or_default()
    }

    fn problem_error(&self, at: Place, problem: RowProblem) -> SessionError {
        let file = self.file.clone();
        match problem {
            // Unreachable in practice (handled in drop_row), but an error is better than a panic.
            RowProblem::Missing => SessionError::NoValidRows {
                file,
                skipped: Box::new(self.skipped.clone()),
            },
            RowProblem::FieldCount { expected, found } => SessionError::FieldCount {
                file,
                at,
                expected,
                found,
            },
            RowProblem::NotText => SessionError::NotText { file, at },
            RowProblem::Unparsable { column, text } => {
                let expected = match self.plan.roles.get(column) {
                    Some(ColumnRole::Time) => {
                        "a time (seconds, or an ISO-8601 date-time like 2026-03-01T12:00:00.250Z)"
                    }
                    _ => "a number",
                };
                SessionError::Unparsable {
                    file,
                    at,
                    column: self.column_name(column),
                    text,
                    expected,
                }
            }
            RowProblem::NonFinite { column, text } => SessionError::NonFinite {
                file,
                at,
                column: self.column_name(column),
                text,
            },
            RowProblem::NotPositive { column, value } => SessionError::NotPositive {
                file,
                at,
                column: self.column_name(column),
                value,
            },
            RowProblem::OutOfRange { column, value } => SessionError::OutOfRange {
                file,
                at,
                column: self.column_name(column),
                value,
            },
            RowProblem::TemperatureOutOfRange { column, value } => {
                SessionError::TemperatureOutOfRange {
                    file,
                    at,
                    column: self.column_name(column),
                    value,
                }
            }
        }
    }

    fn check_time_order(&mut self, at: Place, time: f64) -> Result<()> {
        if let Some((previous_time, previous_at)) = self.last_time {
            let column = self
                .time_index
                .map(|i| self.column_name(i))
                .unwrap_or_default();
            let file = self.file.clone();
            if time == previous_time {
                return Err(SessionError::DuplicateTime {
                    file,
                    at,
                    column,
                    time,
                    previous_at,
                });
            }
            // Times are finite (parsed and checked), so "not equal, not after" is "before".
            if time < previous_time {
                return Err(SessionError::TimeNotIncreasing {
                    file,
                    at,
                    column,
                    time,
                    previous_at,
                    previous_time,
                });
            }
        }
        self.last_time = Some((time, at));
        Ok(())
    }

    /// The accepted rows so far, column-wise, leaving the accumulator empty for the next chunk.
    pub fn take_columns(&mut self) -> Vec<Vec<f64>> {
        let width = self.columns.len();
        std::mem::replace(&mut self.columns, vec![Vec::new(); width])
    }

    /// The skip report so far, leaving it empty.
    pub fn take_skipped(&mut self) -> SkipReport {
        std::mem::take(&mut self.skipped)
    }

    /// After the last row: an error if the file had no data rows, or none survived.
    pub fn check_not_empty(&self, accepted_total: u64) -> Result<()> {
        if self.rows_seen == 0 {
            return Err(SessionError::HeaderOnly {
                file: self.file.clone(),
            });
        }
        if accepted_total == 0 {
            return Err(SessionError::NoValidRows {
                file: self.file.clone(),
                skipped: Box::new(self.skipped.clone()),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> ColumnPlan {
        ColumnPlan {
            names: vec!["t".into(), "F".into()],
            roles: vec![ColumnRole::Time, ColumnRole::Positive],
        }
    }

    fn push(acc: &mut Accumulator, line: u64, fields: [&str; 2]) -> Result<()> {
        acc.push_row(Place::Line(line), |i, role| {
            parse_field(role, i, fields[i].as_bytes())
        })
    }

    #[test]
    fn strict_rows_error_with_line_and_column() {
        let mut acc = Accumulator::new(Path::new("s.csv"), plan(), false);
        push(&mut acc, 2, ["0.0", "50000"]).unwrap();
        let e = push(&mut acc, 3, ["1.0", "-5"]).unwrap_err();
        assert!(
            matches!(e, SessionError::NotPositive { at: Place::Line(3), ref column, .. } if column == "F")
        );
        let e = push(&mut acc, 4, ["1.0", "x"]).unwrap_err();
        assert!(matches!(
            e,
            SessionError::Unparsable {
                at: Place::Line(4),
                ..
            }
        ));
        let e = push(&mut acc, 5, ["0.0", "1"]).unwrap_err();
        assert!(matches!(
            e,
            SessionError::DuplicateTime {
                previous_at: Place::Line(2),
                ..
            }
        ));
        let e = push(&mut acc, 6, ["-1.0", "1"]).unwrap_err();
        assert!(
            matches!(e, SessionError::TimeNotIncreasing { previous_time, .. } if previous_time == 0.0)
        );
        assert_eq!(acc.rows(), 1);
    }

    #[test]
    fn skipping_rows_counts_them() {
        let mut acc = Accumulator::new(Path::new("s.csv"), plan(), true);
        push(&mut acc, 2, ["0.0", "NaN"]).unwrap();
        push(&mut acc, 3, ["0.5", "0"]).unwrap();
        push(&mut acc, 4, ["1.0", "1"]).unwrap();
        acc.push_bad_row(
            Place::Line(5),
            RowProblem::FieldCount {
                expected: 2,
                found: 3,
            },
        )
        .unwrap();
        let skipped = acc.take_skipped();
        assert_eq!(
            (
                skipped.non_finite.rows,
                skipped.not_positive.rows,
                skipped.wrong_field_count.rows
            ),
            (1, 1, 1)
        );
        assert_eq!(acc.take_columns(), vec![vec![1.0], vec![1.0]]);
    }
}
