//! The gate judges what the fit sees (offset-corrected directions and the readings' own spread),
//! not the raw readings: offsets of 0 and of 10× the field, each with full coverage (accepted,
//! errors within σ over fixed seeds) and with coplanar or one-direction attitudes (refused, with
//! the reason); and an airborne-like pattern judged honestly.
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_model::ErrorModel;
use fluxcal_solve::{
    Degeneracy, FitOptions, ModelKind, Reference, Samples, SensorProfile, SolveError, assess, fit,
};

const FIELD_NT: f64 = 50_000.0;

/// A MEMS-like sensor: gains off by up to 8 %, angles of tens of mrad, and offsets `factor` times
/// the field (`factor` 0: a zero-offset sensor with the same K and θ).
fn sensor(factor: f64) -> ErrorModel {
    let dir = normalize([0.6, -0.7, 0.4]);
    ErrorModel {
        scale: [1.08, 0.95, 1.03],
        theta: [0.04, -0.02, 0.03],
        offset: dir.map(|d| factor * FIELD_NT * d),
    }
}

fn mems_options() -> FitOptions {
    FitOptions {
        plausibility: Some(SensorProfile::Mems.plausibility()),
        ..FitOptions::default()
    }
}

fn readings(model: &ErrorModel, dirs: &[[f64; 3]], sigma: f64, seed: u64) -> Vec<[f64; 3]> {
    simulate(model, dirs, &|_| FIELD_NT, sigma, 0.0, &mut rng(seed)).vector_nt
}

fn samples(bm: &[[f64; 3]]) -> Samples<'_> {
    Samples {
        vector_nt: bm,
        reference: Reference::Constant(FIELD_NT),
        cluster: None,
        temperature_c: None,
    }
}

/// Fixed-seed Monte Carlo: every trial accepted; |error|/σ of all nine parameters below 4.5 and
/// their rms (the spread in units of the reported σ) within 0.8–1.2.
fn accepted_within_sigma(factor: f64) {
    let truth = sensor(factor);
    let p = truth.to_params();
    let dirs = random_directions(200, 17);
    let mut z_squared = [0.0; 9];
    let trials = 60;
    for t in 0..trials {
        let bm = readings(&truth, &dirs, 1.0, 100 + t);
        let f = fit(&samples(&bm), &mems_options())
            .unwrap_or_else(|e| panic!("offsets {factor}× field, trial {t}: refused: {e}"));
        let est = f.model.to_params();
        for j in 0..9 {
            let z = (est[j] - p[j]) / f.std_error.to_array()[j];
            assert!(
                z.abs() < 4.5,
                "offsets {factor}×, trial {t}, parameter {j}: {z} σ"
            );
            z_squared[j] += z * z;
        }
    }
    for j in 0..9 {
        let rms = (z_squared[j] / trials as f64).sqrt();
        println!("offsets {factor}× field, parameter {j}: rms of error/σ {rms:.3}");
        assert!((0.8..=1.2).contains(&rms), "parameter {j}: rms z {rms}");
    }
}

#[test]
fn full_coverage_is_accepted_and_within_sigma_without_offsets() {
    accepted_within_sigma(0.0);
}

#[test]
fn full_coverage_is_accepted_and_within_sigma_with_offsets_ten_times_the_field() {
    let bm = readings(&sensor(10.0), &random_directions(200, 17), 1.0, 1);
    let a = assess(&samples(&bm)).unwrap();
    println!(
        "10× field: corrected {:?}, spread {:?}, raw {:?}, κ {:.3e}",
        a.direction_eigenvalues,
        a.spread_eigenvalues,
        a.raw_direction_eigenvalues,
        a.condition_number
    );
    // The raw directions crowd around the offset (the old gate refused this), the corrected ones
    // cover the sphere.
    assert!(a.raw_direction_eigenvalues[1] < 1e-2, "{a:?}");
    assert!(a.direction_eigenvalues[0] > 0.2, "{a:?}");
    assert_eq!(a.verdict, None);
    accepted_within_sigma(10.0);
}

/// The refusal of `bm` by the full model, with its message.
fn refusal(bm: &[[f64; 3]]) -> (Degeneracy, String) {
    match fit(&samples(bm), &mems_options()) {
        Err(e @ SolveError::Unidentifiable { reason, .. }) => (reason, e.to_string()),
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(f) => panic!("accepted: {:?}", f.identifiability),
    }
}

#[test]
fn rotation_about_one_axis_is_refused_with_and_without_offsets() {
    for factor in [0.0, 10.0] {
        for (axis, beta) in [
            ([0.0, 0.0, 1.0], 1.0),
            ([0.3, -0.5, 0.8], std::f64::consts::FRAC_PI_2),
        ] {
            let dirs = cone_directions(72, axis, beta);
            let (reason, message) = refusal(&readings(&sensor(factor), &dirs, 1.0, 3));
            println!("{factor}×, cone {beta}: {message}");
            assert!(
                matches!(reason, Degeneracy::SingleCone | Degeneracy::IllConditioned),
                "{factor}×: {message}"
            );
            assert!(message.contains("add attitudes"), "{message}");
        }
    }
}

