//! Units that cannot be right: a session whose declared (or undeclared) units put the field
//! where no fluxgate or helium magnetometer reads, or whose probes and reference disagree by a
//! unit's factor. Caught before any fit, whose own refusal would name a symptom (no plateaus,
//! no ellipsoid), not the cause.

use fluxcal_model::{PLAUSIBLE_FIELD_NT, Units};
use fluxcal_prep::Session;

/// Fields a declared unit may give, nT: outside it no fluxgate reads (1 mT) and no scalar
/// reference works (100 nT). Wider than [`PLAUSIBLE_FIELD_NT`], which undeclared units must meet:
/// declaring `units: nT` is how a lab says its field really is unusual.
pub const DECLARED_FIELD_NT: (f64, f64) = (100.0, 1.0e6);

/// A probe's median reading may differ from the reference's field by at most this factor
/// either way: scale errors are a few %, and offsets that rival the field (MEMS) move the median
/// |Bm| by up to about 2×; a unit's factor is 100× or more.
pub const PROBE_TO_REFERENCE_MAX_RATIO: f64 = 10.0;

/// Samples per probe used for the medians (evenly spaced): enough for a median, cheap at 10⁶.
const MEDIAN_SAMPLES: usize = 20_001;

/// Why a session's units cannot be right.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UnitsFault {
    /// The reference's units were not declared and its field is outside 1 000–100 000 nT.
    #[error(
        "the reference's median field {median:.4} is outside {lo}–{hi} nT; it looks like {looks_like}: declare units: {looks_like} for the scalar (and vector) source",
        lo = PLAUSIBLE_FIELD_NT.0, hi = PLAUSIBLE_FIELD_NT.1
    )]
    ReferenceUndeclared {
        /// The median reference value as read, in the file's units.
        median: f64,
        /// The unit that puts it inside the plausible range (counts when none does).
        looks_like: Units,
    },
    /// The declared unit puts the reference's field outside [`DECLARED_FIELD_NT`].
    #[error(
        "units: {declared} puts the reference's median field at {median_nt:.3e} nT, outside {lo}–{hi:e} nT: the scalar source looks like {looks_like}: declare units: {looks_like} for it",
        lo = DECLARED_FIELD_NT.0, hi = DECLARED_FIELD_NT.1
    )]
    ReferenceImplausible {
        /// The declared unit.
        declared: Units,
        /// The median reference field after conversion, nT.
        median_nt: f64,
        /// The unit that puts the values as read inside 1 000–100 000 nT.
        looks_like: Units,
    },
    /// A probe's readings and the reference differ by a unit's factor.
    #[error(
        "probe {probe}'s median |B| {probe_nt:.3e} nT is {} the reference's {reference_nt:.3e} nT: the vector source looks like {looks_like}, not {declared}: declare units: {looks_like} for it",
        ratio_words(.ratio)
    )]
    ProbeDisagrees {
        /// The probe's name.
        probe: String,
        /// Its median |Bm| after conversion, nT.
        probe_nt: f64,
        /// The reference's median field, nT.
        reference_nt: f64,
        /// `probe_nt / reference_nt`.
        ratio: f64,
        /// The vector source's declared unit (nT when none).
        declared: Units,
        /// The unit that brings the probe's median nearest the reference's.
        looks_like: Units,
    },
}

/// Checks the session's units against the physics: the reference's field where a magnetometer
/// reads (1 000–100 000 nT undeclared, 100–10⁶ nT declared), and every probe's median |Bm|
/// within 10× of the reference's. Skipped without a reference, and for any source in counts.
pub fn check_units(session: &Session) -> Result<(), UnitsFault> {
    let (Some(scalar), Some(reference)) = (&session.spec.scalar, &session.reference) else {
        return Ok(());
    };
    let declared_scalar = scalar.units;
    if declared_scalar == Some(Units::Counts) {
        return Ok(());
    }
    let reference_nt = subsampled_median(reference.field_nt.len(), |i| reference.field_nt[i]);
    if !reference_nt.is_finite() {
        return Ok(());
    }
    match declared_scalar {
        None => {
            if let Some(looks_like) = Units::guess(reference_nt) {
                return Err(UnitsFault::ReferenceUndeclared {
                    median: reference_nt,
                    looks_like,
                });
            }
        }
        Some(declared) => {
            let (lo, hi) = DECLARED_FIELD_NT;
            if !(lo..=hi).contains(&reference_nt) {
                let as_read = reference_nt / declared.factor_to_nt();
                return Err(UnitsFault::ReferenceImplausible {
                    declared,
                    median_nt: reference_nt,
                    looks_like: Units::guess(as_read).unwrap_or(Units::NanoTesla),
                });
            }
        }
    }
    let declared_vector = session.spec.vector.units.unwrap_or(Units::NanoTesla);
    if declared_vector == Units::Counts {
        return Ok(());
    }
    for probe in &session.vector.probes {
        let probe_nt = subsampled_median(probe.field_nt.len(), |i| {
            let v = probe.field_nt[i];
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        });
        let ratio = probe_nt / reference_nt;
        if !ratio.is_finite() || ratio == 0.0 {
            continue;
        }
        let max = PROBE_TO_REFERENCE_MAX_RATIO;
        if !(1.0 / max..=max).contains(&ratio) {
            return Err(UnitsFault::ProbeDisagrees {
                probe: probe.name.clone(),
                probe_nt,
                reference_nt,
                ratio,
                declared: declared_vector,
                looks_like: nearest_unit(probe_nt / declared_vector.factor_to_nt(), reference_nt),
            });
        }
    }
    Ok(())
}

/// `1003×` or `1/1003 of`: a ratio far from 1 in words.
fn ratio_words(ratio: &f64) -> String {
    if *ratio >= 1.0 {
        format!("{ratio:.0}×")
    } else {
        format!("1/{:.0} of", 1.0 / ratio)
    }
}

/// The physical unit (nT, µT or G) that takes `as_read` nearest `target_nt`, in ratio.
fn nearest_unit(as_read: f64, target_nt: f64) -> Units {
    let distance = |u: Units| (as_read * u.factor_to_nt() / target_nt).ln().abs();
    [Units::NanoTesla, Units::MicroTesla, Units::Gauss]
        .into_iter()
        .min_by(|a, b| distance(*a).total_cmp(&distance(*b)))
        .unwrap_or(Units::NanoTesla)
}

/// The median of `value(i)` at most [`MEDIAN_SAMPLES`] evenly spaced `i < len` (only those are
/// computed), finite values only; NaN for none.
fn subsampled_median(len: usize, value: impl Fn(usize) -> f64) -> f64 {
    let step = len.div_ceil(MEDIAN_SAMPLES).max(1);
    let mut kept: Vec<f64> = (0..len)
        .step_by(step)
        .map(value)
        .filter(|v| v.is_finite())
        .collect();
    fluxcal_model::median(&mut kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_unit_is_the_one_a_factor_of_1000_or_100_000_points_to() {
        assert_eq!(nearest_unit(50.0, 50_000.0), Units::MicroTesla);
        assert_eq!(nearest_unit(0.5, 50_000.0), Units::Gauss);
        assert_eq!(nearest_unit(49_000.0, 50_000.0), Units::NanoTesla);
    }

    #[test]
    fn a_median_of_a_long_series_uses_a_subsample_but_the_right_value() {
        let values: Vec<f64> = (0..1_000_001).map(f64::from).collect();
        let m = subsampled_median(values.len(), |i| values[i]);
        assert!((m - 500_000.0).abs() < 100.0, "{m}");
        assert!(subsampled_median(0, |_| 1.0).is_nan());
    }
}
