//! Bad input as a user would try it, one test per case, through the binary: every reader the user
//! can reach (`fit` on paired CSV; `calibrate`/`apply` on a session of CSV, Parquet or XYZ files;
//! `apply` on a calibration file). Each refusal exits 2 with one or two plain lines naming the
//! file (and line, column or field), no panic text, and leaves nothing behind (see
//! `common::refused`). Cases `tests/cli.rs` already covers are not repeated here.

use std::path::Path;

use crate::common::{fluxcal, grid, identity_sensor, paired_text, refused, stderr, tmp};
use fluxcal::calfile::CalibrationFile;

// ---------------------------------------------------------------------------------------------
// Fixtures: a one-probe session (`a_x, a_y, a_z` at 10 Hz, reference `F` at 2 Hz) whose vector
// and scalar files can be written in any of the three formats, with chosen rows.

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fmt {
    Csv,
    Parquet,
    Xyz,
}

const FORMATS: [Fmt; 3] = [Fmt::Csv, Fmt::Parquet, Fmt::Xyz];
const TEXT_FORMATS: [Fmt; 2] = [Fmt::Csv, Fmt::Xyz];
const VECTOR_COLUMNS: [&str; 4] = ["t", "a_x", "a_y", "a_z"];
const SCALAR_COLUMNS: [&str; 2] = ["t", "F"];
const FIELD_NT: f64 = 50_000.0;

impl Fmt {
    fn ext(self) -> &'static str {
        match self {
            Fmt::Csv => "csv",
            Fmt::Parquet => "parquet",
            Fmt::Xyz => "xyz",
        }
    }
}

/// Directions of the static attitudes: spread over the sphere, enough for the nine parameters.
fn directions(n: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect()
}

/// Vector rows (t, x, y, z): `plateaus` static attitudes of 5 s, each followed by a 1 s move, at
/// 10 Hz, readings of an ideal sensor in a constant field; and the matching reference rows.
fn session_rows(plateaus: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let dirs = directions(plateaus);
    let mut vector = Vec::new();
    let mut t = 0.0;
    for (k, d) in dirs.iter().enumerate() {
        let next = dirs.get(k + 1).unwrap_or(d);
        for i in 0..60 {
            // 50 static samples, then 10 along the way to the next attitude.
            let w = if i < 50 { 0.0 } else { (i - 49) as f64 / 10.0 };
            let v: Vec<f64> = (0..3).map(|j| d[j] + w * (next[j] - d[j])).collect();
            let norm = v.iter().map(|c| c * c).sum::<f64>().sqrt();
            vector.push(vec![
                t,
                FIELD_NT * v[0] / norm,
                FIELD_NT * v[1] / norm,
                FIELD_NT * v[2] / norm,
            ]);
            t = (10.0 * t + 1.0).round() / 10.0;
        }
    }
    let scalar = (0..=(2.0 * t) as usize)
        .map(|i| vec![i as f64 / 2.0, FIELD_NT])
        .collect();
    (vector, scalar)
}

fn text_rows(rows: &[Vec<f64>]) -> Vec<Vec<String>> {
    rows.iter()
        .map(|r| r.iter().map(|v| format!("{v:?}")).collect())
        .collect()
}

