//! End-to-end alignment of simulated 4-probe gradiometer sessions (in memory, fixed seeds): the
//! mounting rotations of 0.3–1.2° are recovered within 2e-5 rad and within 4 of the pipeline's σ,
//! the probe differences drop from hundreds of nT to the noise, and the σ is honest (Monte Carlo,
//! `--ignored`, release: `cargo test --release -p fluxcal --test alignment -- --ignored --nocapture`).

use fluxcal::align::{Alignment, angle_between, rotation_angle, rotation_vector};
use fluxcal::model::linalg::{mat_mul, transpose};
use fluxcal::model::{Mat3, Vec3};
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration, calibrate_session};
use fluxcal::sim::{LabConfig, LabSimulation, LabTruth, simulate_lab};

fn simulate(config: &LabConfig) -> LabSimulation {
    simulate_lab(config).expect("a valid lab configuration")
}

/// The error `δ = rotation_vector(R̂ R_trueᵀ)` of every probe, common frame (the aligner's convention).
fn rotation_errors(alignment: &Alignment, truth: &LabTruth) -> Vec<Vec3> {
    truth
        .true_rotations(alignment.reference)
        .iter()
        .zip(&alignment.rotations)
        .map(|(want, got)| rotation_vector(&mat_mul(got, &transpose(want))))
        .collect()
}

fn calibrate(sim: &LabSimulation, options: &CalibrateOptions) -> SessionCalibration {
    calibrate_session(&sim.session, options).expect("the simulated session calibrates")
}

#[test]
fn rotations_are_recovered_within_their_sigma() {
    for seed in [2024, 7, 31] {
        let sim = simulate(&LabConfig::default_gradiometer().with_seed(seed));
        let result = calibrate(&sim, &CalibrateOptions::default());
        let a = result.alignment.as_ref().expect("four probes are aligned");
        let want = sim.truth.true_rotations(a.reference);
        for (i, want) in want.iter().enumerate() {
            if i == a.reference {
                continue;
            }
            let angle = rotation_angle(want).to_degrees();
            assert!(
                (0.2..=1.5).contains(&angle),
                "probe {i}: true relative angle {angle}°"
            );
            let err = angle_between(&a.rotations[i], want);
            let sigma = a.sigma_rad[i];
            println!(
                "seed {seed} probe {i}: angle {angle:.3}°, error {err:.2e} rad, σ {sigma:.2e} rad \
                 ({:.2} σ), aligner's noise-only σ {:.2e}",
                err / sigma,
                result
                    .alignment_uncertainty
                    .as_ref()
                    .unwrap()
                    .noise_only_sigma_rad[i]
            );
            assert!(err < 2e-5, "seed {seed} probe {i}: error {err:e} rad");
            assert!(
                err < 4.0 * sigma,
                "seed {seed} probe {i}: error {err:e} rad > 4 σ = {:e}",
                4.0 * sigma
            );
        }
    }
}

#[test]
fn differences_drop_from_hundreds_of_nt_to_the_noise() {
    for seed in [2024, 11] {
        let sim = simulate(&LabConfig::default_gradiometer().with_seed(seed));
        let options = CalibrateOptions {
            bootstrap_replicates: 0,
            ..CalibrateOptions::default()
        };
        let result = calibrate(&sim, &options);
        let a = result.alignment.as_ref().expect("four probes are aligned");
        for i in 0..a.len() {
            if i == a.reference {
                continue;
            }
            let (before, after) = (a.before[i].rms_nt, a.after[i].rms_nt);
            println!("seed {seed} probe {i}: |b_i − b_ref| rms {before:.1} nT → {after:.4} nT");
            assert!(before > 100.0, "seed {seed} probe {i}: before {before} nT");
            assert!(after < 1.0, "seed {seed} probe {i}: after {after} nT");
        }
    }
}

#[test]
fn bootstrap_is_deterministic_whatever_the_thread_count() {
    let sim = simulate(
        &LabConfig::default_gradiometer()
            .with_attitude_count(40)
            .with_samples_per_probe(12_000)
            .with_seed(5),
    );
    let options = CalibrateOptions {
        bootstrap_replicates: 40,
        ..CalibrateOptions::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool");
        pool.install(|| calibrate(&sim, &options))
    };
    let (one, three) = (run(1), run(3));
    let bits = |r: &SessionCalibration| -> Vec<u64> {
        let a = r.alignment.as_ref().unwrap();
        a.sigma_rad
            .iter()
            .chain(a.rotation_covariance.iter().flatten().flatten())
            .map(|x| x.to_bits())
            .collect()
    };
    assert_eq!(bits(&one), bits(&three));
    let u = one.alignment_uncertainty.as_ref().unwrap();
    assert_eq!(u.replicates, 40);
    assert_eq!(u.replicates_failed, 0);
    for (i, (&s, &noise)) in u.sigma_rad.iter().zip(&u.noise_only_sigma_rad).enumerate() {
        if i != one.alignment.as_ref().unwrap().reference {
            assert!(
                s > noise,
                "probe {i}: bootstrap σ {s:e} ≤ noise-only σ {noise:e}"
            );
        }
    }
}

