//! Time alignment, clock-offset estimate, plateau detection and fit-sample preparation on
//! simulated laboratory sessions (`fluxcal-sim`, fixed seeds). Run with `--nocapture` to see the
//! measured numbers.

use fluxcal_model::ErrorModel;
use fluxcal_prep::{
    ClockOffsetError, PlateauSpec, PrepareError, ProbeStream, ReferenceStream, SampleMode,
    TimingSpec, VectorStream, align_reference, detect_plateaus, estimate_clock_offset,
    prepare_fit_samples,
};
use fluxcal_sim::{DriftConfig, LabConfig, LabSimulation, simulate_lab};

/// The session these tests start from: two probes, 50 attitudes (15 s dwell, 4 s move), fluxgates
/// at 25 Hz with 0.2 nT noise, a 0.5 Hz reference with 0.3 nT noise stamped 1.3 s late, and the
/// ambient magnitude varying by ±3 nT over a minute (what the clock-offset estimate needs).
fn lab_config() -> LabConfig {
    let mut config = LabConfig::default_gradiometer()
        .with_probe_count(2)
        .with_seed(1);
    config.turntable.dwell_s = 15.0;
    config.turntable.move_s = 4.0;
    config.fluxgate.rate_hz = 25.0;
    config.fluxgate.noise_nt = 0.2;
    config.reference.noise_nt = 0.3;
    config.reference.clock_offset_s = 1.3;
    config.ambient.drift = drift(3.0, 60.0);
    config
}

/// A sine of `amplitude_nt` and `period_s` on the ambient magnitude, no trend.
fn drift(amplitude_nt: f64, period_s: f64) -> DriftConfig {
    DriftConfig {
        trend_nt_per_s: 0.0,
        sine_amplitude_nt: amplitude_nt,
        sine_period_s: period_s,
        sine_phase_deg: 0.0,
    }
}

fn simulate(config: &LabConfig) -> LabSimulation {
    simulate_lab(config).expect("a valid lab configuration")
}

/// The true ambient magnitude at vector time `t_s`, nT.
fn true_magnitude_nt(lab: &LabSimulation, t_s: f64) -> f64 {
    lab.truth.ambient.magnitude_nt(t_s)
}

fn timing_with_offset(offset_s: f64) -> TimingSpec {
    TimingSpec {
        clock_offset_s: offset_s,
        ..TimingSpec::default()
    }
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v * v;
        n += 1;
    }
    (sum / n as f64).sqrt()
}

/// Calibrated modulus of probe `p` with its true model.
fn calibrated_modulus(lab: &LabSimulation, p: usize) -> Vec<f64> {
    let model: ErrorModel = lab.truth.probes[p].model;
    lab.session.vector.probes[p]
        .field_nt
        .iter()
        .map(|bm| {
            let bt = model.correct(bm);
            (bt[0] * bt[0] + bt[1] * bt[1] + bt[2] * bt[2]).sqrt()
        })
        .collect()
}

// ---------------------------------------------------------------- alignment

#[test]
fn interpolation_is_exact_on_a_linear_reference_with_an_offset() {
    let offset_s = -0.75;
    // F(t_vector) = 48000 + 0.5 t; the reference stamps t_ref = t_vector + offset.
    let time_s: Vec<f64> = (0..100).map(|j| 1.9 * j as f64 + 0.3).collect();
    let field_nt = time_s
        .iter()
        .map(|&t_ref| 48_000.0 + 0.5 * (t_ref - offset_s))
        .collect();
    let reference = ReferenceStream { time_s, field_nt };
    let vector_time_s: Vec<f64> = (0..4000).map(|i| 0.04 * i as f64 + 1.5).collect();
    let aligned =
        align_reference(&vector_time_s, &reference, &timing_with_offset(offset_s)).unwrap();
    assert_eq!(aligned.dropped_reference_gap, 0);
    let mut kept = 0;
    for (i, &t) in vector_time_s.iter().enumerate() {
        if let Some(f) = aligned.reference_nt(i) {
            assert!((f - (48_000.0 + 0.5 * t)).abs() < 1e-8);
            kept += 1;
        }
    }
    assert_eq!(kept, aligned.kept());
    // Shifted span [0.3 + 0.75, 188.4 + 0.75]: samples from 1.5 s on are inside up to 189.15 s.
    let expected_outside = vector_time_s.iter().filter(|&&t| t > 189.15).count();
    assert_eq!(aligned.dropped_outside_reference, expected_outside);
}

