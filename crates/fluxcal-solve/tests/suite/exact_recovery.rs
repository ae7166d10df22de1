//! Noise-free sessions: the linear step alone must recover the preset exactly.
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_model::ErrorModel;
use fluxcal_solve::{
    FitOptions, GnSolver, LinearFit, Reference, Samples, StopReason, fit, linear_fit,
};

/// Relative error of K and θ (θ relative to its own size) and absolute error of b (nT).
fn errors(got: &ErrorModel, want: &ErrorModel) -> ([f64; 6], [f64; 3]) {
    let (g, w) = (got.to_params(), want.to_params());
    (
        std::array::from_fn(|i| (g[i] - w[i]).abs() / w[i].abs()),
        std::array::from_fn(|i| (g[6 + i] - w[6 + i]).abs()),
    )
}

fn assert_exact(got: &ErrorModel, want: &ErrorModel, what: &str) {
    let (rel, abs) = errors(got, want);
    println!(
        "{what}: max relative error of K, θ {:.2e}; max offset error {:.2e} nT",
        rel.iter().fold(0.0f64, |a, &b| a.max(b)),
        abs.iter().fold(0.0f64, |a, &b| a.max(b))
    );
    assert!(
        rel.iter().all(|&e| e < 1e-9),
        "{what}: K, θ relative errors {rel:?}"
    );
    assert!(
        abs.iter().all(|&e| e < 1e-6),
        "{what}: offset errors {abs:?} nT"
    );
}

fn linear(
    dirs: &[[f64; 3]],
    b0: &dyn Fn(usize) -> f64,
    constant: Option<f64>,
) -> (LinearFit, Vec<[f64; 3]>, Vec<f64>) {
    let s = simulate(&table1(), dirs, b0, 0.0, 0.0, &mut rng(0));
    let reference = match constant {
        Some(c) => Reference::Constant(c),
        None => Reference::PerSample(&s.reference_nt),
    };
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference,
        cluster: None,
        temperature_c: None,
    };
    (
        linear_fit(&samples).expect("linear fit"),
        s.vector_nt.clone(),
        s.reference_nt.clone(),
    )
}

#[test]
fn linear_step_is_exact_for_a_constant_5000_nt_field() {
    let (lin, _, _) = linear(&eq18_directions(), &|_| 5000.0, Some(5000.0));
    // The design is exactly rank 9 with a constant reference.
    assert!(
        lin.singular_values[9] < 1e-12 * lin.singular_values[0],
        "{:?}",
        lin.singular_values
    );
    assert!(lin.weak_direction_used);
    assert_exact(&lin.model, &table1(), "constant 5000 nT, Eq. 18");
}

#[test]
fn linear_step_is_exact_for_a_drifting_reference() {
    let drift = |i: usize| 5000.0 + 30.0 * (0.7 * i as f64).sin() + 0.5 * i as f64;
    let (lin, _, _) = linear(&eq18_directions(), &drift, None);
    assert!(lin.singular_values[9] > 0.0);
    assert_exact(&lin.model, &table1(), "drifting 5000 ± 30 nT, Eq. 18");
}

#[test]
fn linear_step_is_exact_for_a_50000_nt_field_and_random_attitudes() {
    let (lin, _, _) = linear(&eq18_directions(), &|_| 50_000.0, Some(50_000.0));
    assert_exact(&lin.model, &table1(), "constant 50000 nT, Eq. 18");
    for seed in 0..5 {
        let (lin, _, _) = linear(&random_directions(25, seed), &|_| 50_000.0, Some(50_000.0));
        assert_exact(&lin.model, &table1(), "constant 50000 nT, random attitudes");
    }
}

/// The quadric's null direction with a constant reference scales K by 1/√(1+t): a minimum-norm
/// solution is off by parts in 1e3 (NOTES.md); the constraint pins t.
#[test]
fn the_constraint_fixes_what_a_minimum_norm_solution_gets_wrong() {
    let (lin, bm, _) = linear(&eq18_directions(), &|_| 5000.0, Some(5000.0));
    let q = lin.quadric;
    // Shift along the exact null direction c − B0² e10 (what a rank-deficient solver may return).
    let mut c = q.c;
    let t = 1e-3;
    for (k, ck) in c.iter_mut().enumerate() {
        let null = if k == 9 {
            q.c[9] - 5000.0f64.powi(2)
        } else {
            q.c[k]
        };
        *ck += t * null;
    }
    let shifted = fluxcal_model::Quadric { c };
    // Same data misfit...
    let misfit = |q: &fluxcal_model::Quadric| {
        bm.iter()
            .map(|b| (q.eval(b) - 5000.0f64.powi(2)).abs())
            .fold(0.0f64, f64::max)
    };
    assert!(
        misfit(&shifted) < 1e-6 * 5000.0f64.powi(2),
        "{}",
        misfit(&shifted)
    );
    // ...but K wrong by about t/2, and the constraint violated.
    let wrong = ErrorModel::from_quadric(&shifted).unwrap();
    let (rel, _) = errors(&wrong, &table1());
    assert!(rel[0] > 1e-4, "{rel:?}");
    assert!(shifted.constraint_residual().unwrap().abs() > 1.0);
    assert!(lin.quadric.constraint_residual().unwrap().abs() < 1e-6);
}

#[test]
fn full_fit_is_exact_and_stops_at_once_both_solvers() {
    let s = simulate(
        &table1(),
        &eq18_directions(),
        &|_| 5000.0,
        0.0,
        0.0,
        &mut rng(0),
    );
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::Constant(5000.0),
        cluster: None,
        temperature_c: None,
    };
    for gn_solver in [GnSolver::NormalEquations, GnSolver::Qr] {
        let f = fit(
            &samples,
            &FitOptions {
                gn_solver,
                ..FitOptions::default()
            },
        )
        .unwrap();
        assert_exact(&f.model, &table1(), "fit");
        assert_exact(&f.linear, &table1(), "fit (linear)");
        assert!(f.after.max_nt < 1e-9, "{:?}", f.after);
        assert!(f.before.max_nt > 100.0, "{:?}", f.before);
        assert!(f.convergence.final_cost_nt2 <= f.convergence.initial_cost_nt2);
        assert!(f.convergence.iterations <= 3, "{:?}", f.convergence);
        assert_ne!(f.convergence.stop, StopReason::MaxIterations);
    }
    let f = fit(
        &samples,
        &FitOptions {
            refine: false,
            ..FitOptions::default()
        },
    )
    .unwrap();
    assert_eq!(f.convergence.stop, StopReason::LinearOnly);
    assert_eq!(f.model, f.linear);
}

/// The paper's Figure 3 claim (405.1 nT) against what the preset gives (NOTES.md: about 215 nT).
#[test]
fn raw_worst_case_error_of_the_preset() {
    let s = simulate(
        &table1(),
        &eq18_directions(),
        &|_| 5000.0,
        0.0,
        0.0,
        &mut rng(0),
    );
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::Constant(5000.0),
        cluster: None,
        temperature_c: None,
    };
    let f = fit(&samples, &FitOptions::default()).unwrap();
    println!(
        "raw | |Bm| − B0 |: rms {:.1} nT, max {:.1} nT",
        f.before.rms_nt, f.before.max_nt
    );
    assert!(f.before.max_nt > 100.0 && f.before.max_nt < 300.0);
}
