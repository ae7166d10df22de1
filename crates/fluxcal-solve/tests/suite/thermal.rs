//! The temperature-dependent fit: exact recovery on noise-free sessions spanning 45 °C with the
//! attitudes repeated at four temperatures, honest σ on a noisy one, and the gate's refusals.

use crate::common::*;
use fluxcal_model::{ErrorModel, ModelKind, ThermalModel};
use fluxcal_solve::{Reference, Samples, SolveError, ThermalOptions, fit_thermal};
use rand_distr::{Distribution, Normal};

const FIELD_NT: f64 = 50_000.0;
const LEVELS_C: [f64; 4] = [-5.0, 10.0, 25.0, 40.0];

fn truth(gamma: bool) -> ThermalModel {
    ThermalModel {
        at_t0: ErrorModel {
            scale: [1.00566, 0.999516, 1.002954],
            theta: [0.026, -0.0014, 0.0035],
            offset: [130.242, 45.845, 20.39],
        },
        t0_c: 20.0,
        scale_per_c: [28e-6, -12e-6, 35e-6],
        offset_nt_per_c: [0.3, -0.05, 0.45],
        theta_rad_per_c: if gamma { [2e-6, -1e-6, 3e-6] } else { [0.0; 3] },
    }
}

/// Readings of `model` at `dirs` (unit vectors of the field) and temperatures `t_c`.
fn readings(model: &ThermalModel, dirs: &[[f64; 3]], t_c: &[f64]) -> Vec<[f64; 3]> {
    dirs.iter()
        .zip(t_c)
        .map(|(d, &t)| model.measure(&d.map(|v| v * FIELD_NT), t))
        .collect()
}

/// The same 30 attitudes at each of `levels`.
fn session(levels: &[f64]) -> (Vec<[f64; 3]>, Vec<f64>) {
    let attitudes = random_directions(30, 11);
    let mut dirs = Vec::new();
    let mut t = Vec::new();
    for &level in levels {
        dirs.extend(&attitudes);
        t.extend(std::iter::repeat_n(level, attitudes.len()));
    }
    (dirs, t)
}

fn options(kind: ModelKind) -> ThermalOptions {
    ThermalOptions {
        kind,
        t0_c: Some(20.0),
        ..ThermalOptions::default()
    }
}

fn samples<'a>(bm: &'a [[f64; 3]], t: &'a [f64]) -> Samples<'a> {
    Samples {
        vector_nt: bm,
        reference: Reference::Constant(FIELD_NT),
        cluster: None,
        temperature_c: Some(t),
    }
}

#[test]
fn noise_free_sessions_are_recovered_exactly() {
    for (kind, gamma) in [(ModelKind::Thermal, false), (ModelKind::ThermalFull, true)] {
        let want = truth(gamma);
        let (dirs, t) = session(&LEVELS_C);
        let bm = readings(&want, &dirs, &t);
        let f = fit_thermal(&samples(&bm, &t), &options(kind)).expect("thermal fit");
        let got = f.model.to_params(kind);
        let wanted = want.to_params(kind);
        // Absolute tolerances in each parameter's unit: 1, rad, nT, 1/°C, nT/°C, rad/°C.
        let tolerance = [1e-9, 1e-9, 1e-6, 1e-11, 1e-7, 1e-11];
        for (j, p) in kind.parameters().iter().enumerate() {
            let error = (got[j] - wanted[j]).abs();
            assert!(
                error < tolerance[j / 3],
                "{kind:?} {}: {} vs {}",
                p.name,
                got[j],
                wanted[j]
            );
        }
        println!(
            "{kind:?}: after rms {:.1e} nT (nine-parameter fit {:.2} nT), smallest share {:.3}, {} iterations",
            f.after.rms_nt,
            f.start.after.rms_nt,
            f.gate.min_share(),
            f.iterations
        );
        assert!(f.after.rms_nt < 1e-6, "{kind:?}: rms {}", f.after.rms_nt);
        assert_eq!(f.covariance.dim(), kind.count());
        assert_eq!(f.correlation.dim(), kind.count());
        assert_eq!(f.std_error.len(), kind.count());
        assert!(f.gate.min_share() > 0.05, "{kind:?}: {:?}", f.gate);
        // The nine-parameter fit of the same data leaves the temperature's effect.
        assert!(
            f.start.after.rms_nt > 1.0,
            "{kind:?}: {}",
            f.start.after.rms_nt
        );
    }
}