#[test]
fn span_and_gap_drops_are_counted() {
    let mut lab = simulate(&lab_config().with_attitude_count(10));
    let offset = lab.truth.clock_offset_s;
    let end_s = lab.session.vector.time_s[lab.session.vector.time_s.len() - 1];
    // Cut a 30 s hole in the reference (vector clock 60–90 s), and 5 s at both ends.
    let reference = lab.session.reference.as_mut().unwrap();
    let keep: Vec<bool> = reference
        .time_s
        .iter()
        .map(|&t| {
            !(60.0..90.0).contains(&(t - offset)) && (5.0..end_s - 5.0).contains(&(t - offset))
        })
        .collect();
    let mut k = keep.iter();
    reference.time_s.retain(|_| *k.next().unwrap());
    let mut k = keep.iter();
    reference.field_nt.retain(|_| *k.next().unwrap());

    let (first, last) = (
        reference.time_s[0] - offset,
        reference.time_s[reference.time_s.len() - 1] - offset,
    );
    let gap_start = reference
        .time_s
        .iter()
        .map(|&t| t - offset)
        .filter(|&t| t < 60.0)
        .fold(f64::MIN, f64::max);
    let gap_end = reference
        .time_s
        .iter()
        .map(|&t| t - offset)
        .find(|&t| t >= 90.0)
        .unwrap();
    let times = &lab.session.vector.time_s;
    let expected_outside = times.iter().filter(|&&t| t < first || t > last).count();
    let expected_gap = times
        .iter()
        .filter(|&&t| t >= gap_start && t < gap_end)
        .count();

    let aligned = align_reference(
        times,
        lab.session.reference.as_ref().unwrap(),
        &timing_with_offset(offset),
    )
    .unwrap();
    assert_eq!(aligned.dropped_outside_reference, expected_outside);
    assert_eq!(aligned.dropped_reference_gap, expected_gap);
    assert_eq!(
        aligned.kept(),
        times.len() - expected_outside - expected_gap
    );
    println!(
        "drops: {} outside the reference span, {} in the 30 s gap, {} kept of {}",
        expected_outside,
        expected_gap,
        aligned.kept(),
        times.len()
    );
}

#[test]
fn the_clock_offset_is_applied_with_the_right_sign() {
    let mut config = lab_config();
    config.reference.clock_offset_s = 3.0;
    config.ambient.drift = drift(6.0, 40.0);
    let lab = simulate(&config);
    let reference = lab.session.reference.as_ref().unwrap();
    let times = &lab.session.vector.time_s;
    let error_rms = |offset: f64| {
        let aligned = align_reference(times, reference, &timing_with_offset(offset)).unwrap();
        rms((0..times.len())
            .filter_map(|i| Some(aligned.reference_nt(i)? - true_magnitude_nt(&lab, times[i]))))
    };
    let (right, none, wrong) = (error_rms(3.0), error_rms(0.0), error_rms(-3.0));
    println!(
        "interpolated reference − truth, rms: offset +3 s {right:.3} nT, 0 s {none:.3} nT, −3 s {wrong:.3} nT"
    );
    assert!(right < 0.35, "{right}");
    assert!(none > right && wrong > none, "{right} {none} {wrong}");
}

#[test]
fn interpolated_reference_error_against_truth() {
    let lab = simulate(&lab_config());
    let reference = lab.session.reference.as_ref().unwrap();
    let times = &lab.session.vector.time_s;
    let aligned = align_reference(
        times,
        reference,
        &timing_with_offset(lab.truth.clock_offset_s),
    )
    .unwrap();
    let error = rms((0..times.len())
        .filter_map(|i| Some(aligned.reference_nt(i)? - true_magnitude_nt(&lab, times[i]))));
    println!(
        "interpolated reference − truth: {error:.3} nT rms (reference noise {} nT, {} of {} samples kept)",
        lab.truth.reference_noise_nt,
        aligned.kept(),
        times.len()
    );
    // Linear interpolation of white noise: rms between σ/√2·… and σ (2/3 of the variance on average).
    assert!(error < lab.truth.reference_noise_nt && error > 0.7 * lab.truth.reference_noise_nt);
}