/// Writes a CSV or XYZ file from text fields (so a test can put any text in a cell).
fn write_text(path: &Path, fmt: Fmt, names: &[&str], rows: &[Vec<String>]) {
    let sep = match fmt {
        Fmt::Csv => ",",
        Fmt::Xyz => " ",
        Fmt::Parquet => unreachable!("Parquet is not text"),
    };
    let mut text = String::new();
    if fmt == Fmt::Xyz {
        text.push_str("/ a survey file\n/ ");
    }
    text.push_str(&names.join(sep));
    text.push('\n');
    for row in rows {
        text.push_str(&row.join(sep));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// Writes numeric rows in `fmt`.
fn write_rows(path: &Path, fmt: Fmt, names: &[&str], rows: &[Vec<f64>]) {
    match fmt {
        Fmt::Parquet => {
            let columns: Vec<Vec<f64>> = (0..names.len())
                .map(|j| rows.iter().map(|r| r[j]).collect())
                .collect();
            let named: Vec<(&str, &[f64])> = names
                .iter()
                .zip(&columns)
                .map(|(n, c)| (*n, c.as_slice()))
                .collect();
            fluxcal::read::write_parquet(path, &named).unwrap();
        }
        text => write_text(path, text, names, &text_rows(rows)),
    }
}

/// Writes `session.ron` naming `vector` and (optionally) `scalar`.
fn write_spec(dir: &Path, vector: &str, scalar: Option<&str>) {
    let scalar = scalar
        .map(|s| format!("scalar: (path: \"{s}\", time: \"t\", field: \"F\"),"))
        .unwrap_or_default();
    let text = format!(
        "(\n    vector: (path: \"{vector}\", time: \"t\"),\n    {scalar}\n    sensors: [\n        \
         (name: \"a\", x: \"a_x\", y: \"a_y\", z: \"a_z\"),\n    ],\n)\n"
    );
    std::fs::write(dir.join("session.ron"), text).unwrap();
}

/// A complete, valid session in `fmt` (vector and scalar files), `plateaus` attitudes.
fn good_session(dir: &Path, fmt: Fmt, plateaus: usize) {
    let (vector, scalar) = session_rows(plateaus);
    let (v, s) = (format!("v.{}", fmt.ext()), format!("s.{}", fmt.ext()));
    write_rows(&dir.join(&v), fmt, &VECTOR_COLUMNS, &vector);
    write_rows(&dir.join(&s), fmt, &SCALAR_COLUMNS, &scalar);
    write_spec(dir, &v, Some(&s));
}

/// An identity calibration of the probes `names`, saved at `dir/file`.
fn write_calibration(dir: &Path, file: &str, names: &[&str]) {
    write_calibration_with(dir, file, names, |_| {});
}

/// [`write_calibration`], changed by `edit` before it is saved.
fn write_calibration_with(
    dir: &Path,
    file: &str,
    names: &[&str],
    edit: impl FnOnce(&mut CalibrationFile),
) {
    let mut file_value = CalibrationFile {
        sensors: names.iter().map(|n| identity_sensor(n)).collect(),
        reference_sensor: None,
        session_date: None,
    };
    edit(&mut file_value);
    file_value.save(&dir.join(file), true).unwrap();
}

/// A fresh directory holding a good session in `fmt` whose vector file is then replaced by
/// `bytes`; returns the guard, the directory and the vector file's name.
fn session_with_vector_bytes(
    fmt: Fmt,
    bytes: &[u8],
) -> (tempfile::TempDir, std::path::PathBuf, String) {
    let (guard, dir) = tmp();
    good_session(&dir, fmt, 12);
    let v = format!("v.{}", fmt.ext());
    std::fs::write(dir.join(&v), bytes).unwrap();
    (guard, dir, v)
}

/// A fresh directory holding a good session in `fmt` whose vector rows are changed by `edit`.
fn session_with_vector_rows(
    fmt: Fmt,
    edit: impl FnOnce(&mut Vec<Vec<f64>>),
) -> (tempfile::TempDir, std::path::PathBuf, String) {
    let (guard, dir) = tmp();
    good_session(&dir, fmt, 12);
    let (mut vector, _) = session_rows(12);
    edit(&mut vector);
    let v = format!("v.{}", fmt.ext());
    write_rows(&dir.join(&v), fmt, &VECTOR_COLUMNS, &vector);
    (guard, dir, v)
}

/// A text session (CSV or XYZ) whose vector rows' text is changed by `edit`.
fn session_with_vector_text(
    fmt: Fmt,
    edit: impl FnOnce(&mut Vec<Vec<String>>),
) -> (tempfile::TempDir, std::path::PathBuf, String) {
    let (guard, dir) = tmp();
    good_session(&dir, fmt, 12);
    let (vector, _) = session_rows(12);
    let mut rows = text_rows(&vector);
    edit(&mut rows);
    let v = format!("v.{}", fmt.ext());
    write_text(&dir.join(&v), fmt, &VECTOR_COLUMNS, &rows);
    (guard, dir, v)
}

/// The line (CSV, XYZ) or row (Parquet) of data row `i` (0-based) in a file of [`write_rows`].
fn place(fmt: Fmt, i: usize) -> String {
    match fmt {
        Fmt::Csv => format!("line {}", i + 2),
        Fmt::Xyz => format!("line {}", i + 3),
        Fmt::Parquet => format!("row {}", i + 1),
    }
}

/// Both commands that read a session: `calibrate` (whole load) and `apply` (streamed).
fn refused_by_both(dir: &Path, needles: &[&str]) {
    refused(
        &["calibrate", "session.ron", "--out", "cal.json"],
        dir,
        needles,
    );
    write_calibration(dir, "id.json", &["a"]);
    refused(
        &[
            "apply",
            "id.json",
            "--session",
            "session.ron",
            "--out",
            "out.csv",
        ],
        dir,
        needles,
    );
}

/// Garbage that is no format: random-looking bytes with NULs and invalid UTF-8.
fn garbage() -> Vec<u8> {
    let mut x: u32 = 0x1234_5678;
    (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x >> 24) as u8
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// `fluxcal fit` on paired CSV.

fn fit_file(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

/// The paired CSV with data row `i` (0-based) replaced by `row`.
fn paired_with_row(i: usize, row: &str) -> String {
    let text = paired_text(&grid(), 5000.0);
    let mut lines: Vec<&str> = text.lines().collect();
    lines[i + 1] = row;
    lines.join("\n") + "\n"
}

#[test]
fn fit_empty_file() {
    let (_g, dir) = tmp();
    fit_file(&dir, "e.csv", "");
    refused(
        &["fit", "e.csv", "--out", "c.json"],
        &dir,
        &["e.csv", "empty"],
    );
    fit_file(&dir, "blank.csv", "\n\n  \n");
    refused(
        &["fit", "blank.csv", "--out", "c.json"],
        &dir,
        &["blank.csv"],
    );
}

#[test]
fn fit_header_only() {
    let (_g, dir) = tmp();
    fit_file(&dir, "h.csv", "x,y,z,F\n");
    refused(
        &["fit", "h.csv", "--out", "c.json"],
        &dir,
        &["h.csv", "no data rows"],
    );
}

#[test]
fn fit_binary_garbage() {
    let (_g, dir) = tmp();
    std::fs::write(dir.join("g.csv"), garbage()).unwrap();
    refused(
        &["fit", "g.csv", "--out", "c.json"],
        &dir,
        &["g.csv", "not UTF-8 text"],
    );
    // No NUL, but a header that is not UTF-8 (Latin-1 'µ').
    std::fs::write(dir.join("l.csv"), b"x,y,z,F \xb5T\n1,2,3,4\n").unwrap();
    refused(
        &["fit", "l.csv", "--out", "c.json"],
        &dir,
        &["l.csv", "line 1", "UTF-8"],
    );
}

#[test]
fn fit_wrong_or_missing_columns() {
    let (_g, dir) = tmp();
    fit_file(&dir, "s.csv", &paired_text(&grid(), 5000.0));
    refused(
        &["fit", "s.csv", "--x", "bx", "--out", "c.json"],
        &dir,
        &["s.csv", "no column 'bx'", "'x', 'y', 'z', 'F'"],
    );
    // The same column for two roles.
    refused(
        &["fit", "s.csv", "--y", "x", "--out", "c.json"],
        &dir,
        &["s.csv", "'x'", "twice"],
    );
    // A header naming a column twice.
    let text = paired_text(&grid(), 5000.0).replacen("x,y,z,F", "x,y,z,x,F", 1);
    let text = text.replace(",5000.0\n", ",0.0,5000.0\n");
    fit_file(&dir, "dup.csv", &text);
    refused(
        &["fit", "dup.csv", "--out", "c.json"],
        &dir,
        &["dup.csv", "'x' 2 times"],
    );
}

#[test]
fn fit_an_unclosed_quote_names_the_line_it_opens_on() {
    let (_g, dir) = tmp();
    fit_file(&dir, "q.csv", &paired_with_row(4, "\"1.0,2.0,3.0,5000.0"));
    for extra in [&[][..], &["--skip-invalid"][..]] {
        let mut args = vec!["fit", "q.csv", "--out", "c.json"];
        args.extend(extra);
        refused(&args, &dir, &["q.csv", "line 6", "quote", "never closed"]);
    }
}

#[test]
fn fit_ragged_row_with_too_many_fields() {
    let (_g, dir) = tmp();
    fit_file(&dir, "r.csv", &paired_with_row(4, "1.0,2.0,3.0,5000.0,7.0"));
    refused(
        &["fit", "r.csv", "--out", "c.json"],
        &dir,
        &[
            "r.csv",
            "line 6",
            "5 fields",
            "header has 4",
            "--skip-invalid",
        ],
    );
}

#[test]
fn fit_nan_and_empty_cells() {
    let (_g, dir) = tmp();
    fit_file(&dir, "n.csv", &paired_with_row(2, "NaN,2.0,3.0,5000.0"));
    refused(
        &["fit", "n.csv", "--out", "c.json"],
        &dir,
        &[
            "n.csv",
            "line 4",
            "column 'x'",
            "NaN",
            "not a finite number",
        ],
    );
    fit_file(&dir, "i.csv", &paired_with_row(2, "1.0,-inf,3.0,5000.0"));
    refused(
        &["fit", "i.csv", "--out", "c.json"],
        &dir,
        &["line 4", "column 'y'"],
    );
    fit_file(&dir, "o.csv", &paired_with_row(2, "1.0,2.0,1e400,5000.0"));
    refused(
        &["fit", "o.csv", "--out", "c.json"],
        &dir,
        &["line 4", "column 'z'", "1e400"],
    );
    fit_file(&dir, "e.csv", &paired_with_row(2, "1.0,,3.0,5000.0"));
    refused(
        &["fit", "e.csv", "--out", "c.json"],
        &dir,
        &[
            "e.csv",
            "line 4",
            "column 'y'",
            "''",
            "fix or remove the row",
        ],
    );
}

#[test]
fn fit_a_reading_of_1e300_names_its_line() {
    let (_g, dir) = tmp();
    fit_file(&dir, "b.csv", &paired_with_row(4, "1e300,2.0,3.0,5000.0"));
    refused(
        &["fit", "b.csv", "--out", "c.json"],
        &dir,
        &["b.csv", "line 6", "column 'x'"],
    );
    let o = fluxcal(&["fit", "b.csv", "--out", "c.json", "--skip-invalid"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("skipped 1"), "{}", stderr(&o));
    fit_file(&dir, "f.csv", &paired_with_row(4, "1.0,2.0,3.0,1e300"));
    refused(
        &["fit", "f.csv", "--out", "d.json"],
        &dir,
        &["f.csv", "line 6", "column 'F'", "1e12"],
    );
}

#[test]
fn fit_a_zero_reference_or_field_is_refused() {
    let (_g, dir) = tmp();
    fit_file(&dir, "z.csv", &paired_with_row(0, "1.0,2.0,3.0,0"));
    refused(
        &["fit", "z.csv", "--out", "c.json"],
        &dir,
        &["z.csv", "line 2", "column 'F'", "not positive"],
    );
    fit_file(&dir, "s.csv", &paired_text(&grid(), 5000.0));
    for field in ["0", "-5000", "NaN", "inf", "1e300"] {
        refused(
            &[
                "fit",
                "s.csv",
                &format!("--field={field}"),
                "--out",
                "c.json",
            ],
            &dir,
            &["--field", "positive"],
        );
    }
    refused(
        &[
            "fit", "s.csv", "--field", "5000", "--name", " ", "--out", "c.json",
        ],
        &dir,
        &["--name", "non-empty"],
    );
}

#[test]
fn fit_every_row_skipped_or_too_few_left() {
    let (_g, dir) = tmp();
    fit_file(&dir, "all.csv", "x,y,z,F\nNaN,1,2,3\n1,2\n");
    refused(
        &["fit", "all.csv", "--skip-invalid", "--out", "c.json"],
        &dir,
        &["all.csv", "no usable rows"],
    );
    // 32 rows, 25 malformed: 7 left for nine parameters.
    let mut text = paired_text(&grid(), 5000.0);
    for _ in 0..25 {
        text = text.replacen(",5000.0\n", ",-1\n", 1);
    }
    fit_file(&dir, "few.csv", &text);
    refused(
        &["fit", "few.csv", "--skip-invalid", "--out", "c.json"],
        &dir,
        &["few.csv", "7 samples", "at least 10"],
    );
    // The offsets-only model needs fewer, but still more than 3.
    fit_file(&dir, "three.csv", &paired_text(&grid()[..3], 5000.0));
    refused(
        &["fit", "three.csv", "--model", "offsets", "--out", "c.json"],
        &dir,
        &["three.csv", "3 samples"],
    );
}

#[test]
fn fit_outputs_that_cannot_be_written() {
    let (_g, dir) = tmp();
    fit_file(&dir, "s.csv", &paired_text(&grid(), 5000.0));
    std::fs::create_dir(dir.join("sub")).unwrap();
    refused(
        &["fit", "s.csv", "--out", "missing/c.json"],
        &dir,
        &["missing", "does not exist"],
    );
    refused(
        &["fit", "s.csv", "--out", "sub"],
        &dir,
        &["sub", "is a directory"],
    );
    refused(
        &["fit", "s.csv", "--out", "c.txt"],
        &dir,
        &["c.txt", ".json or *.ron"],
    );
}

// ---------------------------------------------------------------------------------------------
// Sessions (`calibrate`, `apply`): the vector and scalar files in every format.

#[test]
fn session_empty_data_file() {
    for fmt in FORMATS {
        let (_g, dir, v) = session_with_vector_bytes(fmt, b"");
        refused_by_both(&dir, &[&v, "empty"]);
    }
}

#[test]
fn session_header_only() {
    for fmt in FORMATS {
        let (_g, dir) = tmp();
        good_session(&dir, fmt, 12);
        let v = format!("v.{}", fmt.ext());
        write_rows(&dir.join(&v), fmt, &VECTOR_COLUMNS, &[]);
        refused_by_both(&dir, &[&v, "no data rows"]);
    }
}

#[test]
fn session_binary_garbage() {
    for fmt in FORMATS {
        let (_g, dir, v) = session_with_vector_bytes(fmt, &garbage());
        let needle = if fmt == Fmt::Parquet {
            "Parquet"
        } else {
            "not UTF-8 text"
        };
        refused_by_both(&dir, &[&v, needle]);
    }
    // A Parquet file cut short (a copy interrupted).
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Parquet, 12);
    let bytes = std::fs::read(dir.join("v.parquet")).unwrap();
    std::fs::write(dir.join("v.parquet"), &bytes[..bytes.len() / 2]).unwrap();
    refused_by_both(&dir, &["v.parquet", "Parquet"]);
}

#[test]
fn session_wrong_or_missing_columns() {
    for fmt in FORMATS {
        let (_g, dir) = tmp();
        good_session(&dir, fmt, 12);
        let (vector, _) = session_rows(12);
        let v = format!("v.{}", fmt.ext());
        write_rows(&dir.join(&v), fmt, &["t", "a_x", "a_y", "A_Z"], &vector);
        refused_by_both(&dir, &[&v, "no column 'a_z'", "'A_Z'"]);
    }
    // A column named twice in the header.
    for fmt in TEXT_FORMATS {
        let (_g, dir) = tmp();
        good_session(&dir, fmt, 12);
        let (vector, _) = session_rows(12);
        let v = format!("v.{}", fmt.ext());
        let rows: Vec<Vec<f64>> = vector.iter().map(|r| [&r[..], &[0.0]].concat()).collect();
        write_rows(
            &dir.join(&v),
            fmt,
            &["t", "a_x", "a_y", "a_z", "a_x"],
            &rows,
        );
        refused_by_both(&dir, &[&v, "'a_x' 2 times"]);
    }
}

#[test]
fn session_ragged_rows() {
    for fmt in TEXT_FORMATS {
        let (_g, dir, v) = session_with_vector_text(fmt, |rows| rows[7].push("1.0".into()));
        refused_by_both(&dir, &[&v, &place(fmt, 7), "5 fields", "header has 4"]);
        let (_g, dir, v) = session_with_vector_text(fmt, |rows| {
            rows[7].pop();
        });
        refused_by_both(&dir, &[&v, &place(fmt, 7), "3 fields"]);
    }
}

#[test]
fn session_nan_and_inf() {
    for fmt in FORMATS {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (_g, dir, v) = session_with_vector_rows(fmt, |rows| rows[9][2] = bad);
            refused_by_both(
                &dir,
                &[&v, &place(fmt, 9), "column 'a_y'", "not a finite number"],
            );
        }
    }
    // Overflowing text (1e400) in the text formats.
    for fmt in TEXT_FORMATS {
        let (_g, dir, v) = session_with_vector_text(fmt, |rows| rows[9][3] = "1e400".into());
        refused_by_both(&dir, &[&v, &place(fmt, 9), "column 'a_z'", "1e400"]);
    }
}

#[test]
fn session_empty_cells() {
    let (_g, dir, v) = session_with_vector_text(Fmt::Csv, |rows| rows[9][1] = String::new());
    refused_by_both(&dir, &[&v, "line 11", "column 'a_x'", "not a number"]);
    let (_g, dir, v) = session_with_vector_text(Fmt::Csv, |rows| rows[9][0] = " ".into());
    refused_by_both(&dir, &[&v, "line 11", "column 't'", "time"]);
}

#[test]
fn session_xyz_missing_value_marker_drops_the_row() {
    // `*` says "no reading here" (docs/formats.md): the row is dropped, counted, never parsed.
    let (_g, dir, _) = session_with_vector_text(Fmt::Xyz, |rows| rows[9][1] = "*".into());
    write_calibration(&dir, "id.json", &["a"]);
    let o = fluxcal(
        &[
            "apply",
            "id.json",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("skipped 1 row of v.xyz: 1 with a missing value"),
        "{}",
        stderr(&o)
    );
    let t = fluxcal::read::read_columns(&dir.join("o.csv"), &["t"], &Default::default()).unwrap();
    assert_eq!(t.rows(), session_rows(12).0.len() - 1);
}

/// One absurd sample (1e300 nT) must be refused cleanly or be unable to decide the calibration:
/// the session holds an ideal sensor, so a calibration that is written must be the identity.
fn refused_or_not_dominated(dir: &Path) {
    let o = fluxcal(&["calibrate", "session.ron", "--out", "cal.json"], dir);
    let msg = stderr(&o);
    assert!(!msg.contains("panicked"), "{msg}");
    if o.status.success() {
        let cal = CalibrationFile::load(&dir.join("cal.json")).unwrap();
        let s = &cal.sensors[0];
        assert!(
            s.scale.iter().all(|k| (k - 1.0).abs() < 1e-6)
                && s.offset.iter().all(|b| b.abs() < 1e-3),
            "dominated by the spike: {s:?}"
        );
    } else {
        assert_eq!(o.status.code(), Some(2), "{msg}");
        let place = msg.contains("line ") || msg.contains("row ");
        assert!(place && msg.contains("1e12"), "{msg}");
        assert!(msg.lines().count() <= 2, "{msg}");
        assert!(!dir.join("cal.json").exists());
    }
}

#[test]
fn session_a_reading_of_1e300_does_not_dominate_the_fit() {
    // In a plateau (row 9) and during a move (row 55).
    for fmt in FORMATS {
        for row in [9, 55] {
            let (_g, dir, _) = session_with_vector_rows(fmt, |rows| rows[row][1] = 1e300);
            refused_or_not_dominated(&dir);
        }
    }
}

#[test]
fn session_a_reference_of_1e300_does_not_dominate_the_fit() {
    for fmt in FORMATS {
        let (_g, dir) = tmp();
        good_session(&dir, fmt, 12);
        let (_, mut scalar) = session_rows(12);
        scalar[5][1] = 1e300;
        let s = format!("s.{}", fmt.ext());
        write_rows(&dir.join(&s), fmt, &SCALAR_COLUMNS, &scalar);
        refused_or_not_dominated(&dir);
    }
}

#[test]
fn session_a_reading_of_1e300_names_its_file_line_and_column() {
    for fmt in FORMATS {
        let (_g, dir, v) = session_with_vector_rows(fmt, |rows| rows[9][1] = 1e300);
        refused_by_both(&dir, &[&v, &place(fmt, 9), "column 'a_x'"]);
        let (_g, dir) = tmp();
        good_session(&dir, fmt, 12);
        let (_, mut scalar) = session_rows(12);
        scalar[5][1] = 1e300;
        let s = format!("s.{}", fmt.ext());
        write_rows(&dir.join(&s), fmt, &SCALAR_COLUMNS, &scalar);
        refused(
            &["calibrate", "session.ron", "--out", "cal.json"],
            &dir,
            &[&s, &place(fmt, 5), "column 'F'"],
        );
    }
}

#[test]
fn session_fewer_samples_than_parameters() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 6);
    refused(
        &[
            "calibrate",
            "session.ron",
            "--out",
            "cal.json",
            "--mode",
            "plateaus",
            "--verbose",
        ],
        &dir,
        &[
            "session.ron",
            "6 static plateaus",
            "at least 10",
            "plateaus.window_s",
        ],
    );
    // Plateau settings that find no dwell say so, with the settings to check.
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    let ron = std::fs::read_to_string(dir.join("session.ron")).unwrap();
    let strict = ron.replacen(
        "sensors:",
        "plateaus: (min_duration_s: 1e9, mode: Plateaus),\n    sensors:",
        1,
    );
    std::fs::write(dir.join("session.ron"), strict).unwrap();
    // The settings are behind --verbose; the first line names the flag's alternative.
    refused(
        &["calibrate", "session.ron", "--out", "cal.json", "--verbose"],
        &dir,
        &[
            "0 static plateaus",
            "min_duration_s = 1000000000 s",
            "hint: --mode all",
        ],
    );
}

#[test]
fn an_absurd_clock_offset_gives_a_short_error() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    let ron = std::fs::read_to_string(dir.join("session.ron")).unwrap();
    let shifted = ron.replacen(
        "sensors:",
        "timing: (clock_offset_s: 1e300),\n    sensors:",
        1,
    );
    std::fs::write(dir.join("session.ron"), shifted).unwrap();
    let msg = refused(
        &["calibrate", "session.ron", "--out", "cal.json", "--verbose"],
        &dir,
        &["does not overlap", "1e300", "clock_offset_s"],
    );
    assert!(msg.len() < 400, "{} characters: {msg}", msg.len());
}

#[test]
fn session_a_reference_that_is_not_positive() {
    for fmt in FORMATS {
        for bad in [0.0, -50_000.0] {
            let (_g, dir) = tmp();
            good_session(&dir, fmt, 12);
            let (_, mut scalar) = session_rows(12);
            scalar[5][1] = bad;
            let s = format!("s.{}", fmt.ext());
            write_rows(&dir.join(&s), fmt, &SCALAR_COLUMNS, &scalar);
            refused(
                &["calibrate", "session.ron", "--out", "cal.json"],
                &dir,
                &[&s, &place(fmt, 5), "column 'F'", "not positive"],
            );
        }
    }
}

#[test]
fn session_duplicate_time_stamps() {
    for fmt in FORMATS {
        let (_g, dir, v) = session_with_vector_rows(fmt, |rows| rows[9][0] = rows[8][0]);
        refused_by_both(
            &dir,
            &[&v, &place(fmt, 9), "column 't'", "repeats", &place(fmt, 8)],
        );
    }
}

#[test]
fn session_decreasing_time_stamps() {
    for fmt in FORMATS {
        let (_g, dir, v) = session_with_vector_rows(fmt, |rows| rows[9][0] = 0.05);
        refused_by_both(
            &dir,
            &[
                &v,
                &place(fmt, 9),
                "column 't'",
                "is before",
                "sort the file",
            ],
        );
    }
    // In the reference file, with huge times: the message stays short.
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    let (_, mut scalar) = session_rows(12);
    scalar[3][0] = 1e300;
    write_rows(&dir.join("s.csv"), Fmt::Csv, &SCALAR_COLUMNS, &scalar);
    let msg = refused(
        &["calibrate", "session.ron", "--out", "cal.json"],
        &dir,
        &["s.csv", "line 6", "1e300"],
    );
    assert!(msg.len() < 400, "{msg}");
}

#[test]
fn session_data_paths_that_do_not_exist_or_are_directories() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    std::fs::remove_file(dir.join("v.csv")).unwrap();
    refused_by_both(
        &dir,
        &["v.csv", "no such file", "relative to the session file"],
    );
    std::fs::create_dir(dir.join("v.csv")).unwrap();
    refused_by_both(&dir, &["v.csv", "is a directory"]);

    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    std::fs::remove_file(dir.join("s.csv")).unwrap();
    refused(
        &["calibrate", "session.ron", "--out", "cal.json"],
        &dir,
        &["s.csv", "no such file"],
    );
    // A data file of another kind.
    write_spec(&dir, "v.txt", None);
    std::fs::write(dir.join("v.txt"), "t,a_x,a_y,a_z\n").unwrap();
    refused_by_both(
        &dir,
        &["v.txt", "unsupported file type", ".csv, .parquet or .xyz"],
    );
}

