//! Messages in the user's words, through the binary: each named case gives its own message, with
//! a first line of at most 160 characters and no Rust names.

use crate::common::*;

#[test]
fn a_semicolon_separated_file_is_named_as_such() {
    let (_t, dir) = tmp();
    let text = paired_text(&grid(), 50_000.0).replace(',', ";");
    std::fs::write(dir.join("s.csv"), text).unwrap();
    refused(
        &["fit", "s.csv", "--out", "c.json"],
        &dir,
        &["semicolons (;)", "not commas"],
    );
    let tabs = paired_text(&grid(), 50_000.0).replace(',', "\t");
    std::fs::write(dir.join("t.csv"), tabs).unwrap();
    refused(&["fit", "t.csv", "--out", "c.json"], &dir, &["tabs"]);
}

#[test]
fn a_dead_channel_is_named() {
    let (_t, dir) = tmp();
    let text: String = paired_text(&grid(), 50_000.0)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<&str> = l.split(',').collect();
            if i > 0 {
                f[1] = "0";
            }
            f.join(",") + "\n"
        })
        .collect();
    std::fs::write(dir.join("d.csv"), text).unwrap();
    let msg = refused(
        &["fit", "d.csv", "--out", "c.json"],
        &dir,
        &["the y channel", "dead"],
    );
    assert!(!msg.contains("ill-conditioned"), "{msg}");
}

#[test]
fn one_direction_suggests_the_offsets_flag_and_verbose_gives_numbers() {
    let (_t, dir) = tmp();
    let attitudes: Vec<(f64, f64)> = (0..40)
        .map(|k| (10.0 + 0.01 * k as f64, 0.02 * k as f64))
        .collect();
    paired_csv(&dir.join("o.csv"), &attitudes, 50_000.0);
    let msg = refused(
        &["fit", "o.csv", "--out", "c.json"],
        &dir,
        &["one direction", "hint: --model offsets"],
    );
    assert!(!msg.contains("eigenvalues"), "{msg}");
    let o = fluxcal(&["fit", "o.csv", "--out", "c.json", "--verbose"], &dir);
    let verbose = stderr(&o);
    assert!(verbose.contains("eigenvalues"), "{verbose}");
    assert_user_words(&verbose);
}

#[test]
fn one_sample_is_singular() {
    let (_t, dir) = tmp();
    paired_csv(&dir.join("one.csv"), &grid()[..1], 50_000.0);
    let msg = refused(&["fit", "one.csv", "--out", "c.json"], &dir, &["1 sample"]);
    assert!(!msg.contains("1 samples"), "{msg}");
}

#[cfg(unix)]
#[test]
fn a_fifo_is_not_called_empty() {
    let (_t, dir) = tmp();
    let fifo = dir.join("f.csv");
    let status = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !status.is_ok_and(|s| s.success()) {
        return; // no mkfifo on this system
    }
    let msg = refused(
        &["fit", "f.csv", "--out", "c.json"],
        &dir,
        &["not a regular file"],
    );
    assert!(!msg.contains("empty"), "{msg}");
}

#[test]
fn heavy_tailed_residuals_warn_with_the_huber_flag() {
    let (_t, dir) = tmp();
    // 600 noisy samples over the sphere; 2 % of them carry a 300–800 nT spike on the reference.
    let mut attitudes = Vec::new();
    for i in 0..20 {
        for k in 0..30 {
            attitudes.push((-80.0 + 8.0 * i as f64, 12.0 * k as f64));
        }
    }
    let text = paired_text(&attitudes, 50_000.0);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut state = 12345u64;
    for (n, line) in lines.iter_mut().enumerate().skip(1) {
        let mut f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        for x in f.iter_mut().take(3) {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *x += ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.0;
        }
        if n % 50 == 0 {
            f[3] += 300.0 + (n % 500) as f64;
        }
        *line = f
            .iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(",");
    }
    std::fs::write(dir.join("h.csv"), lines.join("\n") + "\n").unwrap();
    let o = fluxcal(&["fit", "h.csv", "--out", "c.json"], &dir);
    let msg = stderr(&o);
    assert!(
        msg.lines().any(|l| l.starts_with("warning: ")
            && l.contains("heavy-tailed")
            && l.contains("--robust huber")),
        "{msg}"
    );
    assert_user_words(&msg);
    let o = fluxcal(
        &["fit", "h.csv", "--out", "d.json", "--robust", "huber"],
        &dir,
    );
    assert!(!stderr(&o).contains("heavy-tailed"), "{}", stderr(&o));
}

