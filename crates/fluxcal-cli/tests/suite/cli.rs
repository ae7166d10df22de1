//! The `fluxcal` binary as a user runs it: exit codes, messages, and what is (not) written.

use std::process::Command;

use crate::common::{fluxcal, grid, paired_csv, stderr, stdout, tmp};

#[test]
fn fit_recovers_table1_and_writes_json_and_ron() {
    let (_guard, dir) = tmp();
    paired_csv(&dir.join("s.csv"), &grid(), 5000.0);
    for out in ["cal.json", "cal.ron"] {
        let o = fluxcal(&["fit", "s.csv", "--out", out], &dir);
        assert!(o.status.success(), "{}", stderr(&o));
        let cal = fluxcal::calfile::CalibrationFile::load(&dir.join(out)).unwrap();
        let s = &cal.sensors[0];
        assert_eq!(s.name, "s");
        assert!((s.scale[0] - 1.00566).abs() < 1e-9 && (s.offset[0] - 130.242).abs() < 1e-6);
        assert!(stdout(&o).contains("kx") && stdout(&o).contains("before"));
    }
}

#[test]
fn known_constant_field_replaces_the_reference_column() {
    let (_guard, dir) = tmp();
    paired_csv(&dir.join("s.csv"), &grid(), 5000.0);
    let text = std::fs::read_to_string(dir.join("s.csv")).unwrap();
    let no_ref: String = text
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect();
    std::fs::write(dir.join("v.csv"), no_ref).unwrap();
    let o = fluxcal(
        &["fit", "v.csv", "--field", "5000", "--out", "c.json"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fluxcal(&["fit", "v.csv", "--out", "d.json"], &dir);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("F"), "{}", stderr(&o));
    assert!(!dir.join("d.json").exists());
}

#[test]
fn coplanar_attitudes_are_refused_and_nothing_is_written() {
    let (_guard, dir) = tmp();
    let ring: Vec<(f64, f64)> = (0..36).map(|k| (0.0, 10.0 * k as f64)).collect();
    paired_csv(&dir.join("ring.csv"), &ring, 5000.0);
    let o = fluxcal(&["fit", "ring.csv", "--out", "cal.json"], &dir);
    assert_eq!(o.status.code(), Some(2));
    let msg = stderr(&o);
    assert!(msg.contains("cone") || msg.contains("plane"), "{msg}");
    assert!(msg.lines().count() <= 2, "{msg}");
    assert!(!dir.join("cal.json").exists());
}

#[test]
fn too_few_samples_are_refused() {
    let (_guard, dir) = tmp();
    paired_csv(&dir.join("few.csv"), &grid()[..9], 5000.0);
    let o = fluxcal(&["fit", "few.csv", "--out", "cal.json"], &dir);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("10"), "{}", stderr(&o));
    assert!(!dir.join("cal.json").exists());
}

