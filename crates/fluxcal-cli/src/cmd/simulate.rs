//! `fluxcal simulate paper|lab`: write simulated data with its truth.

use crate::terminal::say;
use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use fluxcal::sim::{
    LabConfig, LabSimulation, PaperConfig, SCALAR_FILE, SESSION_FILE, TRUTH_FILE, VECTOR_FILE,
    VectorFormat, simulate_lab, simulate_paper, write_lab_session, write_paired_csv,
};

use crate::staging::Staging;

/// Arguments of `fluxcal simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(subcommand)]
    pub what: Simulation,
}

/// What to simulate.
#[derive(Subcommand, Debug)]
pub enum Simulation {
    /// The paper's §4: one sensor, Table 1 errors, 32 attitudes (Eq. 18) at 5000 nT.
    /// Writes `paper.csv` (x, y, z, F in nT) and `truth.ron`.
    Paper {
        /// A RON config like configs/paper-table1.ron (default: that file, embedded).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Gaussian noise on each vector axis, nT (overrides the config).
        #[arg(long, value_name = "NT", allow_negative_numbers = true)]
        vector_noise_nt: Option<f64>,
        /// Gaussian noise on the reference, nT (overrides the config).
        #[arg(long, value_name = "NT", allow_negative_numbers = true)]
        reference_noise_nt: Option<f64>,
        /// Random seed (overrides the config).
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory.
        #[arg(long, default_value = "fluxcal-paper")]
        out_dir: PathBuf,
        /// Overwrite existing files.
        #[arg(long)]
        force: bool,
    },
    /// A laboratory session of an inline gradiometer: fluxgates.csv, scalar.csv, session.ron, truth.ron.
    Lab {
        /// A RON config like configs/lab-gradiometer.ron (default: that file, embedded).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Random seed (overrides the config).
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory.
        #[arg(long, default_value = "fluxcal-lab")]
        out_dir: PathBuf,
        /// Overwrite existing files.
        #[arg(long)]
        force: bool,
    },
}

/// Runs `fluxcal simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    match &args.what {
        Simulation::Paper {
            config,
            vector_noise_nt,
            reference_noise_nt,
            seed,
            out_dir,
            force,
        } => {
            refuse_config_as_output(config.as_deref(), out_dir, &["paper.csv", TRUTH_FILE])?;
            let mut cfg = match config {
                Some(path) => PaperConfig::from_ron_file(path)?,
                None => PaperConfig::from_ron_str(fluxcal::sim::PAPER_TABLE1_RON)?,
            };
            if let Some(v) = vector_noise_nt {
                cfg.vector_noise_nt = *v;
            }
            if let Some(v) = reference_noise_nt {
                cfg.reference_noise_nt = *v;
            }
            if let Some(s) = seed {
                cfg.seed = *s;
            }
            let sim = simulate_paper(&cfg)?;
            let staging = Staging::new(out_dir, *force)?;
            write_paired_csv(&staging.path().join("paper.csv"), &sim)?;
            let files = staging.planned()?;
            say!(
                "{} attitudes at {} nT; worst | |Bm| − B0 | before calibration: {:.3} nT",
                sim.vector_nt.len(),
                cfg.field_nt,
                sim.max_total_field_error_nt()
            );
            announce(&files);
            staging.commit()?;
        }
        Simulation::Lab {
            config,
            seed,
            out_dir,
            force,
        } => {
            refuse_config_as_output(
                config.as_deref(),
                out_dir,
                &[SESSION_FILE, VECTOR_FILE, SCALAR_FILE, TRUTH_FILE],
            )?;
            let mut cfg = match config {
                Some(path) => lab_config(path)?,
                None => LabConfig::from_ron_str(fluxcal::sim::LAB_GRADIOMETER_RON)?,
            };
            if let Some(s) = seed {
                cfg.seed = *s;
            }
            let (staging, _) = write_lab(&cfg, out_dir, *force)?;
            announce(&staging.planned()?);
            staging.commit()?;
        }
    }
    Ok(())
}

/// Refuses, even with `--force`, an `--out-dir` where one of the files written is the `--config`
/// read.
fn refuse_config_as_output(
    config: Option<&std::path::Path>,
    out_dir: &std::path::Path,
    names: &[&str],
) -> Result<()> {
    let Some(config) = config else {
        return Ok(());
    };
    for name in names {
        crate::output::refuse_input(
            "--out-dir",
            &out_dir.join(name),
            std::slice::from_ref(&config.to_path_buf()),
        )?;
    }
    Ok(())
}

/// The `wrote` line of each file, printed before the files take their names.
fn announce(files: &[PathBuf]) {
    for f in files {
        say!("wrote {}", f.display());
    }
}

/// Simulates a lab session and stages its files for `out_dir`; returns the staging (to commit)
/// and the simulation (with its truth).
pub fn write_lab(
    cfg: &LabConfig,
    out_dir: &std::path::Path,
    force: bool,
) -> Result<(Staging, LabSimulation)> {
    let sim = crate::progress::spin("simulating", || simulate_lab(cfg))?;
    let staging = Staging::new(out_dir, force)?;
    crate::progress::spin("writing", || {
        write_lab_session(staging.path(), &sim, VectorFormat::Csv)
    })?;
    Ok((staging, sim))
}

/// A lab configuration from `path`; a session description given in its place (a common mix-up:
/// both are RON files of a lab session) is named as such.
pub fn lab_config(path: &std::path::Path) -> anyhow::Result<LabConfig> {
    LabConfig::from_ron_file(path).map_err(|err| {
        if fluxcal::read::read_spec(path).is_ok() {
            anyhow::anyhow!(
                "{} is a session description (what calibrate reads), not a lab configuration: give one such as configs/lab-gradiometer.ron",
                path.display()
            )
        } else {
            err.into()
        }
    })
}
