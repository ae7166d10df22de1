//! Wiring faults: a probe whose axes were connected swapped or inverted.
//!
//! Scalar calibration cannot see such a fault: `|B|` does not change when two components trade
//! places or one changes sign, so the fit absorbs it into a calibrated frame that is a *reflection*
//! of the probe's true frame (determinant −1). No rotation maps a reflected frame onto the
//! reference probe's, so the aligner leaves a residual of the order of the field itself. This module
//! finds, among the 48 signed permutations of the axes, the one that makes the probe a small proper
//! rotation of the reference again: that is the rewiring that fixes it.

use fluxcal_model::linalg::{det3, mat_vec};
use fluxcal_model::{Mat3, Vec3};

use crate::procrustes::{cross_covariance, svd3, wahba};
use crate::rotation::rotation_angle;

/// Axis names, in order.
pub const AXES: [&str; 3] = ["x", "y", "z"];

/// A signed permutation of the three axes: axis `k` of the fixed probe reads
/// `sign[k] × (axis source[k] as wired)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignedPermutation {
    /// Which wired axis each fixed axis reads.
    pub source: [usize; 3],
    /// `true` where the wired axis is negated.
    pub negated: [bool; 3],
}

impl SignedPermutation {
    /// Leaves every axis as it is.
    pub const IDENTITY: SignedPermutation = SignedPermutation {
        source: [0, 1, 2],
        negated: [false; 3],
    };

    /// All 48, the identity first.
    pub fn all() -> Vec<SignedPermutation> {
        const PERMUTATIONS: [[usize; 3]; 6] = [
            [0, 1, 2],
            [1, 0, 2],
            [2, 1, 0],
            [0, 2, 1],
            [1, 2, 0],
            [2, 0, 1],
        ];
        let mut out = Vec::with_capacity(48);
        for source in PERMUTATIONS {
            for signs in 0..8u8 {
                out.push(SignedPermutation {
                    source,
                    negated: [signs & 1 != 0, signs & 2 != 0, signs & 4 != 0],
                });
            }
        }
        out
    }

    /// The matrix `P` with `fixed = P · wired`.
    pub fn matrix(&self) -> Mat3 {
        let mut m = [[0.0; 3]; 3];
        for ((row, &source), &negated) in m.iter_mut().zip(&self.source).zip(&self.negated) {
            row[source] = if negated { -1.0 } else { 1.0 };
        }
        m
    }

    /// Whether this is the identity.
    pub fn is_identity(&self) -> bool {
        *self == Self::IDENTITY
    }

    /// The fault this permutation undoes, in words: "x and y swapped", "z inverted", or the
    /// general "axes crossed".
    pub fn fault(&self) -> String {
        let moved: Vec<usize> = (0..3).filter(|&k| self.source[k] != k).collect();
        let negated: Vec<&str> = (0..3)
            .filter(|&k| self.negated[k])
            .map(|k| AXES[k])
            .collect();
        match (moved.as_slice(), negated.as_slice()) {
            ([a, b], []) => format!("{} and {} swapped", AXES[*a], AXES[*b]),
            ([], [one]) => format!("{one} inverted"),
            ([], all) if all.len() == 3 => "x, y and z inverted".to_owned(),
            _ => "its axes crossed".to_owned(),
        }
    }
}

/// What [`diagnose_wiring`] found for one probe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WiringDiagnosis {
    /// Per-component residual σ of the best proper rotation as wired, nT (3n − 3 degrees of freedom).
    pub residual_nt: f64,
    /// Whether the best orthogonal map onto the reference (reflections allowed) is a reflection.
    pub improper: bool,
    /// The signed permutation that makes the probe fit best with the smallest rotation (the identity
    /// when the probe is wired right).
    pub fix: SignedPermutation,
    /// Per-component residual σ after the fix and the best proper rotation, nT.
    pub fixed_residual_nt: f64,
    /// Angle of that rotation, rad: the probe's mounting, small on a gradiometer bar.
    pub fixed_angle_rad: f64,
}

/// Compares `probe` (calibrated vectors, its own frame, nT) with `reference` (the reference probe's
/// at the same epochs) under each of the 48 signed permutations of the probe's axes.
///
/// A permutation is acceptable when its residual is at most `tolerance_nt` (per component) or
/// equal to the smallest one (the 24 permutations that differ by a proper one, a rotation, fit
/// alike); among the acceptable ones the one needing the smallest rotation wins, so a probe wired
/// right keeps the identity and a miswired one gets the rewiring, not a rewiring plus a quarter
/// turn. `None` when the input cannot be compared (fewer than 2 epochs, lengths differ, or an SVD
/// fails).
pub fn diagnose_wiring(
    probe: &[Vec3],
    reference: &[Vec3],
    tolerance_nt: f64,
) -> Option<WiringDiagnosis> {
    if probe.len() != reference.len() || probe.len() < 2 {
        return None;
    }
    let dof = (3 * probe.len() - 3) as f64;
    let h = cross_covariance(reference, probe, None);
    let fit = |p: &SignedPermutation| -> Option<(f64, f64)> {
        let pm = p.matrix();
        // H_P = Σ r (P c)ᵀ = H Pᵀ.
        let mut hp = [[0.0; 3]; 3];
        for (i, row) in hp.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|k| h[i][k] * pm[j][k]).sum();
            }
        }
        let r = wahba(&hp)?;
        let sum2: f64 = probe
            .iter()
            .zip(reference)
            .map(|(c, b)| {
                let d = mat_vec(&r, &mat_vec(&pm, c));
                (d[0] - b[0]).powi(2) + (d[1] - b[1]).powi(2) + (d[2] - b[2]).powi(2)
            })
            .sum();
        Some(((sum2 / dof).sqrt(), rotation_angle(&r)))
    };
    let candidates: Vec<(SignedPermutation, f64, f64)> = SignedPermutation::all()
        .into_iter()
        .map(|p| fit(&p).map(|(res, angle)| (p, res, angle)))
        .collect::<Option<_>>()?;
    let (_, residual_nt, _) = candidates[0];
    let smallest = candidates.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    // Equal up to rounding: a rotation absorbs the proper part exactly.
    let accept = tolerance_nt.max(smallest * (1.0 + 1e-9));
    let best = candidates
        .iter()
        .filter(|c| c.1 <= accept)
        .min_by(|a, b| a.2.total_cmp(&b.2))?;
    let (u, _, v) = svd3(&h.map(|row| row.map(|x| x / scale(&h))))?;
    Some(WiringDiagnosis {
        residual_nt,
        improper: det3(&u) * det3(&v) < 0.0,
        fix: best.0,
        fixed_residual_nt: best.1,
        fixed_angle_rad: best.2,
    })
}