#[test]
fn malformed_rows_name_line_and_column_unless_skipped() {
    let (_guard, dir) = tmp();
    paired_csv(&dir.join("s.csv"), &grid(), 5000.0);
    let mut lines: Vec<String> = std::fs::read_to_string(dir.join("s.csv"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    lines[3] = "1.0,2.0,abc,5000.0".into(); // line 4: unparsable z
    lines[6] = "1.0,2.0".into(); // line 7: too few fields
    lines[9] = "1.0,2.0,3.0,inf".into(); // line 10: non-finite reference
    std::fs::write(dir.join("bad.csv"), lines.join("\n") + "\n").unwrap();
    let o = fluxcal(&["fit", "bad.csv", "--out", "cal.json"], &dir);
    assert!(!o.status.success());
    let msg = stderr(&o);
    assert!(
        msg.contains("bad.csv") && msg.contains("line 4") && msg.contains('z'),
        "{msg}"
    );
    assert!(!dir.join("cal.json").exists());

    let o = fluxcal(
        &["fit", "bad.csv", "--out", "cal.json", "--skip-invalid"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("skipped 3"), "{}", stderr(&o));
}

#[test]
fn a_non_positive_reference_is_an_error() {
    let (_guard, dir) = tmp();
    paired_csv(&dir.join("s.csv"), &grid(), 5000.0);
    let text = std::fs::read_to_string(dir.join("s.csv"))
        .unwrap()
        .replacen(",5000.0\n", ",-5.0\n", 1);
    std::fs::write(dir.join("neg.csv"), text).unwrap();
    let o = fluxcal(&["fit", "neg.csv", "--out", "cal.json"], &dir);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("line 2"), "{}", stderr(&o));
    assert!(!dir.join("cal.json").exists());
}

#[test]
fn an_existing_output_is_kept_without_force() {
    let (_guard, dir) = tmp();
    paired_csv(&dir.join("s.csv"), &grid(), 5000.0);
    std::fs::write(dir.join("cal.json"), "precious").unwrap();
    let o = fluxcal(&["fit", "s.csv", "--out", "cal.json"], &dir);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(dir.join("cal.json")).unwrap(),
        "precious"
    );
    let o = fluxcal(&["fit", "s.csv", "--out", "cal.json", "--force"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(dir.join("cal.json"))
            .unwrap()
            .contains("sensors")
    );
}

#[test]
fn missing_files_and_directories_are_clear_errors() {
    let (_guard, dir) = tmp();
    for (args, needle) in [
        (vec!["fit", "nope.csv", "--out", "c.json"], "nope.csv"),
        (vec!["fit", ".", "--out", "c.json"], "directory"),
        (vec!["calibrate", "nope.ron", "--out", "c.json"], "nope.ron"),
    ] {
        let o = fluxcal(&args, &dir);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    assert!(!dir.join("c.json").exists());
}

#[test]
fn simulate_paper_then_fit_is_exact() {
    let (_guard, dir) = tmp();
    let o = fluxcal(&["simulate", "paper", "--out-dir", "p"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("worst"));
    let o = fluxcal(&["fit", "p/paper.csv", "--out", "p/cal.json"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let cal = fluxcal::calfile::CalibrationFile::load(&dir.join("p/cal.json")).unwrap();
    let want = [
        1.00566, 0.999516, 1.002954, 0.026, -0.0014, 0.0035, 130.242, 45.845, 20.39,
    ];
    let got = cal.sensors[0].error_model().to_params();
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= 1e-9 * w.abs().max(1.0), "{g} vs {w}");
    }
}

#[test]
fn calibrate_is_byte_identical_whatever_the_thread_count_and_apply_agrees_across_formats() {
    let (_guard, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut files = Vec::new();
    for threads in ["1", "2", "2"] {
        let out = format!("cal-{threads}-{}.json", files.len());
        let o = Command::new(env!("CARGO_BIN_EXE_fluxcal"))
            .args(["calibrate", "lab/session.ron", "--out", &out])
            .current_dir(&dir)
            .env("CI", "1")
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        files.push(std::fs::read(dir.join(&out)).unwrap());
    }
    assert!(
        files.windows(2).all(|w| w[0] == w[1]),
        "calibration files differ between runs"
    );
    let cal = fluxcal::calfile::CalibrationFile::load(&dir.join("cal-1-0.json")).unwrap();
    assert_eq!(cal.sensors.len(), 4);
    assert_eq!(cal.reference_sensor.as_deref(), Some("p1"));
    assert!(
        cal.sensors
            .iter()
            .all(|s| s.alignment.is_some() && s.position.is_some())
    );

    for out in ["a.csv", "a.parquet"] {
        let o = fluxcal(
            &[
                "apply",
                "cal-1-0.json",
                "--session",
                "lab/session.ron",
                "--out",
                out,
            ],
            &dir,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let cols = ["t", "p2_x", "p3_f", "grad_p1_p2_y"];
    let opts = Default::default();
    let a = fluxcal::read::read_columns(&dir.join("a.csv"), &cols, &opts).unwrap();
    let b = fluxcal::read::read_columns(&dir.join("a.parquet"), &cols, &opts).unwrap();
    for c in cols {
        assert_eq!(a.column(c).unwrap(), b.column(c).unwrap(), "column {c}");
    }
    // The calibration session's own total fields reproduce the reference within the residual:
    // compare every probe's |B| with the reference interpolated to the vector times.
    let spec = fluxcal::read::read_spec(&dir.join("lab/session.ron")).unwrap();
    let scalar =
        fluxcal::read::read_columns(&dir.join("lab/scalar.csv"), &["t", "F"], &opts).unwrap();
    let (tr, fr) = (scalar.column("t").unwrap(), scalar.column("F").unwrap());
    let shifted: Vec<f64> = tr.iter().map(|t| t - spec.timing.clock_offset_s).collect();
    let all = fluxcal::read::read_columns(
        &dir.join("a.csv"),
        &["t", "p1_f", "p2_f", "p3_f", "p4_f"],
        &opts,
    )
    .unwrap();
    let t = all.column("t").unwrap();
    for (probe, entry) in cal.sensors.iter().enumerate() {
        let f = all.column(&format!("p{}_f", probe + 1)).unwrap();
        let (mut sum2, mut n) = (0.0, 0usize);
        for (ti, fi) in t.iter().zip(f) {
            let k = shifted.partition_point(|s| s <= ti);
            if k == 0 || k == shifted.len() {
                continue;
            }
            let w = (ti - shifted[k - 1]) / (shifted[k] - shifted[k - 1]);
            let reference = fr[k - 1] + w * (fr[k] - fr[k - 1]);
            sum2 += (fi - reference).powi(2);
            n += 1;
        }
        let rms = (sum2 / n as f64).sqrt();
        // The reference itself has 0.3 nT of noise; the fit's residual is over plateau means.
        let allowed = 0.3 + 3.0 * entry.residual.rms_nt;
        assert!(
            n > 10_000 && rms < allowed,
            "{}: rms |B| − F = {rms} nT over {n} samples (allowed {allowed})",
            entry.name
        );
    }
}

#[test]
fn apply_names_a_probe_missing_from_the_calibration() {
    let (_guard, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    paired_csv(&dir.join("s.csv"), &grid(), 5000.0);
    let o = fluxcal(&["fit", "s.csv", "--name", "p1", "--out", "one.json"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fluxcal(
        &[
            "apply",
            "one.json",
            "--session",
            "lab/session.ron",
            "--out",
            "x.csv",
        ],
        &dir,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("p2"), "{}", stderr(&o));
    assert!(!dir.join("x.csv").exists());
}

#[test]
fn a_reference_that_does_not_overlap_the_vector_stream_is_named() {
    let (_guard, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    // Move the reference an hour later.
    let text = std::fs::read_to_string(dir.join("lab/scalar.csv")).unwrap();
    let mut lines = text.lines();
    let mut shifted = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let (t, f) = line.split_once(',').unwrap();
        shifted.push_str(&format!("{:?},{f}\n", t.parse::<f64>().unwrap() + 3600.0));
    }
    std::fs::write(dir.join("lab/scalar.csv"), shifted).unwrap();
    let o = fluxcal(&["calibrate", "lab/session.ron", "--out", "cal.json"], &dir);
    assert!(!o.status.success());
    let msg = stderr(&o);
    assert!(
        msg.contains("scalar.csv") && msg.contains("fluxgates.csv") && msg.contains("overlap"),
        "{msg}"
    );
    assert!(!dir.join("cal.json").exists());
}
