//! The parallel passes use fixed chunks and combine them in chunk order: a fit must be the same,
//! bit for bit, with one thread or two, and from run to run.

use crate::common::*;
use fluxcal_solve::{
    FitOptions, GnSolver, ModelKind, Reference, Robust, Samples, assess, fit, linear_fit,
};

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

#[test]
fn one_and_two_threads_give_identical_fits() {
    // Several parallel chunks (4096 samples) and QR blocks, with a partial last chunk.
    let n = 2 * 8192 + 1234;
    let mut r = rng(7);
    let s = simulate(
        &table1(),
        &random_directions(n, 11),
        &|i| 50_000.0 + 20.0 * (i as f64 * 1e-3).sin(),
        0.5,
        0.3,
        &mut r,
    );
    let cluster: Vec<u32> = (0..n as u32).map(|i| i / 4).collect();
    let plain = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::PerSample(&s.reference_nt),
        cluster: None,
        temperature_c: None,
    };
    let clustered = Samples {
        cluster: Some(&cluster),
        ..plain
    };
    let constant = Samples {
        reference: Reference::Constant(50_000.0),
        ..plain
    };
    let variants = [
        (plain, FitOptions::default()),
        (constant, FitOptions::default()),
        (clustered, FitOptions::default()),
        (
            plain,
            FitOptions {
                gn_solver: GnSolver::Qr,
                ..FitOptions::default()
            },
        ),
        (
            plain,
            FitOptions {
                robust: Some(Robust::Huber { k: 1.345 }),
                ..FitOptions::default()
            },
        ),
        (
            plain,
            FitOptions {
                model: ModelKind::OffsetsOnly,
                ..FitOptions::default()
            },
        ),
    ];
    for (samples, options) in variants {
        // `{:?}` prints every f64 in its shortest round-trip form: equal strings, equal bits.
        let run = || {
            format!(
                "{:?}\n{:?}\n{:?}",
                fit(&samples, &options),
                linear_fit(&samples),
                assess(&samples)
            )
        };
        let one = in_pool(1, run);
        let two = in_pool(2, run);
        let again = in_pool(2, run);
        assert!(one.contains("Ok("), "{one}");
        assert_eq!(one, two, "{options:?}: 1 vs 2 threads");
        assert_eq!(two, again, "{options:?}: run to run");
    }
}
