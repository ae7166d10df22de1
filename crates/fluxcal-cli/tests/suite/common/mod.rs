//! Helpers shared by the CLI test files: running the binary, fixtures, and the checks every
//! refusal must pass.
// Each test file uses its own subset of these helpers.
#![allow(dead_code)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use fluxcal::calfile::{ErrorStats, ModelName, ParameterSigma, SensorCalibration};

pub fn fluxcal(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fluxcal"))
        .args(args)
        .current_dir(dir)
        .env("CI", "1")
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("the binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Readings of a sensor with Table-1-like errors at `attitudes` (α1, α2 in degrees), field `f_nt`.
pub fn paired_csv(path: &Path, attitudes: &[(f64, f64)], f_nt: f64) {
    std::fs::write(path, paired_text(attitudes, f_nt)).unwrap();
}

/// The text of [`paired_csv`].
pub fn paired_text(attitudes: &[(f64, f64)], f_nt: f64) -> String {
    let model = fluxcal::model::ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    };
    let mut text = String::from("x,y,z,F\n");
    for &(a1, a2) in attitudes {
        let (a1, a2) = (a1.to_radians(), a2.to_radians());
        let bt = [
            f_nt * a1.cos() * a2.cos(),
            f_nt * a1.cos() * a2.sin(),
            f_nt * a1.sin(),
        ];
        let bm = model.measure(&bt);
        text.push_str(&format!("{:?},{:?},{:?},{:?}\n", bm[0], bm[1], bm[2], f_nt));
    }
    text
}

pub fn grid() -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for a1 in [-60.0, -20.0, 20.0, 60.0] {
        for k in 0..8 {
            out.push((a1, 45.0 * k as f64));
        }
    }
    out
}

pub fn tmp() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().to_path_buf();
    (dir, path)
}

/// Every file and directory under `dir`, relative to it.
pub fn listing(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            out.insert(path.strip_prefix(dir).unwrap().to_path_buf());
            if path.is_dir() {
                stack.push(path);
            }
        }
    }
    out
}

/// Runs the binary in `dir` and checks what every refusal must be: exit code 2, one or two plain
/// lines on stderr containing each of `needles` (besides `hint:` lines and, under `--verbose`,
/// indented details), the error's line at most 160 characters in the user's words
/// ([`assert_user_words`]), no panic text, and nothing new in `dir` (neither an output nor a
/// temporary file). Returns stderr for further checks.
pub fn refused(args: &[&str], dir: &Path, needles: &[&str]) -> String {
    let before = listing(dir);
    let o = fluxcal(args, dir);
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {msg}");
    assert!(
        !msg.contains("panicked") && !msg.contains("RUST_BACKTRACE"),
        "{args:?}: {msg}"
    );
    // `hint:` lines (flags that address the cause) follow the error, and `--verbose` details.
    let plain: Vec<&str> = msg
        .lines()
        .filter(|l| !l.starts_with("hint: ") && !l.starts_with("  "))
        .collect();
    let lines = plain.len();
    assert!((1..=2).contains(&lines), "{args:?}: {lines} lines: {msg}");
    // `--skip-invalid` may first say what it dropped; the error is the last line.
    let last = plain.last().copied().unwrap_or_default();
    assert!(last.starts_with("error: "), "{args:?}: {msg}");
    assert_user_words(last);
    assert!(!msg.contains("::"), "{args:?}: a Rust path in: {msg}");
    for needle in needles {
        assert!(msg.contains(needle), "{args:?}: no {needle:?} in: {msg}");
    }
    let after = listing(dir);
    let new: Vec<_> = after.difference(&before).collect();
    assert!(new.is_empty(), "{args:?} left {new:?} behind");
    msg
}

/// What every message must be: a first line of at most 160 characters, and no Rust in it (no
/// paths `a::b`, no type names such as `ModelKind` or `OffsetsOnly`). `StaticSamples`, a value
/// the session file takes, is the user's word.
pub fn assert_user_words(msg: &str) {
    let first = msg
        .lines()
        .find(|l| !l.starts_with("warning: "))
        .unwrap_or_default();
    assert!(
        first.chars().count() <= 160,
        "first line over 160 characters: {first}"
    );
    assert!(!msg.contains("::"), "a Rust path in: {msg}");
    for word in msg.split(|c: char| !c.is_alphanumeric() && c != '_') {
        let camel = word.len() > 2
            && word != "NaN"
            && word != "StaticSamples"
            && word.starts_with(|c: char| c.is_ascii_uppercase())
            && word.chars().skip(1).any(|c| c.is_ascii_uppercase())
            && word.chars().any(|c| c.is_ascii_lowercase());
        assert!(!camel, "a type name {word:?} in: {msg}");
    }
}

/// A calibration entry for an ideal sensor (identity model, zero σ).
pub fn identity_sensor(name: &str) -> SensorCalibration {
    SensorCalibration {
        name: name.into(),
        scale: [1.0; 3],
        theta: [0.0; 3],
        offset: [0.0; 3],
        std_error: ParameterSigma {
            scale: [0.0; 3],
            theta: [0.0; 3],
            offset: [0.0; 3],
        },
        correlation: fluxcal::model::ParameterMatrix::from_fn(9, |i, j| f64::from(i == j)),
        residual: ErrorStats {
            rms_nt: 0.0,
            max_nt: 0.0,
        },
        before: ErrorStats {
            rms_nt: 0.0,
            max_nt: 0.0,
        },
        n_samples: 10,
        model: ModelName::Full,
        sigma_nt: None,
        convergence: None,
        position: None,
        alignment: None,
        alignment_sigma_rad: None,
        downweighted_fraction: None,
        sensor: None,
        units: None,
        sigma_source: None,
        thermal: None,
    }
}

/// The cells of the HTML table with `id`, row by row (header row first).
pub fn table(html: &str, id: &str) -> Vec<Vec<String>> {
    let start = html
        .find(&format!("<table id=\"{id}\">"))
        .unwrap_or_else(|| panic!("no table {id}"));
    let body = &html[start..];
    let body = &body[..body.find("</table>").unwrap()];
    body.split("<tr>")
        .skip(1)
        .map(|row| {
            row.split(['<', '>'])
                .collect::<Vec<_>>()
                .windows(2)
                .filter(|w| w[0].starts_with("td") || w[0] == "th")
                .map(|w| w[1].to_string())
                .collect()
        })
        .collect()
}

/// "v ± s" → (v, decimals printed).
fn printed(cell: &str) -> (f64, usize) {
    let value = cell.split(" ± ").next().unwrap();
    let decimals = value.split('.').nth(1).map_or(0, str::len);
    (
        value.parse().unwrap_or_else(|_| panic!("{cell:?}")),
        decimals,
    )
}

/// `cell` shows `want` rounded to the digits it prints.
pub fn shows(cell: &str, want: f64) {
    let (value, decimals) = printed(cell);
    let half_digit = 0.5 * 10f64.powi(-(decimals as i32)) * (1.0 + 1e-9);
    assert!(
        (value - want).abs() <= half_digit,
        "cell {cell:?} does not show {want}"
    );
}