// ---------------------------------------------------------------- clock offset estimate

#[test]
fn the_estimate_recovers_a_known_offset_within_its_sigma() {
    let mut z = Vec::new();
    for seed in 1..=12 {
        let offset_s = -2.0 + 0.37 * seed as f64;
        let mut config = lab_config().with_seed(seed);
        config.reference.clock_offset_s = offset_s;
        let lab = simulate(&config);
        let modulus = calibrated_modulus(&lab, 0);
        let estimate = estimate_clock_offset(
            &lab.session.vector.time_s,
            &modulus,
            lab.session.reference.as_ref().unwrap(),
            (-6.0, 6.0),
        )
        .unwrap();
        let error = estimate.offset_s - offset_s;
        println!(
            "seed {seed:2}: true {offset_s:+.3} s, estimate {:+.4} ± {:.4} s (error {:+.4} s, {:+.2} σ), \
             {} epochs, residual {:.3} nT, reference std {:.2} nT",
            estimate.offset_s,
            estimate.std_error_s,
            error,
            error / estimate.std_error_s,
            estimate.epochs_used,
            estimate.rms_residual_nt,
            estimate.reference_std_nt
        );
        assert!(
            error.abs() < 3.5 * estimate.std_error_s,
            "seed {seed}: {estimate:?}"
        );
        assert!(estimate.std_error_s < 0.2);
        z.push(error / estimate.std_error_s);
    }
    let z_rms = rms(z.into_iter());
    println!("rms of (estimate − truth)/σ over 12 seeds: {z_rms:.2} (1 if σ is honest)");
    assert!(z_rms < 2.0);
}

#[test]
fn the_estimate_refuses_a_field_without_variation() {
    let mut config = lab_config();
    config.ambient.drift = drift(0.0, 60.0);
    let lab = simulate(&config);
    let modulus = calibrated_modulus(&lab, 0);
    let result = estimate_clock_offset(
        &lab.session.vector.time_s,
        &modulus,
        lab.session.reference.as_ref().unwrap(),
        (-6.0, 6.0),
    );
    println!("constant field: {result:?}");
    assert!(matches!(
        result,
        Err(ClockOffsetError::FieldTooQuiet { .. }
            | ClockOffsetError::Undetermined { .. }
            | ClockOffsetError::AtSearchBoundary { .. })
    ));
}

#[test]
fn a_slow_drift_alone_gives_a_wide_sigma_or_a_refusal() {
    let mut config = lab_config();
    config.ambient.drift = drift(3.0, 900.0);
    let lab = simulate(&config);
    let modulus = calibrated_modulus(&lab, 0);
    let result = estimate_clock_offset(
        &lab.session.vector.time_s,
        &modulus,
        lab.session.reference.as_ref().unwrap(),
        (-6.0, 6.0),
    );
    println!("3 nT slow drift only: {result:?}");
    if let Ok(estimate) = result {
        assert!((estimate.offset_s - lab.truth.clock_offset_s).abs() < 3.5 * estimate.std_error_s);
        assert!(estimate.std_error_s > 0.2);
    }
}

// ---------------------------------------------------------------- plateau detection

fn check_detection(config: &LabConfig, spec: &PlateauSpec) -> (usize, f64) {
    let lab = simulate(config);
    let plateaus = detect_plateaus(&lab.session.vector, spec).unwrap();
    for p in &plateaus {
        let inside_a_dwell = lab
            .truth
            .dwells
            .iter()
            .any(|d| d.start_s <= p.start_s && p.end_s <= d.end_s);
        assert!(inside_a_dwell, "plateau {p:?} includes move samples");
    }
    let used: f64 = plateaus.iter().map(|p| p.duration_s()).sum();
    let dwelt: f64 = lab.truth.dwells.iter().map(|d| d.end_s - d.start_s).sum();
    assert_eq!(plateaus.len(), lab.truth.dwells.len(), "config {config:?}");
    (plateaus.len(), used / dwelt)
}

