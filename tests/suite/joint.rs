//! The joint gradiometer fit (`--alignment joint`) against two-step on simulated sessions with
//! truth: the RMS parameter and rotation errors, their spread ÷ σ (the RMS over seeds, probes and
//! parameters of error ÷ own σ: 1 when the σ is honest), the probe differences left after
//! calibration and alignment (the gradient floor at the aligner's epochs) and the time.
//! `cargo test -p fluxcal --test suite joint:: -- --ignored --nocapture` runs 100 seeds of the lab
//! session (docs/solvers.md); a short one runs by default.

use std::time::Instant;

use fluxcal::align::rotation_vector;
use fluxcal::model::linalg::{mat_mul, transpose};
use fluxcal::pipeline::{AlignmentMethod, CalibrateOptions, calibrate_session};
use fluxcal::sim::{LabConfig, simulate_lab};

/// Sums over seeds for one method.
#[derive(Default)]
struct Tally {
    runs: usize,
    theta_error2: f64,
    offset_error2_nt: f64,
    scale_error2: f64,
    z2: f64,
    z2_by_kind: [f64; 3],
    parameters: usize,
    rotation_error2: f64,
    rotation_sigma2: f64,
    rotations: usize,
    floor2_nt: f64,
    floors: usize,
    seconds: f64,
}

impl Tally {
    fn line(&self, name: &str) -> String {
        let p = self.parameters as f64 / 9.0;
        format!(
            "{name:9} runs {:3}  rms error: k {:.2e}  θ {:.2e} rad  b {:.4} nT  parameter spread/σ {:.2} (k {:.2} θ {:.2} b {:.2})  \
             rotation {:.2e} rad  rotation spread/σ {:.2}  floor {:.4} nT  time {:.3} s",
            self.runs,
            (self.scale_error2 / (3.0 * p)).sqrt(),
            (self.theta_error2 / (3.0 * p)).sqrt(),
            (self.offset_error2_nt / (3.0 * p)).sqrt(),
            self.parameter_spread(),
            (self.z2_by_kind[0] / (3.0 * p)).sqrt(),
            (self.z2_by_kind[1] / (3.0 * p)).sqrt(),
            (self.z2_by_kind[2] / (3.0 * p)).sqrt(),
            (self.rotation_error2 / self.rotations as f64).sqrt(),
            self.rotation_spread(),
            (self.floor2_nt / self.floors as f64).sqrt(),
            self.seconds / self.runs as f64,
        )
    }
    fn parameter_spread(&self) -> f64 {
        (self.z2 / self.parameters as f64).sqrt()
    }
    fn rotation_spread(&self) -> f64 {
        (self.rotation_error2 / self.rotation_sigma2).sqrt()
    }
}

fn run(config: &LabConfig, seed: u64, method: AlignmentMethod, tally: &mut Tally) {
    let sim = simulate_lab(&config.clone().with_seed(seed)).unwrap();
    let options = CalibrateOptions {
        alignment: method,
        bootstrap_replicates: 40,
        ..Default::default()
    };
    let start = Instant::now();
    let cal = calibrate_session(&sim.session, &options).unwrap();
    tally.seconds += start.elapsed().as_secs_f64();
    tally.runs += 1;
    for (fit, truth) in cal.fits.iter().zip(&sim.truth.probes) {
        let (got, want, sigma) = (
            fit.model.to_params(),
            truth.model.to_params(),
            fit.std_error.to_array(),
        );
        for j in 0..9 {
            let e = got[j] - want[j];
            match j {
                0..3 => tally.scale_error2 += e * e,
                3..6 => tally.theta_error2 += e * e,
                _ => tally.offset_error2_nt += e * e,
            }
            tally.z2 += (e / sigma[j]).powi(2);
            tally.z2_by_kind[j / 3] += (e / sigma[j]).powi(2);
            tally.parameters += 1;
        }
    }
    let a = cal.alignment.as_ref().unwrap();
    let want = sim.truth.true_rotations(a.reference);
    for (i, want) in want.iter().enumerate() {
        if i == a.reference {
            continue;
        }
        let d = rotation_vector(&mat_mul(&a.rotations[i], &transpose(want)));
        tally.rotation_error2 += d.iter().map(|x| x * x).sum::<f64>();
        tally.rotation_sigma2 += a.sigma_rad[i].powi(2);
        tally.rotations += 1;
        tally.floor2_nt += a.after[i].rms_nt.powi(2);
        tally.floors += 1;
    }
}

fn compare(name: &str, config: &LabConfig, seeds: std::ops::Range<u64>) -> (Tally, Tally) {
    let (mut two, mut joint) = (Tally::default(), Tally::default());
    for seed in seeds {
        run(config, seed, AlignmentMethod::TwoStep, &mut two);
        run(config, seed, AlignmentMethod::Joint, &mut joint);
    }
    println!(
        "{name}\n  {}\n  {}",
        two.line("two-step"),
        joint.line("joint")
    );
    (two, joint)
}

fn lab() -> LabConfig {
    LabConfig::default_gradiometer()
}

#[test]
fn a_session_fitted_sample_by_sample_is_refused_by_the_joint_fit() {
    let config = LabConfig::continuous_gradiometer().with_samples_per_probe(1500);
    let sim = simulate_lab(&config).unwrap();
    let options = CalibrateOptions {
        alignment: AlignmentMethod::Joint,
        bootstrap_replicates: 0,
        ..Default::default()
    };
    let error = calibrate_session(&sim.session, &options)
        .unwrap_err()
        .to_string();
    assert!(error.contains("--alignment two-step"), "{error}");
}

#[test]
fn joint_and_two_step_agree_with_the_truth_short() {
    let (two, joint) = compare("lab", &lab(), 1..6);
    for t in [&two, &joint] {
        assert!(
            (0.5..1.6).contains(&t.parameter_spread()),
            "{}",
            t.parameter_spread()
        );
        assert!(
            (0.4..1.8).contains(&t.rotation_spread()),
            "{}",
            t.rotation_spread()
        );
    }
}

#[test]
#[ignore = "100 seeds: minutes; run with --ignored --nocapture"]
fn joint_against_two_step_monte_carlo() {
    compare("lab (configs/lab-gradiometer.ron)", &lab(), 1..101);
}
