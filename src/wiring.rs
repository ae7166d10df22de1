//! The wiring check of a session calibration, between the fits and the aligner: a probe whose axes
//! were connected swapped or inverted calibrates cleanly (|B| does not see it) but is a reflection
//! of the reference probe, which no rotation aligns. Such a probe is refused with the column mapping
//! of the session description that fixes it (numerics in `fluxcal_align::diagnose_wiring`).
//!
//! Every threshold is in units of the probes' noise, taken from the fits: a probe `i` compared
//! with the reference probe `r` has the noise unit `√(σ_i² + σ_r²)` (each fit's residual σ, nT),
//! which bounds the per-axis scatter of their difference on the aligner's input (plateau means or,
//! in `All` mode, synchronous samples: the fits' σ also carry the reference's noise, which the
//! difference does not). A probe wired right aligns to about one noise unit; a reflection leaves
//! about ⅔ |B| per axis — some 10⁴ units for a fluxgate of 0.1–1 nT, still about 10 units for a
//! MEMS probe with the profile's largest σ (5 % of the field).

use fluxcal_align::{AXES, SignedPermutation, WiringDiagnosis, diagnose_wiring};
use fluxcal_model::Vec3;
use fluxcal_prep::SensorSpec;
use fluxcal_solve::Fit;

/// A probe whose residual as wired exceeds this many noise units, and which a signed permutation
/// brings down by [`FIX_GAIN`], is miswired.
pub const FAULT_NOISE_FACTOR: f64 = 5.0;
/// ... by at least this factor (residual as wired over residual so mapped).
pub const FIX_GAIN: f64 = 3.0;
/// A residual above this many noise units that no permutation explains refuses the probe as not
/// aligning: beyond any noise, it is a fault of the columns, the sampling or the field.
pub const MISALIGNED_NOISE_FACTOR: f64 = 20.0;
/// The noise unit is at least this fraction of the field (rms |B|): noise-free data would otherwise
/// make rounding look like a fault (10⁻⁶ of 50 000 nT is 0.05 nT, below any fluxgate's noise).
pub const RESOLUTION_FRACTION: f64 = 1e-6;

/// What the check found for one probe against the reference probe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProbeWiring {
    /// The probe (session order).
    pub probe: usize,
    /// The probe it was compared with.
    pub against: usize,
    /// The noise unit `√(σ_probe² + σ_against²)` of the fits, nT (at least
    /// [`RESOLUTION_FRACTION`] of the field).
    pub noise_nt: f64,
    /// The 48 signed permutations compared.
    pub diagnosis: WiringDiagnosis,
}

impl ProbeWiring {
    /// The residual as wired after the best rotation, in noise units.
    pub fn residual_in_noise(&self) -> f64 {
        self.diagnosis.residual_nt / self.noise_nt
    }

    /// How much the best rewiring reduces the residual (as wired over so mapped).
    pub fn fix_gain(&self) -> f64 {
        let fixed = self.diagnosis.fixed_residual_nt.max(1e-3 * self.noise_nt);
        self.diagnosis.residual_nt / fixed
    }

    /// A swap or inversion explains the residual.
    pub fn miswired(&self) -> bool {
        self.diagnosis.improper
            && !self.diagnosis.fix.is_identity()
            && self.residual_in_noise() > FAULT_NOISE_FACTOR
            && self.fix_gain() > FIX_GAIN
    }

    /// Refused: miswired, or far above its noise anyway.
    pub fn refused(&self) -> bool {
        self.miswired() || self.residual_in_noise() > MISALIGNED_NOISE_FACTOR
    }
}

/// A probe the aligner cannot take as it is wired.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WiringFault {
    /// A swap or inversion of the probe's axes explains the residual.
    #[error(
        "probe {probe} looks wired with {fault}: map {mapping} in the session description\n  \
         (|{probe} − {reference}| after alignment: {residual_nt:.1} nT rms per axis as wired, \
         {noise_units:.0}× the noise of {noise_nt:.3} nT; {fixed_residual_nt:.3} nT so mapped{two})",
        two = if *two_probes { "; with two probes the fault may be the other's" } else { "" }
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
        /// The same in noise units.
        noise_units: f64,
        /// The noise unit, nT.
        noise_nt: f64,
        /// Residual with the mapping, nT per axis.
        fixed_residual_nt: f64,
        /// Only two probes: either may be the miswired one.
        two_probes: bool,
    },
    /// No swap or inversion explains the residual.
    #[error(
        "probe {probe} does not align with {reference}: {residual_nt:.1} nT rms per axis after \
         alignment, {noise_units:.0}× its noise; check its columns and that the field is uniform\n  (noise √(σ_{probe}² + σ_{reference}²) = {noise_nt:.3} nT from \
         the fits; refused above {limit}×)",
        limit = MISALIGNED_NOISE_FACTOR
    )]
    NotARotation {
        /// The probe.
        probe: String,
        /// The reference probe.
        reference: String,
        /// Residual, nT per axis.
        residual_nt: f64,
        /// The same in noise units.
        noise_units: f64,
        /// The noise unit, nT.
        noise_nt: f64,
    },
}

