//! A small uniform-field gradiometer simulator for the aligner's tests.
#![allow(dead_code)]

use fluxcal_align::axis_angle_to_matrix;
use fluxcal_model::linalg::{mat_mul, mat_t_vec, transpose};
use fluxcal_model::{Mat3, Vec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal, StandardNormal};

/// Field magnitude of the simulated sessions, nT.
pub const FIELD_NT: f64 = 50_000.0;

/// A uniformly distributed unit vector.
pub fn unit(rng: &mut StdRng) -> Vec3 {
    loop {
        let v: Vec3 = [
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
            rng.sample(StandardNormal),
        ];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 1e-6 {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

/// A rotation by a uniform angle in [lo, hi] degrees about a uniform random axis.
pub fn random_rotation(rng: &mut StdRng, lo_deg: f64, hi_deg: f64) -> Mat3 {
    let axis = unit(rng);
    let angle = rng.random_range(lo_deg..=hi_deg).to_radians();
    axis_angle_to_matrix(&axis, angle)
}

/// One simulated session: probe i is mounted with `mounts[i]` (B_bar = Q_i B_probe) and reads
/// `Q_iᵀ B_bar + noise` at every attitude.
pub struct Session {
    /// Q_i, probe frame → bar frame.
    pub mounts: Vec<Mat3>,
    /// The calibrated vectors, per probe.
    pub probes: Vec<Vec<Vec3>>,
}

impl Session {
    /// Slices for `align`.
    pub fn views(&self) -> Vec<&[Vec3]> {
        self.probes.iter().map(|p| p.as_slice()).collect()
    }

    /// The rotation the aligner should find for probe i: `Q_refᵀ Q_i`.
    pub fn expected(&self, reference: usize, i: usize) -> Mat3 {
        mat_mul(&transpose(&self.mounts[reference]), &self.mounts[i])
    }
}

/// `n_probes` probes with mounting rotations of 0.3–1.2°, `n_attitudes` uniformly spread field
/// directions at |B| = 50 000 nT, white noise σ per component (nT).
pub fn session(seed: u64, n_probes: usize, n_attitudes: usize, sigma_nt: f64) -> Session {
    let mut rng = StdRng::seed_from_u64(seed);
    let mounts: Vec<Mat3> = (0..n_probes)
        .map(|_| random_rotation(&mut rng, 0.3, 1.2))
        .collect();
    let fields: Vec<Vec3> = (0..n_attitudes)
        .map(|_| unit(&mut rng).map(|x| x * FIELD_NT))
        .collect();
    with_fields(&mut rng, mounts, &fields, sigma_nt)
}

/// Probe readings of given bar-frame fields.
pub fn with_fields(rng: &mut StdRng, mounts: Vec<Mat3>, fields: &[Vec3], sigma_nt: f64) -> Session {
    let noise = Normal::new(0.0, sigma_nt.max(0.0)).unwrap();
    let probes = mounts
        .iter()
        .map(|q| {
            fields
                .iter()
                .map(|b| {
                    let v = mat_t_vec(q, b);
                    if sigma_nt > 0.0 {
                        [
                            v[0] + noise.sample(rng),
                            v[1] + noise.sample(rng),
                            v[2] + noise.sample(rng),
                        ]
                    } else {
                        v
                    }
                })
                .collect()
        })
        .collect();
    Session { mounts, probes }
}
