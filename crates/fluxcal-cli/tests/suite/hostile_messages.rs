//! Hostile cases of the messages, through the binary: operating-system errors in words with the
//! path, computed numbers rounded, the right diagnosis for a dead axis, a corrupt value and times
//! in milliseconds, and flags that take negative numbers refused in words.

use std::path::Path;

use crate::common::{fluxcal, grid, paired_text, refused, stderr, tmp};

/// The paired file of [`paired_text`] with `edit(row, fields)` applied to each data row.
fn edited_pairs(path: &Path, edit: impl Fn(usize, &mut Vec<String>)) {
    let text = paired_text(&grid(), 50_000.0);
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for (row, line) in lines.enumerate() {
        let mut fields: Vec<String> = line.split(',').map(String::from).collect();
        edit(row, &mut fields);
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn os_errors_are_said_in_words_with_the_path() {
    let (_g, dir) = tmp();
    std::fs::create_dir(dir.join("adir")).unwrap();
    for (args, path) in [
        (
            &["fit", "missing.csv", "--out", "c.json"][..],
            "missing.csv",
        ),
        (
            &[
                "apply",
                "missing.json",
                "--session",
                "s.ron",
                "--out",
                "o.csv",
            ][..],
            "missing.json",
        ),
        (
            &["apply", "adir", "--session", "s.ron", "--out", "o.csv"][..],
            "adir",
        ),
        (&["calibrate", "adir", "--out", "c.json"][..], "adir"),
        (
            &["plan", "missing.ron", "--attitudes", "24", "--out", "p.ron"][..],
            "missing.ron",
        ),
    ] {
        let msg = refused(args, &dir, &[path]);
        assert!(
            !msg.contains("os error") && !msg.contains("No such file or directory"),
            "{args:?}: {msg}"
        );
    }
}

#[test]
fn a_dead_axis_and_a_corrupt_value_are_named_not_the_solver() {
    let (_g, dir) = tmp();
    // A dead channel reads its amplifier's noise about 0 (exactly 0 is the solver's to name).
    edited_pairs(&dir.join("dead.csv"), |row, f| {
        f[1] = format!("{:?}", 0.3 * (row as f64 * 1.7).sin())
    });
    let msg = refused(
        &["fit", "dead.csv", "--out", "c.json"],
        &dir,
        &[
            "the y channel reads only noise about 0",
            "dead or disconnected?",
        ],
    );
    assert!(
        !msg.contains("--max-iterations") && !msg.contains("tilt"),
        "{msg}"
    );
    edited_pairs(&dir.join("spike.csv"), |row, f| {
        if row == 16 {
            f[2] = "1e11".into();
        }
    });
    let msg = refused(
        &["fit", "spike.csv", "--out", "c.json"],
        &dir,
        &["z = 1e11 in sample 17", "a corrupt value; remove that row"],
    );
    assert!(!msg.contains("tilt"), "{msg}");
}

#[test]
fn session_times_in_milliseconds_and_short_windows_are_told_apart() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    // A window shorter than three samples: the period is the median step, rounded.
    std::fs::write(
        lab.join("short.ron"),
        spec.replacen("window_s: 1.0,", "window_s: 0.05,", 1),
    )
    .unwrap();
    let msg = refused(
        &["calibrate", "short.ron", "--out", "c.json"],
        &lab,
        &["median sample period of 0.04 s; lengthen it"],
    );
    assert!(!msg.contains("0.0400000"), "{msg}");
    // The same times written in milliseconds: named as such, not a window to lengthen.
    for file in ["fluxgates.csv", "scalar.csv"] {
        let text = std::fs::read_to_string(lab.join(file)).unwrap();
        let mut lines = text.lines();
        let mut out = format!("{}\n", lines.next().unwrap());
        for line in lines {
            let (t, rest) = line.split_once(',').unwrap();
            let ms = (t.parse::<f64>().unwrap() * 1000.0).round();
            out.push_str(&format!("{ms},{rest}\n"));
        }
        std::fs::write(lab.join(format!("ms-{file}")), out).unwrap();
    }
    std::fs::write(
        lab.join("ms.ron"),
        spec.replace("\"fluxgates.csv\"", "\"ms-fluxgates.csv\"")
            .replace("\"scalar.csv\"", "\"ms-scalar.csv\""),
    )
    .unwrap();
    let msg = refused(
        &["calibrate", "ms.ron", "--out", "c.json"],
        &lab,
        &["the vector times step by 40 (median)", "milliseconds"],
    );
    assert!(!msg.contains("lengthen"), "{msg}");
}

#[test]
fn a_dead_axis_in_a_session_is_named_with_its_probe_and_column() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    let text = std::fs::read_to_string(lab.join("fluxgates.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let column = header.split(',').position(|c| c == "p3_z").unwrap();
    let mut out = format!("{header}\n");
    for (row, line) in lines.enumerate() {
        let mut fields: Vec<String> = line.split(',').map(String::from).collect();
        fields[column] = format!("{:?}", 0.2 * (row as f64 * 0.9).cos());
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    std::fs::write(lab.join("fluxgates.csv"), out).unwrap();
    refused(
        &["calibrate", "session.ron", "--out", "c.json"],
        &lab,
        &["the p3_z channel reads only noise about 0"],
    );
}

#[test]
fn negative_numbers_reach_the_checks_and_are_refused_in_words() {
    let (_g, dir) = tmp();
    std::fs::write(dir.join("p.csv"), paired_text(&grid(), 50_000.0)).unwrap();
    let msg = refused(
        &[
            "fit",
            "p.csv",
            "--out",
            "c.json",
            "--robust",
            "huber",
            "--huber-k",
            "-1",
        ],
        &dir,
        &["--huber-k -1: must be a positive number"],
    );
    assert!(!msg.contains("'--"), "clap's advice: {msg}");
}

#[test]
fn a_declared_unit_that_cannot_be_right_ends_on_its_fix() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    std::fs::write(
        lab.join("ut.ron"),
        spec.replacen("field: \"F\",", "field: \"F\", units: uT,", 1),
    )
    .unwrap();
    let msg = refused(
        &["calibrate", "ut.ron", "--out", "c.json"],
        &lab,
        &["declare units: nT for it"],
    );
    let first = msg.lines().next().unwrap();
    assert!(!first.trim_end().ends_with(':'), "{first}");
}
