//! The day a session was recorded, `YYYY-MM-DD` (proleptic Gregorian calendar), and the days
//! between two of them: what a comparison of calibrations over time divides by.

use std::fmt;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A calendar date, written `YYYY-MM-DD` (ISO 8601) in every file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SessionDate {
    year: i32,
    month: u32,
    day: u32,
}

impl SessionDate {
    /// The date `text` names, exactly `YYYY-MM-DD` with a day that exists (`2024-02-29` but not
    /// `2023-02-29`); otherwise why not, in words.
    pub fn parse(text: &str) -> Result<SessionDate, String> {
        let bad = || format!("{text:?} is not a date YYYY-MM-DD");
        let bytes = text.as_bytes();
        let digits = |range: std::ops::Range<usize>| -> Option<u32> {
            let part = bytes.get(range)?;
            part.iter()
                .all(u8::is_ascii_digit)
                .then(|| part.iter().fold(0, |v, d| v * 10 + u32::from(d - b'0')))
        };
        if bytes.len() != 10 || bytes[4] != b'-' || bytes[7] != b'-' {
            return Err(bad());
        }
        let (Some(year), Some(month), Some(day)) = (digits(0..4), digits(5..7), digits(8..10))
        else {
            return Err(bad());
        };
        SessionDate::from_ymd(year as i32, month, day)
            .ok_or_else(|| format!("{text:?} is not a day of the calendar (YYYY-MM-DD)"))
    }

    /// The date of year, month (1–12) and day (1–31), if it exists.
    pub fn from_ymd(year: i32, month: u32, day: u32) -> Option<SessionDate> {
        let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
        let days_in_month = match month {
            1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
            4 | 6 | 9 | 11 => 30,
            2 if leap => 29,
            2 => 28,
            _ => return None,
        };
        ((0..=9999).contains(&year) && (1..=days_in_month).contains(&day)).then_some(SessionDate {
            year,
            month,
            day,
        })
    }

    /// The UTC date of a time `seconds` after 1970-01-01T00:00:00Z (none outside years 0–9999).
    pub fn of_unix_seconds(seconds: f64) -> Option<SessionDate> {
        if !seconds.is_finite() {
            return None;
        }
        let days = (seconds / 86_400.0).floor();
        if days.abs() > 4e6 {
            return None;
        }
        let (year, month, day) = civil_from_days(days as i64);
        SessionDate::from_ymd(i32::try_from(year).ok()?, month, day)
    }

    /// Days from `earlier` to this date (negative when this one is earlier).
    pub fn days_since(self, earlier: SessionDate) -> i64 {
        self.days_from_epoch() - earlier.days_from_epoch()
    }

    /// Days since 1970-01-01 (H. Hinnant's `days_from_civil`).
    fn days_from_epoch(self) -> i64 {
        let (month, day) = (i64::from(self.month), i64::from(self.day));
        let year = i64::from(self.year) - i64::from(month <= 2);
        let era = year.div_euclid(400);
        let year_of_era = year - era * 400;
        let day_of_year = (153 * (month + if month > 2 { -3 } else { 9 }) + 2) / 5 + day - 1;
        let day_of_era = year_of_era * 365 + year_of_era / 4 - year_of_era / 100 + day_of_year;
        era * 146_097 + day_of_era - 719_468
    }
}

/// Year, month and day of the day `days` after 1970-01-01 (H. Hinnant's `civil_from_days`).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z - era * 146_097;
    let year_of_era =
        (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let mp = (5 * day_of_year + 2) / 153;
    let day = (day_of_year - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (year_of_era + era * 400 + i64::from(month <= 2), month, day)
}

impl fmt::Display for SessionDate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }
}

impl Serialize for SessionDate {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for SessionDate {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        SessionDate::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// An optional date field of a file, its error naming the field: for
/// `#[serde(default, deserialize_with = "…")]` wrappers that pass their field's name.
pub fn deserialize_optional_date<'de, D: Deserializer<'de>>(
    deserializer: D,
    field: &str,
) -> Result<Option<SessionDate>, D::Error> {
    let text = String::deserialize(deserializer)?;
    SessionDate::parse(&text)
        .map(Some)
        .map_err(|e| serde::de::Error::custom(format!("{field}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn date(text: &str) -> SessionDate {
        SessionDate::parse(text).expect(text)
    }

    #[test]
    fn dates_parse_print_and_count_days() {
        assert_eq!(date("2026-03-01").to_string(), "2026-03-01");
        assert_eq!(date("0999-12-31").to_string(), "0999-12-31");
        assert_eq!(date("1970-01-01").days_from_epoch(), 0);
        assert_eq!(date("2000-03-01").days_from_epoch(), 11_017);
        assert_eq!(date("2024-03-01").days_since(date("2024-02-28")), 2);
        assert_eq!(date("2023-03-01").days_since(date("2023-02-28")), 1);
        assert_eq!(date("2026-01-01").days_since(date("2025-01-01")), 365);
        assert_eq!(date("2025-01-01").days_since(date("2026-01-01")), -365);
    }

    #[test]
    fn bad_dates_are_refused_in_words() {
        for bad in [
            "",
            "2026-3-01",
            "2026-03-1",
            "26-03-01",
            "2026/03/01",
            "2026-13-01",
            "2026-00-10",
            "2026-02-29",
            "2026-04-31",
            "2026-03-01T00:00",
            " 2026-03-01",
            "２０２６-03-01",
        ] {
            let err = SessionDate::parse(bad).expect_err(bad);
            assert!(err.contains("YYYY-MM-DD"), "{bad}: {err}");
        }
        assert!(SessionDate::parse("2024-02-29").is_ok());
        assert!(SessionDate::parse("1900-02-29").is_err());
        assert!(SessionDate::parse("2000-02-29").is_ok());
    }

    #[test]
    fn unix_seconds_give_the_utc_day() {
        assert_eq!(SessionDate::of_unix_seconds(0.0), Some(date("1970-01-01")));
        assert_eq!(SessionDate::of_unix_seconds(-0.5), Some(date("1969-12-31")));
        // 2026-03-01T12:00:00Z and the last second of that day.
        assert_eq!(
            SessionDate::of_unix_seconds(1_772_366_400.0),
            Some(date("2026-03-01"))
        );
        assert_eq!(
            SessionDate::of_unix_seconds(1_772_409_599.9),
            Some(date("2026-03-01"))
        );
        assert_eq!(SessionDate::of_unix_seconds(f64::NAN), None);
        assert_eq!(SessionDate::of_unix_seconds(1e300), None);
    }

    #[test]
    fn every_day_round_trips_through_its_day_number() {
        for days in (-700_000..2_900_000).step_by(997) {
            let (y, m, d) = civil_from_days(days);
            let date = SessionDate::from_ymd(y as i32, m, d).expect("a valid day");
            assert_eq!(date.days_from_epoch(), days);
        }
    }

    #[test]
    fn files_hold_the_iso_text() {
        let json = serde_json::to_string(&date("2026-03-01")).unwrap();
        assert_eq!(json, "\"2026-03-01\"");
        let back: SessionDate = serde_json::from_str(&json).unwrap();
        assert_eq!(back, date("2026-03-01"));
        let err = serde_json::from_str::<SessionDate>("\"2026-02-30\"").unwrap_err();
        assert!(
            err.to_string().contains("not a day of the calendar"),
            "{err}"
        );
    }
}
