//! `fluxcal fit FILE --out CAL.json`: one probe from paired samples.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use fluxcal::calfile::CalibrationFile;
use fluxcal::read::{PairedColumns, read_paired};
use fluxcal::solve::{Reference, Samples, fit_checked};

use crate::output;

/// Arguments of `fluxcal fit`.
#[derive(Args, Debug)]
pub struct FitArgs {
    /// Paired samples: CSV (or Parquet, XYZ), one row per sample.
    pub file: PathBuf,
    /// Where to write the calibration (.json or .ron).
    #[arg(long)]
    pub out: PathBuf,
    /// Column of the x component, nT.
    #[arg(long, default_value = "x")]
    pub x: String,
    /// Column of the y component, nT.
    #[arg(long, default_value = "y")]
    pub y: String,
    /// Column of the z component, nT.
    #[arg(long, default_value = "z")]
    pub z: String,
    /// Column of the scalar reference (total field), nT.
    #[arg(long, default_value = "F", conflicts_with = "field")]
    pub reference: String,
    /// Known constant total field, nT, instead of a reference column.
    #[arg(long, value_name = "NT")]
    pub field: Option<f64>,
    /// Name of the sensor in the calibration file (default: the file stem).
    #[arg(long)]
    pub name: Option<String>,
    /// Drop malformed rows (and report them) instead of stopping at the first.
    #[arg(long)]
    pub skip_invalid: bool,
    #[command(flatten)]
    pub solver: output::SolverArgs,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal fit`.
pub fn run(args: &FitArgs) -> Result<()> {
    output::check_calibration_output(&args.out, args.force)?;
    if args.file.is_dir() {
        bail!(
            "{} is a directory; give a CSV, Parquet or XYZ file of paired samples",
            args.file.display()
        );
    }
    if let Some(f) = args.field
        && !(f.is_finite() && f > 0.0 && f <= fluxcal::model::MAX_READING_NT)
    {
        bail!("--field {f:e}: the total field must be a positive number of nT, at most 1e12");
    }
    if args.name.as_deref().is_some_and(|n| n.trim().is_empty()) {
        bail!(
            "--name: give the sensor a non-empty name (it identifies the sensor in the calibration file)"
        );
    }
    let columns = PairedColumns {
        x: args.x.clone(),
        y: args.y.clone(),
        z: args.z.clone(),
        reference: args.field.is_none().then(|| args.reference.clone()),
    };
    let table = read_paired(&args.file, &columns, args.skip_invalid)?;
    output::report_skipped(&table.skipped);
    let reference = match (&table.reference_nt, args.field) {
        (_, Some(f)) => Reference::Constant(f),
        (Some(r), None) => Reference::PerSample(r),
        (None, None) => bail!(
            "{}: no reference column; give --reference NAME or --field NT",
            args.file.display()
        ),
    };
    let samples = Samples {
        vector_nt: &table.vector_nt,
        reference,
        cluster: None,
    };
    let options = args.solver.options()?;
    let result =
        fit_checked(&samples, &options).with_context(|| format!("{}", args.file.display()))?;
    let name = args.name.clone().unwrap_or_else(|| stem(&args.file));
    output::print_fit(&name, &result);
    let file = CalibrationFile {
        sensors: vec![fluxcal::calibration_entry(name, &result)],
        reference_sensor: None,
    };
    file.save(&args.out, args.force)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sensor".into())
}
