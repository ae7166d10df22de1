//! End-to-end alignment of simulated 4-probe gradiometer sessions (in memory, fixed seeds): the
//! mounting rotations of 0.3–1.2° are recovered within 2e-5 rad and within 4 of the pipeline's σ,
//! the probe differences drop from hundreds of nT to the noise, the σ is the same for any thread
//! count, and the σ is honest (Monte Carlo of the candidates, `--ignored`:
//! `cargo test --workspace --test suite alignment:: -- --ignored --nocapture`; a short one runs by default).

use fluxcal::align::{Alignment, angle_between, rotation_angle, rotation_vector};
use fluxcal::model::linalg::{mat_mul, transpose};
use fluxcal::model::{Mat3, Vec3};
use fluxcal::pipeline::{
    AlignmentSigmaMethod, CalibrateOptions, SessionCalibration, calibrate_session,
};
use fluxcal::sim::{LabConfig, LabSimulation, LabTruth, simulate_lab};

fn simulate(config: &LabConfig) -> LabSimulation {
    simulate_lab(config).expect("a valid lab configuration")
}

/// The error `δ = rotation_vector(R̂ R_trueᵀ)` of every probe, common frame (the aligner's convention).
pub(crate) fn rotation_errors(alignment: &Alignment, truth: &LabTruth) -> Vec<Vec3> {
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

/// The rotation σ is bit-identical for every thread count: the propagated one (`Plateaus` mode)
/// and the plateau bootstrap (`StaticSamples` mode), whose replicates run in parallel.
#[test]
fn rotation_sigma_is_deterministic_whatever_the_thread_count() {
    let sim = simulate(
        &LabConfig::default_gradiometer()
            .with_attitude_count(40)
            .with_samples_per_probe(12_000)
            .with_seed(5),
    );
    let static_samples = fluxcal::prep::PlateauSpec {
        mode: fluxcal::prep::SampleMode::StaticSamples,
        ..sim.session.spec.plateaus.clone()
    };
    for (plateaus, method) in [
        (None, AlignmentSigmaMethod::Propagated),
        (Some(static_samples), AlignmentSigmaMethod::PlateauBootstrap),
    ] {
        let options = CalibrateOptions {
            bootstrap_replicates: 40,
            plateaus,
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
        assert_eq!(bits(&one), bits(&three), "{method:?}");
        let u = one.alignment_uncertainty.as_ref().unwrap();
        assert_eq!(u.method, method);
        let drawn = if method == AlignmentSigmaMethod::Propagated {
            0
        } else {
            40
        };
        assert_eq!(u.replicates, drawn);
        assert_eq!(u.replicates_failed, 0);
        for (i, (&s, &noise)) in u.sigma_rad.iter().zip(&u.noise_only_sigma_rad).enumerate() {
            if i != one.alignment.as_ref().unwrap().reference {
                assert!(
                    s > noise,
                    "{method:?} probe {i}: σ {s:e} ≤ noise-only σ {noise:e}"
                );
            }
        }
    }
}

/// Per rotation component, pooled over probes and sessions: `Σ δ²` and `Σ σ²` (spread / σ is
/// their ratio's root) and how often `|δ_c| ≤ 1.96 σ_c`.
#[derive(Default)]
pub(crate) struct Components {
    sum_err2: f64,
    sum_var: f64,
    covered: usize,
    n: usize,
}

impl Components {
    pub(crate) fn add(&mut self, d: &Vec3, cov: &Mat3) {
        for c in 0..3 {
            self.sum_err2 += d[c] * d[c];
            self.sum_var += cov[c][c];
            self.covered += usize::from(d[c].abs() <= 1.96 * cov[c][c].max(0.0).sqrt());
            self.n += 1;
        }
    }

    pub(crate) fn spread_over_sigma(&self) -> f64 {
        (self.sum_err2 / self.sum_var).sqrt()
    }

    pub(crate) fn coverage(&self) -> f64 {
        self.covered as f64 / self.n as f64
    }
}

/// The candidates for the σ of the rotations in `Plateaus` mode on the same sessions: the
/// aligner's own, the propagated σ (what the pipeline reports), the delete-one-plateau jackknife,
/// and (with `FLUXCAL_MC_REPLICATES` > 0) the plateau bootstrap. Sessions of
/// `FLUXCAL_MC_ATTITUDES` (default 20 and 50: `Spiral(count: 20)` and the default 5 × 10 grid, the
/// default 12 s dwell) with seeds 20 000 + trial, `FLUXCAL_MC_TRIALS` (default 100) each.
#[test]
#[ignore = "Monte Carlo of docs/alignment.md: run with --ignored --nocapture"]
fn rotation_sigma_candidates_monte_carlo() {
    let env = |name: &str| {
        std::env::var(name)
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
    };
    let trials = env("FLUXCAL_MC_TRIALS").unwrap_or(100) as u64;
    let replicates = env("FLUXCAL_MC_REPLICATES").unwrap_or(0);
    let counts = env("FLUXCAL_MC_ATTITUDES").map_or(vec![20, 50], |n| vec![n]);
    for attitudes in counts {
        let summary = candidates(attitudes, trials, replicates);
        let propagated = &summary[1].1;
        assert!(
            (0.85..=1.15).contains(&propagated.spread_over_sigma()),
            "{attitudes} attitudes: propagated spread / σ {}",
            propagated.spread_over_sigma()
        );
        // The upper bound catches a σ far too large. The Birge rule only ever raises the σ (by
        // about 5 % on average at 20 plateaus, 11 degrees of freedom): 97.8 % there.
        assert!(
            (0.92..=0.985).contains(&propagated.coverage()),
            "{attitudes} attitudes: propagated coverage {}",
            propagated.coverage()
        );
    }
}

/// The CI-sized version: 6 sessions of 20 attitudes, wide bounds; the aligner's own σ must be
/// clearly too small and the propagated one must not be.
#[test]
fn rotation_sigma_candidates_short_monte_carlo() {
    let summary = candidates(20, 6, 0);
    let (noise, propagated) = (&summary[0].1, &summary[1].1);
    assert!(
        noise.spread_over_sigma() > 1.5,
        "noise-only {}",
        noise.spread_over_sigma()
    );
    assert!(
        (0.6..=1.5).contains(&propagated.spread_over_sigma()),
        "propagated {}",
        propagated.spread_over_sigma()
    );
}

fn candidates(attitudes: usize, trials: u64, replicates: usize) -> Vec<(&'static str, Components)> {
    use fluxcal::pipeline::alignment_sigma::{
        bootstrap_rotation_sigma, jackknife_rotation_sigma, propagated_rotation_sigma,
    };
    let base = if attitudes == 50 {
        LabConfig::default_gradiometer()
    } else {
        LabConfig::default_gradiometer().with_attitude_count(attitudes)
    };
    let options = CalibrateOptions {
        bootstrap_replicates: 0,
        ..CalibrateOptions::default()
    };
    let checked = CalibrateOptions {
        bootstrap_replicates: replicates,
        ..CalibrateOptions::default()
    }
    .check()
    .expect("default options");
    let mut out: Vec<(&'static str, Components)> = ["aligner's own", "propagated", "jackknife"]
        .into_iter()
        .chain((replicates > 0).then_some("plateau bootstrap"))
        .map(|name| (name, Components::default()))
        .collect();
    let mut sigma_sum = vec![0.0; out.len()];
    let mut probes = 0usize;
    for trial in 0..trials {
        let sim = simulate(&base.clone().with_seed(20_000 + trial));
        // The rotation σ is measured here, not the clock check (its false alarms are measured by
        // `clock_check_false_alarms_monte_carlo` in tests/sessions.rs): every session is
        // calibrated with its declared offset, unchecked.
        let unchecked = CalibrateOptions {
            timing: Some(fluxcal::prep::TimingSpec {
                check_clock_offset: false,
                ..sim.session.spec.timing.clone()
            }),
            ..options.clone()
        };
        let cal = calibrate(&sim, &unchecked);
        let a = cal.alignment.as_ref().expect("aligned");
        let mut covs = vec![a.rotation_covariance.clone()];
        covs.push(
            propagated_rotation_sigma(&cal)
                .expect("propagated")
                .covariance,
        );
        covs.push(
            jackknife_rotation_sigma(&cal, &checked.get().fit.check().expect("options"))
                .expect("jackknife")
                .covariance,
        );
        if replicates > 0 {
            covs.push(
                bootstrap_rotation_sigma(&cal, &checked)
                    .expect("bootstrap")
                    .covariance,
            );
        }
        for (i, d) in rotation_errors(a, &sim.truth).iter().enumerate() {
            if i == a.reference {
                continue;
            }
            probes += 1;
            for (k, cov) in covs.iter().enumerate() {
                out[k].1.add(d, &cov[i]);
                sigma_sum[k] += (cov[i][0][0] + cov[i][1][1] + cov[i][2][2]).sqrt();
            }
        }
    }
    println!(
        "{trials} sessions × 3 probes, {attitudes} attitudes (seeds 20000–{}), per component pooled:",
        20_000 + trials - 1
    );
    for (k, (name, c)) in out.iter().enumerate() {
        println!(
            "  {name:<18} spread / σ {:.3}, ±1.96 σ coverage {:.1} %, mean σ {:.3e} rad",
            c.spread_over_sigma(),
            100.0 * c.coverage(),
            sigma_sum[k] / probes as f64
        );
    }
    out
}
