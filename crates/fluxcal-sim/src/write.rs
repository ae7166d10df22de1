//! Files: the paired CSV of the paper's simulation and the laboratory session directory.
//!
//! Numbers are written with `{:?}`: Rust's shortest representation that reads back to the same
//! `f64` (so a file round-trips exactly), and unlike `{}` it keeps a `.0` on whole numbers, so a
//! column such as `F = 5000` is not taken for integers by a reader that infers types.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Result, SimError};
use crate::lab::{LabSimulation, SESSION_FILE, TRUTH_FILE};
use crate::paper::PairedSimulation;

/// The file format of the vector stream. Only CSV is written here; Parquet conversion belongs to
/// `fluxcal-read`'s tools.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum VectorFormat {
    /// Comma-separated text with a header row.
    #[default]
    Csv,
}

/// Writes the paper's simulation as a CSV with columns `x,y,z,F` (nT; one row per attitude) at
/// `path`, and the error model behind it as `truth.ron` in the same directory. Returns the path of
/// `truth.ron`.
pub fn write_paired_csv(path: &Path, sim: &PairedSimulation) -> Result<PathBuf> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(SimError::io(dir))?;
    write_with(path, |out| {
        writeln!(out, "x,y,z,F")?;
        for (bm, f) in sim.vector_nt.iter().zip(&sim.reference_nt) {
            writeln!(out, "{:?},{:?},{:?},{f:?}", bm[0], bm[1], bm[2])?;
        }
        Ok(())
    })?;
    let truth_path = dir.join(TRUTH_FILE);
    write_ron(&truth_path, &sim.truth, "the error model")?;
    Ok(truth_path)
}

/// Writes a laboratory session into `dir` (created if missing): the vector stream, `scalar.csv`
/// (`t,F`), `session.ron` (the session's [`fluxcal_prep::SessionSpec`]) and `truth.ron` (the
/// [`crate::LabTruth`]). Returns the path of `session.ron`.
pub fn write_lab_session(dir: &Path, sim: &LabSimulation, format: VectorFormat) -> Result<PathBuf> {
    let VectorFormat::Csv = format;
    std::fs::create_dir_all(dir).map_err(SimError::io(dir))?;
    let spec = &sim.session.spec;
    let vector = &sim.session.vector;

    write_with(&dir.join(&spec.vector.path), |out| {
        write!(out, "{}", spec.vector.time)?;
        for s in &spec.sensors {
            write!(out, ",{},{},{}", s.x, s.y, s.z)?;
        }
        // Each probe's thermometer, after every probe's components (thermal sessions only).
        for s in &spec.sensors {
            if let Some(column) = &s.temperature {
                write!(out, ",{column}")?;
            }
        }
        writeln!(out)?;
        for (k, t) in vector.time_s.iter().enumerate() {
            write!(out, "{t:?}")?;
            for probe in &vector.probes {
                let [x, y, z] = probe.field_nt[k];
                write!(out, ",{x:?},{y:?},{z:?}")?;
            }
            for probe in &vector.probes {
                if let Some(t) = &probe.temperature_c {
                    write!(out, ",{:?}", t[k])?;
                }
            }
            writeln!(out)?;
        }
        Ok(())
    })?;

    if let (Some(scalar), Some(reference)) = (&spec.scalar, &sim.session.reference) {
        write_with(&dir.join(&scalar.path), |out| {
            writeln!(out, "{},{}", scalar.time, scalar.field)?;
            for (t, f) in reference.time_s.iter().zip(&reference.field_nt) {
                writeln!(out, "{t:?},{f:?}")?;
            }
            Ok(())
        })?;
    }

    let session_path = dir.join(SESSION_FILE);
    write_ron(&session_path, spec, "the session description")?;
    write_ron(&dir.join(TRUTH_FILE), &sim.truth, "the truth")?;
    Ok(session_path)
}

/// Writes `value` as pretty RON.
fn write_ron<T: Serialize>(path: &Path, value: &T, what: &'static str) -> Result<()> {
    let text = ron::ser::to_string_pretty(value, ron::ser::PrettyConfig::default())
        .map_err(|source| SimError::Serialize { what, source })?;
    std::fs::write(path, text + "\n").map_err(SimError::io(path))
}

/// Creates `path` and streams into it through a buffer; every I/O error names the path.
fn write_with(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let file = File::create(path).map_err(SimError::io(path))?;
    let mut out = BufWriter::new(file);
    body(&mut out)
        .and_then(|()| out.flush())
        .map_err(SimError::io(path))
}
