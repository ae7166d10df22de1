//! Small numeric helpers shared by the preparation, the readers (`fluxcal-read`) and the facade:
//! one implementation each.

/// The median step between consecutive time stamps, s (the sample period of a regular stream);
/// 0 for fewer than two time stamps.
pub fn median_step(time_s: &[f64]) -> f64 {
    let mut steps: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return 0.0;
    }
    let mid = steps.len() / 2;
    *steps.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// A number for a message: as written for everyday magnitudes, in exponent form otherwise (a
/// time of 1e300 s would print as 301 digits).
pub fn short_number(value: f64) -> String {
    let magnitude = value.abs();
    if value == 0.0 || (1e-4..1e15).contains(&magnitude) || !value.is_finite() {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// A computed number for a message, to `digits` significant digits, trailing zeros dropped:
/// `0.03999999999999204` → `0.04` at 4 digits. For values derived from data (a median step, an
/// offset found on a grid), whose last digits are rounding noise; a value the user typed is
/// shown by [`short_number`] as typed.
pub fn significant(value: f64, digits: usize) -> String {
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    let digits = digits.max(1);
    let magnitude = value.abs().log10().floor() as i32;
    if !(-4..7).contains(&magnitude) {
        let text = format!("{:.*e}", digits - 1, value);
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        return format!("{}e{exponent}", trim_zeros(mantissa));
    }
    let excess = magnitude + 1 - digits as i32;
    if excess > 0 {
        let unit = 10f64.powi(excess);
        return format!("{:.0}", (value / unit).round() * unit);
    }
    let decimals = (-excess) as usize;
    trim_zeros(&format!("{value:.decimals$}")).to_string()
}

fn trim_zeros(text: &str) -> &str {
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        text
    }
}

/// A count with its noun for a message, singular for one: `"1 plateau"`, `"2 plateaus"`.
pub fn plural<N: std::fmt::Display + PartialEq + From<u8>>(n: N, noun: &str) -> String {
    if n == N::from(1) {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn computed_numbers_are_rounded() {
        assert_eq!(significant(0.03999999999999204, 4), "0.04");
        assert_eq!(significant(40.0, 4), "40");
        assert_eq!(significant(299.99999999, 4), "300");
        assert_eq!(significant(-2.345678, 3), "-2.35");
        assert_eq!(significant(1.5e-7, 3), "1.5e-7");
        assert_eq!(significant(0.0, 3), "0");
        assert_eq!(significant(19983618.0, 2), "2e7");
        assert_eq!(significant(74991.7, 5), "74992");
        assert_eq!(significant(74991.7, 2), "75000");
        assert_eq!(significant(1e11, 4), "1e11");
    }

    #[test]
    fn one_is_singular() {
        assert_eq!(plural(1, "sample"), "1 sample");
        assert_eq!(plural(0, "sample"), "0 samples");
        assert_eq!(plural(2, "static plateau"), "2 static plateaus");
    }

    #[test]
    fn median_step_of_an_irregular_stream() {
        assert_eq!(median_step(&[0.0, 1.0, 3.0, 4.0, 5.0]), 1.0);
        assert_eq!(median_step(&[0.0, 2.0, 2.5, 5.5]), 2.0);
        assert_eq!(median_step(&[7.0]), 0.0);
        assert_eq!(median_step(&[]), 0.0);
    }

    #[test]
    fn huge_and_tiny_numbers_are_shown_in_exponent_form() {
        assert_eq!(short_number(1e300), "1e300");
        assert_eq!(short_number(-2.5e-9), "-2.5e-9");
        assert_eq!(short_number(49820.25), "49820.25");
        assert_eq!(short_number(0.0), "0");
    }
}