#[test]
fn one_direction_is_refused_with_and_without_offsets() {
    for factor in [0.0, 10.0] {
        let dirs: Vec<[f64; 3]> = random_directions(80, 4)
            .iter()
            .map(|d| normalize([0.02 * d[0], 0.02 * d[1], 1.0 + 0.02 * d[2]]))
            .collect();
        let (reason, message) = refusal(&readings(&sensor(factor), &dirs, 1.0, 4));
        println!("{factor}×: {message}");
        assert_eq!(reason, Degeneracy::OneDirection, "{message}");
        assert!(message.contains("offsets-only model"), "{message}");
    }
}

/// An airborne pattern: straight legs on `headings` (rad), each with rolls, pitches and yaws of up
/// to `amplitude` rad; the field inclined 65° below the horizon. Returns the field's directions in
/// the sensor frame.
fn airborne_directions(headings: &[f64], amplitude: f64, per_leg: usize) -> Vec<[f64; 3]> {
    let inc = 65f64.to_radians();
    let earth = [inc.cos(), 0.0, inc.sin()];
    let rot = |axis: usize, a: f64| -> [[f64; 3]; 3] {
        let (s, c) = a.sin_cos();
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut m = [[0.0; 3]; 3];
        m[axis][axis] = 1.0;
        m[i][i] = c;
        m[j][j] = c;
        m[i][j] = -s;
        m[j][i] = s;
        m
    };
    let transpose_mul = |a: &[[f64; 3]; 3], v: &[f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|k| a[k][i] * v[k]).sum())
    };
    let mut out = Vec::new();
    for &h in headings {
        for k in 0..per_leg {
            // Three incommensurate periods: rolls, pitches and yaws that do not move together.
            let t = k as f64;
            let roll = amplitude * (t * 0.37).sin();
            let pitch = 0.6 * amplitude * (t * 0.23).sin();
            let yaw = 0.5 * amplitude * (t * 0.13).sin();
            // Body-to-earth = Rz(heading + yaw) Ry(pitch) Rx(roll); the sensor sees Rᵀ·field.
            let v = transpose_mul(&rot(2, h + yaw), &earth);
            let v = transpose_mul(&rot(1, pitch), &v);
            let v = transpose_mul(&rot(0, roll), &v);
            out.push(v);
        }
    }
    out
}

#[test]
fn airborne_pattern_is_judged_honestly() {
    let headings: Vec<f64> = (0..4)
        .map(|k| k as f64 * std::f64::consts::FRAC_PI_2)
        .collect();
    let dirs = airborne_directions(&headings, 20f64.to_radians(), 150);
    let truth = sensor(0.0);
    let truth = ErrorModel {
        offset: [300.0, -150.0, 80.0],
        ..truth
    };
    let p = truth.to_params();
    let bm = readings(&truth, &dirs, 1.0, 5);
    let a = assess(&samples(&bm)).unwrap();
    println!(
        "airborne ±20°: corrected {:?}, spread {:?}, κ {:.3e}, whitened design σ9/σ1 {:.3e}, verdict {:?}",
        a.direction_eigenvalues,
        a.spread_eigenvalues,
        a.condition_number,
        a.direction_design_ratio,
        a.verdict
    );
    assert_eq!(a.verdict, None, "{a:?}");
    // Accepted: the σ say what the pattern determines. Over fixed seeds the errors stay within
    // them, and the spread in units of σ is about one.
    let mut z_squared = [0.0; 9];
    let trials = 40;
    let mut sigma = [0.0; 9];
    for t in 0..trials {
        let bm = readings(&truth, &dirs, 1.0, 200 + t);
        let f = fit(&samples(&bm), &FitOptions::default()).expect("airborne fit");
        let est = f.model.to_params();
        for j in 0..9 {
            let z = (est[j] - p[j]) / f.std_error.to_array()[j];
            assert!(z.abs() < 4.5, "trial {t}, parameter {j}: {z} σ");
            z_squared[j] += z * z;
            sigma[j] += f.std_error.to_array()[j] / trials as f64;
        }
    }
    for j in 0..9 {
        let rms = (z_squared[j] / trials as f64).sqrt();
        println!(
            "airborne parameter {j}: mean σ {:.3e}, rms error/σ {rms:.3}",
            sigma[j]
        );
        assert!((0.75..=1.25).contains(&rms), "parameter {j}: rms z {rms}");
    }
    // The reduced model fits the same data too.
    let options = FitOptions {
        model: ModelKind::OffsetsOnly,
        plausibility: None,
        ..FitOptions::default()
    };
    assert!(fit(&samples(&bm), &options).is_ok());
}

#[test]
fn airborne_pattern_on_one_heading_is_refused_and_offered_the_offsets_model() {
    let dirs = airborne_directions(&[0.3], 3f64.to_radians(), 400);
    let bm = readings(&sensor(0.0), &dirs, 1.0, 6);
    let (reason, message) = refusal(&bm);
    println!("one leg ±3°: {message}");
    assert_eq!(reason, Degeneracy::OneDirection, "{message}");
    assert!(message.contains("offsets-only model"), "{message}");
}
