//! Sessions with spikes: 2 % of every probe's vector samples and 2 % of the reference samples
//! carry a glitch of 200–800 nT (either sign, one component or all three). With the default spike
//! rejection every parameter still lands within its σ; without it the same sessions are ruined, so
//! the tests can fail. Fixed seeds throughout.

use fluxcal::model::PARAMETER_NAMES;
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration, calibrate_session};
use fluxcal::prep::{PlateauSpec, Session, SpikeSpec, vector_spikes};
use fluxcal::sim::{LabConfig, LabSimulation, simulate_lab};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const SPIKE_FRACTION: f64 = 0.02;

/// Where the spikes went.
struct Injected {
    /// Vector sample indices with a spike in at least one probe.
    vector: Vec<usize>,
    /// Reference sample indices.
    reference: Vec<usize>,
}

fn spike(rng: &mut StdRng) -> f64 {
    let size = rng.random_range(200.0..800.0);
    if rng.random_bool(0.5) { size } else { -size }
}

/// Adds spikes to every probe (independently) and to the reference.
fn add_spikes(session: &mut Session, seed: u64) -> Injected {
    let mut rng = StdRng::seed_from_u64(seed);
    let n = session.vector.time_s.len();
    let mut hit = vec![false; n];
    for probe in &mut session.vector.probes {
        for (i, reading) in probe.field_nt.iter_mut().enumerate() {
            if rng.random_bool(SPIKE_FRACTION) {
                hit[i] = true;
                if rng.random_bool(1.0 / 3.0) {
                    reading.iter_mut().for_each(|v| *v += spike(&mut rng));
                } else {
                    reading[rng.random_range(0..3)] += spike(&mut rng);
                }
            }
        }
    }
    let reference = session.reference.as_mut().expect("a reference");
    let mut reference_hits = Vec::new();
    for (j, f) in reference.field_nt.iter_mut().enumerate() {
        if rng.random_bool(SPIKE_FRACTION) {
            *f += spike(&mut rng);
            reference_hits.push(j);
        }
    }
    Injected {
        vector: (0..n).filter(|&i| hit[i]).collect(),
        reference: reference_hits,
    }
}

fn spiked(seed: u64) -> (LabSimulation, Injected) {
    let mut sim =
        simulate_lab(&LabConfig::default_gradiometer().with_seed(seed)).expect("a valid config");
    let injected = add_spikes(&mut sim.session, seed ^ 0x5eed);
    (sim, injected)
}

fn calibrate(session: &Session, spikes: SpikeSpec) -> SessionCalibration {
    let options = CalibrateOptions {
        bootstrap_replicates: 0,
        plateaus: Some(PlateauSpec {
            spikes,
            ..session.spec.plateaus.clone()
        }),
        ..CalibrateOptions::default()
    };
    calibrate_session(session, &options).expect("the session calibrates")
}

/// Every probe's nine z-scores against the truth.
fn z_scores(result: &SessionCalibration, sim: &LabSimulation) -> Vec<[f64; 9]> {
    result
        .fits
        .iter()
        .zip(&sim.truth.probes)
        .map(|(f, probe)| {
            let (est, want) = (f.model.to_params(), probe.model.to_params());
            std::array::from_fn(|j| (est[j] - want[j]) / f.std_error.to_array()[j])
        })
        .collect()
}

#[test]
fn every_injected_spike_is_found_and_nothing_else_on_the_plateaus() {
    for seed in [5, 6] {
        let (sim, injected) = spiked(seed);
        let flags = vector_spikes(&sim.session.vector, &SpikeSpec::default()).expect("runs");
        let result = calibrate(&sim.session, SpikeSpec::default());
        let report = &result.prepare;
        let in_plateau = |i: &usize| {
            result
                .samples
                .plateau_means
                .iter()
                .any(|m| (m.plateau.start..m.plateau.end).contains(i))
        };
        // During a rotation the window's own spread hides a few hundred nT; on a dwell, nothing.
        let missed: Vec<&usize> = injected
            .vector
            .iter()
            .filter(|i| in_plateau(i) && !flags[**i])
            .collect();
        assert!(missed.is_empty(), "seed {seed}: missed {missed:?}");
        println!(
            "seed {seed}: {} spiked samples injected, {} flagged in all, {} left out of plateaus; \
             reference {} injected, {} removed",
            injected.vector.len(),
            flags.iter().filter(|&&f| f).count(),
            report.dropped_spikes,
            injected.reference.len(),
            report.reference_spikes
        );
        assert_eq!(report.reference_spikes, injected.reference.len());
        // Inside the plateaus the only flags are the injected spikes.
        let inside: usize = result
            .samples
            .plateau_means
            .iter()
            .map(|m| {
                (m.plateau.start..m.plateau.end)
                    .filter(|i| flags[*i] && injected.vector.binary_search(i).is_err())
                    .count()
            })
            .sum();
        assert_eq!(inside, 0, "seed {seed}: clean plateau samples flagged");
        assert!(report.dropped_spikes > 0);
        // Dwells survive: the default session has 50 attitudes.
        assert!(report.plateaus_found >= 48, "{report:?}");
    }
}

