//! Units and sensor profiles on sessions, through the binary: `units:` declared per source is
//! converted once and gives the nT calibration; undeclared µT stops `calibrate` and `apply`,
//! naming the unit; `--sensor mems` and `sensor: mems` reach the calibration file; a fit in
//! counts prints its table in counts.

use std::path::Path;

use crate::common::{fluxcal, refused, stderr, stdout, tmp};
use fluxcal::CalibrationFile;

/// Rewrites the CSV `from` into `to` with every column divided by `divisor`, but the first when
/// `timed` (time, s).
fn rescaled_csv(from: &Path, to: &Path, divisor: f64, timed: bool) {
    let text = std::fs::read_to_string(from).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        for (k, cell) in line.split(',').enumerate() {
            let sep = if k == 0 { "" } else { "," };
            if timed && k == 0 {
                out.push_str(cell);
            } else {
                let v: f64 = cell.parse().unwrap();
                out.push_str(&format!("{sep}{:?}", v / divisor));
            }
        }
        out.push('\n');
    }
    std::fs::write(to, out).unwrap();
}

/// The simulated lab session `dir/s` and a copy `dir/u` with both files in µT; `units` (when
/// given) is declared for both sources in the copy's description.
fn sessions_in_nt_and_ut(dir: &Path, units: Option<&str>) {
    let o = fluxcal(&["simulate", "lab", "--out-dir", "s"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir_all(dir.join("u")).unwrap();
    for file in ["fluxgates.csv", "scalar.csv"] {
        rescaled_csv(
            &dir.join("s").join(file),
            &dir.join("u").join(file),
            1_000.0,
            true,
        );
    }
    let mut spec = std::fs::read_to_string(dir.join("s/session.ron")).unwrap();
    if let Some(u) = units {
        spec = spec.replacen("time: \"t\",", &format!("time: \"t\", units: {u},"), 2);
        assert_eq!(spec.matches("units:").count(), 2, "{spec}");
    }
    std::fs::write(dir.join("u/session.ron"), spec).unwrap();
}

fn load(path: &Path) -> CalibrationFile {
    CalibrationFile::load(path).unwrap()
}

#[test]
fn declared_microtesla_sessions_calibrate_as_in_nanotesla() {
    let (_guard, dir) = tmp();
    let dir = dir.as_path();
    sessions_in_nt_and_ut(dir, Some("uT"));
    for (session, out) in [("s/session.ron", "nt.json"), ("u/session.ron", "ut.json")] {
        let o = fluxcal(&["calibrate", session, "--out", out], dir);
        assert!(o.status.success(), "{session}: {}", stderr(&o));
    }
    let (nt, ut) = (load(&dir.join("nt.json")), load(&dir.join("ut.json")));
    for (a, b) in nt.sensors.iter().zip(&ut.sensors) {
        let params = |s: &fluxcal::calfile::SensorCalibration| -> Vec<f64> {
            [s.scale, s.theta, s.offset].concat()
        };
        let (pa, pb) = (params(a), params(b));
        for i in 0..9 {
            // Values printed to 17 digits, divided and multiplied by 1000: rounding only.
            let tolerance = if i >= 6 { 1e-6 } else { 1e-10 };
            assert!(
                (pa[i] - pb[i]).abs() <= tolerance,
                "{} parameter {i}: {} vs {}",
                a.name,
                pa[i],
                pb[i]
            );
        }
        assert_eq!(b.units, None, "converted to nT where read");
    }
}

#[test]
fn undeclared_microtesla_stops_calibrate_naming_the_unit() {
    let (_guard, dir) = tmp();
    let dir = dir.as_path();
    sessions_in_nt_and_ut(dir, None);
    refused(
        &["calibrate", "u/session.ron", "--out", "cal.json"],
        dir,
        &["units: uT", "outside 1000–100000 nT"],
    );
}

/// `units:` declared on the nT session `dir/s`: for the first `sources` of its two (vector,
/// scalar), into `dir/s/NAME`.
fn declared_on_nt(dir: &Path, name: &str, sources: usize) {
    let spec = std::fs::read_to_string(dir.join("s/session.ron")).unwrap();
    let spec = spec.replacen("time: \"t\",", "time: \"t\", units: uT,", sources);
    assert_eq!(spec.matches("units:").count(), sources, "{spec}");
    std::fs::write(dir.join("s").join(name), spec).unwrap();
}

#[test]
fn declared_units_that_cannot_be_right_stop_calibrate_naming_the_source() {
    let (_guard, dir) = tmp();
    let dir = dir.as_path();
    sessions_in_nt_and_ut(dir, None);
    // Both sources declared µT but in nT: a 50 mT field, which no magnetometer reads.
    declared_on_nt(dir, "both.ron", 2);
    refused(
        &["calibrate", "s/both.ron", "--out", "cal.json"],
        dir,
        &[
            "units: uT puts the reference's median field at ",
            "e7 nT, outside 100–1e6 nT",
            "looks like nT",
        ],
    );
    // Only the vector source declared µT: the probes read 1000× the reference's field.
    declared_on_nt(dir, "vector.ron", 1);
    refused(
        &["calibrate", "s/vector.ron", "--out", "cal.json"],
        dir,
        &[
            "probe p1's median |B|",
            "× the reference's",
            "the vector source looks like nT, not uT",
        ],
    );
    // The vector file in µT against the nT reference, nothing declared.
    let spec = std::fs::read_to_string(dir.join("s/session.ron")).unwrap();
    let spec = spec.replacen("\"fluxgates.csv\"", "\"../u/fluxgates.csv\"", 1);
    std::fs::write(dir.join("s/mixed.ron"), spec).unwrap();
    let msg = refused(
        &["calibrate", "s/mixed.ron", "--out", "cal.json"],
        dir,
        &[
            "nT is 1/",
            " of the reference's",
            "the vector source looks like uT, not nT",
        ],
    );
    assert!(!msg.contains("hint: check --field"), "{msg}");
}

#[test]
fn apply_to_an_undeclared_microtesla_survey_stops_naming_the_unit() {
    let (_guard, dir) = tmp();
    let dir = dir.as_path();
    sessions_in_nt_and_ut(dir, None);
    let o = fluxcal(&["calibrate", "s/session.ron", "--out", "cal.json"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let message = refused(
        &[
            "apply",
            "cal.json",
            "--session",
            "u/session.ron",
            "--out",
            "out.csv",
        ],
        dir,
        &["p1", "looks like uT", "units: uT"],
    );
    assert!(!message.contains("::"), "{message}");

    // Declared, the same survey applies, and its totals are the nT survey's.
    let spec = std::fs::read_to_string(dir.join("u/session.ron")).unwrap();
    let declared = spec.replacen("time: \"t\",", "time: \"t\", units: uT,", 1);
    std::fs::write(dir.join("u/survey.ron"), declared).unwrap();
    for (session, out) in [("u/survey.ron", "ut.csv"), ("s/session.ron", "nt.csv")] {
        let o = fluxcal(
            &["apply", "cal.json", "--session", session, "--out", out],
            dir,
        );
        assert!(o.status.success(), "{session}: {}", stderr(&o));
    }
    let column = |file: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let k = header.iter().position(|h| h.starts_with("p1_f")).unwrap();
        lines
            .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
            .collect()
    };
    let (ut, nt) = (column("ut.csv"), column("nt.csv"));
    assert_eq!(ut.len(), nt.len());
    let worst = ut
        .iter()
        .zip(&nt)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "total field differs by {worst} nT");
}

#[test]
fn the_sensor_profile_reaches_the_calibration_file() {
    let (_guard, dir) = tmp();
    let dir = dir.as_path();
    sessions_in_nt_and_ut(dir, None);
    let spec = std::fs::read_to_string(dir.join("s/session.ron")).unwrap();
    let (open, rest) = spec.split_once('(').unwrap();
    std::fs::write(
        dir.join("s/mems.ron"),
        format!("{open}(\n    sensor: mems,{rest}"),
    )
    .unwrap();
    let runs: [(&[&str], Option<&str>); 3] = [
        (
            &["calibrate", "s/session.ron", "--out", "a.json"],
            Some("fluxgate"),
        ),
        (
            &[
                "calibrate",
                "s/session.ron",
                "--sensor",
                "mems",
                "--out",
                "b.json",
            ],
            Some("mems"),
        ),
        (
            &["calibrate", "s/mems.ron", "--out", "c.json"],
            Some("mems"),
        ),
    ];
    for (args, profile) in runs {
        let o = fluxcal(args, dir);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let cal = load(&dir.join(args[args.len() - 1]));
        for s in &cal.sensors {
            assert_eq!(s.sensor.as_deref(), profile, "{args:?}");
        }
    }
}

#[test]
fn a_fit_in_counts_prints_its_table_in_counts() {
    let (_guard, dir) = tmp();
    let dir = dir.as_path();
    let o = fluxcal(&["simulate", "paper", "--out-dir", "p"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    // 1 count = 0.1 nT: the file's numbers, field included, are ten times the nT ones.
    rescaled_csv(
        &dir.join("p/paper.csv"),
        &dir.join("counts.csv"),
        0.1,
        false,
    );
    let o = fluxcal(
        &[
            "fit",
            "counts.csv",
            "--units",
            "counts",
            "--out",
            "cal.json",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("residual σ") && out.contains("counts;"),
        "{out}"
    );
    assert!(!out.contains(" nT"), "no nT in a table of counts: {out}");
    assert_eq!(
        load(&dir.join("cal.json")).sensors[0].units,
        Some(fluxcal::model::Units::Counts)
    );
}
