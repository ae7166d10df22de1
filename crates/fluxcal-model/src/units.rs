//! The units readings come in, and their factor to nT (the pipeline works in nT throughout).

use serde::{Deserialize, Serialize};

/// The unit of a file's field values. Values are multiplied by [`Units::factor_to_nt`] once, where
/// they are read; raw counts stay counts (no known factor), and a calibration made from them says so.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Units {
    /// Nanotesla (the default).
    #[default]
    #[serde(rename = "nT")]
    NanoTesla,
    /// Microtesla (1 µT = 1000 nT): most MEMS and phone magnetometers.
    #[serde(rename = "uT")]
    MicroTesla,
    /// Gauss (1 G = 100 000 nT): many MEMS magnetometer data sheets and drivers.
    #[serde(rename = "G")]
    Gauss,
    /// Raw ADC counts of unknown scale: left as they are.
    #[serde(rename = "counts")]
    Counts,
}

/// The range of Earth-like field magnitudes (nT) a value in nT is expected in: Earth's field is
/// 22 000–67 000 nT; laboratories and shielded rooms differ, but not by a factor of 1000.
pub const PLAUSIBLE_FIELD_NT: (f64, f64) = (1_000.0, 100_000.0);

impl Units {
    /// Every unit.
    pub const ALL: [Units; 4] = [
        Units::NanoTesla,
        Units::MicroTesla,
        Units::Gauss,
        Units::Counts,
    ];

    /// The factor that turns a value in these units into nT (1 for counts: they stay counts).
    pub fn factor_to_nt(self) -> f64 {
        match self {
            Units::NanoTesla | Units::Counts => 1.0,
            Units::MicroTesla => 1_000.0,
            Units::Gauss => 100_000.0,
        }
    }

    /// The unit as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Units::NanoTesla => "nT",
            Units::MicroTesla => "uT",
            Units::Gauss => "G",
            Units::Counts => "counts",
        }
    }

    /// The unit a field magnitude of `value` (in unknown units) most likely is in: the one that puts
    /// it inside [`PLAUSIBLE_FIELD_NT`], or counts when none does. `None` when it already looks
    /// like nT (or is not a positive number).
    pub fn guess(value: f64) -> Option<Units> {
        if !(value.is_finite() && value > 0.0) {
            return None;
        }
        let (lo, hi) = PLAUSIBLE_FIELD_NT;
        let inside = |u: Units| (lo..=hi).contains(&(value * u.factor_to_nt()));
        if inside(Units::NanoTesla) {
            None
        } else if inside(Units::MicroTesla) {
            Some(Units::MicroTesla)
        } else if inside(Units::Gauss) {
            Some(Units::Gauss)
        } else {
            Some(Units::Counts)
        }
    }

    /// The median of a series of total fields (finite values only) and the unit it looks like,
    /// when that is not nT ([`Units::guess`]); `None` when it looks like nT or has no finite value.
    pub fn guess_from_series(field: &[f64]) -> Option<(f64, Units)> {
        let mut finite: Vec<f64> = field.iter().copied().filter(|v| v.is_finite()).collect();
        if finite.is_empty() {
            return None;
        }
        let median = crate::median(&mut finite);
        Units::guess(median).map(|u| (median, u))
    }
}

impl std::fmt::Display for Units {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Units {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Units::ALL
            .into_iter()
            .find(|u| u.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown units {s:?}: give nT, uT, G or counts"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_turn_earths_field_into_nt() {
        assert!((Units::MicroTesla.factor_to_nt() * 48.5 - 48_500.0).abs() < 1e-9);
        assert!((Units::Gauss.factor_to_nt() * 0.485 - 48_500.0).abs() < 1e-9);
        assert!((Units::Counts.factor_to_nt() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn guesses_name_the_unit_that_puts_the_field_in_range() {
        assert_eq!(Units::guess(48_500.0), None);
        assert_eq!(Units::guess(48.5), Some(Units::MicroTesla));
        assert_eq!(Units::guess(0.485), Some(Units::Gauss));
        assert_eq!(Units::guess(172.55), Some(Units::Counts));
        assert_eq!(Units::guess(4.85e7), Some(Units::Counts));
        assert_eq!(Units::guess(f64::NAN), None);
    }

    #[test]
    fn a_series_is_judged_by_its_median() {
        assert_eq!(
            Units::guess_from_series(&[48.0, 49.0, 1e9]),
            Some((49.0, Units::MicroTesla))
        );
        assert_eq!(Units::guess_from_series(&[48_000.0, 49_000.0, 0.5]), None);
        assert_eq!(Units::guess_from_series(&[f64::NAN]), None);
        assert_eq!(Units::guess_from_series(&[]), None);
    }

    #[test]
    fn names_round_trip() {
        for u in Units::ALL {
            assert_eq!(u.name().parse::<Units>(), Ok(u));
        }
        assert_eq!("UT".parse::<Units>(), Ok(Units::MicroTesla));
        assert!("tesla".parse::<Units>().is_err());
    }
}
