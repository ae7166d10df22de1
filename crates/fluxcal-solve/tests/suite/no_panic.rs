//! No input makes a public function panic: errors come back as values.
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_solve::{
    FitOptions, GnSolver, ModelKind, Reference, Robust, Samples, assess, field_error, fit,
    linear_fit, refine,
};
use proptest::prelude::*;

fn special() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-f64::INFINITY),
        Just(0.0),
        Just(1e300),
        Just(-1e300),
        Just(5e-324),
        Just(1e12),
        -6e4..6e4f64,
    ]
}

fn run_all(v: &[[f64; 3]], reference: Reference, cluster: Option<&[u32]>) {
    let samples = Samples {
        vector_nt: v,
        reference,
        cluster,
        temperature_c: None,
    };
    for options in [
        FitOptions::default(),
        FitOptions {
            model: ModelKind::OffsetsOnly,
            ..FitOptions::default()
        },
        FitOptions {
            robust: Some(Robust::Huber { k: 1.345 }),
            gn_solver: GnSolver::Qr,
            ..FitOptions::default()
        },
        FitOptions {
            tolerance: f64::NAN,
            ..FitOptions::default()
        },
        FitOptions {
            robust: Some(Robust::Huber { k: -1.0 }),
            ..FitOptions::default()
        },
    ] {
        let _ = fit(&samples, &options);
        let _ = refine(&samples, &table1(), &options);
    }
    let _ = linear_fit(&samples);
    let _ = assess(&samples);
    let _ = field_error(&table1(), &samples);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_small_inputs(v in proptest::collection::vec(proptest::array::uniform3(special()), 0..14),
                              r in proptest::collection::vec(special(), 0..14),
                              c in special(),
                              cl in proptest::collection::vec(0u32..3, 0..14)) {
        run_all(&v, Reference::PerSample(&r), Some(&cl));
        run_all(&v, Reference::Constant(c), None);
    }

    #[test]
    fn perturbed_real_sessions(seed in 0u64..1000, scale in prop_oneof![Just(1e-9), Just(1.0), Just(1e6)],
                               spoil in 0usize..40, value in special()) {
        let mut s = simulate(&table1(), &random_directions(30, seed), &|_| 50_000.0 * scale, 0.0, 0.0, &mut rng(seed));
        if spoil < 30 {
            s.vector_nt[spoil][spoil % 3] = value;
        }
        run_all(&s.vector_nt, Reference::PerSample(&s.reference_nt), None);
        run_all(&s.vector_nt, Reference::Constant(50_000.0 * scale), None);
    }
}

#[test]
fn degenerate_sessions_return_errors() {
    let zeros = vec![[0.0; 3]; 20];
    run_all(&zeros, Reference::Constant(1.0), None);
    let same = vec![[1.0, 2.0, 3.0]; 20];
    run_all(&same, Reference::Constant(3.7), None);
    let s = simulate(
        &table1(),
        &eq18_directions(),
        &|_| 5000.0,
        0.0,
        0.0,
        &mut rng(0),
    );
    run_all(&s.vector_nt, Reference::Constant(5000.0), Some(&[0u32; 32]));
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::Constant(5000.0),
        cluster: Some(&[0u32; 32]),
        temperature_c: None,
    };
    assert!(
        fit(&samples, &FitOptions::default()).is_err(),
        "one cluster cannot give a sandwich"
    );
    assert!(
        field_error(
            &table1(),
            &Samples {
                vector_nt: &[],
                reference: Reference::Constant(1.0),
                cluster: None,
                temperature_c: None,
            }
        )
        .rms_nt
        .is_nan()
    );
}

#[test]
fn results_are_reproducible_bit_for_bit() {
    let s = simulate(
        &table1(),
        &random_directions(200, 1),
        &|_| 50_000.0,
        0.3,
        0.1,
        &mut rng(2),
    );
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::PerSample(&s.reference_nt),
        cluster: None,
        temperature_c: None,
    };
    for options in [
        FitOptions::default(),
        FitOptions {
            gn_solver: GnSolver::Qr,
            robust: Some(Robust::Huber { k: 1.345 }),
            ..FitOptions::default()
        },
    ] {
        let a = fit(&samples, &options).unwrap();
        let b = fit(&samples, &options).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
    // The two step solvers agree to well within the uncertainty.
    let ne = fit(&samples, &FitOptions::default()).unwrap();
    let qr = fit(
        &samples,
        &FitOptions {
            gn_solver: GnSolver::Qr,
            ..FitOptions::default()
        },
    )
    .unwrap();
    for j in 0..9 {
        let d = (ne.model.to_params()[j] - qr.model.to_params()[j]).abs();
        assert!(d < 1e-6 * ne.std_error.to_array()[j], "{j}: {d}");
    }
}
