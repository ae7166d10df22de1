//! Counting the rows a reader dropped, by reason.

use std::fmt;

/// How many line numbers each reason keeps, so a report stays short on a huge file.
const FIRST_LINES_KEPT: usize = 5;

/// Why a row was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SkipReason {
    /// A needed field holds the file's missing-value marker (`*` in XYZ, null in Parquet).
    MissingValue,
    /// The row has more or fewer fields than the header.
    WrongFieldCount,
    /// A needed field is not a number (or not a date-time, in the time column), or not UTF-8.
    Unparsable,
    /// A needed field is `NaN` or infinite.
    NonFinite,
    /// A total-field value is zero or negative.
    NotPositive,
    /// A field value beyond ±1e12 nT ([`fluxcal_model::MAX_READING_NT`]).
    OutOfRange,
}

/// Dropped rows of one reason: how many, and the first few line numbers (Parquet: 1-based rows).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SkipCount {
    /// Rows dropped.
    pub rows: u64,
    /// The first (at most five) line numbers, in file order.
    pub first_lines: Vec<u64>,
}

impl SkipCount {
    fn add(&mut self, line: u64) {
        self.rows += 1;
        if self.first_lines.len() < FIRST_LINES_KEPT {
            self.first_lines.push(line);
        }
    }

    fn merge(&mut self, other: &SkipCount) {
        self.rows += other.rows;
        for &line in &other.first_lines {
            if self.first_lines.len() < FIRST_LINES_KEPT {
                self.first_lines.push(line);
            }
        }
    }
}

/// The rows a reader dropped, by reason. Rows with a missing-value marker are always dropped;
/// malformed rows only when the caller asked to skip them.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SkipReport {
    /// Rows with a missing-value marker in a needed column.
    pub missing_value: SkipCount,
    /// Rows with the wrong number of fields.
    pub wrong_field_count: SkipCount,
    /// Rows with a field that is not a number (or time).
    pub unparsable: SkipCount,
    /// Rows with a `NaN` or infinite field.
    pub non_finite: SkipCount,
    /// Rows whose total field is zero or negative.
    pub not_positive: SkipCount,
    /// Rows with a field value beyond ±1e12 nT.
    pub out_of_range: SkipCount,
}

impl SkipReport {
    /// Rows dropped for any reason.
    pub fn total(&self) -> u64 {
        self.counts().iter().map(|(_, c)| c.rows).sum()
    }

    /// The count of one reason.
    pub fn count(&self, reason: SkipReason) -> &SkipCount {
        match reason {
            SkipReason::MissingValue => &self.missing_value,
            SkipReason::WrongFieldCount => &self.wrong_field_count,
            SkipReason::Unparsable => &self.unparsable,
            SkipReason::NonFinite => &self.non_finite,
            SkipReason::NotPositive => &self.not_positive,
            SkipReason::OutOfRange => &self.out_of_range,
        }
    }

    /// Records one dropped row.
    pub fn add(&mut self, reason: SkipReason, line: u64) {
        let count = match reason {
            SkipReason::MissingValue => &mut self.missing_value,
            SkipReason::WrongFieldCount => &mut self.wrong_field_count,
            SkipReason::Unparsable => &mut self.unparsable,
            SkipReason::NonFinite => &mut self.non_finite,
            SkipReason::NotPositive => &mut self.not_positive,
            SkipReason::OutOfRange => &mut self.out_of_range,
        };
        count.add(line);
    }

    /// Adds another report's counts (e.g. of the next chunk) to this one.
    pub fn merge(&mut self, other: &SkipReport) {
        self.missing_value.merge(&other.missing_value);
        self.wrong_field_count.merge(&other.wrong_field_count);
        self.unparsable.merge(&other.unparsable);
        self.non_finite.merge(&other.non_finite);
        self.not_positive.merge(&other.not_positive);
        self.out_of_range.merge(&other.out_of_range);
    }

    fn counts(&self) -> [(&'static str, &SkipCount); 6] {
        [
            ("with a missing value", &self.missing_value),
            ("with the wrong number of fields", &self.wrong_field_count),
            ("unparsable", &self.unparsable),
            ("not finite", &self.non_finite),
            ("with a non-positive total field", &self.not_positive),
            ("beyond ±1e12 nT", &self.out_of_range),
        ]
    }
}

impl fmt::Display for SkipReport {
    /// E.g. `3 with a missing value (lines 4, 7, 9), 1 unparsable (line 12)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (what, count) in self.counts() {
            if count.rows == 0 {
                continue;
            }
            if !first {
                f.write_str(", ")?;
            }
            first = false;
            let lines: Vec<String> = count.first_lines.iter().map(u64::to_string).collect();
            let noun = if lines.len() == 1 { "line" } else { "lines" };
            let more = if count.rows > count.first_lines.len() as u64 {
                ", …"
            } else {
                ""
            };
            write!(
                f,
                "{} {what} ({noun} {}{more})",
                count.rows,
                lines.join(", ")
            )?;
        }
        if first {
            f.write_str("none")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_counts_and_prints_first_lines() {
        let mut report = SkipReport::default();
        for line in 2..10 {
            report.add(SkipReason::MissingValue, line);
        }
        report.add(SkipReason::NotPositive, 40);
        assert_eq!(report.total(), 9);
        assert_eq!(report.missing_value.first_lines, vec![2, 3, 4, 5, 6]);
        assert_eq!(
            report.to_string(),
            "8 with a missing value (lines 2, 3, 4, 5, 6, …), 1 with a non-positive total field (line 40)"
        );
        let mut sum = SkipReport::default();
        sum.merge(&report);
        sum.merge(&report);
        assert_eq!(sum.total(), 18);
        assert_eq!(sum.count(SkipReason::MissingValue).first_lines.len(), 5);
        assert_eq!(SkipReport::default().to_string(), "none");
    }
}
