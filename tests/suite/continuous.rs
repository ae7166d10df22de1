//! Sessions with no dwell (configs/lab-continuous.ron: a gradiometer tumbled continuously, and
//! the airborne compensation pattern), calibrated by the default pipeline: `auto` picks every
//! sample, the probes are aligned on their synchronous samples, and the σ of the nine parameters
//! and of the rotations are honest (fixed-seed Monte Carlo; the long run is `--ignored`:
//! `cargo test --release -p fluxcal --test suite continuous:: -- --ignored --nocapture`; 80 sessions of
//! 300 s, 100 replicates each).

use fluxcal::align::rotation_vector;
use fluxcal::model::linalg::{mat_mul, transpose};
use fluxcal::model::{PARAMETER_NAMES, Vec3};
use fluxcal::pipeline::{
    AlignmentSigmaMethod, CalibrateOptions, PipelineError, SessionCalibration, calibrate_session,
};
use fluxcal::prep::{AUTO_MIN_PLATEAUS, SampleMode};
use fluxcal::sim::{LabConfig, LabSimulation, LabTruth, simulate_lab};

fn simulate(config: &LabConfig) -> LabSimulation {
    simulate_lab(config).expect("a valid lab configuration")
}

/// `δ = rotation_vector(R̂ R_trueᵀ)` per probe, common frame.
fn rotation_errors(result: &SessionCalibration, truth: &LabTruth) -> Vec<Vec3> {
    let a = result.alignment.as_ref().expect("aligned");
    truth
        .true_rotations(a.reference)
        .iter()
        .zip(&a.rotations)
        .map(|(want, got)| rotation_vector(&mat_mul(got, &transpose(want))))
        .collect()
}

fn options(replicates: usize) -> CalibrateOptions {
    CalibrateOptions {
        bootstrap_replicates: replicates,
        ..CalibrateOptions::default()
    }
}

/// The tumbled gradiometer of configs/lab-continuous.ron, `samples` per probe.
fn tumble(seed: u64, samples: usize) -> LabConfig {
    LabConfig::continuous_gradiometer()
        .with_samples_per_probe(samples)
        .with_seed(seed)
}

#[test]
fn a_tumbled_session_is_fitted_sample_by_sample_and_aligned() {
    let sim = simulate(&tumble(5, 2500));
    let result = calibrate_session(&sim.session, &options(50)).expect("calibrates by default");
    let r = &result.prepare;
    assert_eq!(r.plateaus_found, 0);
    assert_eq!(r.mode, SampleMode::All);
    let choice = r.mode_choice.expect("auto chose the mode");
    assert_eq!(choice.chosen, SampleMode::All);
    assert_eq!(choice.minimum, AUTO_MIN_PLATEAUS);
    assert!(
        choice.reason().contains("0 static plateaus"),
        "{}",
        choice.reason()
    );
    assert!(r.samples_fitted > 2400, "{r:?}");

    for (f, probe) in result.fits.iter().zip(&sim.truth.probes) {
        let (est, want) = (f.model.to_params(), probe.model.to_params());
        for j in 0..9 {
            let z = (est[j] - want[j]) / f.std_error.to_array()[j];
            assert!(
                z.abs() < 4.5,
                "{} {}: z = {z}",
                probe.name,
                PARAMETER_NAMES[j]
            );
        }
    }
    let a = result.alignment.as_ref().expect("four probes are aligned");
    let u = result.alignment_uncertainty.as_ref().expect("bootstrapped");
    assert!(
        matches!(u.method, AlignmentSigmaMethod::TimeBlockBootstrap(n) if n > 20),
        "{:?}",
        u.method
    );
    assert_eq!(u.replicates_failed, 0);
    for (i, d) in rotation_errors(&result, &sim.truth).iter().enumerate() {
        let err = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(err < 2e-5, "probe {i}: {err:e} rad");
        if i != a.reference {
            // The calibration errors move the rotation far more than the samples' own scatter.
            assert!(a.sigma_rad[i] > 2.0 * u.noise_only_sigma_rad[i], "{u:?}");
            assert!(
                err < 4.5 * a.sigma_rad[i],
                "probe {i}: {err:e} rad, σ {:e}",
                a.sigma_rad[i]
            );
        }
    }
    // What the aligner saw: every fitted sample of every probe.
    assert!(
        result
            .aligner_input_nt
            .iter()
            .all(|v| v.len() == r.samples_fitted)
    );
}