#[test]
fn plateaus_match_the_dwells_across_rates_noises_and_dwell_lengths() {
    let spec = PlateauSpec::default();
    let case = |seed: u64, rate_hz: f64, noise_nt: f64, dwell_s: f64, move_s: f64| {
        let mut config = lab_config().with_seed(seed);
        config.fluxgate.rate_hz = rate_hz;
        config.fluxgate.noise_nt = noise_nt;
        config.turntable.dwell_s = dwell_s;
        config.turntable.move_s = move_s;
        config
    };
    let cases = [
        ("25 Hz, 0.2 nT, dwells 15 s", lab_config()),
        ("10 Hz, 1 nT, dwells 5 s", case(2, 10.0, 1.0, 5.0, 4.0)),
        (
            "100 Hz, 0.1 nT, dwells 25 s, 1 probe, 30 attitudes",
            case(3, 100.0, 0.1, 25.0, 4.0)
                .with_probe_count(1)
                .with_attitude_count(30),
        ),
        (
            "10 Hz, 1 nT, dwells 5 s, fast moves (1.5 s)",
            case(4, 10.0, 1.0, 5.0, 1.5),
        ),
    ];
    for (name, config) in cases {
        let (found, fraction) = check_detection(&config, &spec);
        println!(
            "{name}: {found} plateaus = dwells, none includes a move; {:.0} % of dwell time kept",
            100.0 * fraction
        );
    }
}

fn one_probe(time_s: Vec<f64>, field: impl Fn(f64) -> [f64; 3]) -> VectorStream {
    let field_nt = time_s.iter().map(|&t| field(t)).collect();
    VectorStream {
        time_s,
        probes: vec![ProbeStream {
            name: "p".into(),
            position_m: [0.0; 3],
            field_nt,
            temperature_c: None,
        }],
    }
}

#[test]
fn edge_cases_give_empty_results_not_panics() {
    let spec = PlateauSpec::default();
    // Empty stream, one sample, two samples.
    for n in 0..3 {
        let vector = one_probe((0..n).map(|i| i as f64).collect(), |_| [1.0, 2.0, 3.0]);
        assert_eq!(detect_plateaus(&vector, &spec).unwrap(), vec![]);
    }
    // All static: one plateau, trimmed by half a window at both ends.
    let vector = one_probe((0..600).map(|i| 0.04 * i as f64).collect(), |_| {
        [30_000.0, -5_000.0, 40_000.0]
    });
    let plateaus = detect_plateaus(&vector, &spec).unwrap();
    assert_eq!(plateaus.len(), 1);
    assert!(
        (plateaus[0].start_s - 0.5).abs() < 0.05
            && (plateaus[0].end_s - (23.96 - 0.5)).abs() < 0.05
    );
    // All moving: a continuous rotation at 10 °/s.
    let vector = one_probe((0..600).map(|i| 0.04 * i as f64).collect(), |t| {
        let a = t * 10f64.to_radians();
        [48_000.0 * a.cos(), 48_000.0 * a.sin(), 1_000.0]
    });
    assert!(detect_plateaus(&vector, &spec).unwrap().is_empty());
    // Window longer than the stream.
    let vector = one_probe((0..50).map(|i| 0.04 * i as f64).collect(), |_| {
        [1.0, 2.0, 3.0]
    });
    let long = PlateauSpec {
        window_s: 10.0,
        ..spec.clone()
    };
    assert!(detect_plateaus(&vector, &long).unwrap().is_empty());
    // A slow creep (0.005 °/s) under the default threshold is static; the same at 1 °/s is not.
    let creep = |rate_deg_s: f64| {
        one_probe((0..1000).map(|i| 0.04 * i as f64).collect(), move |t| {
            let a = t * rate_deg_s.to_radians();
            [48_000.0 * a.cos(), 48_000.0 * a.sin(), 1_000.0]
        })
    };
    assert!(detect_plateaus(&creep(1.0), &spec).unwrap().is_empty());
    assert_eq!(detect_plateaus(&creep(0.005), &spec).unwrap().len(), 1);
}

