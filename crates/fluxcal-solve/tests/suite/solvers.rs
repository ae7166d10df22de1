//! The solver registry: every method by name, exact recovery of Table 1 where a method is exact,
//! the published method's bias, and refusals that carry their reason.

use crate::common::*;
use fluxcal_model::ErrorModel;
use fluxcal_solve::solver::{DEFAULT_SOLVER, Estimate, Problem, Refusal, Registry, Solver};
use fluxcal_solve::{Reference, Samples};

const NAMES: [&str; 7] = [
    "gauss-newton",
    "gauss-newton-qr",
    "levenberg-marquardt",
    "huber",
    "quadric",
    "ellipsoid",
    "paper",
];

/// The largest relative error of K, the largest absolute error of θ (rad) and of b (nT).
fn worst(got: &ErrorModel, want: &ErrorModel) -> (f64, f64, f64) {
    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0f64, f64::max);
    (
        max(&mut (0..3).map(|i| (got.scale[i] / want.scale[i] - 1.0).abs())),
        max(&mut (0..3).map(|i| (got.theta[i] - want.theta[i]).abs())),
        max(&mut (0..3).map(|i| (got.offset[i] - want.offset[i]).abs())),
    )
}

fn table1_session() -> Session {
    simulate(
        &table1(),
        &eq18_directions(),
        &|_| 5000.0,
        0.0,
        0.0,
        &mut rng(1),
    )
}

fn solve(name: &str, session: &Session) -> Result<Estimate, Refusal> {
    let registry = Registry::builtin();
    let samples = Samples {
        vector_nt: &session.vector_nt,
        reference: Reference::PerSample(&session.reference_nt),
        cluster: None,
        temperature_c: None,
    };
    registry.require(name)?.solve(&Problem::new(samples))
}

#[test]
fn the_registry_lists_every_builtin_name_once() {
    let registry = Registry::builtin();
    assert_eq!(registry.names(), NAMES);
    assert_eq!(registry.names()[0], DEFAULT_SOLVER);
    let err = registry.require("simplex").err().unwrap();
    assert!(err.reason.contains("no solver named simplex"), "{err}");
    for name in NAMES {
        assert!(err.reason.contains(name), "{err} should list {name}");
    }
}

#[test]
fn a_user_solver_registers_beside_the_builtins_but_not_twice() {
    struct Ideal;
    impl Solver for Ideal {
        fn name(&self) -> &str {
            "ideal"
        }
        fn summary(&self) -> &str {
            "assumes a perfect sensor"
        }
        fn solve(&self, _: &Problem) -> Result<Estimate, Refusal> {
            Ok(Estimate::closed_form(ErrorModel::IDEAL))
        }
    }
    let mut registry = Registry::builtin();
    registry.register(Box::new(Ideal)).unwrap();
    assert_eq!(registry.names().len(), NAMES.len() + 1);
    assert!(registry.get("ideal").is_some());
    let again = registry.register(Box::new(Ideal)).unwrap_err();
    assert!(again.reason.contains("already registered"), "{again}");
}

#[test]
fn every_method_but_the_papers_recovers_table1_exactly() {
    let session = table1_session();
    for name in NAMES.iter().filter(|&&n| n != "paper") {
        let estimate = solve(name, &session).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (k, theta, b) = worst(&estimate.model, &table1());
        println!("{name}: |ΔK/K| {k:.1e}, |Δθ| {theta:.1e} rad, |Δb| {b:.1e} nT");
        assert!(
            k < 1e-9 && theta < 1e-9 && b < 1e-6,
            "{name}: {k} {theta} {b}"
        );
        assert!(estimate.converged(), "{name}: {:?}", estimate.stop);
    }
}

#[test]
fn the_papers_method_is_biased_on_table1() {
    let estimate = solve("paper", &table1_session());
    match estimate {
        // The minimum-norm solution of the regression on B0: K off by far more than any noise.
        Ok(e) => {
            let (k, _, b) = worst(&e.model, &table1());
            println!("paper: |ΔK/K| {k:.3e}, |Δb| {b:.3e} nT");
            assert!(k > 1e-3, "paper's K error {k} should be visible");
            assert!(e.std_error.is_none());
        }
        Err(r) => panic!("paper refused noise-free Table 1: {r}"),
    }
}

