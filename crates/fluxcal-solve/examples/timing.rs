//! Wall time of a nine-parameter fit and of its stages (run with `--release`):
//! `cargo run --release -p fluxcal-solve --example timing [N ...]` (default N = 1e3 1e4 1e5 1e6).
//!
//! Stages, each the best of several runs, through the public API:
//! - `linear`: `linear_fit` (validation, median |Bm|, blocked QR of the N × 11 design, SVD, quartic);
//! - `gate`: `assess` (the above plus the direction passes and the Jacobian at the linear estimate);
//! - `no-GN`: `fit` with `refine = false` (gate, linear step, covariance, before/after statistics);
//! - `fit`: the default `fit` (normal equations), and `fit QR` (`GnSolver::Qr`);
//! - `GN/iter`: (`fit` − `no-GN`) / iterations.

use std::time::Instant;

use fluxcal_model::ErrorModel;
use fluxcal_solve::{FitOptions, GnSolver, Reference, Samples, assess, fit, linear_fit};

fn session(n: usize) -> Vec<[f64; 3]> {
    let truth = ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    };
    // Deterministic pseudo-random directions and noise (a tiny LCG keeps the example dependency-free).
    let mut state = 12345u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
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
            m
        })
        .collect()
}

fn best_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    1e3 * best
}

fn main() {
    let sizes: Vec<usize> = {
        let args: Vec<usize> = std::env::args()
            .skip(1)
            .map(|a| a.parse::<f64>().expect("N") as usize)
            .collect();
        if args.is_empty() {
            vec![1_000, 10_000, 100_000, 1_000_000]
        } else {
            args
        }
    };
    println!(
        "{:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}  iterations",
        "N", "linear", "gate", "no-GN", "fit", "GN/iter", "fit QR"
    );
    for n in sizes {
        let bm = session(n);
        let samples = Samples {
            vector_nt: &bm,
            reference: Reference::Constant(50_000.0),
            cluster: None,
            temperature_c: None,
        };
        let runs = (3_000_000 / n).clamp(5, 200);
        let normal = FitOptions::default();
        let linear_only = FitOptions {
            refine: false,
            ..normal
        };
        let qr = FitOptions {
            gn_solver: GnSolver::Qr,
            ..normal
        };
        let t_linear = best_ms(runs, || {
            linear_fit(&samples).unwrap();
        });
        let t_gate = best_ms(runs, || {
            assess(&samples).unwrap();
        });
        let t_nogn = best_ms(runs, || {
            fit(&samples, &linear_only).unwrap();
        });
        let t_fit = best_ms(runs, || {
            fit(&samples, &normal).unwrap();
        });
        let t_qr = best_ms(runs, || {
            fit(&samples, &qr).unwrap();
        });
        let f = fit(&samples, &normal).unwrap();
        let it = f.convergence.iterations.max(1);
        println!(
            "{n:>9} {t_linear:>9.3} {t_gate:>9.3} {t_nogn:>9.3} {t_fit:>9.3} {:>9.3} {t_qr:>9.3}  {} ({:?}), σ {:.4} nT",
            (t_fit - t_nogn) / it as f64,
            f.convergence.iterations,
            f.convergence.stop,
            f.sigma_nt
        );
    }
    println!("times in ms, best of max(5, min(200, 3e6/N)) runs");
}
