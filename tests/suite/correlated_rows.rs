//! σ honest on correlated rows, by Monte Carlo: a sensor turned continuously and read at 25 Hz
//! against a reference whose errors are shared by many rows — a 0.5 Hz magnetometer interpolated
//! to the rows, or a known field that wanders (an AR(1) process of 1 s). Over many seeds the
//! estimates' spread must match the σ the fit reports (ratio 0.8–1.25); without the blocks of
//! `fluxcal::correlated_rows` it is an order of magnitude larger. Short runs here; the long ones
//! are `#[ignore]`d (`cargo test --test correlated_rows -- --ignored --nocapture`).

use fluxcal::ErrorModel;
use fluxcal::correlated_rows::{row_correlation, with_honest_sigma};
use fluxcal::solve::{FitOptions, Reference, Samples, fit_checked};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const RATE_HZ: f64 = 25.0;
const FIELD_NT: f64 = 50_000.0;

/// How the reference the fit is given errs.
#[derive(Clone, Copy)]
enum ReferenceError {
    /// A magnetometer sampled every `every` rows with noise `sigma_nt`, interpolated linearly.
    Interpolated { every: usize, sigma_nt: f64 },
    /// The field wanders about the known value given as a constant: AR(1), time constant `tau_s`,
    /// standard deviation `sigma_nt`.
    Wandering { tau_s: f64, sigma_nt: f64 },
}

fn truth() -> ErrorModel {
    ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    }
}

/// One session: readings of a continuously turned sensor and the reference given to the fit.
fn session(rows: usize, error: ReferenceError, seed: u64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let vector_noise = Normal::new(0.0, 0.05).unwrap();
    let unit = Normal::new(0.0, 1.0).unwrap();
    let model = truth();
    let mut field = vec![FIELD_NT; rows];
    let mut given = vec![FIELD_NT; rows];
    match error {
        ReferenceError::Interpolated { every, sigma_nt } => {
            let knots: Vec<f64> = (0..=rows / every + 1)
                .map(|_| sigma_nt * unit.sample(&mut rng))
                .collect();
            for (i, g) in given.iter_mut().enumerate() {
                let (k, u) = (i / every, (i % every) as f64 / every as f64);
                *g += (1.0 - u) * knots[k] + u * knots[k + 1];
            }
        }
        ReferenceError::Wandering { tau_s, sigma_nt } => {
            let a = (-1.0 / (RATE_HZ * tau_s)).exp();
            let mut x = sigma_nt * unit.sample(&mut rng);
            for f in &mut field {
                x = a * x + sigma_nt * (1.0 - a * a).sqrt() * unit.sample(&mut rng);
                *f += x;
            }
        }
    }
    let vector = (0..rows)
        .map(|i| {
            let t = i as f64 / RATE_HZ;
            let a1 = (60.0f64).to_radians() * (2.0 * std::f64::consts::PI * t / 47.0).sin();
            let a2 = 2.0 * std::f64::consts::PI * t / 20.0;
            let f = field[i];
            let bt = [
                f * a1.cos() * a2.cos(),
                f * a1.cos() * a2.sin(),
                f * a1.sin(),
            ];
            let bm = model.measure(&bt);
            bm.map(|c| c + vector_noise.sample(&mut rng))
        })
        .collect();
    (vector, given)
}