#[test]
fn the_papers_method_refuses_a_noisy_constant_field_with_the_reason() {
    let session = simulate(
        &table1(),
        &eq18_directions(),
        &|_| 5000.0,
        0.5,
        0.0,
        &mut rng(2),
    );
    // The constant term alone fits a constant reference: no ellipsoid, or a wildly wrong one.
    match solve("paper", &session) {
        Err(r) => assert!(r.reason.contains("not an ellipsoid"), "{r}"),
        Ok(e) => assert!(worst(&e.model, &table1()).0 > 1e-2, "{:?}", e.model),
    }
}

#[test]
fn the_paper_is_right_when_the_reference_is_its_square() {
    // Eq. (16) regressed on B0 is the correct regression when the column holds |Bt|²: a check
    // that the published algebra (Eq. 15 read backwards) is implemented as printed.
    let mut session = simulate(
        &table1(),
        &random_directions(60, 3),
        &|i| 40_000.0 + 300.0 * i as f64,
        0.0,
        0.0,
        &mut rng(3),
    );
    session.reference_nt.iter_mut().for_each(|f| *f *= *f);
    let e = solve("paper", &session).unwrap();
    let (k, theta, b) = worst(&e.model, &table1());
    assert!(k < 1e-7 && theta < 1e-7 && b < 1e-3, "{k} {theta} {b}");
}

#[test]
fn refusals_carry_the_reason() {
    let cone = simulate(
        &table1(),
        &cone_directions(40, [0.0, 0.0, 1.0], 0.7),
        &|_| 50_000.0,
        0.1,
        0.0,
        &mut rng(4),
    );
    for name in ["gauss-newton", "gauss-newton-qr", "huber", "quadric"] {
        let r = solve(name, &cone)
            .err()
            .unwrap_or_else(|| panic!("{name} fitted a cone"));
        assert!(r.reason.contains("cone"), "{name}: {r}");
    }
    let few = simulate(
        &table1(),
        &eq18_directions()[..6],
        &|_| 5000.0,
        0.0,
        0.0,
        &mut rng(5),
    );
    for name in NAMES {
        let r = solve(name, &few)
            .err()
            .unwrap_or_else(|| panic!("{name} fitted 6 samples"));
        assert!(r.reason.contains("sample"), "{name}: {r}");
    }
}

#[test]
fn weights_are_checked_and_refused_by_methods_without_them() {
    let session = table1_session();
    let samples = Samples {
        vector_nt: &session.vector_nt,
        reference: Reference::Constant(5000.0),
        cluster: None,
        temperature_c: None,
    };
    let registry = Registry::builtin();
    let short = [1.0; 3];
    let problem = Problem {
        weights: Some(&short),
        ..Problem::new(samples)
    };
    let r = registry
        .require("ellipsoid")
        .unwrap()
        .solve(&problem)
        .unwrap_err();
    assert!(r.reason.contains("3 weights for 32 samples"), "{r}");
    let uneven: Vec<f64> = (0..32).map(|i| 1.0 + i as f64).collect();
    let problem = Problem {
        weights: Some(&uneven),
        ..Problem::new(samples)
    };
    let r = registry
        .require("gauss-newton")
        .unwrap()
        .solve(&problem)
        .unwrap_err();
    assert!(r.reason.contains("takes no per-sample weights"), "{r}");
    // Exact data stay exact under any weights.
    let e = registry
        .require("ellipsoid")
        .unwrap()
        .solve(&problem)
        .unwrap();
    let (k, theta, b) = worst(&e.model, &table1());
    assert!(k < 1e-9 && theta < 1e-9 && b < 1e-6, "{k} {theta} {b}");
}

#[test]
fn evaluate_at_reports_a_given_model_without_moving_it() {
    let session = table1_session();
    let samples = Samples {
        vector_nt: &session.vector_nt,
        reference: Reference::PerSample(&session.reference_nt),
        cluster: None,
        temperature_c: None,
    };
    let options = fluxcal_solve::FitOptions::default().check().unwrap();
    let fit = fluxcal_solve::evaluate_at(&samples, &table1(), &options).unwrap();
    assert_eq!(fit.model, table1());
    assert_eq!(fit.convergence.iterations, 0);
    assert!(fit.after.rms_nt < 1e-9, "{:?}", fit.after);
    // Gains 10 % off leave ≈ 450 nT of residual, above 1 % of the 5000 nT field: refused.
    let mut wrong = table1();
    wrong.scale = wrong.scale.map(|k| k * 1.1);
    let err = fluxcal_solve::evaluate_at(&samples, &wrong, &options).unwrap_err();
    assert!(
        err.to_string().contains("does not describe the data"),
        "{err}"
    );
}
