//! Mutation fuzzing of every reader a user's file reaches: paired CSV, XYZ, the session RON and
//! the calibration file (JSON and RON). cargo-fuzz needs a nightly toolchain, which this project's
//! machines do not have, so this is a deterministic mutation fuzzer over the seed corpus in
//! `tests/fuzz-corpus/`: byte flips, insertions, deletions, duplicated and truncated spans, and
//! interesting tokens. Each reader must return `Ok` or an error, never panic.
//!
//! CI runs a short pass (`FLUXCAL_FUZZ_CASES`, default 1 500 per target); a long run:
//! `FLUXCAL_FUZZ_CASES=250000 cargo test --release --test suite fuzz_readers:: -- --nocapture`
//! (4 targets × 250 000 = one million executions).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use fluxcal::calfile::{CalibrationFile, Format};
use fluxcal::prep::SessionSpec;
use fluxcal::read::{PairedColumns, ReadOptions, read_columns, read_paired};

const TOKENS: &[&[u8]] = &[
    b",",
    b"\n",
    b"\r\n",
    b"\"",
    b"NaN",
    b"inf",
    b"-inf",
    b"1e300",
    b"-1e308",
    b"*",
    b"/",
    b" ",
    b"\t",
    b"0",
    b"-0",
    b"(",
    b")",
    b"[",
    b"]",
    b"{",
    b"}",
    b":",
    b"null",
    b"\xff\xfe",
    b"\0",
    b"x",
    b"F",
    b"2026-03-01T12:00:00Z",
    b"99999999999999999999",
];

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // splitmix64: deterministic, good enough to drive mutations.
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..=rng.below(4) {
        let at = rng.below(data.len() + 1);
        match rng.below(6) {
            0 if !data.is_empty() => {
                let i = at.min(data.len() - 1);
                data[i] ^= 1 << rng.below(8);
            }
            1 => {
                let token = TOKENS[rng.below(TOKENS.len())];
                data.splice(at..at, token.iter().copied());
            }
            2 if at < data.len() => {
                let end = (at + 1 + rng.below(16)).min(data.len());
                data.drain(at..end);
            }
            3 if at < data.len() => {
                let end = (at + 1 + rng.below(64)).min(data.len());
                let span: Vec<u8> = data[at..end].to_vec();
                data.splice(at..at, span);
            }
            4 => data.truncate(at),
            _ => data.insert(at.min(data.len()), rng.next() as u8),
        }
    }
    data
}

fn cases() -> usize {
    std::env::var("FLUXCAL_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1500)
}

fn corpus(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fuzz-corpus")
            .join(name),
    )
    .unwrap()
}

/// Runs `target` on `cases()` mutations of `seed` written to `file`; fails on the first panic,
/// saving the input next to the corpus as `crash-*` so it can be added as a regression case.
fn fuzz(seed_name: &str, file_name: &str, target: impl Fn(&Path)) {
    let dir = tempfile::tempdir().unwrap();
    let path: PathBuf = dir.path().join(file_name);
    let seed = corpus(seed_name);
    let mut rng = Rng(seed.len() as u64 ^ 0x5eed);
    let n = cases();
    for case in 0..n {
        let input = if case == 0 {
            seed.clone()
        } else {
            mutate(&seed, &mut rng)
        };
        std::fs::write(&path, &input).unwrap();
        if catch_unwind(AssertUnwindSafe(|| target(&path))).is_err() {
            let crash =
                Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("crash-{seed_name}-{case}"));
            std::fs::write(&crash, &input).unwrap();
            panic!(
                "{seed_name}: case {case} panicked; input saved to {}",
                crash.display()
            );
        }
    }
    println!("{seed_name}: {n} executions without a panic");
}

#[test]
fn paired_csv_reader_never_panics() {
    let cols = PairedColumns {
        x: "x".into(),
        y: "y".into(),
        z: "z".into(),
        reference: Some("F".into()),
        temperature: None,
    };
    fuzz("paired.csv", "in.csv", |p| {
        let _ = read_paired(p, &cols, false);
        let _ = read_paired(p, &cols, true);
    });
}

#[test]
fn xyz_reader_never_panics() {
    let opts = ReadOptions::default();
    fuzz("survey.xyz", "in.xyz", |p| {
        let _ = read_columns(p, &["FLUXA_X", "FLUXA_Y", "FLUXA_Z", "TIME"], &opts);
    });
}

#[test]
fn session_ron_reader_never_panics() {
    fuzz("session.ron", "in.ron", |p| {
        let _ = fluxcal::read::read_spec(p);
        if let Ok(text) = std::fs::read_to_string(p) {
            let _ = ron::from_str::<SessionSpec>(&text);
        }
    });
}

#[test]
fn calibration_file_reader_never_panics() {
    fuzz("calibration.json", "in.json", |p| {
        let _ = CalibrationFile::load(p);
        if let Ok(text) = std::fs::read_to_string(p) {
            // The same bytes as RON, too.
            let _ = CalibrationFile::from_text(&text, Format::Ron, p);
        }
    });
}
