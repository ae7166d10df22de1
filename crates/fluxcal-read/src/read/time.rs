//! Field text to numbers and times: floats with fast-float2, ISO-8601 date-times by hand (with
//! chrono only for the calendar), so a million time stamps cost no allocation.

use chrono::NaiveDate;

/// Why a field is not a usable value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FieldError {
    /// Not a number (or date-time).
    Unparsable,
    /// A number, but `NaN` or infinite.
    NonFinite,
}

/// A finite `f64` from a field, surrounding ASCII blanks ignored.
pub(crate) fn parse_number(field: &[u8]) -> Result<f64, FieldError> {
    let text = field.trim_ascii();
    match fast_float2::parse::<f64, _>(text) {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(FieldError::NonFinite),
        Err(_) => Err(FieldError::Unparsable),
    }
}

/// A time, s: a float number of seconds, or an ISO-8601 date-time as seconds since the Unix epoch.
pub(crate) fn parse_time(field: &[u8]) -> Result<f64, FieldError> {
    match parse_number(field) {
        Err(FieldError::Unparsable) => {
            parse_iso8601(field.trim_ascii()).ok_or(FieldError::Unparsable)
        }
        other => other,
    }
}

/// `YYYY-MM-DD[(T| )hh:mm[:ss[.fff…]]][Z|±hh[:mm]]` → seconds since 1970-01-01T00:00:00Z.
/// A date-time without a zone is UTC.
pub(crate) fn parse_iso8601(text: &[u8]) -> Option<f64> {
    let mut cur = Cursor { text, pos: 0 };
    let year = cur.digits(4)? as i32;
    cur.expect(b'-')?;
    let month = cur.digits(2)?;
    cur.expect(b'-')?;
    let day = cur.digits(2)?;
    let date = NaiveDate::from_ymd_opt(year, month, day)?;
    let (mut hour, mut minute, mut second, mut fraction) = (0, 0, 0, 0.0);
    if matches!(cur.peek(), Some(b'T' | b't' | b' ')) {
        cur.pos += 1;
        hour = cur.digits(2)?;
        cur.expect(b':')?;
        minute = cur.digits(2)?;
        if cur.peek() == Some(b':') {
            cur.pos += 1;
            second = cur.digits(2)?;
            if matches!(cur.peek(), Some(b'.' | b',')) {
                cur.pos += 1;
                fraction = cur.fraction()?;
            }
        }
    }
    let offset_s = cur.zone()?;
    if cur.pos != text.len() {
        return None;
    }
    let whole = date
        .and_hms_opt(hour, minute, second)?
        .and_utc()
        .timestamp()
        - offset_s;
    Some(whole as f64 + fraction)
}

/// 10^0 … 10^15, each exact in `f64`.
const POWERS_OF_TEN: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

struct Cursor<'a> {
    text: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn peek(&self) -> Option<u8> {
        self.text.get(self.pos).copied()
    }

    fn expect(&mut self, byte: u8) -> Option<()> {
        (self.peek()? == byte).then(|| self.pos += 1)
    }

    /// Exactly `n` decimal digits.
    fn digits(&mut self, n: usize) -> Option<u32> {
        let mut value = 0u32;
        for _ in 0..n {
            let d = self.peek().filter(u8::is_ascii_digit)?;
            value = value * 10 + u32::from(d - b'0');
            self.pos += 1;
        }
        Some(value)
    }

    /// Digits after the decimal point as a fraction of a second.
    fn fraction(&mut self) -> Option<f64> {
        let start = self.pos;
        while self.peek().is_some_and(|b| b.is_ascii_digit()) {
            self.pos += 1;
        }
        let digits = self.text.get(start..self.pos)?;
        if digits.is_empty() {
            return None;
        }
        // Up to 15 digits, numerator and 10^n are exact in f64, so the quotient is correctly
        // rounded; further digits are below a femtosecond.
        let kept = &digits[..digits.len().min(15)];
        let numerator = kept
            .iter()
            .fold(0u64, |acc, d| acc * 10 + u64::from(d - b'0'));
        Some(numerator as f64 / POWERS_OF_TEN[kept.len()])
    }

    /// The zone designator as an offset east of UTC, s; none means UTC.
    fn zone(&mut self) -> Option<i64> {
        let sign = match self.peek() {
            None => return Some(0),
            Some(b'Z' | b'z') => {
                self.pos += 1;
                return Some(0);
            }
            Some(b'+') => 1,
            Some(b'-') => -1,
            Some(_) => return None,
        };
        self.pos += 1;
        let hours = self.digits(2)?;
        let minutes = match self.peek() {
            None => 0,
            Some(b':') => {
                self.pos += 1;
                self.digits(2)?
            }
            Some(_) => self.digits(2)?,
        };
        if hours > 23 || minutes > 59 {
            return None;
        }
        Some(sign * i64::from(hours * 3600 + minutes * 60))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iso(text: &str) -> Option<f64> {
        parse_iso8601(text.as_bytes())
    }

    #[test]
    fn iso_forms_give_unix_seconds() {
        let base = 1_772_366_400.0; // 2026-03-01T12:00:00Z
        assert_eq!(iso("2026-03-01T12:00:00Z"), Some(base));
        assert_eq!(iso("2026-03-01T12:00:00.250Z"), Some(base + 0.25));
        assert_eq!(iso("2026-03-01T12:00:00.250"), Some(base + 0.25));
        assert_eq!(iso("2026-03-01 12:00:00.250"), Some(base + 0.25));
        assert_eq!(iso("2026-03-01T13:30:00+01:30"), Some(base));
        assert_eq!(iso("2026-03-01T07:00:00-0500"), Some(base));
        assert_eq!(iso("2026-03-01T14:00+02"), Some(base));
        assert_eq!(iso("2026-03-01"), Some(base - 43_200.0));
        assert_eq!(iso("1970-01-01T00:00:00Z"), Some(0.0));
        assert_eq!(iso("1969-12-31T23:59:59.5Z"), Some(-0.5));
    }

    #[test]
    fn malformed_dates_are_rejected() {
        for bad in [
            "",
            "2026",
            "2026-02-30",
            "2026-13-01",
            "2026-03-01T25:00:00",
            "2026-03-01T12:00:00.",
            "2026-03-01T12:00:00Zx",
            "2026-03-01T12:00:00+25:00",
            "26-03-01",
            "2026-03-01T12",
            "2026-03-01T12:00:61",
        ] {
            assert_eq!(iso(bad), None, "{bad}");
        }
    }

    #[test]
    fn numbers_and_times() {
        assert_eq!(parse_number(b" 1.5 "), Ok(1.5));
        assert_eq!(parse_number(b"-2e3"), Ok(-2000.0));
        assert_eq!(parse_number(b"NaN"), Err(FieldError::NonFinite));
        assert_eq!(parse_number(b"inf"), Err(FieldError::NonFinite));
        assert_eq!(parse_number(b"1e400"), Err(FieldError::NonFinite));
        assert_eq!(parse_number(b""), Err(FieldError::Unparsable));
        assert_eq!(parse_number(b"1.2.3"), Err(FieldError::Unparsable));
        assert_eq!(parse_number(b"12abc"), Err(FieldError::Unparsable));
        assert_eq!(parse_time(b"12.5"), Ok(12.5));
        assert_eq!(parse_time(b"1970-01-01T00:00:01Z"), Ok(1.0));
        assert_eq!(parse_time(b"noon"), Err(FieldError::Unparsable));
    }
}
