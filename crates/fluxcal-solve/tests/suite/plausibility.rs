//! The plausibility check: data that do not follow the model are refused with the parameter, its
//! value, the range and advice, not answered with nonsense (docs/solver.md, "Plausibility").

use crate::common::{eq18_directions, rng, simulate, table1, uniform};
use fluxcal_solve::{
    FitOptions, ModelKind, Plausibility, Reference, Robust, Samples, SolveError, StopReason, fit,
};

fn unchecked() -> FitOptions {
    FitOptions {
        plausibility: None,
        ..FitOptions::default()
    }
}

/// `n` random vectors, uniform in ±1e5 nT per axis, against a constant 50 000 nT.
fn random_vectors(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| uniform(&mut r, -1e5, 1e5)))
        .collect()
}

/// The paper's §4 data: Table 1 sensor, Eq. (18) attitudes, 5000 nT, with optional noise.
fn paper(noise: Option<(f64, f64)>) -> (Vec<[f64; 3]>, Vec<f64>) {
    let (sv, sr) = noise.unwrap_or((0.0, 0.0));
    let s = simulate(
        &table1(),
        &eq18_directions(),
        &|_| 5000.0,
        sv,
        sr,
        &mut rng(7),
    );
    (s.vector_nt, s.reference_nt)
}

#[test]
fn random_vectors_against_a_constant_field_are_refused() {
    for n in [30, 200] {
        let v = random_vectors(n, 1);
        let samples = Samples {
            vector_nt: &v,
            reference: Reference::Constant(50_000.0),
            cluster: None,
            temperature_c: None,
        };
        let err = fit(&samples, &FitOptions::default()).unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(
                err,
                SolveError::Implausible { .. }
                    | SolveError::PoorFit { .. }
                    | SolveError::NotConverged { .. }
            ),
            "{n}: {msg}"
        );
        // Library words only: the command line maps the cause to its flags.
        assert!(!msg.contains("--"), "{msg}");
        // Without the check the old answer comes back (nonsense, but asked for).
        if let Ok(f) = fit(&samples, &unchecked()) {
            let k = f.model.scale;
            let sigma = f.sigma_nt;
            assert!(
                k.iter().any(|k| !(0.5..=2.0).contains(k)) || sigma > 500.0,
                "{n}: {k:?} σ {sigma}"
            );
        }
    }
}

#[test]
fn an_outlier_in_the_paper_data_is_refused_and_huber_recovers() {
    // Noise-free paper data with one reference row halved (2500 for 5000 nT).
    let (v, mut r) = paper(None);
    r[4] = 2500.0;
    let samples = Samples {
        vector_nt: &v,
        reference: Reference::PerSample(&r),
        cluster: None,
        temperature_c: None,
    };
    let err = fit(&samples, &FitOptions::default()).unwrap_err();
    let msg = err.to_string();
    match &err {
        SolveError::PoorFit {
            sigma_nt, limit_nt, ..
        } => {
            assert!(
                *sigma_nt > 400.0 && (*limit_nt - 50.0).abs() < 1e-9,
                "{msg}"
            );
        }
        other => panic!("{other}"),
    }
    assert!(
        msg.contains("heavy-tailed") && msg.contains("fit robustly"),
        "{msg}"
    );
    assert!(
        matches!(err, SolveError::PoorFit { sigma_nt, robust_scale_nt: Some(s), .. } if s < sigma_nt / 2.0),
        "{err:?}"
    );
    let old = fit(&samples, &unchecked()).unwrap();
    assert!(old.sigma_nt > 400.0, "{}", old.sigma_nt);

    // With realistic noise (0.5 nT per axis, 0.3 nT reference) Huber fits within plausibility.
    let (v, mut r) = paper(Some((0.5, 0.3)));
    r[4] = 2500.0;
    let samples = Samples {
        vector_nt: &v,
        reference: Reference::PerSample(&r),
        cluster: None,
        temperature_c: None,
    };
    assert!(fit(&samples, &FitOptions::default()).is_err());
    let huber = FitOptions {
        robust: Some(Robust::Huber { k: 1.345 }),
        ..FitOptions::default()
    };
    let f = fit(&samples, &huber).unwrap();
    let truth = table1().to_params();
    let got = f.model.to_params();
    for i in 0..9 {
        assert!(
            (got[i] - truth[i]).abs() < 5.0 * f.std_error.to_array()[i] + 1e-6,
            "parameter {i}: {} vs {} ± {}",
            got[i],
            truth[i],
            f.std_error.to_array()[i]
        );
    }
}

