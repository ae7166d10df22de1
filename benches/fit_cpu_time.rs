//! Not criterion: the solver's *CPU time* per call (the whole process's, every thread, from
//! `/proc/self/task/*/schedstat`), which a shared, loaded machine disturbs far less than wall
//! time, next to the mean and the fastest wall time per call.
//!
//! ```sh
//! cargo bench --bench fit_cpu_time            # about two minutes; Linux only
//! ```
//!
//! For each N, every variant runs back to back until the process has used at least 0.5 s of CPU
//! (or 20 s have passed). The data are those of
//! `benches/common/mod.rs` in kind (uniform directions, 50 000 nT ± 3 nT, 0.1 nT noise per axis),
//! drawn from a small self-contained generator so that this file builds on its own.

use std::hint::black_box;
use std::time::Instant;

use fluxcal::ErrorModel;
use fluxcal::solve::{FitOptions, GnSolver, Reference, Samples, fit, linear_fit, refine};

/// CPU time of the whole process (every thread, the rayon workers included), ns (Linux).
fn cpu_ns() -> Option<u64> {
    let mut total = 0;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// Per call of `f`, over at least 0.5 s of process CPU: (mean CPU ms, mean wall ms, fastest
/// wall ms). The fastest call is the one least disturbed by other processes on the cores.
fn per_call(mut f: impl FnMut()) -> (f64, f64, f64) {
    f(); // warm up
    let (c0, t0) = (cpu_ns().unwrap_or(0), Instant::now());
    let mut calls = 0u32;
    let mut fastest = f64::INFINITY;
    loop {
        let t = Instant::now();
        f();
        fastest = fastest.min(t.elapsed().as_secs_f64() * 1e3);
        calls += 1;
        let used = cpu_ns().unwrap_or(0).saturating_sub(c0);
        if used >= 500_000_000 || t0.elapsed().as_secs() >= 20 {
            let n = f64::from(calls);
            let wall = t0.elapsed().as_secs_f64() * 1e3 / n;
            return (used as f64 * 1e-6 / n, wall, fastest);
        }
    }
}

fn data(n: usize) -> (Vec<[f64; 3]>, Vec<f64>) {
    let truth = ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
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
    let threads = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .or_else(|| std::thread::available_parallelism().ok().map(usize::from))
        .unwrap_or(1);
    println!(
        "per call, {threads} threads: process CPU ms (all threads) / mean wall ms / fastest wall ms"
    );
    println!(
        "{:>9} {:>21} {:>21} {:>21} {:>21} {:>21} {:>21}",
        "N", "linear_fit", "refine NE", "refine QR", "fit linear-only", "fit NE", "fit QR"
    );
    for n in [1_000, 10_000, 100_000, 1_000_000] {
        let (bm, b0) = data(n);
        let s = Samples {
            vector_nt: &bm,
            reference: Reference::PerSample(&b0),
            cluster: None,
            temperature_c: None,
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
        for (cpu, wall, fastest) in cells {
            print!(" {:>21}", format!("{cpu:.2}/{wall:.2}/{fastest:.2}"));
        }
        println!();
    }
}
