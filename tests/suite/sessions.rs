//! End-to-end session calibration of simulated laboratory sessions (the paper's §5 set-up: four
//! probes, 50 attitudes, 25 Hz, a 0.5 Hz reference with 0.3 nT noise, a few nT of drift), with
//! fixed seeds: every parameter within 4 of its own σ, CSV and Parquet giving the same calibration,
//! and Monte Carlos showing which σ is honest.

use fluxcal::model::PARAMETER_NAMES;
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration, calibrate_session};
use fluxcal::prep::{PlateauSpec, SampleMode, Session, prepare_fit_samples};
use fluxcal::read::{load_session, write_parquet};
use fluxcal::sim::{LabConfig, LabSimulation, VectorFormat, simulate_lab, write_lab_session};
use fluxcal::{Fit, FitOptions, Reference, Samples, fit};

fn simulate(config: &LabConfig) -> LabSimulation {
    simulate_lab(config).expect("a valid lab configuration")
}

/// Calibration without the alignment bootstrap (not the point of these tests).
fn calibrate(session: &Session) -> SessionCalibration {
    let options = CalibrateOptions {
        bootstrap_replicates: 0,
        ..CalibrateOptions::default()
    };
    calibrate_session(session, &options).expect("the simulated session calibrates")
}

#[test]
fn every_parameter_within_four_sigma_and_residuals_small() {
    for seed in [2024, 3, 99] {
        let sim = simulate(&LabConfig::default_gradiometer().with_seed(seed));
        let result = calibrate(&sim.session);
        assert_eq!(result.fits.len(), 4);
        for (f, probe) in result.fits.iter().zip(&sim.truth.probes) {
            let (est, want) = (f.model.to_params(), probe.model.to_params());
            let z: Vec<f64> = (0..9)
                .map(|j| (est[j] - want[j]) / f.std_error.to_array()[j])
                .collect();
            println!(
                "seed {seed} {}: after max {:.3} nT, rms {:.3} nT; z = {:+.2?}",
                probe.name, f.after.max_nt, f.after.rms_nt, z
            );
            for (j, zj) in z.iter().enumerate() {
                assert!(
                    zj.abs() < 4.0,
                    "seed {seed} {} {}: z = {zj}",
                    probe.name,
                    PARAMETER_NAMES[j]
                );
            }
            assert!(
                f.after.max_nt <= 1.5,
                "{}: {} nT",
                probe.name,
                f.after.max_nt
            );
            assert!(f.before.max_nt > 100.0);
        }
    }
}

#[test]
fn csv_and_parquet_sessions_give_the_same_calibration() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let sim = simulate(&LabConfig::default_gradiometer().with_seed(77));
    let csv_spec = write_lab_session(dir.path(), &sim, VectorFormat::Csv).expect("written");
    let csv = load_session(&csv_spec).expect("the CSV session loads");

    // Convert the CSV columns to Parquet and point a second session.ron at them.
    let spec = &csv.spec;
    let mut vector: Vec<(String, Vec<f64>)> =
        vec![(spec.vector.time.clone(), csv.vector.time_s.clone())];
    for (sensor, probe) in spec.sensors.iter().zip(&csv.vector.probes) {
        for (c, name) in [&sensor.x, &sensor.y, &sensor.z].into_iter().enumerate() {
            vector.push((name.clone(), probe.field_nt.iter().map(|v| v[c]).collect()));
        }
    }
    let scalar_spec = spec.scalar.as_ref().expect("a scalar source");
    let reference = csv.reference.as_ref().expect("a reference");
    let scalar = [
        (scalar_spec.time.as_str(), reference.time_s.as_slice()),
        (scalar_spec.field.as_str(), reference.field_nt.as_slice()),
    ];
    let columns: Vec<(&str, &[f64])> = vector
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_slice()))
        .collect();
    write_parquet(&dir.path().join("fluxgates.parquet"), &columns).expect("parquet written");
    write_parquet(&dir.path().join("scalar.parquet"), &scalar).expect("parquet written");
    let text = std::fs::read_to_string(&csv_spec).expect("session.ron");
    let (vector_csv, scalar_csv) = (&spec.vector.path, &scalar_spec.path);
    assert!(vector_csv.ends_with(".csv") && scalar_csv.ends_with(".csv"));
    let parquet_text = text
        .replace(vector_csv.as_str(), &vector_csv.replace(".csv", ".parquet"))
        .replace(scalar_csv.as_str(), &scalar_csv.replace(".csv", ".parquet"));
    assert_ne!(text, parquet_text);
    let parquet_spec = dir.path().join("session-parquet.ron");
    std::fs::write(&parquet_spec, parquet_text).expect("written");
    let parquet = load_session(&parquet_spec).expect("the Parquet session loads");
    assert!(parquet.spec.vector.path.ends_with(".parquet"));

    let (a, b) = (calibrate(&csv), calibrate(&parquet));
    for (fa, fb) in a.fits.iter().zip(&b.fits) {
        let (pa, pb) = (fa.model.to_params(), fb.model.to_params());
        for j in 0..9 {
            let rel = (pa[j] - pb[j]).abs() / pa[j].abs().max(1e-300);
            assert!(
                rel < 1e-12,
                "{}: {} vs {}",
                PARAMETER_NAMES[j],
                pa[j],
                pb[j]
            );
        }
    }
    let (ra, rb) = (a.alignment.unwrap(), b.alignment.unwrap());
    for (x, y) in ra.rotations.iter().zip(&rb.rotations) {
        for (u, v) in x.iter().flatten().zip(y.iter().flatten()) {
            assert!((u - v).abs() < 1e-12);
        }
    }
}