#[test]
fn a_wrong_field_or_unit_is_refused_with_the_common_factor() {
    let (v, _) = paper(None);
    // --field 50000 when the field is 5000 nT: K = 0.1.
    let samples = Samples {
        vector_nt: &v,
        reference: Reference::Constant(50_000.0),
        cluster: None,
        temperature_c: None,
    };
    let err = fit(&samples, &FitOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(&err, SolveError::Implausible { parameter, value, .. }
            if parameter == "kx" && (value - 0.1).abs() < 1e-3),
        "{msg}"
    );
    assert!(
        msg.contains("[0.5, 2]") && msg.contains("about 0.1") && msg.contains("wrong field"),
        "{msg}"
    );
    assert!((fit(&samples, &unchecked()).unwrap().model.scale[0] - 0.1).abs() < 1e-3);

    // Vectors in pT against a reference in nT: K = 1000.
    let pt: Vec<[f64; 3]> = v.iter().map(|b| b.map(|x| 1000.0 * x)).collect();
    let samples = Samples {
        vector_nt: &pt,
        reference: Reference::Constant(5000.0),
        cluster: None,
        temperature_c: None,
    };
    let err = fit(&samples, &FitOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(&err, SolveError::Implausible { parameter, value, common_scale: Some(g), .. }
            if parameter == "kx" && (value - 1000.0).abs() < 10.0 && (g - 1000.0).abs() < 10.0),
        "{err:?}"
    );
    assert!(msg.contains("kx = 100") && msg.contains("units"), "{msg}");
}

#[test]
fn a_fit_that_stops_at_max_iterations_is_refused() {
    // Random vectors wander: after two iterations the tolerance is not met.
    let v = random_vectors(200, 3);
    let samples = Samples {
        vector_nt: &v,
        reference: Reference::Constant(50_000.0),
        cluster: None,
        temperature_c: None,
    };
    let few = FitOptions {
        max_iterations: 2,
        ..FitOptions::default()
    };
    let old = fit(
        &samples,
        &FitOptions {
            plausibility: None,
            ..few
        },
    )
    .unwrap();
    assert_eq!(old.convergence.stop, StopReason::MaxIterations);
    let err = fit(&samples, &few).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, SolveError::NotConverged { iterations: 2, .. }),
        "{msg}"
    );
    assert!(msg.contains("allow more iterations"), "{msg}");
    // The convergence requirement alone can be switched off.
    let lax = FitOptions {
        plausibility: Some(Plausibility {
            require_convergence: false,
            ..Plausibility::default()
        }),
        ..few
    };
    assert!(!matches!(
        fit(&samples, &lax),
        Err(SolveError::NotConverged { .. })
    ));
}

#[test]
fn offsets_only_checks_offsets_and_residual_only() {
    let (v, r) = paper(None);
    let offsets = FitOptions {
        model: ModelKind::OffsetsOnly,
        ..FitOptions::default()
    };
    let samples = Samples {
        vector_nt: &v,
        reference: Reference::PerSample(&r),
        cluster: None,
        temperature_c: None,
    };
    // Table 1's K and θ (up to 0.026 rad) leave about 0.5 % of the field: accepted.
    let f = fit(&samples, &offsets).unwrap();
    assert!(f.sigma_nt < 50.0, "{}", f.sigma_nt);
    // An offset vector larger than the field is refused by name.
    let shifted: Vec<[f64; 3]> = v.iter().map(|b| [b[0] + 8000.0, b[1], b[2]]).collect();
    let samples = Samples {
        vector_nt: &shifted,
        reference: Reference::PerSample(&r),
        cluster: None,
        temperature_c: None,
    };
    let msg = fit(&samples, &offsets).unwrap_err().to_string();
    assert!(msg.contains("|b| = ") && msg.contains("nT"), "{msg}");
}

#[test]
fn the_thresholds_are_validated() {
    let (v, r) = paper(None);
    let samples = Samples {
        vector_nt: &v,
        reference: Reference::PerSample(&r),
        cluster: None,
        temperature_c: None,
    };
    let bad = FitOptions {
        plausibility: Some(Plausibility {
            scale_range: [2.0, 0.5],
            ..Plausibility::default()
        }),
        ..FitOptions::default()
    };
    assert!(matches!(
        fit(&samples, &bad),
        Err(SolveError::InvalidOption { .. })
    ));
    // Widened limits accept what the defaults refuse.
    let wide = FitOptions {
        plausibility: Some(Plausibility {
            scale_range: [0.01, 100.0],
            ..Plausibility::default()
        }),
        ..FitOptions::default()
    };
    let far = Samples {
        reference: Reference::Constant(50_000.0),
        ..samples
    };
    assert!(fit(&far, &wide).is_ok());
}
