//! Real MEMS and IMU recordings (tests/data/real, provenance in its README), calibrated through
//! the library with the sensor profile that fits them: each reaches the after-rms of an
//! independent fit (scipy least squares, the README's table) within 1 %, and the default fluxgate
//! profile refuses them naming the profile that accepts them.
#![cfg(feature = "session")]

use std::path::PathBuf;

use fluxcal::model::Units;
use fluxcal::read::{PairedColumns, read_paired_in};
use fluxcal::solve::{SensorProfile, SolveError};
use fluxcal::{Fit, FitOptions, Reference, Samples, fit};

/// A recording and what the independent fit reached on it.
struct Recording {
    file: &'static str,
    units: Units,
    /// rms of `| |Bt| − F |` after the independent fit, in the file's units (README table).
    independent_after_rms: f64,
}

const RECORDINGS: [Recording; 4] = [
    Recording {
        file: "broad_02_slow_rotation.csv",
        units: Units::NanoTesla,
        independent_after_rms: 772.5,
    },
    Recording {
        file: "broad_02_slow_rotation_avg10.csv",
        units: Units::NanoTesla,
        independent_after_rms: 546.8,
    },
    Recording {
        file: "ck_acc_mag_log.csv",
        units: Units::NanoTesla,
        independent_after_rms: 387.9,
    },
    Recording {
        file: "bazhin_mag_out_counts.csv",
        units: Units::Counts,
        independent_after_rms: 3.55,
    },
];

fn path(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/real")
        .join(file)
}

/// Reads a recording and fits it with `profile`; the constant `F` column is one known field.
fn calibrate(r: &Recording, profile: SensorProfile) -> Result<Fit, SolveError> {
    let table = read_paired_in(&path(r.file), &PairedColumns::default(), false, r.units)
        .unwrap_or_else(|e| panic!("{}: {e}", r.file));
    let reference = table.reference_nt.expect("an F column");
    assert!(
        reference.iter().all(|&f| f == reference[0]),
        "{}: F is constant in these files (README)",
        r.file
    );
    let samples = Samples {
        vector_nt: &table.vector_nt,
        reference: Reference::Constant(reference[0]),
        cluster: None,
        temperature_c: None,
    };
    let options = FitOptions {
        plausibility: Some(profile.plausibility()),
        ..FitOptions::default()
    };
    fit(&samples, &options)
}

#[test]
fn each_recording_reaches_the_independent_fit_within_one_percent_with_the_mems_profile() {
    for r in &RECORDINGS {
        let f = calibrate(r, SensorProfile::Mems).unwrap_or_else(|e| panic!("{}: {e}", r.file));
        let ratio = f.after.rms_nt / r.independent_after_rms;
        println!(
            "{}: rms {:.4} → {:.4} (independent fit {}, ratio {ratio:.5}), σ̂ {:.4}, {} iterations, b {:?}",
            r.file,
            f.before.rms_nt,
            f.after.rms_nt,
            r.independent_after_rms,
            f.sigma_nt,
            f.convergence.iterations,
            f.model.offset
        );
        assert!(
            (ratio - 1.0).abs() <= 0.01,
            "{}: after rms {} vs {}",
            r.file,
            f.after.rms_nt,
            r.independent_after_rms
        );
        assert!(f.after.rms_nt < f.before.rms_nt);
    }
}

#[test]
fn the_gate_judges_the_offset_corrected_directions_of_the_ck_file() {
    let r = &RECORDINGS[2];
    let table = read_paired_in(&path(r.file), &PairedColumns::default(), false, r.units).unwrap();
    let samples = Samples {
        vector_nt: &table.vector_nt,
        reference: Reference::Constant(30_907.2),
        cluster: None,
        temperature_c: None,
    };
    let a = fluxcal::solve::assess(&samples).unwrap();
    println!(
        "CK: corrected {:?}, spread {:?}, raw {:?}",
        a.direction_eigenvalues, a.spread_eigenvalues, a.raw_direction_eigenvalues
    );
    // The raw directions crowd (smallest eigenvalue about 0.012, README); the corrected ones
    // cover the sphere (about 0.43, 0.34, 0.18).
    assert!(a.raw_direction_eigenvalues[0] < 0.02);
    assert!(a.direction_eigenvalues[0] > 0.15, "{a:?}");
    assert_eq!(a.verdict, None);
}

#[test]
fn the_fluxgate_profile_refuses_them_and_names_the_mems_profile() {
    for r in &RECORDINGS {
        match calibrate(r, SensorProfile::Fluxgate) {
            Ok(f) => panic!("{}: accepted with σ̂ {}", r.file, f.sigma_nt),
            Err(e) => {
                let message = e.to_string();
                println!("{}: {message}", r.file);
                assert!(
                    matches!(
                        e,
                        SolveError::PoorFit {
                            accepting_profile: Some(SensorProfile::Mems),
                            ..
                        } | SolveError::Implausible {
                            accepting_profile: Some(SensorProfile::Mems),
                            ..
                        }
                    ),
                    "{}: {e:?}",
                    r.file
                );
                assert!(
                    message.contains("mems sensor profile"),
                    "{}: {message}",
                    r.file
                );
            }
        }
    }
}