/// One probe, 40 attitudes, 5 Hz (6 s dwells, ~3 reference samples each): short sessions for the
/// Monte Carlos.
fn short_config(seed: u64) -> LabConfig {
    let mut config = LabConfig::default_gradiometer()
        .with_probe_count(1)
        .with_attitude_count(40);
    config.fluxgate.rate_hz = 5.0;
    config.with_samples_per_probe(1600).with_seed(seed)
}

/// Per parameter: empirical spread of the errors and RMS of the reported σ; coverage of ±1.96 σ.
struct Spread {
    err2: [f64; 9],
    sigma2: [f64; 9],
    covered: usize,
    n: usize,
}

impl Spread {
    fn new() -> Self {
        Spread {
            err2: [0.0; 9],
            sigma2: [0.0; 9],
            covered: 0,
            n: 0,
        }
    }

    fn add(&mut self, f: &Fit, truth: &[f64; 9]) {
        let est = f.model.to_params();
        for j in 0..9 {
            let e = est[j] - truth[j];
            self.err2[j] += e * e;
            self.sigma2[j] += f.std_error.to_array()[j] * f.std_error.to_array()[j];
            self.covered += usize::from(e.abs() < 1.96 * f.std_error.to_array()[j]);
        }
        self.n += 1;
    }

    /// Empirical RMS error over RMS reported σ, per parameter.
    fn ratios(&self) -> [f64; 9] {
        std::array::from_fn(|j| (self.err2[j] / self.sigma2[j]).sqrt())
    }

    fn coverage(&self) -> f64 {
        self.covered as f64 / (9 * self.n) as f64
    }

    fn line(&self, name: &str) -> String {
        let r = self.ratios();
        format!(
            "{name}: empirical/reported σ per parameter {:.3?} (mean {:.3}), 95 % coverage {:.1} %",
            r,
            r.iter().sum::<f64>() / 9.0,
            100.0 * self.coverage()
        )
    }
}

