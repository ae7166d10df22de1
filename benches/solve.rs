//! The solver: linear step, Gauss-Newton refinement and the whole per-probe fit, at N = 1e3 … 1e6
//! samples, with the solver variants side by side.
//!
//! ```sh
//! cargo bench --bench solve                 # everything (about 3 minutes on 2 cores)
//! cargo bench --bench solve -- 'fit/'       # the whole fit only
//! ```
//!
//! Before timing, an accuracy table is printed once per variant: the largest parameter error
//! against the simulated truth at 0.1 nT noise, so the trade-off between time and accuracy is
//! visible next to the timings.

mod common;

use std::hint::black_box;
use std::time::Duration;

use common::{SIZES, label, paired, parameter_errors};
use criterion::{
    BenchmarkId, Criterion, SamplingMode, Throughput, criterion_group, criterion_main,
};
use fluxcal::solve::{FitOptions, GnSolver, Reference, Samples, fit, linear_fit, refine};

/// The variants of the whole fit, by name.
fn variants() -> [(&'static str, FitOptions); 3] {
    [
        (
            "linear_only",
            FitOptions {
                refine: false,
                ..FitOptions::default()
            },
        ),
        ("gn_normal_equations", FitOptions::default()),
        (
            "gn_qr",
            FitOptions {
                gn_solver: GnSolver::Qr,
                ..FitOptions::default()
            },
        ),
    ]
}

/// Short measurements for the large sizes, so `cargo bench` stays reasonable on 2 cores.
fn configure(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
) {
    group.throughput(Throughput::Elements(n as u64));
    if n >= 100_000 {
        group
            .sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(if n >= 1_000_000 { 4 } else { 2 }))
            .sampling_mode(SamplingMode::Flat);
    } else {
        group
            .sample_size(30)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2));
    }
}

fn print_accuracy_table() {
    println!("\naccuracy vs truth at 0.1 nT noise (max over axes; N samples, fixed seed)");
    println!(
        "{:<22} {:>5} {:>10} {:>11} {:>10} {:>5} {:>10}",
        "variant", "N", "|dk| ppm", "|dθ| µrad", "|db| nT", "iter", "σ nT"
    );
    for n in SIZES {
        let data = paired(n);
        let samples = samples_of(&data);
        for (name, options) in variants() {
            let f = fit(&samples, &options).expect("the generated data determine the model");
            let [dk, dt, db] = parameter_errors(&f.model);
            println!(
                "{name:<22} {:>5} {dk:>10.3} {dt:>11.3} {db:>10.4} {:>5} {:>10.4}",
                label(n),
                f.convergence.iterations,
                f.sigma_nt
            );
        }
    }
    println!();
}

fn samples_of(d: &common::Paired) -> Samples<'_> {
    Samples {
        vector_nt: &d.vector_nt,
        reference: Reference::PerSample(&d.reference_nt),
        cluster: None,
        temperature_c: None,
    }
}

fn bench_solver(c: &mut Criterion) {
    print_accuracy_table();
    let data: Vec<_> = SIZES.iter().map(|&n| (n, paired(n))).collect();

    // The linear step alone: the quadric regression by QR and the constraint.
    for (n, d) in &data {
        let mut group = c.benchmark_group("linear");
        configure(&mut group, *n);
        let s = samples_of(d);
        group.bench_with_input(BenchmarkId::from_parameter(label(*n)), &s, |b, s| {
            b.iter(|| linear_fit(black_box(s)).expect("well-spread attitudes"))
        });
        group.finish();
    }

    // Gauss-Newton from the linear start (`refine` also measures the gate and the covariance),
    // normal equations against QR.
    for (n, d) in &data {
        let mut group = c.benchmark_group("refine");
        configure(&mut group, *n);
        let s = samples_of(d);
        let start = linear_fit(&s).expect("well-spread attitudes").model;
        for (name, options) in &variants()[1..] {
            group.bench_with_input(BenchmarkId::new(*name, label(*n)), &s, |b, s| {
                b.iter(|| refine(black_box(s), &start, options).expect("converges"))
            });
        }
        group.finish();
    }

    // The whole per-probe fit: validation, gate, linear step, refinement, covariance.
    for (n, d) in &data {
        let mut group = c.benchmark_group("fit");
        configure(&mut group, *n);
        let s = samples_of(d);
        for (name, options) in &variants() {
            group.bench_with_input(BenchmarkId::new(*name, label(*n)), &s, |b, s| {
                b.iter(|| fit(black_box(s), options).expect("well-spread attitudes"))
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::criterion();
    targets = bench_solver
}
criterion_main!(benches);