// ---------------------------------------------------------------- fit samples

fn prepare(lab: &LabSimulation, mode: SampleMode) -> fluxcal_prep::FitSamples {
    let plateaus = PlateauSpec {
        mode,
        ..PlateauSpec::default()
    };
    prepare_fit_samples(
        &lab.session,
        &timing_with_offset(lab.truth.clock_offset_s),
        &plateaus,
    )
    .unwrap()
}

#[test]
fn the_three_modes_give_the_same_rows_for_every_probe() {
    let lab = simulate(&lab_config());
    for mode in [
        SampleMode::Plateaus,
        SampleMode::StaticSamples,
        SampleMode::All,
    ] {
        let samples = prepare(&lab, mode);
        let r = &samples.report;
        println!("{mode:?}: {r:?}");
        assert_eq!(samples.probes.len(), 2);
        for probe in &samples.probes {
            assert_eq!(probe.vector_nt.len(), r.samples_fitted);
            assert_eq!(probe.reference_nt, samples.probes[0].reference_nt);
            assert_eq!(probe.cluster.is_some(), mode != SampleMode::Plateaus);
        }
        assert_eq!(r.plateaus_found, 50);
        assert_eq!(samples.plateau_means.len(), 50);
        let kept = r.samples_read - r.dropped_outside_reference - r.dropped_reference_gap;
        match mode {
            SampleMode::Plateaus => assert_eq!(r.samples_fitted, 50 - r.plateaus_without_reference),
            SampleMode::StaticSamples => assert_eq!(r.samples_fitted, kept - r.dropped_moving),
            SampleMode::All => assert_eq!(r.samples_fitted, kept),
            SampleMode::Auto => panic!("the report names the mode used, never Auto"),
        }
    }
}

#[test]
fn plateau_rows_carry_the_ambient_magnitude() {
    let lab = simulate(&lab_config());
    let samples = prepare(&lab, SampleMode::Plateaus);
    let modulus = |p: usize, bm: &[f64; 3]| {
        let bt = lab.truth.probes[p].model.correct(bm);
        (bt[0] * bt[0] + bt[1] * bt[1] + bt[2] * bt[2]).sqrt()
    };
    let with_reference: Vec<_> = samples
        .plateau_means
        .iter()
        .filter_map(|m| Some((m, m.reference.as_ref()?)))
        .collect();
    assert_eq!(with_reference.len(), 50);
    let mean_count = with_reference
        .iter()
        .map(|(_, r)| r.count as f64)
        .sum::<f64>()
        / 50.0;
    // The reference of a row against the truth at its epochs: the reference noise, averaged.
    let reference = lab.session.reference.as_ref().unwrap();
    let offset = lab.truth.clock_offset_s;
    let reference_error = rms(with_reference.iter().map(|(m, r)| {
        let epochs: Vec<f64> = reference
            .time_s
            .iter()
            .map(|t| t - offset)
            .filter(|&t| m.plateau.contains_time(t))
            .collect();
        let truth = epochs
            .iter()
            .map(|&t| true_magnitude_nt(&lab, t))
            .sum::<f64>()
            / epochs.len() as f64;
        r.field_nt - truth
    }));
    // The fit residual with the true calibration: time-matched means, and whole-plateau means.
    let matched = rms(with_reference
        .iter()
        .map(|(m, r)| r.field_nt - modulus(0, &m.matched_vector_nt[0])));
    let whole = rms(with_reference
        .iter()
        .map(|(m, r)| r.field_nt - modulus(0, &m.vector_nt[0])));
    println!(
        "Plateaus rows ({mean_count:.1} raw epochs each): reference − truth {reference_error:.3} nT rms; \
         residual with the true calibration {matched:.3} nT rms (time-matched vector means), \
         {whole:.3} nT rms (whole-plateau means)"
    );
    let expected = lab.truth.reference_noise_nt / mean_count.sqrt();
    assert!(reference_error < 1.5 * expected && matched < 1.5 * expected);
    assert!(matched < whole);
    // The calibrated mean vectors of the two probes have the same magnitude at each plateau.
    for m in &samples.plateau_means {
        assert!((modulus(0, &m.vector_nt[0]) - modulus(1, &m.vector_nt[1])).abs() < 0.2);
    }
}