/// The session σ (default `Plateaus` mode) is honest over 240 sessions, and in `All` mode the
/// naive per-sample σ is too small while the cluster-robust σ (reference intervals as clusters)
/// is close.
#[test]
fn session_sigma_is_honest_monte_carlo() {
    const TRIALS: u64 = 240;
    const ALL_MODE_TRIALS: u64 = 120;
    let mut plateaus = Spread::new();
    let mut naive = Spread::new();
    let mut clustered = Spread::new();
    let all = PlateauSpec {
        mode: SampleMode::All,
        ..PlateauSpec::default()
    };
    let options = FitOptions::default();
    for trial in 0..TRIALS {
        let sim = simulate(&short_config(50_000 + trial));
        let truth = sim.truth.probes[0].model.to_params();
        let result = calibrate(&sim.session);
        assert_eq!(result.prepare.mode, SampleMode::Plateaus);
        plateaus.add(&result.fits[0], &truth);

        if trial < ALL_MODE_TRIALS {
            let samples =
                prepare_fit_samples(&sim.session, &sim.session.spec.timing, &all).expect("samples");
            let p = &samples.probes[0];
            let cluster = p.cluster.as_deref().expect("All mode gives cluster ids");
            for (ids, spread) in [(None, &mut naive), (Some(cluster), &mut clustered)] {
                let s = Samples {
                    vector_nt: &p.vector_nt,
                    reference: Reference::PerSample(&p.reference_nt),
                    cluster: ids,
                    temperature_c: None,
                };
                spread.add(&fit(&s, &options).expect("fit"), &truth);
            }
        }
    }
    println!("{TRIALS} sessions (1 probe, 40 attitudes, 1600 samples at 5 Hz)");
    println!("{}", plateaus.line("Plateaus mode"));
    println!("{ALL_MODE_TRIALS} sessions, All mode:");
    println!("{}", naive.line("  naive per-sample σ"));
    println!("{}", clustered.line("  cluster-robust σ"));

    for (j, r) in plateaus.ratios().iter().enumerate() {
        assert!(
            (0.85..=1.15).contains(r),
            "Plateaus {}: ratio {r}",
            PARAMETER_NAMES[j]
        );
    }
    let coverage = plateaus.coverage();
    assert!((0.92..=0.98).contains(&coverage), "coverage {coverage}");
    for (j, r) in naive.ratios().iter().enumerate() {
        assert!(*r > 2.0, "naive {}: ratio {r}", PARAMETER_NAMES[j]);
    }
    for (j, r) in clustered.ratios().iter().enumerate() {
        assert!(
            (0.65..=1.35).contains(r),
            "cluster {}: ratio {r}",
            PARAMETER_NAMES[j]
        );
    }
}

/// How often the clock-offset check refuses or doubts the true offset, declared, over 100 seeds of
/// the default lab at 20 and at 50 attitudes (docs/formats.md, *A wrong clock offset*):
/// `cargo test --workspace --release --test suite sessions::clock_check_false_alarms -- --ignored --nocapture`.
#[test]
#[ignore = "Monte Carlo: 200 calibrations, about a minute in release"]
fn clock_check_false_alarms_monte_carlo() {
    for attitudes in [20, 50] {
        let (mut refused, mut warned) = (0, 0);
        for seed in 20_000..20_100 {
            let base = LabConfig::default_gradiometer();
            let config = if attitudes == 50 {
                base
            } else {
                base.with_attitude_count(attitudes)
            };
            let sim = simulate(&config.with_seed(seed));
            let options = CalibrateOptions {
                bootstrap_replicates: 0,
                no_align: true,
                ..CalibrateOptions::default()
            };
            match calibrate_session(&sim.session, &options) {
                Err(e) => {
                    refused += 1;
                    println!("{attitudes} attitudes, seed {seed}: {e}");
                }
                Ok(c) if c.warnings.iter().any(|w| w.contains("clock offset")) => warned += 1,
                Ok(_) => {}
            }
        }
        println!("{attitudes} attitudes: {refused} refused, {warned} warned of 100");
        // One false refusal in 100 is what the fixed bars gave at 20 attitudes.
        assert_eq!(refused, 0, "{attitudes} attitudes");
        assert!(warned <= 2, "{attitudes} attitudes: {warned} warned");
        // What the higher bar costs: wrong offsets declared (the truth is 0.4 s), 20 seeds.
        for declared_s in [3.4, 300.0] {
            let (mut refused, mut warned) = (0, 0);
            for seed in 30_000..30_020 {
                let base = LabConfig::default_gradiometer();
                let config = if attitudes == 50 {
                    base
                } else {
                    base.with_attitude_count(attitudes)
                };
                let sim = simulate(&config.with_seed(seed));
                let options = CalibrateOptions {
                    bootstrap_replicates: 0,
                    no_align: true,
                    timing: Some(fluxcal::prep::TimingSpec {
                        clock_offset_s: declared_s,
                        ..sim.session.spec.timing.clone()
                    }),
                    ..CalibrateOptions::default()
                };
                match calibrate_session(&sim.session, &options) {
                    Err(_) => refused += 1,
                    Ok(c) if c.warnings.iter().any(|w| w.contains("clock offset")) => warned += 1,
                    Ok(_) => {}
                }
            }
            println!(
                "{attitudes} attitudes, {declared_s} s declared: {refused} refused, {warned} warned of 20"
            );
            if declared_s == 300.0 {
                assert_eq!(refused, 20, "{attitudes} attitudes, 300 s");
            }
        }
    }
}
