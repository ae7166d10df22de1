//! The wiring check in noise units (`fluxcal::wiring`), on simulated four-probe sessions of three
//! kinds: turntable dwells with fluxgates of 0.1 nT and of 1 nT noise (plateau means), and a
//! continuously tumbled bar with MEMS-level noise (500 nT per axis, 1 % of the field; every sample,
//! synchronous alignment). In each, the probes wired right stay within a few noise units and pass,
//! and every single swap and inversion of probe p3's axes is refused as miswired, with the fault
//! named and the rewiring that undoes it. `--nocapture` prints the statistics.

use fluxcal::PipelineError;
use fluxcal::model::Mat3;
use fluxcal::model::linalg::mat_vec;
use fluxcal::pipeline::{CalibrateOptions, calibrate_session};
use fluxcal::prep::{SampleMode, SensorClass};
use fluxcal::sim::{LabConfig, simulate_lab};
use fluxcal::solve::{FitOptions, SensorProfile};
use fluxcal::wiring::{FAULT_NOISE_FACTOR, WiringFault, wiring_statistics};

/// The six single faults: (words of the message, the wiring matrix `W`, `wired = W · right`).
fn single_faults() -> Vec<(&'static str, Mat3)> {
    let swap = |a: usize, b: usize| {
        let mut m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        m.swap(a, b);
        m
    };
    let invert = |a: usize| {
        let mut m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        m[a][a] = -1.0;
        m
    };
    vec![
        ("x and y swapped", swap(0, 1)),
        ("x and z swapped", swap(0, 2)),
        ("y and z swapped", swap(1, 2)),
        ("x inverted", invert(0)),
        ("y inverted", invert(1)),
        ("z inverted", invert(2)),
    ]
}

struct Case {
    name: &'static str,
    config: LabConfig,
    options: CalibrateOptions,
}

fn cases() -> Vec<Case> {
    let fluxgate = |noise_nt: f64| {
        // 50 dwells, 10 000 samples per probe at 25 Hz.
        let mut config = LabConfig::default_gradiometer()
            .with_samples_per_probe(10_000)
            .with_seed(3);
        config.fluxgate.noise_nt = noise_nt;
        config
    };
    let mut mems = LabConfig::continuous_gradiometer()
        .with_samples_per_probe(3000)
        .with_seed(4);
    mems.fluxgate.noise_nt = 500.0;
    let quick = CalibrateOptions {
        bootstrap_replicates: 0,
        ..CalibrateOptions::default()
    };
    vec![
        Case {
            name: "fluxgate 0.1 nT, dwells",
            config: fluxgate(0.1),
            options: quick.clone(),
        },
        Case {
            name: "fluxgate 1 nT, dwells",
            config: fluxgate(1.0),
            options: quick.clone(),
        },
        Case {
            name: "MEMS 500 nT, tumbled",
            config: mems,
            options: CalibrateOptions {
                fit: FitOptions {
                    plausibility: Some(SensorProfile::Mems.plausibility()),
                    ..FitOptions::default()
                },
                ..quick
            },
        },
    ]
}

fn show(case: &str, w: &fluxcal::wiring::ProbeWiring) {
    println!(
        "{case:<24} {:<16} p{}: residual {:>10.3} nT = {:>9.1} noise units of {:.3} nT; \
         best rewiring {:>10.3} nT (gain {:.1})",
        "wired right",
        w.probe + 1,
        w.diagnosis.residual_nt,
        w.residual_in_noise(),
        w.noise_nt,
        w.diagnosis.fixed_residual_nt,
        w.fix_gain()
    );
}

#[test]
fn probes_wired_right_pass_and_every_single_fault_is_named_in_noise_units() {
    for case in cases() {
        let mut sim = simulate_lab(&case.config).expect("a valid configuration");
        if case.name.starts_with("MEMS") {
            sim.session.spec.sensor = Some(SensorClass::Mems);
        }
        let result = calibrate_session(&sim.session, &case.options)
            .unwrap_or_else(|e| panic!("{}: wired right, refused: {e}", case.name));
        let mode = result.prepare.mode;
        let expected = if case.name.starts_with("MEMS") {
            SampleMode::All
        } else {
            SampleMode::Plateaus
        };
        assert_eq!(mode, expected, "{}", case.name);
        let stats = wiring_statistics(&result.fits, &result.aligner_input_nt, 0);
        assert_eq!(stats.len(), 3, "{}", case.name);
        for w in &stats {
            show(case.name, w);
            // About one noise unit: the fits' σ bound the scatter of the difference.
            assert!(w.residual_in_noise() < 2.0, "{}: {w:?}", case.name);
            assert!(
                w.diagnosis.fix.is_identity() && !w.refused(),
                "{}",
                case.name
            );
        }

        for (fault, wiring) in single_faults() {
            let mut session = sim.session.clone();
            for b in &mut session.vector.probes[2].field_nt {
                *b = mat_vec(&wiring, b);
            }
            let error = calibrate_session(&session, &case.options)
                .err()
                .unwrap_or_else(|| panic!("{}: p3 with {fault} accepted", case.name));
            let PipelineError::Wiring(wiring_fault) = &error else {
                panic!("{}: p3 with {fault}: {error}", case.name);
            };
            let WiringFault::Miswired {
                probe,
                fault: named,
                mapping,
                residual_nt,
                noise_units,
                noise_nt,
                fixed_residual_nt,
                ..
            } = wiring_fault.as_ref()
            else {
                panic!("{}: p3 with {fault}: {error}", case.name);
            };
            println!(
                "{:<24} {fault:<16} p3: residual {residual_nt:>10.3} nT = {noise_units:>9.1} noise \
                 units of {noise_nt:.3} nT; rewired ({mapping}) {fixed_residual_nt:>8.3} nT",
                case.name
            );
            assert_eq!((probe.as_str(), named.as_str()), ("p3", fault), "{error}");
            assert!(*noise_units > 2.0 * FAULT_NOISE_FACTOR, "{error}");
            // Rewired, p3 is back within a few noise units.
            assert!(*fixed_residual_nt < 2.0 * noise_nt, "{error}");
        }
    }
}
