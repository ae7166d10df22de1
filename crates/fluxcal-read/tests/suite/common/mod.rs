//! Fixtures written into temporary directories.
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use fluxcal_read::{write_csv, write_parquet_with_row_groups};

/// A two-probe session: vector samples at 10 Hz, scalar at 2 Hz.
pub struct Fixture {
    pub time: Vec<f64>,
    /// p1_x, p1_y, p1_z, p2_x, p2_y, p2_z.
    pub probes: [Vec<f64>; 6],
    pub ref_time: Vec<f64>,
    pub field: Vec<f64>,
}

pub const PROBE_COLUMNS: [&str; 6] = ["p1_x", "p1_y", "p1_z", "p2_x", "p2_y", "p2_z"];

impl Fixture {
    pub fn new(rows: usize) -> Self {
        let time: Vec<f64> = (0..rows).map(|i| i as f64 * 0.1).collect();
        let wave = |k: f64| -> Vec<f64> {
            time.iter()
                .map(|t| 20_000.0 * (t * 0.3 + k).sin() + k * 0.001 - 1.0 / 3.0)
                .collect()
        };
        let probes = [
            wave(0.0),
            wave(1.0),
            wave(2.0),
            wave(3.0),
            wave(4.0),
            wave(5.0),
        ];
        let ref_time: Vec<f64> = (0..rows / 5).map(|i| i as f64 * 0.5 + 0.05).collect();
        let field = ref_time.iter().map(|t| 50_000.0 + t.cos()).collect();
        Fixture {
            time,
            probes,
            ref_time,
            field,
        }
    }

    pub fn vector_columns(&self) -> Vec<(&str, &[f64])> {
        let mut columns = vec![("t", self.time.as_slice())];
        columns.extend(
            PROBE_COLUMNS
                .iter()
                .copied()
                .zip(self.probes.iter().map(Vec::as_slice)),
        );
        columns
    }

    pub fn scalar_columns(&self) -> Vec<(&str, &[f64])> {
        vec![
            ("t", self.ref_time.as_slice()),
            ("F", self.field.as_slice()),
        ]
    }

    /// Writes vector and scalar files in `ext` and the session RON; returns the RON path.
    pub fn write_session(&self, dir: &Path, ext: &str) -> PathBuf {
        let vector = dir.join(format!("fluxgates.{ext}"));
        let scalar = dir.join(format!("scalar.{ext}"));
        write_any(&vector, &self.vector_columns());
        write_any(&scalar, &self.scalar_columns());
        let spec = dir.join(format!("session_{ext}.ron"));
        std::fs::write(
            &spec,
            session_ron(&format!("fluxgates.{ext}"), &format!("scalar.{ext}")),
        )
        .unwrap();
        spec
    }
}

pub fn session_ron(vector: &str, scalar: &str) -> String {
    format!(
        r#"(
    vector: (path: "{vector}", time: "t"),
    scalar: (path: "{scalar}", time: "t", field: "F"),
    sensors: [
        (name: "P1", x: "p1_x", y: "p1_y", z: "p1_z", position: (0.0, 0.0, 0.0)),
        (name: "P2", x: "p2_x", y: "p2_y", z: "p2_z", position: (0.5, 0.0, 0.0)),
    ],
)"#
    )
}

pub fn write_any(path: &Path, columns: &[(&str, &[f64])]) {
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => write_csv(path, columns).unwrap(),
        // Small row groups so slices cross group boundaries.
        Some("parquet") => write_parquet_with_row_groups(path, columns, Some(37)).unwrap(),
        Some("xyz") => write_xyz(path, columns),
        other => panic!("no writer for {other:?}"),
    }
}

/// The airborne layout: two comment lines, the names in a `/` comment, right-aligned fields.
pub fn write_xyz(path: &Path, columns: &[(&str, &[f64])]) {
    let mut text = String::from("/\n/ written by the fluxcal-read tests\n/");
    for (name, _) in columns {
        write!(text, " {name:>24}").unwrap();
    }
    text.push('\n');
    let rows = columns.first().map_or(0, |(_, v)| v.len());
    for r in 0..rows {
        for (_, values) in columns {
            write!(text, " {:>24?}", values[r]).unwrap();
        }
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// The magnav sample folder, or `None` with a note when it is absent.
pub fn magnav_file(name: &str) -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/magnav")
        .join(name);
    if path.is_file() {
        Some(path)
    } else {
        eprintln!("note: {} is absent; skipping this test", path.display());
        None
    }
}