/// Compares every probe with the reference probe on the calibrated means (`means[probe]`, the
/// aligner's input: plateau means, or synchronous samples in `All` mode). Probes that cannot be
/// compared (too few epochs) are left out.
pub fn wiring_statistics(fits: &[Fit], means: &[Vec<Vec3>], reference: usize) -> Vec<ProbeWiring> {
    if reference >= means.len() {
        return Vec::new();
    }
    (0..means.len())
        .filter(|&i| i != reference)
        .filter_map(|i| compare(fits, means, i, reference))
        .collect()
}

fn compare(fits: &[Fit], means: &[Vec<Vec3>], probe: usize, against: usize) -> Option<ProbeWiring> {
    let (a, b) = (means.get(probe)?, means.get(against)?);
    let field_rms = (b
        .iter()
        .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        .sum::<f64>()
        / b.len().max(1) as f64)
        .sqrt();
    let sigma = fits.get(probe)?.sigma_nt.hypot(fits.get(against)?.sigma_nt);
    let noise_nt = if sigma.is_finite() { sigma } else { 0.0 }.max(RESOLUTION_FRACTION * field_rms);
    (noise_nt > 0.0).then_some(())?;
    let diagnosis = diagnose_wiring(a, b, FAULT_NOISE_FACTOR * noise_nt)?;
    Some(ProbeWiring {
        probe,
        against,
        noise_nt,
        diagnosis,
    })
}

/// Checks every probe against the reference probe ([`wiring_statistics`]). When every other probe
/// of three or more is refused and the reference itself is miswired against the first of them,
/// the reference probe is the one named. (The fault is boxed: it carries the message's numbers.)
pub fn check_wiring(
    sensors: &[SensorSpec],
    fits: &[Fit],
    means: &[Vec<Vec3>],
    reference: usize,
) -> Result<(), Box<WiringFault>> {
    let stats = wiring_statistics(fits, means, reference);
    let refused: Vec<&ProbeWiring> = stats.iter().filter(|s| s.refused()).collect();
    let Some(first) = refused.first() else {
        return Ok(());
    };
    let others = means.len().saturating_sub(1);
    if others >= 2
        && refused.len() == others
        && let Some(own) = compare(fits, means, reference, first.probe)
        && own.miswired()
    {
        return Err(Box::new(fault(sensors, &own, false)));
    }
    Err(Box::new(fault(sensors, first, others == 1)))
}

/// Probes that align only through a rotation that a signed permutation of their axes undoes (a
/// cyclic permutation of x, y, z; x and y swapped with z inverted): a proper rotation, so no
/// reflection is refused, but beyond 45° on a bar whose probes are mounted parallel it is a wiring
/// mistake. One warning each, with the mapping of `sensors[]` that undoes it.
pub fn rotation_suspicions(
    sensors: &[SensorSpec],
    fits: &[Fit],
    means: &[Vec<Vec3>],
    reference: usize,
) -> Vec<String> {
    let name = |i: usize| sensors.get(i).map_or(String::new(), |s| s.name.clone());
    wiring_statistics(fits, means, reference)
        .iter()
        .filter(|w| !w.refused() && !w.diagnosis.improper && !w.diagnosis.fix.is_identity())
        .map(|w| {
            let columns = sensors
                .get(w.probe)
                .map(|s| [s.x.clone(), s.y.clone(), s.z.clone()])
                .unwrap_or_default();
            format!(
                "probe {} aligns with {} only turned by more than 45°, as a probe wired with {} \
                 would: if the probes are mounted parallel, map {} in the session description \
                 ({:.1} mrad from {} then)",
                name(w.probe),
                name(w.against),
                w.diagnosis.fix.fault(),
                mapping(&columns, &w.diagnosis.fix),
                1e3 * w.diagnosis.fixed_angle_rad,
                name(w.against)
            )
        })
        .collect()
}

fn fault(sensors: &[SensorSpec], w: &ProbeWiring, two_probes: bool) -> WiringFault {
    let name = |i: usize| sensors.get(i).map_or(String::new(), |s| s.name.clone());
    let d = &w.diagnosis;
    if !w.miswired() {
        return WiringFault::NotARotation {
            probe: name(w.probe),
            reference: name(w.against),
            residual_nt: d.residual_nt,
            noise_units: w.residual_in_noise(),
            noise_nt: w.noise_nt,
        };
    }
    let columns = sensors
        .get(w.probe)
        .map(|s| [s.x.clone(), s.y.clone(), s.z.clone()])
        .unwrap_or_default();
    WiringFault::Miswired {
        probe: name(w.probe),
        reference: name(w.against),
        fault: d.fix.fault(),
        mapping: mapping(&columns, &d.fix),
        residual_nt: d.residual_nt,
        noise_units: w.residual_in_noise(),
        noise_nt: w.noise_nt,
        fixed_residual_nt: d.fixed_residual_nt,
        two_probes,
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