/// The compensation pattern sees the field only on a wobbling cone about the vertical: either
/// the pipeline refuses it with the reason, or the σ it reports cover the truth.
#[test]
fn an_airborne_pattern_is_refused_with_the_reason_or_its_sigma_cover_the_truth() {
    for seed in [1, 2] {
        let config = LabConfig::airborne_gradiometer()
            .with_samples_per_probe(3000)
            .with_seed(seed);
        let sim = simulate(&config);
        match calibrate_session(&sim.session, &options(50)) {
            Err(e) => {
                let msg = e.to_string();
                println!("seed {seed}: refused: {msg}");
                assert!(
                    matches!(
                        e,
                        PipelineError::FitOfEverySample {
                            plateaus_with_reference: 0,
                            ..
                        }
                    ),
                    "{e:?}"
                );
                assert!(
                    msg.contains("every sample was fitted: 0 static plateaus"),
                    "{msg}"
                );
                assert!(msg.starts_with("sensor \"p"), "{msg}");
            }
            Ok(result) => {
                for (f, probe) in result.fits.iter().zip(&sim.truth.probes) {
                    let (est, want) = (f.model.to_params(), probe.model.to_params());
                    let z: Vec<f64> = (0..9)
                        .map(|j| (est[j] - want[j]) / f.std_error.to_array()[j])
                        .collect();
                    println!("seed {seed} {}: accepted, z = {z:+.2?}", probe.name);
                    assert!(z.iter().all(|z| z.abs() < 4.5), "{z:?}");
                }
                for (i, d) in rotation_errors(&result, &sim.truth).iter().enumerate() {
                    let a = result.alignment.as_ref().unwrap();
                    let err = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                    assert!(i == a.reference || err < 4.5 * a.sigma_rad[i], "probe {i}");
                }
            }
        }
    }
}

/// Errors against reported σ, pooled: spread/σ per quantity and the share within ±1.96 σ.
struct Honesty {
    names: Vec<String>,
    err2: Vec<f64>,
    sigma2: Vec<f64>,
    covered: Vec<usize>,
    n: Vec<usize>,
}

impl Honesty {
    fn new(names: &[&str]) -> Self {
        let k = names.len();
        Honesty {
            names: names.iter().map(|s| s.to_string()).collect(),
            err2: vec![0.0; k],
            sigma2: vec![0.0; k],
            covered: vec![0; k],
            n: vec![0; k],
        }
    }

    fn add(&mut self, j: usize, error: f64, sigma: f64) {
        self.err2[j] += error * error;
        self.sigma2[j] += sigma * sigma;
        self.covered[j] += usize::from(error.abs() < 1.96 * sigma);
        self.n[j] += 1;
    }

    fn ratios(&self) -> Vec<f64> {
        (0..self.n.len())
            .map(|j| (self.err2[j] / self.sigma2[j]).sqrt())
            .collect()
    }

    fn coverage(&self) -> f64 {
        self.covered.iter().sum::<usize>() as f64 / self.n.iter().sum::<usize>() as f64
    }

    fn report(&self, what: &str) {
        let r = self.ratios();
        let (lo, hi) = r.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
        println!(
            "{what}: spread/σ {lo:.3}–{hi:.3} (mean {:.3}), ±1.96 σ coverage {:.1} % of {}",
            r.iter().sum::<f64>() / r.len() as f64,
            100.0 * self.coverage(),
            self.n.iter().sum::<usize>()
        );
        for (name, x) in self.names.iter().zip(&r) {
            print!(" {name} {x:.3}");
        }
        println!();
    }
}

