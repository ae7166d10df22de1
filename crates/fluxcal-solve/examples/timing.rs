//! Wall time of a nine-parameter fit at N = 1e5 (run with `--release`).

use std::time::Instant;

use fluxcal_model::ErrorModel;
use fluxcal_solve::{FitOptions, GnSolver, Reference, Samples, fit, linear_fit};

fn main() {
    let truth = ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta_rad: [0.026, -0.0014, 0.0035],
        offset_nt: [130.242, 45.845, 20.39],
    };
    let n = 100_000;
    // Deterministic pseudo-random directions and noise (a tiny LCG keeps the example dependency-free).
    let mut state = 12345u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut bm = Vec::with_capacity(n);
    for _ in 0..n {
        let z = 2.0 * next() - 1.0;
        let phi = 2.0 * std::f64::consts::PI * next();
        let r = (1.0 - z * z).sqrt();
        let bt = [
            50_000.0 * r * phi.cos(),
            50_000.0 * r * phi.sin(),
            50_000.0 * z,
        ];
        let mut m = truth.measure(&bt);
        for x in &mut m {
            *x += 0.5 * (next() + next() + next() - 1.5);
        }
        bm.push(m);
    }
    let samples = Samples {
        vector_nt: &bm,
        reference: Reference::Constant(50_000.0),
        cluster: None,
    };
    for (name, options) in [
        ("normal equations", FitOptions::default()),
        (
            "QR",
            FitOptions {
                gn_solver: GnSolver::Qr,
                ..FitOptions::default()
            },
        ),
    ] {
        let mut best = f64::INFINITY;
        let mut last = None;
        for _ in 0..10 {
            let t = Instant::now();
            last = Some(fit(&samples, &options).unwrap());
            best = best.min(t.elapsed().as_secs_f64());
        }
        let f = last.unwrap();
        println!(
            "fit ({name}), N = {n}: best of 10 {:.2} ms; {:?}; σ {:.3} nT",
            1e3 * best,
            f.convergence,
            f.sigma_nt
        );
    }
    let mut best = f64::INFINITY;
    for _ in 0..10 {
        let t = Instant::now();
        let _ = linear_fit(&samples).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!("linear step alone: best of 10 {:.2} ms", 1e3 * best);
}