/// Spread of the estimates over their mean reported σ, for `kx` and `bx`, over `seeds` sessions;
/// also the same ratio without the blocks (the σ of independent rows).
fn spread_over_sigma(rows: usize, error: ReferenceError, seeds: u64) -> ([f64; 2], [f64; 2]) {
    let options = FitOptions::default().check().unwrap();
    let mut estimates = [Vec::new(), Vec::new()];
    let mut sigmas = [Vec::new(), Vec::new()];
    let mut naive = [Vec::new(), Vec::new()];
    for seed in 0..seeds {
        let (vector, given) = session(rows, error, 1000 + seed);
        let reference = match error {
            ReferenceError::Interpolated { .. } => Reference::PerSample(&given),
            ReferenceError::Wandering { .. } => Reference::Constant(FIELD_NT),
        };
        let samples = Samples {
            vector_nt: &vector,
            reference,
            cluster: None,
            temperature_c: None,
        };
        let fit = fit_checked(&samples, &options)
            .unwrap_or_else(|e| panic!("seed {seed}: a well-spread session fits: {e}"));
        naive[0].push(fit.std_error.scale[0]);
        naive[1].push(fit.std_error.offset[0]);
        let (fit, correlation) = with_honest_sigma(fit, &samples, &options).unwrap();
        assert!(correlation.is_some(), "seed {seed}: correlation not seen");
        estimates[0].push(fit.model.scale[0]);
        estimates[1].push(fit.model.offset[0]);
        sigmas[0].push(fit.std_error.scale[0]);
        sigmas[1].push(fit.std_error.offset[0]);
    }
    let sd = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ratio = |i: usize, s: &[Vec<f64>; 2]| sd(&estimates[i]) / mean(&s[i]);
    (
        [ratio(0, &sigmas), ratio(1, &sigmas)],
        [ratio(0, &naive), ratio(1, &naive)],
    )
}

fn assert_honest(rows: usize, error: ReferenceError, seeds: u64) {
    let (honest, naive) = spread_over_sigma(rows, error, seeds);
    println!(
        "spread / σ: kx {:.3}, bx {:.3} (independent rows: {:.2}, {:.2})",
        honest[0], honest[1], naive[0], naive[1]
    );
    // With few seeds the spread itself scatters by ±1/√(2·seeds): the band is widened by it.
    let slack = 2.0 / (2.0 * seeds as f64).sqrt();
    for r in honest {
        assert!(
            (0.8 - slack..=1.25 + slack).contains(&r),
            "spread / σ {r:.3} over {seeds} seeds"
        );
    }
    assert!(
        naive.iter().all(|&r| r > 2.5),
        "the naive σ was not too small: {naive:?}"
    );
}

const INTERPOLATED: ReferenceError = ReferenceError::Interpolated {
    every: 50,
    sigma_nt: 1.0,
};
const WANDERING: ReferenceError = ReferenceError::Wandering {
    tau_s: 1.0,
    sigma_nt: 1.0,
};

#[test]
fn an_interpolated_reference_gets_an_honest_sigma() {
    assert_honest(6000, INTERPOLATED, 40);
}

#[test]
fn a_wandering_known_field_gets_an_honest_sigma() {
    assert_honest(6000, WANDERING, 40);
}

#[test]
#[ignore = "long Monte Carlo: 400 seeds each"]
fn long_monte_carlo_of_correlated_rows() {
    assert_honest(6000, INTERPOLATED, 400);
    assert_honest(6000, WANDERING, 400);
}

#[test]
fn a_field_that_drifts_over_the_whole_record_is_doubted() {
    let drift: Vec<f64> = (0..6000)
        .map(|i| 3.0 * (f64::from(i) / 6000.0 * 3.0).sin() + 1e-3 * f64::from((i * 7919) % 13))
        .collect();
    let c = row_correlation(&drift).expect("correlated");
    assert!(c.reaches_further && c.blocks == 10, "{c:?}");
}

/// A reference that barely varies (1 nT about 50 000 nT) leaves the linear step's weak direction
/// to noise; for this seed a spurious root beside the singular quadric once won by its misfit, a
/// model with scale factors of hundreds that Gauss-Newton did not leave. The linear step keeps the
/// sensor's root, and the fit recovers the truth.
#[test]
fn a_barely_varying_reference_does_not_lead_to_a_spurious_root() {
    let (vector, given) = session(6000, INTERPOLATED, 1156);
    let samples = Samples {
        vector_nt: &vector,
        reference: Reference::PerSample(&given),
        cluster: None,
        temperature_c: None,
    };
    let linear = fluxcal::solve::linear_fit(&samples).unwrap();
    let fit = fit_checked(&samples, &FitOptions::default().check().unwrap()).unwrap();
    for (model, tolerance) in [(&linear.model, 1e-4), (&fit.model, 1e-5)] {
        for (k, truth) in model.scale.iter().zip(truth().scale) {
            assert!((k - truth).abs() < tolerance, "{model:?}");
        }
    }
}
