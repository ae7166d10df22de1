//! The real MEMS and IMU recordings of tests/data/real through the binary, as a user runs them:
//! `fluxcal fit FILE.csv --sensor mems --out CAL.json` (with `--units counts` for the file in
//! counts) reaches the independent fit's after-rms within 1 % and writes the profile (and the
//! counts) into the calibration file; without `--sensor mems` the run stops naming it; without
//! `--units counts` the counts file stops naming the unit it looks like.

use crate::common::*;

use std::path::PathBuf;

use fluxcal::calfile::CalibrationFile;
use fluxcal::model::Units;

fn data(file: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/real")
        .join(file)
        .to_string_lossy()
        .into_owned()
}

/// (file, extra flags, the independent fit's after-rms in the file's units; README table).
const CASES: [(&str, &[&str], f64); 4] = [
    ("broad_02_slow_rotation.csv", &[], 772.5),
    ("broad_02_slow_rotation_avg10.csv", &[], 546.8),
    ("ck_acc_mag_log.csv", &[], 387.9),
    ("bazhin_mag_out_counts.csv", &["--units", "counts"], 3.55),
];

#[test]
fn fit_with_the_mems_profile_reaches_the_independent_fit() {
    let dir = tempfile::tempdir().unwrap();
    for (file, extra, independent) in CASES {
        let input = data(file);
        let mut args = vec![
            "fit",
            input.as_str(),
            "--sensor",
            "mems",
            "--out",
            "cal.json",
        ];
        args.extend_from_slice(extra);
        args.push("--force");
        let o = fluxcal(&args, dir.path());
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        assert!(stdout(&o).contains("is constant"), "{}", stdout(&o));
        let cal = CalibrationFile::load(&dir.path().join("cal.json")).unwrap();
        let entry = &cal.sensors[0];
        let ratio = entry.residual.rms_nt / independent;
        println!(
            "{file}: after rms {:.4} (independent {independent}, ratio {ratio:.5})",
            entry.residual.rms_nt
        );
        assert!(
            (ratio - 1.0).abs() <= 0.01,
            "{file}: {}",
            entry.residual.rms_nt
        );
        assert_eq!(entry.sensor.as_deref(), Some("mems"));
        let counts = extra.contains(&"counts");
        assert_eq!(entry.units, counts.then_some(Units::Counts));
    }
}

#[test]
fn the_default_profile_refuses_them_and_names_mems() {
    let dir = tempfile::tempdir().unwrap();
    for (file, extra, _) in CASES {
        let input = data(file);
        let mut args = vec!["fit", input.as_str(), "--out", "cal.json"];
        args.extend_from_slice(extra);
        let o = fluxcal(&args, dir.path());
        let message = stderr(&o);
        assert!(!o.status.success(), "{file} accepted");
        assert!(message.contains("--sensor mems"), "{file}: {message}");
        assert!(!dir.path().join("cal.json").exists());
    }
}

#[test]
fn counts_without_units_stop_naming_the_unit() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("bazhin_mag_out_counts.csv");
    let o = fluxcal(
        &["fit", &input, "--sensor", "mems", "--out", "cal.json"],
        dir.path(),
    );
    let message = stderr(&o);
    assert!(!o.status.success());
    assert!(message.contains("--units counts"), "{message}");
    assert!(!dir.path().join("cal.json").exists());
}

/// The same readings in nT, µT and gauss: declared, they give one calibration (in nT); undeclared,
/// the µT and gauss files stop naming their unit.
#[test]
fn units_are_converted_once_and_undeclared_ones_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let nt = paired_text(&grid(), 48_000.0);
    let scaled = |divisor: f64| -> String {
        let mut out = String::from("x,y,z,F\n");
        for line in nt.lines().skip(1) {
            let v: Vec<String> = line
                .split(',')
                .map(|s| format!("{:?}", s.parse::<f64>().unwrap() / divisor))
                .collect();
            out.push_str(&v.join(","));
            out.push('\n');
        }
        out
    };
    std::fs::write(dir.path().join("nt.csv"), &nt).unwrap();
    std::fs::write(dir.path().join("ut.csv"), scaled(1e3)).unwrap();
    std::fs::write(dir.path().join("g.csv"), scaled(1e5)).unwrap();
    let o = fluxcal(&["fit", "nt.csv", "--out", "nt.json"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let reference = CalibrationFile::load(&dir.path().join("nt.json")).unwrap();
    for (file, units, looks) in [("ut.csv", "uT", "µT"), ("g.csv", "G", "gauss")] {
        let out = format!("{file}.json");
        let o = fluxcal(&["fit", file, "--out", &out], dir.path());
        let message = stderr(&o);
        assert!(!o.status.success(), "{file}");
        assert!(
            message.contains(&format!("looks like {looks}: add --units {units}")),
            "{message}"
        );
        assert!(!dir.path().join(&out).exists(), "nothing written");
        let o = fluxcal(&["fit", file, "--units", units, "--out", &out], dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let cal = CalibrationFile::load(&dir.path().join(&out)).unwrap();
        let (a, b) = (&cal.sensors[0], &reference.sensors[0]);
        for i in 0..3 {
            assert!((a.scale[i] - b.scale[i]).abs() < 1e-9, "{file}: {a:?}");
            assert!((a.offset[i] - b.offset[i]).abs() < 1e-5, "{file}: {a:?}");
        }
        assert_eq!(a.units, None, "converted to nT");
    }
    // --field is in the file's units too.
    let o = fluxcal(
        &["fit", "nt.csv", "--field", "48", "--out", "y.json"],
        dir.path(),
    );
    assert!(stderr(&o).contains("--units uT"), "{}", stderr(&o));
}