#[test]
fn spiked_sessions_calibrate_within_sigma() {
    for seed in [5, 6, 7] {
        let (sim, _) = spiked(seed);
        let result = calibrate(&sim.session, SpikeSpec::default());
        for ((z, f), probe) in z_scores(&result, &sim)
            .iter()
            .zip(&result.fits)
            .zip(&sim.truth.probes)
        {
            println!(
                "seed {seed} {}: after max {:.3} nT; z = {:+.2?}",
                probe.name, f.after.max_nt, z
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
        }
    }
}

#[test]
fn without_rejection_the_same_spikes_ruin_the_fit() {
    let (sim, _) = spiked(5);
    let off = SpikeSpec {
        enabled: false,
        ..SpikeSpec::default()
    };
    let options = CalibrateOptions {
        bootstrap_replicates: 0,
        plateaus: Some(PlateauSpec {
            spikes: off.clone(),
            ..PlateauSpec::default()
        }),
        ..CalibrateOptions::default()
    };
    // Either the broken dwells are refused, or the fit lands far outside its σ, or (its σ honest)
    // it pays for the spikes in precision: σ far above the despiked fit's.
    let despiked = calibrate(&sim.session, SpikeSpec::default());
    match calibrate_session(&sim.session, &options) {
        Err(e) => println!("without rejection: refused: {e}"),
        Ok(result) => {
            let worst = z_scores(&result, &sim)
                .iter()
                .flatten()
                .fold(0.0f64, |m, z| m.max(z.abs()));
            let widening = result
                .fits
                .iter()
                .zip(&despiked.fits)
                .flat_map(|(a, b)| {
                    let (a, b) = (a.std_error.to_array(), b.std_error.to_array());
                    (0..9).map(move |j| a[j] / b[j])
                })
                .fold(f64::INFINITY, f64::min);
            println!(
                "without rejection: worst |z| = {worst:.1}; σ at least {widening:.1}× the despiked fit's"
            );
            assert!(
                worst > 10.0 || widening > 5.0,
                "worst |z| = {worst}, σ × {widening}"
            );
        }
    }
}

#[test]
fn clean_sessions_are_untouched_by_rejection() {
    let sim = simulate_lab(&LabConfig::default_gradiometer().with_seed(2024)).expect("valid");
    let on = calibrate(&sim.session, SpikeSpec::default());
    let off = calibrate(
        &sim.session,
        SpikeSpec {
            enabled: false,
            ..SpikeSpec::default()
        },
    );
    assert_eq!(on.prepare.dropped_spikes, 0);
    assert_eq!(on.prepare.reference_spikes, 0);
    for (a, b) in on.fits.iter().zip(&off.fits) {
        assert_eq!(a.model.to_params(), b.model.to_params());
    }
}

/// σ honesty with spikes: over spiked one-probe sessions, the spread of each parameter's error
/// against its reported σ, and the ±1.96 σ coverage.
/// `cargo test --workspace --test suite spikes:: -- --ignored --nocapture` (about 40 s unoptimised)
#[test]
#[ignore = "Monte Carlo of 100 sessions, about 40 s unoptimised"]
fn spiked_sigma_is_honest_monte_carlo() {
    const TRIALS: u64 = 100;
    let (mut err2, mut sigma2, mut covered) = ([0.0; 9], [0.0; 9], 0usize);
    for trial in 0..TRIALS {
        let config = LabConfig::default_gradiometer()
            .with_probe_count(1)
            .with_seed(7_000 + trial);
        let mut sim = simulate_lab(&config).expect("valid");
        add_spikes(&mut sim.session, trial);
        let result = calibrate(&sim.session, SpikeSpec::default());
        let z = z_scores(&result, &sim)[0];
        let f = &result.fits[0];
        for j in 0..9 {
            err2[j] += (z[j] * f.std_error.to_array()[j]).powi(2);
            sigma2[j] += f.std_error.to_array()[j].powi(2);
        }
        covered += z.iter().filter(|z| z.abs() <= 1.96).count();
    }
    let ratios: Vec<f64> = (0..9).map(|j| (err2[j] / sigma2[j]).sqrt()).collect();
    let coverage = covered as f64 / (9 * TRIALS) as f64;
    println!(
        "{TRIALS} spiked sessions: spread/σ {:.2?}, coverage {:.1} %",
        ratios,
        100.0 * coverage
    );
    for (j, r) in ratios.iter().enumerate() {
        assert!((0.8..1.25).contains(r), "{}: {r}", PARAMETER_NAMES[j]);
    }
    assert!((0.92..0.98).contains(&coverage), "coverage {coverage}");
}

/// The clock-offset estimator sees the spikes too (they survive its smoothing as bumps): with a
/// field that varies fast enough to time (a 4 nT, 30 s sine) the offset is still found within its σ.
#[test]
fn the_clock_offset_is_estimated_through_the_spikes() {
    for seed in [21, 22] {
        let mut config = LabConfig::default_gradiometer().with_seed(seed);
        config.ambient.drift.sine_amplitude_nt = 4.0;
        config.ambient.drift.sine_period_s = 30.0;
        config.reference.declare_clock_offset = false;
        config.reference.estimate_clock_offset = true;
        let mut sim = simulate_lab(&config).expect("valid");
        add_spikes(&mut sim.session, seed);
        let result = calibrate(&sim.session, SpikeSpec::default());
        let estimate = result.clock_offset.expect("an estimate");
        let z = (estimate.offset_s - sim.truth.clock_offset_s) / estimate.std_error_s;
        println!(
            "seed {seed}: offset {:.3} ± {:.3} s (truth {:.3} s), z = {z:+.2}",
            estimate.offset_s, estimate.std_error_s, sim.truth.clock_offset_s
        );
        assert!(z.abs() < 4.0, "seed {seed}: z = {z}");
        for z in z_scores(&result, &sim).iter().flatten() {
            assert!(z.abs() < 4.0, "seed {seed}: parameter z = {z}");
        }
    }
}