fn scale(h: &Mat3) -> f64 {
    let s = h.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    if s > 0.0 && s.is_finite() { s } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::axis_angle_to_matrix;

    fn directions(n: usize) -> Vec<Vec3> {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|k| {
                let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let phi = golden * k as f64;
                [5e4 * r * phi.cos(), 5e4 * r * phi.sin(), 5e4 * z]
            })
            .collect()
    }

    #[test]
    fn there_are_48_distinct_signed_permutations_24_of_them_reflections() {
        let all = SignedPermutation::all();
        assert_eq!(all.len(), 48);
        assert!(all[0].is_identity());
        for (i, a) in all.iter().enumerate() {
            assert!(all[..i].iter().all(|b| b != a));
        }
        let reflections = all.iter().filter(|p| det3(&p.matrix()) < 0.0).count();
        assert_eq!(reflections, 24);
    }

    #[test]
    fn every_signed_permutation_is_found_and_undone_exactly() {
        let reference = directions(40);
        let mounting = axis_angle_to_matrix(&[0.3, -0.5, 1.0], 1.5_f64.to_radians());
        for wiring in SignedPermutation::all() {
            // The probe reads W · (mounting · B): fixing it means P = W⁻¹ = Wᵀ.
            let w = wiring.matrix();
            let probe: Vec<Vec3> = reference
                .iter()
                .map(|b| mat_vec(&w, &mat_vec(&mounting, b)))
                .collect();
            let d = diagnose_wiring(&probe, &reference, 1e-6).unwrap();
            let undone = fluxcal_model::linalg::mat_mul(&d.fix.matrix(), &w);
            assert!(
                (0..3).all(|i| (0..3).all(|j| (undone[i][j] - f64::from(i == j)).abs() < 1e-12)),
                "{wiring:?}: fix {:?}",
                d.fix
            );
            assert!(d.fixed_residual_nt < 1e-6, "{wiring:?}: {d:?}");
            assert!((d.fixed_angle_rad - 1.5_f64.to_radians()).abs() < 1e-9);
            assert_eq!(d.improper, det3(&w) < 0.0, "{wiring:?}");
            if wiring.is_identity() {
                assert!(d.residual_nt < 1e-6);
            } else if det3(&w) < 0.0 {
                // A reflection leaves a residual of the order of the field.
                assert!(d.residual_nt > 1e3, "{wiring:?}: {d:?}");
            }
        }
    }

    #[test]
    fn with_noise_and_no_tolerance_the_fix_is_the_rewiring_not_a_rewiring_and_a_quarter_turn() {
        let reference = directions(60);
        let mut seed = 7_u64;
        let mut noise = || {
            // A uniform deviate of zero mean, 1 nT rms: enough to break every tie of rounding.
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 12f64.sqrt()
        };
        let swap = SignedPermutation {
            source: [1, 0, 2],
            negated: [false; 3],
        };
        let probe: Vec<Vec3> = reference
            .iter()
            .map(|b| {
                let w = mat_vec(&swap.matrix(), b);
                [w[0] + noise(), w[1] + noise(), w[2] + noise()]
            })
            .collect();
        let d = diagnose_wiring(&probe, &reference, 0.0).unwrap();
        assert_eq!(d.fix, swap, "{d:?}");
        assert!(d.fixed_angle_rad < 1e-3, "{d:?}");
        assert!(d.fixed_residual_nt < 1.5 && d.residual_nt > 1e4, "{d:?}");
    }

    #[test]
    fn faults_are_named_in_words() {
        let swap = SignedPermutation {
            source: [1, 0, 2],
            negated: [false; 3],
        };
        assert_eq!(swap.fault(), "x and y swapped");
        let inverted = SignedPermutation {
            source: [0, 1, 2],
            negated: [false, false, true],
        };
        assert_eq!(inverted.fault(), "z inverted");
        let crossed = SignedPermutation {
            source: [1, 2, 0],
            negated: [true, false, false],
        };
        assert_eq!(crossed.fault(), "its axes crossed");
    }

    #[test]
    fn unusable_input_gives_none() {
        assert!(diagnose_wiring(&[[1.0, 0.0, 0.0]], &[[1.0, 0.0, 0.0]], 1.0).is_none());
        assert!(diagnose_wiring(&[[1.0; 3]; 3], &[[1.0; 3]; 4], 1.0).is_none());
        assert!(diagnose_wiring(&[[0.0; 3]; 4], &[[0.0; 3]; 4], 1.0).is_none());
    }
}