/// One noisy session: every parameter within 4.5 σ of the truth, and σ̂ the noise.
#[test]
fn a_noisy_session_is_fitted_within_its_sigma() {
    let kind = ModelKind::ThermalFull;
    let want = truth(true);
    let (dirs, t) = session(&LEVELS_C);
    let mut bm = readings(&want, &dirs, &t);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let mut r = rng(5);
    for v in bm.iter_mut().flatten() {
        *v += noise.sample(&mut r);
    }
    let f = fit_thermal(&samples(&bm, &t), &options(kind)).expect("thermal fit");
    let (got, wanted) = (f.model.to_params(kind), want.to_params(kind));
    for (j, p) in kind.parameters().iter().enumerate() {
        let z = (got[j] - wanted[j]) / f.std_error[j];
        assert!(z.abs() < 4.5, "{}: z {z}", p.name);
    }
    let worst = (0..kind.count())
        .map(|j| ((got[j] - wanted[j]) / f.std_error[j]).abs())
        .fold(0.0, f64::max);
    println!(
        "noisy: σ̂ {:.4} nT, largest |error|/σ {worst:.2}",
        f.sigma_nt
    );
    assert!((0.15..0.25).contains(&f.sigma_nt), "σ̂ {}", f.sigma_nt);
    for i in 0..kind.count() {
        assert!((f.correlation[i][i] - 1.0).abs() < 1e-12);
    }
}

fn refusal(bm: &[[f64; 3]], t: &[f64]) -> String {
    match fit_thermal(&samples(bm, t), &options(ModelKind::Thermal)) {
        Err(e @ SolveError::ThermalUndetermined { .. }) => e.to_string(),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn one_temperature_or_a_narrow_span_is_refused_with_the_fix() {
    let want = truth(false);
    let (dirs, t) = session(&[20.0; 4]);
    let msg = refusal(&readings(&want, &dirs, &t), &t);
    assert_eq!(
        msg,
        "the session is at one temperature (20.0 °C): the temperature terms need attitudes \
         repeated at temperatures ≥ 10 °C apart; fit with --model full"
    );
    let (dirs, t) = session(&[19.6, 19.8, 20.1, 20.3]);
    let msg = refusal(&readings(&want, &dirs, &t), &t);
    assert_eq!(
        msg,
        "the session covers 19.6–20.3 °C: the temperature terms need attitudes repeated at \
         temperatures ≥ 10 °C apart; fit with --model full"
    );
}

/// A temperature that is a function of the attitude (here linear in the field's direction) makes
/// β indistinguishable from the constant parameters, however wide the span.
#[test]
fn a_temperature_that_follows_the_attitude_is_refused() {
    let want = truth(false);
    let dirs = random_directions(120, 3);
    let e = normalize([0.3, -0.5, 0.8]);
    let t: Vec<f64> = dirs
        .iter()
        .map(|d| 20.0 + 25.0 * (d[0] * e[0] + d[1] * e[1] + d[2] * e[2]))
        .collect();
    let msg = refusal(&readings(&want, &dirs, &t), &t);
    println!("{msg}");
    assert!(
        msg.contains("the temperature follows the attitude"),
        "{msg}"
    );
    assert!(msg.ends_with("fit with --model full"), "{msg}");
}

#[test]
fn missing_or_impossible_temperatures_are_bad_input() {
    let want = truth(false);
    let (dirs, mut t) = session(&LEVELS_C);
    let bm = readings(&want, &dirs, &t);
    let none = Samples {
        temperature_c: None,
        ..samples(&bm, &t)
    };
    let e = fit_thermal(&none, &options(ModelKind::Thermal)).unwrap_err();
    assert!(e.to_string().contains("temperature (°C)"), "{e}");
    t[7] = 250.0;
    let e = fit_thermal(&samples(&bm, &t), &options(ModelKind::Thermal)).unwrap_err();
    assert!(
        matches!(e, SolveError::InvalidTemperature { index: 7, .. }),
        "{e}"
    );
    t[7] = f64::NAN;
    let e = fit_thermal(&samples(&bm, &t), &options(ModelKind::Thermal)).unwrap_err();
    assert!(
        matches!(e, SolveError::NonFiniteSample { index: 7, .. }),
        "{e}"
    );
    let short = &t[..10];
    let e = fit_thermal(&samples(&bm, short), &options(ModelKind::Thermal)).unwrap_err();
    assert!(matches!(e, SolveError::LengthMismatch { .. }), "{e}");
}

/// The temperature rising once while the attitudes are swept once: reported, not asserted —
/// the gate's share says whether it is fitted (docs/model.md).
#[test]
fn a_single_ramp_is_decided_by_the_measured_share() {
    let want = truth(false);
    let dirs = random_directions(120, 9);
    let t: Vec<f64> = (0..dirs.len())
        .map(|k| -5.0 + 45.0 * k as f64 / 119.0)
        .collect();
    let bm = readings(&want, &dirs, &t);
    match fit_thermal(&samples(&bm, &t), &options(ModelKind::Thermal)) {
        Ok(f) => {
            println!(
                "single ramp fitted: smallest share {:.3e}",
                f.gate.min_share()
            );
            let (got, wanted) = (
                f.model.to_params(ModelKind::Thermal),
                want.to_params(ModelKind::Thermal),
            );
            assert!(
                (got[9] - wanted[9]).abs() < 1e-9,
                "{} vs {}",
                got[9],
                wanted[9]
            );
        }
        Err(e) => println!("single ramp refused: {e}"),
    }
}
