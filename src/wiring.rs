//! The wiring check of a session calibration, between the fits and the aligner: a probe whose axes
//! were connected swapped or inverted calibrates cleanly (|B| does not see it) but is a reflection
//! of the reference probe, which no rotation aligns. Such a probe is refused with the column mapping
//! of the session description that fixes it (numerics in `fluxcal_align::diagnose_wiring`).

use fluxcal_align::{AXES, SignedPermutation, WiringDiagnosis, diagnose_wiring};
use fluxcal_model::Vec3;
use fluxcal_prep::SensorSpec;
use fluxcal_solve::Fit;

/// A residual this many times the probes' noise is no misalignment but a fault.
pub const NOISE_FACTOR: f64 = 20.0;
/// Below this fraction of the field (rms |B|) a residual is never called a fault: noise-free or
/// very quiet data would otherwise flag rounding.
pub const FIELD_FRACTION: f64 = 1e-4;

/// A probe the aligner cannot take as it is wired.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WiringFault {
    /// A swap or inversion of the probe's axes explains the residual.
    #[error(
        "probe {probe} looks wired with {fault}: map {mapping} in the session description\n  \
         (|{probe} − {reference}| after alignment: {residual_nt:.1} nT rms per axis as wired, \
         {fixed_residual_nt:.3} nT so mapped)"
    )]
    Miswired {
        /// The probe.
        probe: String,
        /// The probe it was compared with.
        reference: String,
        /// The fault in words ("x and y swapped").
        fault: String,
        /// The mapping that fixes it (`x = 'p3_y', y = 'p3_x'`).
        mapping: String,
        /// Residual as wired, nT per axis.
        residual_nt: f64,
        /// Residual with the mapping, nT per axis.
        fixed_residual_nt: f64,
    },
    /// No swap or inversion explains the residual.
    #[error(
        "probe {probe} does not align with {reference}: {residual_nt:.1} nT rms per axis after \
         alignment, {ratio:.0}× the noise; check the columns, that the probes are sampled together \
         and the field is uniform, or pass --no-align"
    )]
    NotARotation {
        /// The probe.
        probe: String,
        /// The reference probe.
        reference: String,
        /// Residual, nT per axis.
        residual_nt: f64,
        /// Residual over the tolerance's noise.
        ratio: f64,
    },
}

/// Checks every probe against the reference probe on the calibrated plateau means (`means[probe]`,
/// the aligner's input). When every other probe of three or more looks miswired the same way, the
/// reference probe is the one named.
pub fn check_wiring(
    sensors: &[SensorSpec],
    fits: &[Fit],
    means: &[Vec<Vec3>],
    reference: usize,
) -> Result<(), WiringFault> {
    let Some(ref_means) = means.get(reference) else {
        return Ok(());
    };
    let field_rms = (ref_means
        .iter()
        .map(|b| b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
        .sum::<f64>()
        / ref_means.len().max(1) as f64)
        .sqrt();
    let tolerance = |i: usize| {
        let noise = fits[i].sigma_nt.hypot(fits[reference].sigma_nt);
        (NOISE_FACTOR * noise).max(FIELD_FRACTION * field_rms)
    };
    let mut faults = Vec::new();
    for (i, probe) in means.iter().enumerate() {
        if i == reference {
            continue;
        }
        let tol = tolerance(i);
        let Some(d) = diagnose_wiring(probe, ref_means, tol) else {
            continue;
        };
        if d.residual_nt > tol {
            faults.push((i, d, tol));
        }
    }
    let others = means.len().saturating_sub(1);
    if others >= 2
        && faults.len() == others
        && let Some(&(first, _, tol)) = faults.first()
        && let Some(d) = diagnose_wiring(ref_means, &means[first], tol)
        && !d.fix.is_identity()
        && d.fixed_residual_nt <= tol
    {
        return Err(fault(sensors, reference, first, &d, tol));
    }
    match faults.first() {
        Some(&(i, d, tol)) => Err(fault(sensors, i, reference, &d, tol)),
        None => Ok(()),
    }
}

fn fault(
    sensors: &[SensorSpec],
    probe: usize,
    against: usize,
    d: &WiringDiagnosis,
    tolerance_nt: f64,
) -> WiringFault {
    let name = |i: usize| sensors.get(i).map_or(String::new(), |s| s.name.clone());
    if d.fix.is_identity() || d.fixed_residual_nt > tolerance_nt {
        return WiringFault::NotARotation {
            probe: name(probe),
            reference: name(against),
            residual_nt: d.residual_nt,
            ratio: d.residual_nt / (tolerance_nt / NOISE_FACTOR),
        };
    }
    let columns = sensors
        .get(probe)
        .map(|s| [s.x.clone(), s.y.clone(), s.z.clone()])
        .unwrap_or_default();
    WiringFault::Miswired {
        probe: name(probe),
        reference: name(against),
        fault: d.fix.fault(),
        mapping: mapping(&columns, &d.fix),
        residual_nt: d.residual_nt,
        fixed_residual_nt: d.fixed_residual_nt,
    }
}

/// The session description's new columns for the changed axes: `x = 'p3_y', y = 'p3_x'`; a
/// negated column is written with a leading `-` (and a `-` already there is dropped).
pub fn mapping(columns: &[String; 3], fix: &SignedPermutation) -> String {
    let mut parts = Vec::new();
    for (k, (&from, &negated)) in fix.source.iter().zip(&fix.negated).enumerate() {
        let source = &columns[from];
        let column = if negated {
            match source.strip_prefix('-') {
                Some(plain) => plain.to_owned(),
                None => format!("-{source}"),
            }
        } else {
            source.clone()
        };
        if column != columns[k] {
            parts.push(format!("{} = '{column}'", AXES[k]));
        }
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mappings_name_only_the_changed_axes() {
        let cols = ["p3_x".to_owned(), "p3_y".to_owned(), "-p3_z".to_owned()];
        let swap = SignedPermutation {
            source: [1, 0, 2],
            negated: [false; 3],
        };
        assert_eq!(mapping(&cols, &swap), "x = 'p3_y', y = 'p3_x'");
        let invert_z = SignedPermutation {
            source: [0, 1, 2],
            negated: [false, false, true],
        };
        assert_eq!(mapping(&cols, &invert_z), "z = 'p3_z'");
        let invert_x = SignedPermutation {
            source: [0, 1, 2],
            negated: [true, false, false],
        };
        assert_eq!(mapping(&cols, &invert_x), "x = '-p3_x'");
    }
}
