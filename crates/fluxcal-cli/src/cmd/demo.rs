//! `fluxcal demo`: the main job on the embedded default — simulate the laboratory gradiometer
//! session of configs/lab-gradiometer.ron, calibrate and align it, write the report, and compare
//! every estimate with the simulation's truth.

use crate::terminal::say;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration};
use fluxcal::sim::{
    LabConfig, LabTruth, SCALAR_FILE, SESSION_FILE, TRUTH_FILE, VECTOR_FILE, VectorFormat,
    simulate_lab, write_lab_session,
};
use fluxcal::truth::compare_with_truth;

use crate::cmd::calibrate::{load_with_bar, print_summary};
use crate::staging::Staging;

/// Arguments of `fluxcal demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Directory for the simulated session, the calibration and the report.
    #[arg(long, default_value = "fluxcal-demo")]
    pub out_dir: PathBuf,
    /// Random seed of the simulation (default: the config's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Overwrite the files of an earlier demo.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal demo`.
pub fn run(args: &DemoArgs) -> Result<()> {
    let mut config = LabConfig::from_ron_str(fluxcal::sim::LAB_GRADIOMETER_RON)?;
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    // Everything is written into one staging directory and moved into place at the end, so a
    // failure at any step leaves nothing; the outputs of an earlier demo are refused up front.
    let calibration = "calibration.json";
    if !args.force {
        for name in [
            calibration,
            SESSION_FILE,
            VECTOR_FILE,
            SCALAR_FILE,
            TRUTH_FILE,
        ] {
            let path = args.out_dir.join(name);
            if path.exists() {
                anyhow::bail!(
                    "{} exists (an earlier demo); pass --force to overwrite it",
                    path.display()
                );
            }
        }
    }
    // A fresh output directory holds no earlier report; the staging below creates it.
    if args.out_dir.is_dir() {
        crate::report::check_destination(&args.out_dir.join("report"), args.force)?;
    }
    let staging = Staging::new(&args.out_dir, args.force)?;
    say!(
        "simulating {} probes, {} attitudes, {} samples per probe (configs/lab-gradiometer.ron) into {}",
        config.probes.len(),
        config.turntable.attitudes.len(),
        config.samples_per_probe()?,
        args.out_dir.display()
    );
    let simulation = crate::progress::spin("simulating", || simulate_lab(&config))?;
    crate::progress::spin("writing", || {
        write_lab_session(staging.path(), &simulation, VectorFormat::Csv)
    })?;
    let truth = simulation.truth;

    let session_path = staging.path().join(SESSION_FILE);
    let session = load_with_bar(&session_path)?;
    // The default options check the fluxgate profile's limits: the file says so, as calibrate's do.
    let result = crate::progress::calibrate(&session, &CalibrateOptions::default())
        .with_context(|| args.out_dir.join(SESSION_FILE).display().to_string())?;
    print_summary(&result);
    print_truth_comparison(&result, &truth);
    // The report names the session file where it will be once the staging directory is moved.
    let session_file = args.out_dir.join(SESSION_FILE);
    let session_file = std::path::absolute(&session_file).unwrap_or(session_file);
    crate::report::write_into(
        &staging.path().join("report"),
        &session_file,
        &session,
        &result,
    )?;
    result.file.save(&staging.path().join(calibration), false)?;
    let files = staging.planned()?;
    let out = args.out_dir.join(calibration);
    say!(
        "wrote {} files in {} (the report in {})",
        files.len(),
        args.out_dir.display(),
        args.out_dir.join("report").display()
    );
    say!("wrote {}", out.display());
    staging.commit()?;
    Ok(())
}

/// How far each estimate is from the truth, in units of its own σ, and the alignment error.
fn print_truth_comparison(result: &SessionCalibration, truth: &LabTruth) {
    let comparison = compare_with_truth(result, truth);
    say!("estimate − truth, in units of the estimate's own σ (|z| ≤ 4 expected):");
    for probe in &comparison.probes {
        let cells: Vec<String> = probe.z.iter().map(|v| format!("{v:+.2}")).collect();
        say!(
            "  {:<6} z = [{}]  max |z| {:.2} ({})",
            probe.name,
            cells.join(" "),
            probe.max_abs_z,
            probe.worst_parameter
        );
    }
    if let Some(alignment) = &comparison.alignment {
        say!("alignment rotation error (true R = Q_refᵀ Q_i):");
        for probe in alignment {
            // mrad, as every angle on the terminal and in the report (docs/report.md).
            say!(
                "  {:<6} true angle {:.5} mrad, error {:.2e} mrad (σ {:.2e} mrad)",
                probe.name,
                1e3 * probe.true_angle_rad,
                1e3 * probe.error_rad,
                1e3 * probe.sigma_rad
            );
        }
    }
}
