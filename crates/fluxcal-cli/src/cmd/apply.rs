//! `fluxcal apply CAL.json --session SURVEY.ron --out OUT.csv|OUT.parquet` (work in progress).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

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
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal apply`.
pub fn run(_args: &ApplyArgs) -> Result<()> {
    bail!("apply is not implemented yet")
}