#[test]
fn a_session_without_reference_is_refused() {
    let mut lab = simulate(&lab_config().with_attitude_count(5));
    lab.session.reference = None;
    let result = prepare_fit_samples(
        &lab.session,
        &TimingSpec::default(),
        &PlateauSpec::default(),
    );
    assert_eq!(result, Err(PrepareError::NoReference));
}

/// The measurement behind the default mode. With the true calibration, the fit residual
/// `F − |Bt|` is pure noise; a one-parameter "fit" of its mean shows, per mode, the spread of the
/// estimate across seeds against the standard error a solver would quote: plain (rows independent)
/// and cluster-robust (clusters = reference intervals).
#[test]
fn which_mode_gives_honest_standard_errors() {
    let seed_count: u64 = std::env::var("FLUXCAL_MC_SEEDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let seeds = 1..=seed_count;
    for mode in [
        SampleMode::Plateaus,
        SampleMode::StaticSamples,
        SampleMode::All,
    ] {
        let (mut estimates, mut plain, mut clustered, mut rows) =
            (Vec::new(), Vec::new(), Vec::new(), 0);
        for seed in seeds.clone() {
            let lab = simulate(
                &lab_config()
                    .with_seed(seed)
                    .with_probe_count(1)
                    .with_attitude_count(30),
            );
            let samples = prepare(&lab, mode);
            let probe = &samples.probes[0];
            let residual: Vec<f64> = probe
                .vector_nt
                .iter()
                .zip(&probe.reference_nt)
                .map(|(bm, f)| {
                    let bt = lab.truth.probes[0].model.correct(bm);
                    f - (bt[0] * bt[0] + bt[1] * bt[1] + bt[2] * bt[2]).sqrt()
                })
                .collect();
            let n = residual.len() as f64;
            let mean = residual.iter().sum::<f64>() / n;
            let variance = residual.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0);
            estimates.push(mean);
            plain.push((variance / n).sqrt());
            if let Some(cluster) = &probe.cluster {
                let mut sums = std::collections::BTreeMap::<u32, f64>::new();
                for (r, &c) in residual.iter().zip(cluster) {
                    *sums.entry(c).or_default() += r - mean;
                }
                clustered.push((sums.values().map(|s| s * s).sum::<f64>()).sqrt() / n);
            }
            rows += residual.len();
        }
        let k = estimates.len() as f64;
        let grand = estimates.iter().sum::<f64>() / k;
        let spread =
            (estimates.iter().map(|e| (e - grand).powi(2)).sum::<f64>() / (k - 1.0)).sqrt();
        let quoted = plain.iter().sum::<f64>() / k;
        let quoted_cluster = if clustered.is_empty() {
            f64::NAN
        } else {
            clustered.iter().sum::<f64>() / k
        };
        println!(
            "{mode:?}: {:.0} rows/session; spread of the mean over seeds {spread:.4} nT; plain σ {quoted:.4} nT \
             (ratio {:.2}); cluster-robust σ {quoted_cluster:.4} nT (ratio {:.2})",
            rows as f64 / k,
            spread / quoted,
            spread / quoted_cluster
        );
        if mode == SampleMode::Plateaus {
            // Honest within the precision of a 20-seed spread (±~30 %).
            assert!(
                (0.6..1.6).contains(&(spread / quoted)),
                "{spread} vs {quoted}"
            );
        } else {
            // Per-sample rows share the reference's noise: the plain σ is far too small.
            assert!(spread / quoted > 3.0, "{spread} vs {quoted}");
            // Cluster ids (blocks of reference intervals) restore an honest σ.
            assert!(
                (0.6..1.6).contains(&(spread / quoted_cluster)),
                "{spread} vs {quoted_cluster}"
            );
        }
    }
}
