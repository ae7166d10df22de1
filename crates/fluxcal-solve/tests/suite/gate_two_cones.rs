//! Two cones do not determine the nine parameters: directions on two circles of the sphere also
//! lie on the product of the circles' planes, a second quadric, so the ellipsoid through the
//! readings is not unique. The gate refuses them (`TwoCones`) before Gauss-Newton, with the
//! measured number; three tilts and the usual attitude sets pass by orders of magnitude.
//!
//! The margins: `cargo test -p fluxcal-solve --test suite gate_two_cones:: -- --nocapture`.
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_model::ErrorModel;
use fluxcal_solve::{
    Degeneracy, FitOptions, MIN_DIRECTION_DESIGN_RATIO, ModelKind, Reference, Samples, SolveError,
    assess, fit,
};

const FIELD_NT: f64 = 50_000.0;

/// Sensor-frame field directions of a turntable session: for each tilt (about the bar's y axis)
/// a full azimuth sweep of `steps` (about the lab vertical), `B_bar = Ry(tilt)ᵀ Rz(az)ᵀ F` with
/// F at `inclination_deg` (the lab's `bar_to_lab`). Each tilt puts the directions on one cone.
fn sweeps(tilts_deg: &[f64], steps: usize, inclination_deg: f64) -> Vec<[f64; 3]> {
    let (si, ci) = inclination_deg.to_radians().sin_cos();
    let field = [ci, 0.0, -si];
    let mut out = Vec::new();
    for &tilt in tilts_deg {
        let (st, ct) = tilt.to_radians().sin_cos();
        for k in 0..steps {
            let (sa, ca) = (2.0 * std::f64::consts::PI * k as f64 / steps as f64).sin_cos();
            // Rz(az)ᵀ F
            let v = [
                ca * field[0] + sa * field[1],
                -sa * field[0] + ca * field[1],
                field[2],
            ];
            // Ry(tilt)ᵀ v
            out.push([ct * v[0] - st * v[2], v[1], st * v[0] + ct * v[2]]);
        }
    }
    out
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

/// A MEMS-like sensor with offsets `factor` times the field.
fn mems(factor: f64) -> ErrorModel {
    let dir = normalize([0.6, -0.7, 0.4]);
    ErrorModel {
        scale: [1.08, 0.95, 1.03],
        theta: [0.04, -0.02, 0.03],
        offset: dir.map(|d| factor * FIELD_NT * d),
    }
}

#[test]
fn two_cones_are_refused_before_gauss_newton_with_the_cause() {
    let mut worst: f64 = 0.0;
    for tilts in [[0.0, 90.0], [0.0, 180.0], [30.0, 120.0], [-20.0, 45.0]] {
        for steps in [12, 24, 36] {
            for sigma in [0.0, 0.1] {
                for inclination in [60.0, 65.0] {
                    let dirs = sweeps(&tilts, steps, inclination);
                    let bm = readings(&table1(), &dirs, sigma, 7 + steps as u64);
                    let a = assess(&samples(&bm)).unwrap();
                    worst = worst.max(a.direction_design_ratio);
                    let e = fit(&samples(&bm), &FitOptions::default()).unwrap_err();
                    let message = e.to_string();
                    println!(
                        "tilts {tilts:?}, {steps} steps, {sigma} nT, I {inclination}°: ratio {:.2e}; {message}",
                        a.direction_design_ratio
                    );
                    assert!(
                        matches!(
                            e,
                            SolveError::Unidentifiable {
                                reason: Degeneracy::TwoCones,
                                model: ModelKind::Full,
                                ..
                            }
                        ),
                        "{e:?}"
                    );
                    assert_eq!(a.verdict, Some(Degeneracy::TwoCones));
                    assert!(message.contains("two cones") && message.contains("third tilt"));
                    assert!(message.chars().count() <= 120, "{message}");
                    assert!(!message.contains("iterations"), "{message}");
                }
            }
        }
    }
    println!(
        "two cones: largest ratio {worst:.2e}, limit {MIN_DIRECTION_DESIGN_RATIO:.0e} ({:.0}× below)",
        MIN_DIRECTION_DESIGN_RATIO / worst
    );
    assert!(worst < MIN_DIRECTION_DESIGN_RATIO / 50.0);
}

#[test]
fn two_cones_with_large_offsets_and_a_mems_sensor_are_refused() {
    for factor in [0.0, 3.0] {
        let bm = readings(&mems(factor), &sweeps(&[0.0, 90.0], 24, 60.0), 1.0, 5);
        let a = assess(&samples(&bm)).unwrap();
        println!(
            "mems two cones, offsets {factor}× field: ratio {:.2e}",
            a.direction_design_ratio
        );
        assert_eq!(a.verdict, Some(Degeneracy::TwoCones));
    }
}

/// The offsets-only model is determined on two cones: the three offsets' Jacobian `Σ u uᵀ` is
/// full rank whenever the directions span space, which two distinct circles do (a sphere of known
/// radius through two circles is unique). With a sensor that has only offsets it recovers them.
#[test]
fn the_offsets_only_model_is_determined_on_two_cones() {
    let truth = ErrorModel {
        offset: [130.242, 45.845, 20.39],
        ..ErrorModel::IDEAL
    };
    for tilts in [[0.0, 90.0], [0.0, 180.0], [30.0, 120.0]] {
        let bm = readings(&truth, &sweeps(&tilts, 24, 60.0), 0.1, 3);
        let options = FitOptions {
            model: ModelKind::OffsetsOnly,
            ..FitOptions::default()
        };
        let f = fit(&samples(&bm), &options).expect("offsets-only fit on two cones");
        let sigma = f.std_error.to_array();
        println!(
            "offsets-only, tilts {tilts:?}: κ {:.2}, b {:?} ± {:?}",
            f.identifiability.offsets_condition_number,
            f.model.offset,
            &sigma[6..]
        );
        for i in 0..3 {
            let err = f.model.offset[i] - truth.offset[i];
            assert!(
                err.abs() < 5.0 * sigma[6 + i] && sigma[6 + i] < 0.5,
                "{err}"
            );
        }
    }
}

#[test]
fn three_tilts_and_spread_attitudes_pass_by_orders_of_magnitude() {
    let lab_grid = sweeps(&[-144.0, -72.0, 0.0, 72.0, 144.0], 10, 60.0);
    let cases: Vec<(&str, ErrorModel, Vec<[f64; 3]>, f64)> = vec![
        ("lab grid (5 tilts × 10)", table1(), lab_grid, 0.1),
        ("paper Eq. 18 (32)", table1(), eq18_directions(), 0.1),
        (
            "three tilts 0/90/180 × 12",
            table1(),
            sweeps(&[0.0, 90.0, 180.0], 12, 60.0),
            0.1,
        ),
        (
            "three tilts 0/45/90 × 12",
            table1(),
            sweeps(&[0.0, 45.0, 90.0], 12, 65.0),
            0.1,
        ),
        (
            "three tilts 30/120/210 × 36",
            table1(),
            sweeps(&[30.0, 120.0, 210.0], 36, 65.0),
            0.1,
        ),
        (
            "random sphere (200)",
            table1(),
            random_directions(200, 17),
            1.0,
        ),
        (
            "random sphere (30)",
            table1(),
            random_directions(30, 3),
            0.1,
        ),
        (
            "MEMS tumble, offsets 10× field",
            mems(10.0),
            random_directions(200, 17),
            1.0,
        ),
    ];
    let mut least = f64::INFINITY;
    for (name, truth, dirs, sigma) in cases {
        let bm = readings(&truth, &dirs, sigma, 11);
        let a = assess(&samples(&bm)).unwrap();
        println!(
            "{name}: ratio {:.3e} ({:.0}× the limit), verdict {:?}",
            a.direction_design_ratio,
            a.direction_design_ratio / MIN_DIRECTION_DESIGN_RATIO,
            a.verdict
        );
        least = least.min(a.direction_design_ratio);
        assert_eq!(a.verdict, None, "{name}");
        if truth == table1() {
            let f = fit(&samples(&bm), &FitOptions::default()).expect(name);
            let (est, p) = (f.model.to_params(), truth.to_params());
            let sd = f.std_error.to_array();
            for j in 0..9 {
                assert!(
                    (est[j] - p[j]).abs() < 5.0 * sd[j],
                    "{name}: parameter {j} off by {:.2e}, σ {:.2e}",
                    est[j] - p[j],
                    sd[j]
                );
            }
        }
    }
    println!(
        "spread attitudes: least ratio {least:.3e}, {:.0}× the limit",
        least / MIN_DIRECTION_DESIGN_RATIO
    );
    assert!(least > 50.0 * MIN_DIRECTION_DESIGN_RATIO);
}
