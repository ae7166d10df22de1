//! A common factor in the three scale factors: a fluxgate's axes share their electronics' gain to a
//! few per mille, so scale factors that all sit 5 % (or 50 %) from 1 together are not the sensor's
//! but a units, gain-range or field mistake (readings in raw counts, `--field` 5 % wrong), which the
//! fit absorbs silently. Refused for the fluxgate profile; MEMS sensors and fits in counts are not
//! judged.

use fluxcal_prep::significant;

/// The largest accepted |c − 1| of the scale factors' geometric mean `c` (fluxgate profile):
/// simulated and datasheet fluxgates sit within 0.3 % of 1 (configs/*.ron), a field off by 2 %
/// or more is a mistake of the field or units.
pub const MAX_COMMON_SCALE_DEVIATION: f64 = 0.02;

/// Three scale factors that share a factor no fluxgate shows.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}", common_scale_message(self))]
pub struct CommonScale {
    /// The probe (or sensor) name.
    pub sensor: String,
    /// The fitted scale factors.
    pub scale: [f64; 3],
    /// Their geometric mean.
    pub factor: f64,
}

fn common_scale_message(c: &CommonScale) -> String {
    let [kx, ky, kz] = c.scale.map(|k| significant(k, 4));
    let likely = if (c.factor - 1.0).abs() > 0.25 {
        "raw counts, or another gain range?".to_string()
    } else {
        format!(
            "is the field (reference or --field) {}× the readings'?",
            significant(1.0 / c.factor, 3)
        )
    };
    format!(
        "sensor {}: scale factors {kx}, {ky}, {kz} share a factor {} (fluxgates: < {}%): {likely}",
        c.sensor,
        significant(c.factor, 4),
        significant(100.0 * MAX_COMMON_SCALE_DEVIATION, 2)
    )
}

/// Refuses scale factors whose geometric mean lies more than [`MAX_COMMON_SCALE_DEVIATION`]
/// from 1.
pub fn check_common_scale(sensor: &str, scale: [f64; 3]) -> Result<(), CommonScale> {
    let factor = (scale[0] * scale[1] * scale[2]).cbrt();
    if factor.is_finite() && (factor - 1.0).abs() > MAX_COMMON_SCALE_DEVIATION {
        return Err(CommonScale {
            sensor: sensor.to_string(),
            scale,
            factor,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_common_factor_is_refused_and_the_sensors_spread_is_not() {
        assert!(check_common_scale("p1", [1.00566, 0.999516, 1.002954]).is_ok());
        assert!(check_common_scale("p1", [1.0049, 0.9971, 1.0012]).is_ok());
        let e = check_common_scale("p1", [1.5, 1.503, 1.498]).unwrap_err();
        assert!(e.to_string().contains("raw counts"), "{e}");
        let e = check_common_scale("p1", [0.952, 0.953, 0.951]).unwrap_err();
        assert!(e.to_string().contains("1.05× the readings'?"), "{e}");
    }
}