/// Fixed-seed Monte Carlo over tumbled 4-probe sessions of `samples` per probe: per parameter
/// (pooled over the probes) the cluster-robust σ the fit reports and the block-bootstrap σ, per
/// rotation component (pooled over the three non-reference probes) the bootstrap σ.
fn monte_carlo(sessions: u64, samples: usize, replicates: usize) -> [Honesty; 4] {
    let mut cluster = Honesty::new(&PARAMETER_NAMES);
    let mut unwidened = Honesty::new(&PARAMETER_NAMES);
    let mut bootstrap = Honesty::new(&PARAMETER_NAMES);
    let mut rotation = Honesty::new(&["δx", "δy", "δz"]);
    let mut noise_only = Honesty::new(&["δx", "δy", "δz"]);
    for seed in 0..sessions {
        let sim = simulate(&tumble(9_000 + seed, samples));
        let mut o = options(replicates);
        o.bootstrap_seed = seed;
        let result = calibrate_session(&sim.session, &o).expect("calibrates");
        let boot = result.sample_bootstrap.as_ref().expect("bootstrapped");
        // The pipeline's widening of the solver's cluster-robust σ (one cluster per block here).
        let g = boot.blocks as f64;
        let widening = ((g - 1.0) / (g - 9.0) * 5.0 / 4.5).sqrt();
        for (i, (f, probe)) in result.fits.iter().zip(&sim.truth.probes).enumerate() {
            let (est, want) = (f.model.to_params(), probe.model.to_params());
            for j in 0..9 {
                let e = est[j] - want[j];
                cluster.add(j, e, f.std_error.to_array()[j]);
                unwidened.add(j, e, f.std_error.to_array()[j] / widening);
                bootstrap.add(j, e, boot.parameter_covariance[i][j][j].sqrt());
            }
        }
        let u = result.alignment_uncertainty.as_ref().expect("bootstrapped");
        let a = result.alignment.as_ref().unwrap();
        for (i, d) in rotation_errors(&result, &sim.truth).iter().enumerate() {
            if i == a.reference {
                continue;
            }
            for (c, &dc) in d.iter().enumerate() {
                rotation.add(c, dc, u.covariance[i][c][c].sqrt());
                noise_only.add(c, dc, u.noise_only_covariance[i][c][c].sqrt());
            }
        }
    }
    println!(
        "{sessions} tumbled sessions, 4 probes, {samples} samples per probe at 25 Hz, 1 Hz reference, {replicates} replicates:"
    );
    cluster.report("parameters, widened cluster-robust σ (reported)");
    unwidened.report("parameters, the solver's cluster-robust σ");
    bootstrap.report("parameters, block-bootstrap σ");
    rotation.report("rotations, block-bootstrap σ (reported)");
    noise_only.report("rotations, aligner's noise-only σ");
    [cluster, bootstrap, rotation, noise_only]
}

fn assert_honest(h: &Honesty, what: &str, ratio: (f64, f64), coverage: (f64, f64)) {
    for (name, r) in h.names.iter().zip(h.ratios()) {
        assert!(
            (ratio.0..=ratio.1).contains(&r),
            "{what} {name}: spread/σ {r}"
        );
    }
    let c = h.coverage();
    assert!(
        (coverage.0..=coverage.1).contains(&c),
        "{what}: coverage {c}"
    );
}

/// A few sessions, in seconds: the reported σ are the right size within wide bounds, and the
/// aligner's own σ is far too small (what the bootstrap is for).
#[test]
fn sigma_is_honest_short_monte_carlo() {
    let [cluster, _, rotation, noise_only] = monte_carlo(3, 2000, 20);
    let mean = |h: &Honesty| h.ratios().iter().sum::<f64>() / h.names.len() as f64;
    for (h, what) in [(&cluster, "parameters"), (&rotation, "rotations")] {
        assert!(
            (0.4..=2.5).contains(&mean(h)),
            "{what}: mean spread/σ {}",
            mean(h)
        );
        assert!(h.coverage() >= 0.7, "{what}: coverage {}", h.coverage());
    }
    assert!(
        noise_only.ratios().iter().all(|&r| r > 1.2),
        "{:?}",
        noise_only.ratios()
    );
}

/// The acceptance run: spread/σ within 0.85–1.15 and ±1.96 σ coverage 95 ± 3 % for the nine
/// parameters and the rotations.
#[test]
#[ignore = "Monte Carlo of about 5 minutes with optimised crates; run with --ignored --nocapture"]
fn sigma_is_honest_monte_carlo() {
    let env = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    };
    let [cluster, _, rotation, _] = monte_carlo(
        env("FLUXCAL_MC_SESSIONS", 80),
        env("FLUXCAL_MC_SAMPLES", 7500) as usize,
        env("FLUXCAL_MC_REPLICATES", 100) as usize,
    );
    assert_honest(&cluster, "parameters", (0.85, 1.15), (0.92, 0.98));
    assert_honest(&rotation, "rotations", (0.85, 1.15), (0.92, 0.98));
}
