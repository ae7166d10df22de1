//! A small generator of calibration sessions for the tests (no other workspace crate needed).
#![allow(dead_code)]

use fluxcal_model::ErrorModel;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// The paper's Table 1 preset.
pub fn table1() -> ErrorModel {
    ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    }
}

/// Unit field directions of Eq. (18): α1 ∈ {−60, −20, 20, 60}°, α2 in 8 steps of 45°.
pub fn eq18_directions() -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for a1 in [-60.0f64, -20.0, 20.0, 60.0] {
        for k in 0..8 {
            let a2 = (k as f64 * 45.0).to_radians();
            let a1 = a1.to_radians();
            out.push([a1.cos() * a2.cos(), a1.cos() * a2.sin(), a1.sin()]);
        }
    }
    out
}

/// `n` directions uniform on the sphere.
pub fn random_directions(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = StdRng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    (0..n)
        .map(|_| {
            loop {
                let v: [f64; 3] = std::array::from_fn(|_| normal.sample(&mut rng));
                let m = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if m > 1e-6 {
                    break [v[0] / m, v[1] / m, v[2] / m];
                }
            }
        })
        .collect()
}

/// Directions on one cone of half-angle `beta` about `axis` (rotation about a single axis).
pub fn cone_directions(n: usize, axis: [f64; 3], beta: f64) -> Vec<[f64; 3]> {
    let a = normalize(axis);
    let helper = if a[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let e1 = normalize(cross(a, helper));
    let e2 = cross(a, e1);
    (0..n)
        .map(|k| {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let (s, c) = phi.sin_cos();
            std::array::from_fn(|i| beta.cos() * a[i] + beta.sin() * (c * e1[i] + s * e2[i]))
        })
        .collect()
}

pub fn normalize(v: [f64; 3]) -> [f64; 3] {
    let m = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / m, v[1] / m, v[2] / m]
}

pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A simulated session: readings of `model` for fields `b0[n]·dir[n]`, plus Gaussian noise
/// `sigma_vector` per axis on the readings and `sigma_reference` on the reported reference.
pub struct Session {
    pub vector_nt: Vec<[f64; 3]>,
    pub reference_nt: Vec<f64>,
}

pub fn simulate(
    model: &ErrorModel,
    dirs: &[[f64; 3]],
    b0: &dyn Fn(usize) -> f64,
    sigma_vector: f64,
    sigma_reference: f64,
    rng: &mut StdRng,
) -> Session {
    let nv = Normal::new(0.0, sigma_vector.max(0.0)).unwrap();
    let nr = Normal::new(0.0, sigma_reference.max(0.0)).unwrap();
    let mut vector_nt = Vec::with_capacity(dirs.len());
    let mut reference_nt = Vec::with_capacity(dirs.len());
    for (i, d) in dirs.iter().enumerate() {
        let f = b0(i);
        let bt = [f * d[0], f * d[1], f * d[2]];
        let mut bm = model.measure(&bt);
        if sigma_vector > 0.0 {
            for x in &mut bm {
                *x += nv.sample(rng);
            }
        }
        vector_nt.push(bm);
        reference_nt.push(if sigma_reference > 0.0 {
            f + nr.sample(rng)
        } else {
            f
        });
    }
    Session {
        vector_nt,
        reference_nt,
    }
}

pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

pub fn uniform(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    rng.random_range(lo..hi)
}
