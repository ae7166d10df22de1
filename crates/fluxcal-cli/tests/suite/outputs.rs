//! What `fluxcal` leaves in its output directories: table sizes whatever the chunk size, nothing
//! behind after an interruption, no partial multi-file outputs, and never an input overwritten.

use std::path::Path;

use crate::common::{fluxcal, identity_sensor, listing, refused, stderr, tmp};
use fluxcal::calfile::CalibrationFile;

/// A survey session `survey.ron` of two probes, `a` and `b` 0.5 m apart, over `rows` samples in
/// `v.csv` (no scalar reference), and an identity calibration `c.json` of both.
fn survey(dir: &Path, rows: usize) {
    use std::io::Write;
    let file = std::fs::File::create(dir.join("v.csv")).unwrap();
    let mut out = std::io::BufWriter::new(file);
    writeln!(out, "t,a_x,a_y,a_z,b_x,b_y,b_z").unwrap();
    for i in 0..rows {
        let t = i as f64 * 0.01;
        let (s, c) = t.sin_cos();
        writeln!(
            out,
            "{t},{},{},{},{},{},{}",
            20_000.0 + 100.0 * s,
            30_000.0 + c,
            -40_000.0 + (i % 7) as f64,
            20_001.0 + 100.0 * s,
            30_002.0,
            -40_003.0 + c
        )
        .unwrap();
    }
    out.flush().unwrap();
    std::fs::write(
        dir.join("survey.ron"),
        "(\n    vector: (path: \"v.csv\", time: \"t\"),\n    sensors: [\n        \
         (name: \"a\", x: \"a_x\", y: \"a_y\", z: \"a_z\"),\n        \
         (name: \"b\", x: \"b_x\", y: \"b_y\", z: \"b_z\", position: (0.5, 0.0, 0.0)),\n    ],\n)\n",
    )
    .unwrap();
    // Aligned (identity rotations): `apply` refuses gradients from unaligned probes.
    let aligned = |name: &str| fluxcal::SensorCalibration {
        alignment: Some([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        ..identity_sensor(name)
    };
    CalibrationFile {
        sensors: vec![aligned("a"), aligned("b")],
        reference_sensor: Some("a".into()),
        session_date: None,
    }
    .save(&dir.join("c.json"), true)
    .unwrap();
}

/// The named columns of a table `fluxcal apply` wrote.
fn read_columns(path: &Path, columns: &[&str]) -> Vec<Vec<f64>> {
    let t = fluxcal::read::read_columns(path, columns, &Default::default()).unwrap();
    columns
        .iter()
        .map(|c| t.column(c).unwrap().to_vec())
        .collect()
}

fn apply(dir: &Path, out: &str, extra: &[&str]) {
    let mut args = vec!["apply", "c.json", "--session", "survey.ron", "--out", out];
    args.extend_from_slice(extra);
    let o = fluxcal(&args, dir);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

#[test]
fn parquet_with_tiny_chunks_has_the_rows_and_about_the_size_of_the_default() {
    let (_g, dir) = tmp();
    survey(&dir, 19_900);
    apply(&dir, "default.parquet", &[]);
    apply(&dir, "one.parquet", &["--chunk-rows", "1"]);
    apply(&dir, "odd.parquet", &["--chunk-rows", "777"]);
    let columns = ["t", "a_x", "a_f", "b_z", "grad_a_b_x", "grad_a_b_z"];
    let read = |name: &str| read_columns(&dir.join(name), &columns);
    let want = read("default.parquet");
    assert_eq!(want[0].len(), 19_900);
    let size = |name: &str| std::fs::metadata(dir.join(name)).unwrap().len();
    for name in ["one.parquet", "odd.parquet"] {
        assert!(read(name) == want, "{name} differs from the default run");
        assert!(
            size(name) <= 2 * size("default.parquet"),
            "{name}: {} bytes, the default {}",
            size(name),
            size("default.parquet")
        );
    }
}

#[test]
fn every_compression_writes_the_same_values() {
    let (_g, dir) = tmp();
    survey(&dir, 70_000);
    let columns = ["t", "a_y", "b_f", "grad_a_b_y"];
    let read = |name: &str| read_columns(&dir.join(name), &columns);
    apply(&dir, "default.parquet", &[]);
    let want = read("default.parquet");
    for codec in ["lz4", "snappy", "zstd", "none"] {
        let name = format!("{codec}.parquet");
        apply(&dir, &name, &["--compression", codec]);
        assert!(read(&name) == want, "--compression {codec} changed values");
    }
    let o = fluxcal(
        &[
            "apply",
            "c.json",
            "--session",
            "survey.ron",
            "--out",
            "x.parquet",
            "--compression",
            "gzip",
        ],
        &dir,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("lz4"), "{}", stderr(&o));
}

/// `apply` on a large survey, stopped by `signal` once its temporary file exists: it exits with
/// `code`, and leaves neither the output nor a temporary file.
fn interrupted_apply_leaves_nothing(signal: i32, code: i32, out: &str) {
    let (_g, dir) = tmp();
    survey(&dir, 300_000);
    let before = listing(&dir);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_fluxcal"))
        .args([
            "apply",
            "c.json",
            "--session",
            "survey.ron",
            "--out",
            out,
            "--chunk-rows",
            "100",
        ])
        .current_dir(&dir)
        .env("CI", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let is_tmp = |p: &std::path::PathBuf| {
        p.to_string_lossy().starts_with(".fluxcal-") && p.to_string_lossy().ends_with(".tmp")
    };
    let started = std::time::Instant::now();
    loop {
        let tmp_file = listing(&dir).into_iter().find(is_tmp);
        if let Some(t) = tmp_file
            && std::fs::metadata(dir.join(t)).is_ok_and(|m| m.len() > 0)
        {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "apply ended before it was signalled; make the survey larger"
        );
        assert!(
            started.elapsed().as_secs() < 60,
            "no temporary file appeared"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: `pid` is our own child, still running (it has not been waited for).
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
    let o = child.wait_with_output().unwrap();
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{msg}");
    assert!(msg.contains("interrupted"), "{msg}");
    assert!(!msg.contains("panicked"), "{msg}");
    assert_eq!(listing(&dir), before, "left files behind");
}

#[test]
fn apply_interrupted_by_sigterm_leaves_no_temporary_file() {
    interrupted_apply_leaves_nothing(libc::SIGTERM, 143, "o.csv");
    interrupted_apply_leaves_nothing(libc::SIGTERM, 143, "o.parquet");
}

#[test]
fn apply_interrupted_by_sigint_exits_130_and_leaves_nothing() {
    interrupted_apply_leaves_nothing(libc::SIGINT, 130, "o.csv");
}

#[test]
fn apply_refuses_to_overwrite_its_own_inputs_even_with_force() {
    let (_g, dir) = tmp();
    survey(&dir, 50);
    std::fs::write(dir.join("s.csv"), "t,F\n0,50000\n1,50000\n").unwrap();
    let ron = std::fs::read_to_string(dir.join("survey.ron"))
        .unwrap()
        .replacen(
            "sensors:",
            "scalar: (path: \"s.csv\", time: \"t\", field: \"F\"),\n    sensors:",
            1,
        );
    std::fs::write(dir.join("survey.ron"), ron).unwrap();
    std::fs::create_dir(dir.join("sub")).unwrap();
    let before: Vec<Vec<u8>> = ["v.csv", "s.csv"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect();
    for out in ["v.csv", "./v.csv", "sub/../v.csv", "s.csv"] {
        refused(
            &[
                "apply",
                "c.json",
                "--session",
                "survey.ron",
                "--out",
                out,
                "--force",
            ],
            &dir,
            &["is an input", out],
        );
    }
    let after: Vec<Vec<u8>> = ["v.csv", "s.csv"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect();
    assert!(before == after, "an input was changed");
    apply(&dir, "o.csv", &["--force"]);
}

/// The README's main command: `fluxcal demo` from nothing, as a new user runs it, then once more
/// (refused without --force, done with it).
#[test]
fn demo_runs_in_a_fresh_directory_and_reruns_with_force() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["demo"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["calibration.json", "session.ron", "report/index.html"] {
        assert!(dir.join("fluxcal-demo").join(name).is_file(), "{name}");
    }
    let cal = fluxcal::CalibrationFile::load(&dir.join("fluxcal-demo/calibration.json")).unwrap();
    assert!(
        cal.sensors
            .iter()
            .all(|s| s.sensor.as_deref() == Some("fluxgate")),
        "the demo's calibration names the profile whose limits it passed"
    );
    let again = fluxcal(&["demo"], &dir);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    let forced = fluxcal(&["demo", "--force"], &dir);
    assert!(forced.status.success(), "{}", stderr(&forced));
}

#[test]
fn demo_over_an_earlier_report_is_refused_before_writing_anything() {
    let (_g, dir) = tmp();
    std::fs::create_dir_all(dir.join("d/report")).unwrap();
    std::fs::write(dir.join("d/report/index.html"), "old").unwrap();
    refused(
        &["demo", "--out-dir", "d"],
        &dir,
        &["index.html", "--force"],
    );
    std::fs::remove_file(dir.join("d/report/index.html")).unwrap();
    std::fs::write(dir.join("d/report/probe1-p1-error-vs-index.svg"), "old").unwrap();
    refused(&["demo", "--out-dir", "d"], &dir, &["probe1", "--force"]);
    // A rerun over an earlier demo's session files is refused too, and changes nothing.
    std::fs::remove_file(dir.join("d/report/probe1-p1-error-vs-index.svg")).unwrap();
    std::fs::write(dir.join("d/fluxgates.csv"), "old").unwrap();
    refused(
        &["demo", "--out-dir", "d"],
        &dir,
        &["fluxgates.csv", "--force"],
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("d/fluxgates.csv")).unwrap(),
        "old"
    );
}

#[test]
fn calibrate_into_an_earlier_report_is_refused_up_front() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "s"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir(dir.join("r")).unwrap();
    std::fs::write(dir.join("r/index.html"), "old").unwrap();
    let started = std::time::Instant::now();
    refused(
        &[
            "calibrate",
            "s/session.ron",
            "--out",
            "c.json",
            "--report",
            "r",
        ],
        &dir,
        &["index.html", "--force"],
    );
    assert!(
        started.elapsed().as_secs_f64() < 5.0,
        "refused only after the work"
    );
}
