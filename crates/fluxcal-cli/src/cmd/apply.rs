//! `fluxcal apply CAL.json --session SURVEY.ron --out OUT.csv|OUT.parquet`: every vector sample of
//! a survey, corrected into the common frame, with total fields and gradients along the bar.
//! Streams in chunks, so a survey larger than memory works.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use fluxcal_align::Baselines;
use fluxcal_calfile::{CalibrationFile, persist, temp_file_beside};
use fluxcal_model::Correction;
use fluxcal_model::linalg::norm;
use fluxcal_read::{TableWriter, read_spec, vector_chunks};

use crate::output::check_table_output;

/// Arguments of `fluxcal apply`.
#[derive(Args, Debug)]
pub struct ApplyArgs {
    /// The calibration file (.json or .ron).
    pub calibration: PathBuf,
    /// The survey session (RON); the scalar reference may be omitted.
    #[arg(long)]
    pub session: PathBuf,
    /// Output table (.csv or .parquet).
    #[arg(long)]
    pub out: PathBuf,
    /// Samples per chunk (memory is bounded by this).
    #[arg(long, default_value_t = 65_536)]
    pub chunk_rows: usize,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Output columns: `t` (s), per probe `NAME_x, NAME_y, NAME_z` (nT, common frame) and `NAME_f`
/// (total field, nT), then per consecutive pair `grad_A_B_x, _y, _z` (nT/m).
pub fn run(args: &ApplyArgs) -> Result<()> {
    check_table_output(&args.out, args.force)?;
    if args.chunk_rows == 0 {
        bail!("--chunk-rows 0: give at least 1");
    }
    let calibration = CalibrationFile::load(&args.calibration)?;
    let spec = read_spec(&args.session)?;
    let base_dir = args.session.parent().map(PathBuf::from).unwrap_or_default();
    let mut inputs = vec![args.calibration.clone(), args.session.clone()];
    inputs.push(base_dir.join(&spec.vector.path));
    inputs.extend(spec.scalar.iter().map(|s| base_dir.join(&s.path)));
    refuse_overwriting_an_input(&args.out, &inputs)?;
    let correctors = spec
        .sensors
        .iter()
        .map(|s| {
            let entry = calibration.require(&s.name, &args.calibration)?;
            entry
                .correction()
                .with_context(|| format!("{}: sensor {:?}", args.calibration.display(), s.name))
        })
        .collect::<Result<Vec<_>>>()?;
    let names: Vec<&str> = spec.sensors.iter().map(|s| s.name.as_str()).collect();
    let positions: Vec<[f64; 3]> = spec.sensors.iter().map(|s| s.position).collect();
    let baselines = if names.len() > 1 {
        Some(
            Baselines::new(&positions)
                .with_context(|| format!("{}: sensor positions", args.session.display()))?,
        )
    } else {
        None
    };
    let mut columns = vec!["t".to_string()];
    for n in &names {
        columns.extend(["x", "y", "z", "f"].map(|c| format!("{n}_{c}")));
    }
    for pair in names.windows(2) {
        columns.extend(["x", "y", "z"].map(|c| format!("grad_{}_{}_{c}", pair[0], pair[1])));
    }

    let _graceful = crate::interrupt::Graceful::new();
    let tmp = temp_file_beside(&args.out)?;
    let mut writer = TableWriter::new(tmp.as_file().try_clone()?, &args.out, &columns)?;
    let chunks = vector_chunks(&spec, &base_dir, args.chunk_rows)?;
    let show = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
    let bar = if show {
        indicatif::ProgressBar::new(0)
    } else {
        indicatif::ProgressBar::hidden()
    };

    let mut buffers = ChunkBuffers::new(names.len(), names.len().saturating_sub(1));
    let mut skipped = 0;
    for chunk in chunks {
        crate::interrupt::check()?;
        let chunk = chunk?;
        skipped += chunk.skipped.total();
        buffers.fill(&chunk.field_nt, &correctors, baselines.as_ref())?;
        let mut cols: Vec<&[f64]> = vec![&chunk.time_s];
        cols.extend(buffers.columns());
        writer.write_chunk(&cols)?;
        bar.inc(chunk.time_s.len() as u64);
    }
    bar.finish_and_clear();
    let rows = writer.finish()?;
    crate::interrupt::check()?;
    persist(tmp, &args.out, args.force)?;
    if skipped > 0 {
        eprintln!("skipped {skipped} rows with missing values");
    }
    println!(
        "wrote {} samples × {} columns to {}",
        rows,
        columns.len(),
        args.out.display()
    );
    Ok(())
}

/// `--out --force` naming one of the run's own inputs would destroy it: refused (a path that does
/// not exist yet cannot be an input).
fn refuse_overwriting_an_input(out: &Path, inputs: &[PathBuf]) -> Result<()> {
    let Ok(target) = out.canonicalize() else {
        return Ok(());
    };
    if let Some(input) = inputs
        .iter()
        .find(|i| i.canonicalize().is_ok_and(|c| c == target))
    {
        bail!(
            "--out {} is an input of this run ({}); name another output file",
            out.display(),
            input.display()
        );
    }
    Ok(())
}

/// Per-chunk buffers, reused: corrected vectors per probe, gradients per pair, and the flat
/// columns written out.
struct ChunkBuffers {
    corrected: Vec<Vec<[f64; 3]>>,
    gradients: Vec<Vec<[f64; 3]>>,
    flat: Vec<Vec<f64>>,
}

impl ChunkBuffers {
    fn new(probes: usize, pairs: usize) -> Self {
        ChunkBuffers {
            corrected: vec![Vec::new(); probes],
            gradients: vec![Vec::new(); pairs],
            flat: vec![Vec::new(); 4 * probes + 3 * pairs],
        }
    }

    fn fill(
        &mut self,
        raw: &[Vec<[f64; 3]>],
        correctors: &[Correction],
        baselines: Option<&Baselines>,
    ) -> Result<()> {
        let rows = raw.first().map_or(0, Vec::len);
        for ((out, readings), c) in self.corrected.iter_mut().zip(raw).zip(correctors) {
            out.resize(rows, [0.0; 3]);
            c.apply_into(readings, out)?;
        }
        if let Some(b) = baselines {
            for g in &mut self.gradients {
                g.resize(rows, [0.0; 3]);
            }
            let fields: Vec<&[[f64; 3]]> = self.corrected.iter().map(Vec::as_slice).collect();
            let mut outs: Vec<&mut [[f64; 3]]> =
                self.gradients.iter_mut().map(Vec::as_mut_slice).collect();
            b.gradients_into(&fields, &mut outs)?;
        }
        // `flat` has 4 columns per probe and 3 per pair (`new`), so `col + k` stays in bounds.
        let mut col = 0;
        for probe in &self.corrected {
            for k in 0..4 {
                let flat = &mut self.flat[col + k];
                flat.clear();
                flat.extend(probe.iter().map(|v| if k < 3 { v[k] } else { norm(v) }));
            }
            col += 4;
        }
        for pair in &self.gradients {
            for k in 0..3 {
                let flat = &mut self.flat[col + k];
                flat.clear();
                flat.extend(pair.iter().map(|v| v[k]));
            }
            col += 3;
        }
        Ok(())
    }

    fn columns(&self) -> impl Iterator<Item = &[f64]> {
        self.flat.iter().map(Vec::as_slice)
    }
}