/// Summary of one Monte Carlo: empirical RMS of `|δ|` over the mean σ², and the mean `δᵀ cov⁻¹ δ`.
#[derive(Default)]
struct Tally {
    sum_err2: f64,
    sum_sigma2: f64,
    sum_mahalanobis: f64,
    within_2sigma: usize,
    n: usize,
}

impl Tally {
    fn add(&mut self, d: &Vec3, sigma: f64, cov: &Mat3) {
        let e2 = d.iter().map(|x| x * x).sum::<f64>();
        self.sum_err2 += e2;
        self.sum_sigma2 += sigma * sigma;
        self.sum_mahalanobis += mahalanobis(d, cov);
        self.within_2sigma += usize::from(e2.sqrt() < 2.0 * sigma);
        self.n += 1;
    }

    fn ratio(&self) -> f64 {
        (self.sum_err2 / self.sum_sigma2).sqrt()
    }

    fn line(&self, name: &str) -> String {
        format!(
            "{name}: RMS|δ| / RMS σ = {:.3}, mean δᵀcov⁻¹δ = {:.2} (expect 3), |δ| < 2σ in {:.1} %",
            self.ratio(),
            self.sum_mahalanobis / self.n as f64,
            100.0 * self.within_2sigma as f64 / self.n as f64
        )
    }
}

fn mahalanobis(d: &Vec3, cov: &Mat3) -> f64 {
    let m = cov;
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    let inv = [
        [
            c00,
            m[0][2] * m[2][1] - m[0][1] * m[2][2],
            m[0][1] * m[1][2] - m[0][2] * m[1][1],
        ],
        [
            c01,
            m[0][0] * m[2][2] - m[0][2] * m[2][0],
            m[0][2] * m[1][0] - m[0][0] * m[1][2],
        ],
        [
            c02,
            m[0][1] * m[2][0] - m[0][0] * m[2][1],
            m[0][0] * m[1][1] - m[0][1] * m[1][0],
        ],
    ];
    let mut q = 0.0;
    for a in 0..3 {
        for b in 0..3 {
            q += d[a] * inv[a][b] * d[b];
        }
    }
    q / det
}

/// Monte Carlo over simulation seeds: the aligner's noise-only σ against the pipeline's bootstrap
/// σ. Release only (about a minute): see the crate docs at the top.
#[test]
#[ignore = "Monte Carlo, run in release with --ignored --nocapture"]
fn alignment_sigma_monte_carlo() {
    let trials: u64 = std::env::var("FLUXCAL_MC_TRIALS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100);
    let attitudes: usize = std::env::var("FLUXCAL_MC_ATTITUDES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let replicates: usize = std::env::var("FLUXCAL_MC_REPLICATES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(fluxcal::pipeline::DEFAULT_BOOTSTRAP_REPLICATES);
    let options = CalibrateOptions {
        bootstrap_replicates: replicates,
        ..CalibrateOptions::default()
    };
    let mut noise_only = Tally::default();
    let mut bootstrap = Tally::default();
    let base = if attitudes == 50 {
        LabConfig::default_gradiometer()
    } else {
        LabConfig::default_gradiometer()
            .with_attitude_count(attitudes)
            .with_samples_per_probe(19_900)
    };
    for trial in 0..trials {
        let sim = simulate(&base.clone().with_seed(10_000 + trial));
        let result = calibrate(&sim, &options);
        let a = result.alignment.as_ref().unwrap();
        let u = result.alignment_uncertainty.as_ref().unwrap();
        for (i, d) in rotation_errors(a, &sim.truth).iter().enumerate() {
            if i == a.reference {
                continue;
            }
            noise_only.add(d, u.noise_only_sigma_rad[i], &u.noise_only_covariance[i]);
            bootstrap.add(d, u.sigma_rad[i], &u.covariance[i]);
        }
    }
    println!(
        "{trials} sessions × 3 probes, {attitudes} attitudes, {replicates} replicates\n{}\n{}",
        noise_only.line("noise-only σ (aligner)"),
        bootstrap.line("bootstrap σ (pipeline)")
    );
    // Measured (300 sessions, 50 attitudes): noise-only 2.25, bootstrap 0.93.
    assert!(noise_only.ratio() > 1.5, "{}", noise_only.ratio());
    assert!(
        (0.8..=1.15).contains(&bootstrap.ratio()),
        "{}",
        bootstrap.ratio()
    );
}
