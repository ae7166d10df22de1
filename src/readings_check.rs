//! Readings no working fluxgate gives, caught before a fit whose own refusal would name a symptom
//! (it did not converge, the attitudes look degenerate) instead of the cause: an axis that reads
//! only noise about zero (dead or unconnected), and a value so far beyond every other
//! reading that it is corrupt (one 1e11 among 5·10⁴ nT readings); and a scalar reference that
//! reads one value throughout (stuck or disconnected), which a fit would take for a known
//! constant field without a word.

use fluxcal_prep::significant;

/// A reading this many times the median |B| of the readings is corrupt: offsets of a MEMS
/// magnetometer move |Bm| by up to about 21× the field, never by 1000×.
pub const CORRUPT_FACTOR: f64 = 1000.0;

/// Rows needed before an axis is called dead: fewer is too small a record to tell.
pub const DEAD_AXIS_MIN_ROWS: usize = 10;

/// An axis whose mean and scatter both stay below this fraction of |B| reads only noise: a live
/// axis of a turned sensor swings by |B|, and one at right angles to the field (a ring of
/// attitudes about it) still reads its offset and cross-coupling, per mille of |B| and more.
pub const DEAD_FRACTION: f64 = 1e-3;

/// A reading no working sensor gives.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReadingFault {
    /// An axis reads only noise about zero.
    #[error(
        "the {column} channel reads only noise about 0 (std {} at |B| {}): dead or disconnected? check the probe and its cable",
        significant(*std, 2), significant(*field, 3)
    )]
    DeadAxis {
        /// The column (or `probe p3's column p3_x`).
        column: String,
        /// Its mean reading.
        mean: f64,
        /// Its standard deviation.
        std: f64,
        /// The median |B| of the readings.
        field: f64,
    },
    /// One reading is far beyond all others.
    #[error(
        "{column} = {} in sample {} is {}× the median |B| of the readings ({}): a corrupt value; remove that row",
        significant(*value, 4), sample + 1, significant(*factor, 2), significant(*median_nt, 4)
    )]
    Corrupt {
        /// The column.
        column: String,
        /// Index of the sample (0-based).
        sample: usize,
        /// The value.
        value: f64,
        /// `|value| / median_nt`.
        factor: f64,
        /// The median |B| of all readings.
        median_nt: f64,
    },
}

/// Checks three-axis readings (columns named `names`) for a dead axis or a corrupt value; see the
/// module doc.
pub fn check_readings(names: [&str; 3], vector: &[[f64; 3]]) -> Result<(), ReadingFault> {
    if vector.is_empty() {
        return Ok(());
    }
    let mut magnitudes: Vec<f64> = vector
        .iter()
        .map(|v| v.iter().map(|c| c * c).sum::<f64>().sqrt())
        .collect();
    let mid = magnitudes.len() / 2;
    let median_nt = *magnitudes.select_nth_unstable_by(mid, f64::total_cmp).1;
    if !(median_nt > 0.0 && median_nt.is_finite()) {
        return Ok(());
    }
    if vector.len() >= DEAD_AXIS_MIN_ROWS {
        let n = vector.len() as f64;
        for (axis, name) in names.iter().enumerate() {
            let first = vector[0][axis];
            // A constant channel is the solver's (it names it); noise alone is this check's.
            if vector.iter().all(|v| v[axis] == first) {
                continue;
            }
            let mean = vector.iter().map(|v| v[axis]).sum::<f64>() / n;
            let std = (vector.iter().map(|v| (v[axis] - mean).powi(2)).sum::<f64>() / n).sqrt();
            if mean.abs() < DEAD_FRACTION * median_nt && std < DEAD_FRACTION * median_nt {
                return Err(ReadingFault::DeadAxis {
                    column: (*name).to_string(),
                    mean,
                    std,
                    field: median_nt,
                });
            }
        }
    }
    for (sample, v) in vector.iter().enumerate() {
        for (axis, name) in names.iter().enumerate() {
            let factor = v[axis].abs() / median_nt;
            if factor > CORRUPT_FACTOR {
                return Err(ReadingFault::Corrupt {
                    column: (*name).to_string(),
                    sample,
                    value: v[axis],
                    factor,
                    median_nt,
                });
            }
        }
    }
    Ok(())
}

/// Checks every probe of a session for an axis that reads only noise about zero (spikes are
/// left to the despiker), naming the probe and its column.
pub fn check_session_readings(session: &fluxcal_prep::Session) -> Result<(), ReadingFault> {
    for (probe, sensor) in session.vector.probes.iter().zip(&session.spec.sensors) {
        let names = [sensor.x.as_str(), sensor.y.as_str(), sensor.z.as_str()];
        if let Err(fault @ ReadingFault::DeadAxis { .. }) = check_readings(names, &probe.field_nt) {
            return Err(fault);
        }
    }
    Ok(())
}

/// A warning (without the `warning:` prefix) when the session's scalar reference reads one value
/// at every sample: a stuck or disconnected magnetometer, or a placeholder column. The fit then
/// calibrates to that one field, as `fit --field` would, so a drift of the true field during the
/// session goes into the probes' parameters unseen (the residuals grow, their σ with them, and
/// nothing else tells).
pub fn constant_reference_warning(session: &fluxcal_prep::Session) -> Option<String> {
    let reference = session.reference.as_ref()?;
    if reference.field_nt.len() < 2 {
        return None;
    }
    let value = crate::constant_column(&reference.field_nt)?;
    let (file, column) = session
        .spec
        .scalar
        .as_ref()
        .map_or(("the scalar file", "field"), |s| {
            (s.path.as_str(), s.field.as_str())
        });
    Some(format!(
        "the reference column {column} of {file} reads {value:.3} nT at all {} samples: a stuck \
         or disconnected magnetometer? the probes are calibrated to that one field, and any drift \
         of the field during the session goes into their parameters",
        reference.field_nt.len()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn readings() -> Vec<[f64; 3]> {
        (0..32)
            .map(|i| {
                let a = f64::from(i) * 0.4;
                [5e4 * a.cos(), 5e4 * a.sin() * 0.8, 3e4 * a.sin()]
            })
            .collect()
    }

    #[test]
    fn a_dead_axis_is_named() {
        let mut v = readings();
        assert_eq!(check_readings(["x", "y", "z"], &v), Ok(()));
        for (i, r) in v.iter_mut().enumerate() {
            r[1] = 0.3 * (i as f64).sin();
        }
        let e = check_readings(["x", "y", "z"], &v).unwrap_err();
        assert!(matches!(e, ReadingFault::DeadAxis { ref column, .. } if column == "y"));
        assert!(
            e.to_string()
                .starts_with("the y channel reads only noise about 0"),
            "{e}"
        );
        // Exactly constant: left to the solver, which names it.
        for r in &mut v {
            r[1] = 0.0;
        }
        assert_eq!(check_readings(["x", "y", "z"], &v), Ok(()));
    }

    #[test]
    fn one_corrupt_value_is_named_with_its_sample() {
        let mut v = readings();
        v[16][2] = 1e11;
        let e = check_readings(["x", "y", "z"], &v).unwrap_err();
        assert!(e.to_string().starts_with("z = 1e11 in sample 17"), "{e}");
        // A MEMS offset of 20× the field is no corrupt value.
        let mems: Vec<[f64; 3]> = readings()
            .iter()
            .map(|r| [r[0] + 1e6, r[1], r[2]])
            .collect();
        assert_eq!(check_readings(["x", "y", "z"], &mems), Ok(()));
    }
}
