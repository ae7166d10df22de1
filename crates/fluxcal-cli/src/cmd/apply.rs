//! `fluxcal apply CAL.json --session SURVEY.ron --out OUT.csv|OUT.parquet`: every vector sample of
//! a survey, corrected into the common frame, with total fields and gradients along the bar.
//! Streams in chunks, so a survey larger than memory works.

use crate::terminal::{say, tell};
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use fluxcal::CalibrationFile;
use fluxcal::apply::{CorrectedChunk, SurveyCorrection};
use fluxcal::calfile::temp_file_beside;
use fluxcal::read::{ParquetCodec, SkipReport, TableWriter, read_spec};

use fluxcal::prep::plural;

use crate::output::{self, check_table_output};

/// The output's columns and their units, for `--help` (docs/formats.md, "apply output").
const OUTPUT_COLUMNS: &str = "\
Output columns, one row per vector sample of the survey:
  t                         time, s (the session's vector time column)
  NAME_x, NAME_y, NAME_z    probe NAME's calibrated field in the common frame, nT
  NAME_f                    its total field, nT
  grad_A_B_x, _y, _z        field difference of consecutive probes A and B over their distance, nT/m
Values are in counts (counts/m) instead when the calibration file says units: counts.";

/// `--compression`: how a Parquet output's columns are compressed.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum CompressionArg {
    /// LZ4 (Parquet LZ4_RAW): the fastest to write.
    Lz4,
    /// Snappy: what pyarrow and Spark write by default.
    Snappy,
    /// Zstandard: about a fifth smaller on survey data, about three times slower to write.
    Zstd,
    /// None.
    None,
}

impl From<CompressionArg> for ParquetCodec {
    fn from(c: CompressionArg) -> Self {
        match c {
            CompressionArg::Lz4 => ParquetCodec::Lz4,
            CompressionArg::Snappy => ParquetCodec::Snappy,
            CompressionArg::Zstd => ParquetCodec::Zstd,
            CompressionArg::None => ParquetCodec::None,
        }
    }
}

/// Arguments of `fluxcal apply`.
#[derive(Args, Debug)]
#[command(after_help = OUTPUT_COLUMNS)]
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
    /// Drop malformed rows of the vector file (counted by reason) instead of stopping at the first
    /// (also `skip_invalid: true` in the session description).
    #[arg(long)]
    pub skip_invalid: bool,
    /// Write gradients even from a calibration without alignment (`calibrate --no-align`): each
    /// is then off by about |B| × the probes' relative mounting angle / baseline.
    #[arg(long)]
    pub allow_unaligned: bool,
    /// Write the output even when a probe's corrected field disagrees with the reference probe's
    /// by more than 20 % (median over the first 65 536 epochs, then over each later window of as
    /// many): for a survey whose probes really see fields that different, or one kept whole past a
    /// probe that failed. Without it such a probe (an axis swapped or inverted, a failed probe or
    /// cable?) is refused.
    #[arg(long)]
    pub allow_disagreement: bool,
    /// The probes' temperature during the survey, °C: for a thermal calibration applied to a
    /// survey that names no temperature columns.
    #[arg(long, value_name = "VALUE", allow_negative_numbers = true)]
    pub temperature_c: Option<f64>,
    /// Correct a probe whose survey temperature lies more than 5 °C outside the span its thermal
    /// calibration covers (said in the summary) instead of refusing it.
    #[arg(long)]
    pub allow_extrapolation: bool,
    /// How a Parquet output's columns are compressed (ignored for CSV).
    #[arg(long, value_enum, default_value_t = CompressionArg::Lz4)]
    pub compression: CompressionArg,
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
    let mut spec = read_spec(&args.session)?;
    spec.skip_invalid |= args.skip_invalid;
    let base_dir = args.session.parent().map(PathBuf::from).unwrap_or_default();
    let mut inputs = vec![args.calibration.clone()];
    inputs.extend(output::session_inputs(&args.session, &spec));
    output::refuse_input("--out", &args.out, &inputs)?;
    output::check_writable("--out", &args.out)?;
    if let Some(t) = args.temperature_c
        && !(-80.0..=150.0).contains(&t)
    {
        bail!("--temperature-c {t}: give the probes' temperature in °C, within −80…150");
    }
    let correction =
        SurveyCorrection::for_session(&calibration, &args.calibration, &spec, &args.session)?
            .with_declared_temperature(args.temperature_c)
            .allowing_extrapolation(args.allow_extrapolation);
    let (unaligned, probes) = (
        correction.unaligned_probes().len(),
        correction.names().len(),
    );
    if !args.allow_unaligned {
        correction.require_aligned(&args.calibration)?;
    }
    for warning in correction.warnings() {
        tell!("warning: {warning}");
    }
    let mut columns = vec!["t".to_string()];
    columns.extend(correction.column_names());

    let _graceful = crate::interrupt::Graceful::new();
    let tmp = temp_file_beside(&args.out)?;
    let mut writer = TableWriter::with_codec(
        tmp.as_file()
            .try_clone()
            .with_context(|| format!("cannot write {}", args.out.display()))?,
        &args.out,
        &columns,
        args.compression.into(),
    )?;
    let mut chunks = correction.chunks(&spec, &base_dir, args.chunk_rows)?;
    if args.allow_disagreement {
        chunks = chunks.without_agreement_check();
    }
    let bar = crate::progress::Stage::new("applying", crate::progress::Unit::Rows);

    let mut chunk = CorrectedChunk::default();
    let mut skipped = SkipReport::default();
    loop {
        crate::interrupt::check()?;
        let Some(filled) = chunks.next_into(&mut chunk) else {
            break;
        };
        filled?;
        skipped.merge(&chunk.skipped);
        let mut cols: Vec<&[f64]> = vec![&chunk.time_s];
        cols.extend(chunk.data.columns());
        writer.write_chunk(&cols)?;
        bar.inc(chunk.time_s.len() as u64);
    }
    drop(bar);
    for warning in chunks.warnings() {
        tell!("warning: {warning}");
    }
    let rows = writer.finish()?;
    output::sync_staged(&tmp, &args.out)?;
    output::report_skipped_in(&base_dir.join(&spec.vector.path), &skipped);
    let mut note = if unaligned == 0 {
        String::new()
    } else {
        format!(
            "; gradients UNALIGNED (--allow-unaligned: {unaligned} of {probes} not aligned)",
            probes = plural(probes, "probe")
        )
    };
    if !chunks.extrapolated().is_empty() {
        note.push_str(&format!(
            "; EXTRAPOLATED beyond the calibrated temperatures (--allow-extrapolation): {}",
            chunks.extrapolated().join(", ")
        ));
    }
    say!(
        "wrote {} × {} to {}{note}",
        plural(rows, "sample"),
        plural(columns.len(), "column"),
        args.out.display()
    );
    output::commit_files(vec![(tmp, args.out.as_path())], args.force)?;
    Ok(())
}
