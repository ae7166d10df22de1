//! `fluxcal apply CAL.json --session SURVEY.ron --out OUT.csv|OUT.parquet`: every vector sample of
//! a survey, corrected into the common frame, with total fields and gradients along the bar.
//! Streams in chunks, so a survey larger than memory works.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args;
use fluxcal::CalibrationFile;
use fluxcal::apply::{CorrectedChunk, SurveyCorrection};
use fluxcal::calfile::{persist, temp_file_beside};
use fluxcal::read::{TableWriter, read_spec};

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
    let correction =
        SurveyCorrection::for_session(&calibration, &args.calibration, &spec, &args.session)?;
    let mut columns = vec!["t".to_string()];
    columns.extend(correction.column_names());

    let _graceful = crate::interrupt::Graceful::new();
    let tmp = temp_file_beside(&args.out)?;
    let mut writer = TableWriter::new(tmp.as_file().try_clone()?, &args.out, &columns)?;
    let mut chunks = correction.chunks(&spec, &base_dir, args.chunk_rows)?;
    let bar = crate::progress::Stage::new("applying", crate::progress::Unit::Rows);

    let mut chunk = CorrectedChunk::default();
    let mut skipped = 0;
    loop {
        crate::interrupt::check()?;
        let Some(filled) = chunks.next_into(&mut chunk) else {
            break;
        };
        filled?;
        skipped += chunk.skipped.total();
        let mut cols: Vec<&[f64]> = vec![&chunk.time_s];
        cols.extend(chunk.data.columns());
        writer.write_chunk(&cols)?;
        bar.inc(chunk.time_s.len() as u64);
    }
    drop(bar);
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