#[test]
fn session_file_that_does_not_exist_or_is_a_directory() {
    let (_g, dir) = tmp();
    write_calibration(&dir, "id.json", &["a"]);
    std::fs::create_dir(dir.join("s.ron")).unwrap();
    refused(
        &["calibrate", "s.ron", "--out", "cal.json"],
        &dir,
        &["s.ron", "directory", "session description"],
    );
    for session in ["s.ron", "none.ron"] {
        refused(
            &["apply", "id.json", "--session", session, "--out", "o.csv"],
            &dir,
            &[session],
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The session description (RON).

fn spec_refused(text: &[u8], needles: &[&str]) {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    std::fs::write(dir.join("session.ron"), text).unwrap();
    refused_by_both(&dir, needles);
}

#[test]
fn session_ron_that_does_not_parse() {
    spec_refused(
        b"(\n    vector: (path: \"v.csv\" time: \"t\"),\n    sensors: [],\n)\n",
        &["session.ron:2:"],
    );
    spec_refused(
        b"(\n    vector: (path: \"v.csv\", time: \"t\"),\n",
        &["session.ron:"],
    );
    spec_refused(b"", &["session.ron", "empty", "minimal form"]);
    spec_refused(&garbage(), &["session.ron", "UTF-8"]);
    // Valid RON, but a data file named as the session by mistake.
    spec_refused(b"t,a_x,a_y,a_z\n0,1,2,3\n", &["session.ron:1:"]);
}

#[test]
fn session_ron_that_lacks_a_required_field() {
    spec_refused(
        b"(\n    vector: (path: \"v.csv\"),\n    sensors: [(name: \"a\", x: \"a_x\", y: \"a_y\", z: \"a_z\")],\n)\n",
        &["session.ron:2:", "missing field 'time'", "docs/formats.md"],
    );
    spec_refused(
        b"(\n    vector: (path: \"v.csv\", time: \"t\"),\n    sensors: [(name: \"a\", x: \"a_x\", y: \"a_y\")],\n)\n",
        &["session.ron:3:", "missing field 'z'"],
    );
    spec_refused(
        b"(\n    vector: (path: \"v.csv\", time: \"t\"),\n)\n",
        &["session.ron:", "missing field 'sensors'"],
    );
}

#[test]
fn session_ron_with_an_unknown_field_or_an_unusable_value() {
    spec_refused(
        b"(\n    vector: (path: \"v.csv\", time: \"t\", tme: \"t\"),\n    sensors: [(name: \"a\", x: \"a_x\", y: \"a_y\", z: \"a_z\")],\n)\n",
        &["session.ron:2:", "tme"],
    );
    spec_refused(
        b"(vector: (path: \"v.csv\", time: \"t\"), sensors: [])",
        &["session.ron", "no sensors"],
    );
    spec_refused(
        b"(vector: (path: \"v.csv\", time: \"t\"), sensors: [(name: \"a\", x: \"a_x\", y: \"a_x\", z: \"a_z\")])",
        &["session.ron", "'a_x' is used twice"],
    );
}

// ---------------------------------------------------------------------------------------------
// `fluxcal apply`: the calibration file, and the output.

/// A directory with a good CSV session and the calibration file `file` holding `text`.
fn apply_refused(file: &str, text: &[u8], needles: &[&str]) {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    std::fs::write(dir.join(file), text).unwrap();
    refused(
        &["apply", file, "--session", "session.ron", "--out", "o.csv"],
        &dir,
        needles,
    );
}

#[test]
fn calibration_file_that_does_not_parse() {
    apply_refused("c.json", b"", &["c.json", "not a valid calibration file"]);
    apply_refused(
        "c.json",
        b"{\"sensors\": [\n  {\"name\": \"a\",,}\n]}",
        &["c.json", "line 2"],
    );
    apply_refused(
        "c.ron",
        b"(sensors: [(name: \"a\" scale: (1, 1, 1))])",
        &["c.ron", "line 1, column"],
    );
    apply_refused("c.json", &garbage(), &["c.json", "UTF-8"]);
    apply_refused("c.json", b"{\"sensors\": []}", &["c.json", "no sensors"]);
}

#[test]
fn calibration_file_that_lacks_a_field() {
    let (_g, dir) = tmp();
    write_calibration(&dir, "good.json", &["a"]);
    let text = std::fs::read_to_string(dir.join("good.json")).unwrap();
    let lacking: String = {
        let start = text.find("      \"offset\"").unwrap();
        let end = start + text[start..].find("],\n").unwrap() + 3;
        format!("{}{}", &text[..start], &text[end..])
    };
    apply_refused(
        "c.json",
        lacking.as_bytes(),
        &["c.json", "missing field `offset`", "line"],
    );

    write_calibration(&dir, "good.ron", &["a"]);
    let text = std::fs::read_to_string(dir.join("good.ron")).unwrap();
    let lacking = text.replacen("n_samples: 10,", "", 1);
    assert_ne!(lacking, text);
    apply_refused("c.ron", lacking.as_bytes(), &["c.ron", "n_samples"]);
}

#[test]
fn calibration_file_with_unusable_values() {
    let (_g, dir) = tmp();
    write_calibration(&dir, "good.json", &["a"]);
    let text = std::fs::read_to_string(dir.join("good.json")).unwrap();
    let zero_scale = text.replacen("\"scale\": [\n        1.0", "\"scale\": [\n        0.0", 1);
    assert_ne!(zero_scale, text);
    apply_refused("c.json", zero_scale.as_bytes(), &["c.json", "sensor \"a\""]);
    let huge = text.replacen(
        "\"offset\": [\n        0.0",
        "\"offset\": [\n        1e400",
        1,
    );
    assert_ne!(huge, text);
    apply_refused("c.json", huge.as_bytes(), &["c.json"]);
}

/// The calibration `edit` makes of an identity one, saved as `c.ron` (RON keeps NaN and inf), is
/// refused by `apply` with the file, the sensor and `needles` named, and nothing written.
fn apply_refuses_calibration(edit: impl FnOnce(&mut CalibrationFile), needles: &[&str]) {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    write_calibration_with(&dir, "c.ron", &["a"], edit);
    let mut all = vec!["c.ron"];
    all.extend_from_slice(needles);
    refused(
        &[
            "apply",
            "c.ron",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
        ],
        &dir,
        &all,
    );
}

#[test]
fn calibration_file_with_values_no_probe_can_have() {
    let a = "sensor \"a\"";
    for v in [1e300, -1e13, f64::INFINITY] {
        apply_refuses_calibration(|c| c.sensors[0].offset[0] = v, &[a, "offset[0]"]);
    }
    apply_refuses_calibration(|c| c.sensors[0].offset[2] = f64::NAN, &[a, "offset[2]"]);
    for v in [5e-324, 1e-300, 1e-4, 1e4, 1e300] {
        apply_refuses_calibration(
            |c| c.sensors[0].scale[1] = v,
            &[a, "scale[1]", "[1e-3, 1e3]"],
        );
    }
    for v in [std::f64::consts::FRAC_PI_2, -2.0, f64::NAN] {
        apply_refuses_calibration(|c| c.sensors[0].theta[2] = v, &[a, "theta[2]"]);
    }
    apply_refuses_calibration(
        |c| c.sensors[0].position = Some([0.0, f64::NAN, 0.0]),
        &[a, "position[1]", "finite"],
    );
    apply_refuses_calibration(
        |c| c.sensors[0].correlation[3][4] = f64::INFINITY,
        &[a, "correlation[3][4]", "finite"],
    );
    apply_refuses_calibration(
        |c| c.sensors[0].std_error.offset[0] = f64::NAN,
        &[a, "std_error.offset[0]", "finite"],
    );
}

#[test]
fn calibration_file_whose_reference_sensor_is_not_in_it() {
    apply_refuses_calibration(
        |c| c.reference_sensor = Some("P9".into()),
        &["reference_sensor \"P9\"", "(a)"],
    );
}

#[test]
fn calibration_file_that_names_a_sensor_twice() {
    apply_refuses_calibration(
        |c| c.sensors.push(c.sensors[0].clone()),
        &["sensor \"a\"", "twice"],
    );
}

#[test]
fn calibration_file_with_generous_but_possible_values_is_applied() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    write_calibration_with(&dir, "c.ron", &["a"], |c| {
        c.sensors[0].scale = [1e-3, 1e3, 1.0];
        c.sensors[0].offset = [1e12, -1e12, 0.0];
        c.sensors[0].theta = [1.5, -1.5, 0.0];
        c.reference_sensor = Some("a".into());
    });
    // Such a calibration takes the field far outside Earth's: refused, naming the calibration,
    // unless the survey's units are declared.
    refused(
        &[
            "apply",
            "c.ron",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
        ],
        &dir,
        &["probe a", "does not fit this survey"],
    );
    let spec = std::fs::read_to_string(dir.join("session.ron")).unwrap();
    let declared = spec.replacen("time: \"t\"", "time: \"t\", units: nT", 1);
    assert_ne!(spec, declared);
    std::fs::write(dir.join("session.ron"), declared).unwrap();
    let o = fluxcal(
        &[
            "apply",
            "c.ron",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn calibration_file_that_does_not_exist_is_a_directory_or_has_another_extension() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    std::fs::create_dir(dir.join("cal.json")).unwrap();
    write_calibration(&dir, "c.json", &["a"]);
    std::fs::copy(dir.join("c.json"), dir.join("c.txt")).unwrap();
    for (file, needle) in [
        ("none.json", "none.json"),
        ("cal.json", "cal.json"),
        ("c.txt", "*.json or *.ron"),
    ] {
        refused(
            &["apply", file, "--session", "session.ron", "--out", "o.csv"],
            &dir,
            &[needle],
        );
    }
}

#[test]
fn calibration_file_in_ron_from_which_a_probe_is_missing() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    write_calibration(&dir, "c.ron", &["b", "c"]);
    refused(
        &[
            "apply",
            "c.ron",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
        ],
        &dir,
        &["c.ron", "no calibration for sensor \"a\"", "b, c"],
    );
}

#[test]
fn apply_outputs_that_cannot_be_written() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    write_calibration(&dir, "c.json", &["a"]);
    std::fs::create_dir(dir.join("sub")).unwrap();
    std::fs::write(dir.join("old.csv"), "precious").unwrap();
    for (out, needles) in [
        ("missing/o.csv", &["missing", "does not exist"][..]),
        ("sub", &["sub", "is a directory"][..]),
        ("o.txt", &["o.txt", ".csv or *.parquet"][..]),
        ("o.xyz", &["o.xyz", ".csv or *.parquet"][..]),
        ("old.csv", &["old.csv", "--force"][..]),
    ] {
        refused(
            &["apply", "c.json", "--session", "session.ron", "--out", out],
            &dir,
            needles,
        );
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("old.csv")).unwrap(),
        "precious"
    );
    refused(
        &[
            "apply",
            "c.json",
            "--session",
            "session.ron",
            "--out",
            "o.csv",
            "--chunk-rows",
            "0",
        ],
        &dir,
        &["--chunk-rows"],
    );
}

#[test]
fn apply_stopped_by_a_bad_row_late_in_the_file_leaves_no_partial_output() {
    // The bad row comes after several chunks have been written to the temporary file.
    for (fmt, out) in [
        (Fmt::Csv, "o.csv"),
        (Fmt::Parquet, "o.parquet"),
        (Fmt::Xyz, "o.csv"),
    ] {
        let (_g, dir, v) = session_with_vector_rows(fmt, |rows| rows[400][3] = f64::NAN);
        write_calibration(&dir, "c.json", &["a"]);
        refused(
            &[
                "apply",
                "c.json",
                "--session",
                "session.ron",
                "--out",
                out,
                "--chunk-rows",
                "50",
            ],
            &dir,
            &[&v, &place(fmt, 400), "column 'a_z'"],
        );
    }
}

// ---------------------------------------------------------------------------------------------
// `fluxcal calibrate`: outputs.

#[test]
fn calibrate_outputs_that_cannot_be_written_are_refused_before_any_work() {
    let (_g, dir) = tmp();
    good_session(&dir, Fmt::Csv, 12);
    std::fs::create_dir(dir.join("sub")).unwrap();
    std::fs::write(dir.join("file"), "x").unwrap();
    for (args, needles) in [
        (
            &["--out", "missing/c.json"][..],
            &["missing", "does not exist"][..],
        ),
        (&["--out", "sub"][..], &["sub", "is a directory"][..]),
        (&["--out", "c.txt"][..], &["c.txt", "*.json or *.ron"][..]),
        (
            &["--out", "c.json", "--report", "file"][..],
            &["file", "not a directory"][..],
        ),
        (
            &["--out", "c.json", "--report", "missing/report"][..],
            &["missing", "does not exist"][..],
        ),
    ] {
        let mut all = vec!["calibrate", "session.ron"];
        all.extend(args);
        let msg = refused(&all, &dir, needles);
        // Refused before loading: no calibration table was printed.
        assert!(!msg.contains("samples read"), "{msg}");
    }
}

#[test]
fn the_good_session_fixture_calibrates_in_every_format() {
    // The fixtures above are refused for the one defect each test puts in, not for another.
    for fmt in FORMATS {
        let (_g, dir) = tmp();
        good_session(&dir, fmt, 12);
        let o = fluxcal(&["calibrate", "session.ron", "--out", "cal.json"], &dir);
        assert!(o.status.success(), "{fmt:?}: {}", stderr(&o));
        write_calibration(&dir, "id.json", &["a"]);
        let o = fluxcal(
            &[
                "apply",
                "id.json",
                "--session",
                "session.ron",
                "--out",
                "o.csv",
            ],
            &dir,
        );
        assert!(o.status.success(), "{fmt:?}: {}", stderr(&o));
    }
}