/// Parser errors of the files a user writes name the file, the line and column and the field,
/// never the Rust type the file is read into (`refused` checks the words and the length).
#[test]
fn ron_errors_use_the_files_words() {
    let (_t, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let session = std::fs::read_to_string(dir.join("lab/session.ron")).unwrap();
    std::fs::write(
        dir.join("lab/typo.ron"),
        session.replace("sensors:", "sensrs:"),
    )
    .unwrap();
    let msg = refused(
        &["calibrate", "lab/typo.ron", "--out", "c.json"],
        &dir,
        &["typo.ron:", "unknown field 'sensrs'", "sensors"],
    );
    assert!(!msg.contains("SessionSpec"), "{msg}");
    let missing = session.replacen("time: \"t\",", "", 1);
    std::fs::write(dir.join("lab/missing.ron"), missing).unwrap();
    refused(
        &["calibrate", "lab/missing.ron", "--out", "c.json"],
        &dir,
        &["missing.ron:", "missing field 'time' in vector"],
    );
    std::fs::write(dir.join("lab.ron"), "(foo: 1)").unwrap();
    let msg = refused(
        &["simulate", "lab", "--config", "lab.ron", "--out-dir", "s"],
        &dir,
        &[
            "lab.ron:1:2",
            "unknown field 'foo' in the lab configuration",
            "probes",
        ],
    );
    assert!(!msg.contains("LabConfig"), "{msg}");
    std::fs::write(dir.join("c.ron"), "(sensors: [(name: \"a\")])").unwrap();
    let msg = refused(
        &[
            "apply",
            "c.ron",
            "--session",
            "lab/session.ron",
            "--out",
            "o.csv",
        ],
        &dir,
        &[
            "c.ron",
            "line 1, column",
            "missing field 'scale' in a sensor entry",
        ],
    );
    assert!(!msg.contains("SensorCalibration"), "{msg}");
}

#[test]
fn simulate_refuses_parameters_that_overflow() {
    let (_t, dir) = tmp();
    refused(
        &[
            "simulate",
            "paper",
            "--vector-noise-nt",
            "1e308",
            "--out-dir",
            "p",
        ],
        &dir,
        &["vector readings", "not a finite number", "lower the noise"],
    );
    refused(
        &[
            "simulate",
            "paper",
            "--reference-noise-nt",
            "1e300",
            "--out-dir",
            "p",
        ],
        &dir,
        &["reference", "1e12 nT"],
    );
}

#[test]
fn apply_help_lists_the_output_columns_with_units() {
    let (_t, dir) = tmp();
    let o = fluxcal(&["apply", "--help"], &dir);
    let help = String::from_utf8_lossy(&o.stdout).into_owned();
    for (column, unit) in [
        ("t ", "s"),
        ("NAME_x, NAME_y, NAME_z", "nT"),
        ("NAME_f", "nT"),
        ("grad_A_B_x", "nT/m"),
    ] {
        let line = help
            .lines()
            .find(|l| l.trim_start().starts_with(column))
            .unwrap_or_else(|| panic!("no {column:?} in: {help}"));
        assert!(line.contains(unit), "{line}");
    }
    // The same columns as docs/formats.md lists.
    let docs = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/formats.md"),
    )
    .unwrap();
    for column in ["`NAME_x`", "`NAME_f`", "`grad_A_B_x`", "nT/m"] {
        assert!(docs.contains(column), "docs/formats.md: no {column}");
    }
}

#[test]
fn summaries_spell_options_as_the_flags_do() {
    let (_t, dir) = tmp();
    let o = fluxcal(&["simulate", "paper", "--out-dir", "p"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fluxcal(
        &[
            "fit",
            "p/paper.csv",
            "--out",
            "c.json",
            "--model",
            "offsets",
        ],
        &dir,
    );
    let out = String::from_utf8_lossy(&o.stdout).into_owned() + &stderr(&o);
    assert!(out.contains("--model offsets"), "{out}");
    assert!(
        !out.contains("OffsetsOnly") && !out.contains("offsets_only"),
        "{out}"
    );
    assert!(!out.contains(" 1 Gauss-Newton iterations"), "{out}");
}
