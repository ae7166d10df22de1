//! The identifiability gate refuses attitudes that do not determine the model.
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_model::ErrorModel;
use fluxcal_solve::{
    Degeneracy, FitOptions, ModelKind, Reference, Samples, SolveError, assess, fit,
};

fn session(dirs: &[[f64; 3]], model: &ErrorModel, sigma: f64, seed: u64) -> Vec<[f64; 3]> {
    simulate(model, dirs, &|_| 50_000.0, sigma, 0.0, &mut rng(seed)).vector_nt
}

fn refusal(bm: &[[f64; 3]]) -> (Degeneracy, String) {
    let samples = Samples {
        vector_nt: bm,
        reference: Reference::Constant(50_000.0),
        cluster: None,
        temperature_c: None,
    };
    match fit(&samples, &FitOptions::default()) {
        Err(e @ SolveError::Unidentifiable { reason, .. }) => (reason, e.to_string()),
        Err(e) => panic!("unexpected error {e}"),
        Ok(f) => panic!("accepted: {:?}", f.identifiability),
    }
}

#[test]
fn good_attitudes_pass() {
    for dirs in [eq18_directions(), random_directions(30, 3)] {
        let bm = session(&dirs, &table1(), 0.1, 1);
        let samples = Samples {
            vector_nt: &bm,
            reference: Reference::Constant(50_000.0),
            cluster: None,
            temperature_c: None,
        };
        let a = assess(&samples).unwrap();
        println!(
            "good: {:?}, κ {:.2}",
            a.direction_eigenvalues, a.condition_number
        );
        assert_eq!(a.verdict, None);
        assert!(fit(&samples, &FitOptions::default()).is_ok());
    }
}

#[test]
fn nine_samples_are_too_few() {
    let bm = session(&random_directions(9, 1), &table1(), 0.1, 1);
    let samples = Samples {
        vector_nt: &bm,
        reference: Reference::Constant(50_000.0),
        cluster: None,
        temperature_c: None,
    };
    let e = fit(&samples, &FitOptions::default()).unwrap_err();
    assert!(
        matches!(e, SolveError::TooFewSamples { n: 9, needed: 10 }),
        "{e}"
    );
    assert_eq!(
        assess(&samples).unwrap().verdict,
        Some(Degeneracy::TooFewSamples)
    );
}

#[test]
fn rotation_about_one_axis_is_refused() {
    for (axis, beta) in [
        ([0.0, 0.0, 1.0], 1.0),
        ([0.3, -0.5, 0.8], 0.6),
        ([1.0, 0.2, 0.1], 1.2),
    ] {
        let bm = session(&cone_directions(36, axis, beta), &table1(), 0.1, 2);
        let (reason, message) = refusal(&bm);
        println!("{message}");
        assert_eq!(reason, Degeneracy::SingleCone);
        assert!(message.contains("tilt the turntable axis"), "{message}");
    }
}

#[test]
fn coplanar_directions_are_refused() {
    let bm = session(
        &cone_directions(40, [0.2, 0.1, 1.0], std::f64::consts::FRAC_PI_2),
        &table1(),
        0.1,
        3,
    );
    assert_eq!(refusal(&bm).0, Degeneracy::SingleCone);
}

#[test]
fn one_direction_is_refused() {
    let dirs: Vec<[f64; 3]> = random_directions(40, 4)
        .iter()
        .map(|d| normalize([1.0 + 0.01 * d[0], 0.01 * d[1], 0.01 * d[2]]))
        .collect();
    let bm = session(&dirs, &table1(), 0.1, 4);
    let (reason, message) = refusal(&bm);
    println!("{message}");
    assert_eq!(reason, Degeneracy::OneDirection);
    assert!(message.contains("offsets-only model"), "{message}");
}

/// Directions of nearly single-axis survey data: an arc of ±0.42 rad (heading changes) with a
/// 0.02 rad spread across it, eigenvalues about 4e-4, 7e-4, 0.06.
fn survey_directions(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = rng(seed);
    let mean = normalize([0.3, 0.2, 0.93]);
    let e1 = normalize(cross(mean, [1.0, 0.0, 0.0]));
    let e2 = cross(mean, e1);
    (0..n)
        .map(|_| {
            let phi = uniform(&mut r, -0.42, 0.42);
            let psi = 0.02
                * (uniform(&mut r, -1.0, 1.0)
                    + uniform(&mut r, -1.0, 1.0)
                    + uniform(&mut r, -1.0, 1.0));
            let d: [f64; 3] =
                std::array::from_fn(|i| phi.cos() * mean[i] + phi.sin() * e1[i] + psi * e2[i]);
            normalize(d)
        })
        .collect()
}

#[test]
fn nearly_single_axis_survey_data_are_refused_and_fit_by_the_offsets_model() {
    let truth = ErrorModel {
        offset: [130.242, 45.845, 20.39],
        ..ErrorModel::IDEAL
    };
    let bm = session(&survey_directions(2000, 9), &truth, 0.1, 9);
    let samples = Samples {
        vector_nt: &bm,
        reference: Reference::Constant(50_000.0),
        cluster: None,
        temperature_c: None,
    };
    let a = assess(&samples).unwrap();
    println!(
        "survey: eigenvalues {:?}, κ {:.3e}, offsets κ {:.2}",
        a.direction_eigenvalues, a.condition_number, a.offsets_condition_number
    );
    let [l1, l2, l3] = a.raw_direction_eigenvalues;
    assert!(
        l1 > 2e-4 && l1 < 8e-4 && l2 > 4e-4 && l2 < 1.6e-3 && l3 > 0.03 && l3 < 0.09,
        "{:?}",
        a.raw_direction_eigenvalues
    );
    let (reason, message) = refusal(&bm);
    println!("{message}");
    assert_eq!(reason, Degeneracy::OneDirection);
    assert!(message.contains("offsets-only"), "{message}");

    let options = FitOptions {
        model: ModelKind::OffsetsOnly,
        ..FitOptions::default()
    };
    let f = fit(&samples, &options).expect("offsets-only fit");
    println!(
        "offsets: {:?} ± {:?}, after {:?}, {:?}",
        f.model.offset,
        &f.std_error.to_array()[6..],
        f.after,
        f.convergence
    );
    assert_eq!(f.model_kind, ModelKind::OffsetsOnly);
    assert_eq!(f.model.scale, [1.0; 3]);
    assert!(f.std_error.to_array()[..6].iter().all(|&s| s == 0.0));
    for i in 0..3 {
        let z = (f.model.offset[i] - truth.offset[i]).abs() / f.std_error.to_array()[6 + i];
        assert!(z < 4.0, "b{i}: {z} σ");
    }
    assert!(f.after.rms_nt < 0.2, "{:?}", f.after);
}
