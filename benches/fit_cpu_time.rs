//! Not criterion: the solver's *CPU time* per call (this thread's, from
//! `/proc/thread-self/schedstat`), which a shared, loaded machine disturbs far less than wall time.
//!
//! ```sh
//! cargo bench --bench fit_cpu_time            # about a minute; Linux only
//! ```
//!
//! For each N, every variant runs back to back until it has used at least 0.3 s of CPU, and the
//! mean CPU time per call is printed with the mean wall time. The data are those of
//! `benches/common/mod.rs` in kind (uniform directions, 50 000 nT ± 3 nT, 0.1 nT noise per axis),
//! drawn from a small self-contained generator so that this file builds on its own.

use std::hint::black_box;
use std::time::Instant;

use fluxcal::ErrorModel;
use fluxcal::solve::{FitOptions, GnSolver, Reference, Samples, fit, linear_fit, refine};

/// This thread's CPU time, ns (Linux).
fn cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Mean (CPU ms, wall ms) per call of `f`, over at least 0.3 s of CPU.
fn per_call(mut f: impl FnMut()) -> (f64, f64) {
    f(); // warm up
    let (c0, t0) = (cpu_ns().unwrap_or(0), Instant::now());
    let mut calls = 0u32;
    loop {
        f();
        calls += 1;
        let used = cpu_ns().unwrap_or(0).saturating_sub(c0);
        if used >= 300_000_000 || t0.elapsed().as_secs() >= 20 {
            let n = f64::from(calls);
            return (used as f64 * 1e-6 / n, t0.elapsed().as_secs_f64() * 1e3 / n);
        }
    }
}

fn data(n: usize) -> (Vec<[f64; 3]>, Vec<f64>) {
    let truth = ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta_rad: [0.026, -0.0014, 0.0035],
        offset_nt: [130.242, 45.845, 20.39],
    };
    let mut state = 20_240_611u64;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let tau = std::f64::consts::TAU;
    let (mut bm, mut b0) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let z = 2.0 * uniform() - 1.0;
        let phi = tau * uniform();
        let r = (1.0 - z * z).sqrt();
        let f = 50_000.0 + 3.0 * (tau * i as f64 / n as f64).sin();
        let mut m = truth.measure(&[f * r * phi.cos(), f * r * phi.sin(), f * z]);
        for x in &mut m {
            // Box-Muller, 0.1 nT.
            *x += 0.1 * (-2.0 * uniform().ln()).sqrt() * (tau * uniform()).cos();
        }
        bm.push(m);
        b0.push(f);
    }
    (bm, b0)
}

fn main() {
    if cpu_ns().is_none() {
        println!("fit_cpu_time: /proc/thread-self/schedstat is not readable here; nothing to do");
        return;
    }
    let normal = FitOptions::default();
    let qr = FitOptions {
        gn_solver: GnSolver::Qr,
        ..normal
    };
    let linear_only = FitOptions {
        refine: false,
        ..normal
    };
    println!("mean per call: CPU ms (wall ms)");
    println!(
        "{:>9} {:>17} {:>17} {:>17} {:>17} {:>17} {:>17}",
        "N", "linear_fit", "refine NE", "refine QR", "fit linear-only", "fit NE", "fit QR"
    );
    for n in [1_000, 10_000, 100_000, 1_000_000] {
        let (bm, b0) = data(n);
        let s = Samples {
            vector_nt: &bm,
            reference: Reference::PerSample(&b0),
            cluster: None,
        };
        let start = linear_fit(&s).expect("well-spread attitudes").model;
        let cells = [
            per_call(|| {
                black_box(linear_fit(black_box(&s)).ok());
            }),
            per_call(|| {
                black_box(refine(black_box(&s), &start, &normal).ok());
            }),
            per_call(|| {
                black_box(refine(black_box(&s), &start, &qr).ok());
            }),
            per_call(|| {
                black_box(fit(black_box(&s), &linear_only).ok());
            }),
            per_call(|| {
                black_box(fit(black_box(&s), &normal).ok());
            }),
            per_call(|| {
                black_box(fit(black_box(&s), &qr).ok());
            }),
        ];
        print!("{n:>9}");
        for (cpu, wall) in cells {
            print!(" {:>17}", format!("{cpu:.3} ({wall:.3})"));
        }
        println!();
    }
}
