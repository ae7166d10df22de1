//! `fluxcal calibrate SESSION.ron --out CAL.json`: every probe of a session, in parallel, aligned.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use fluxcal::model::{PLAUSIBLE_FIELD_NT, Units};
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration};
use fluxcal::prep::{SampleMode, SensorClass, Session};
use fluxcal::read::load_session_with_progress;
use fluxcal::solve::SensorProfile;

use crate::output::{self, SolverArgs};
use crate::progress::{self, Stage, Unit};

/// Which samples the fit uses (overrides the session file's `plateaus.mode`).
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ModeArg {
    /// `plateaus` when the session has at least 20 static plateaus with a reference, else `all`
    /// (default).
    Auto,
    /// One averaged sample per static plateau.
    Plateaus,
    /// Every sample inside a plateau (cluster-robust σ).
    Static,
    /// Every sample with a reference (cluster-robust σ).
    All,
}

/// Arguments of `fluxcal calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The session description (RON); its paths are relative to it.
    pub session: PathBuf,
    /// Where to write the calibration of every probe (.json or .ron).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write a report (figures and an index) into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Do not align the probes (by default a session of several probes is aligned).
    #[arg(long)]
    pub no_align: bool,
    /// Samples to fit (default: the session file's `plateaus.mode`, itself `Auto` by default).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Estimate the clock offset between the vector logger and the reference from the data.
    #[arg(long)]
    pub estimate_clock_offset: bool,
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal calibrate`.
pub fn run(args: &CalibrateArgs) -> Result<()> {
    output::check_calibration_output(&args.out, args.force)?;
    if let Some(dir) = &args.report {
        crate::report::check_destination(dir, args.force)?;
    }
    let session = load_with_bar(&args.session)?;
    check_units(&args.session, &session)?;
    let declared = match session.spec.sensor {
        Some(SensorClass::Mems) => SensorProfile::Mems,
        Some(SensorClass::Fluxgate) | None => SensorProfile::Fluxgate,
    };
    let mut options = CalibrateOptions {
        fit: *args.solver.options_for(declared)?.get(),
        no_align: args.no_align,
        ..Default::default()
    };
    if let Some(mode) = args.mode {
        let mut plateaus = session.spec.plateaus.clone();
        plateaus.mode = match mode {
            ModeArg::Auto => SampleMode::Auto,
            ModeArg::Plateaus => SampleMode::Plateaus,
            ModeArg::Static => SampleMode::StaticSamples,
            ModeArg::All => SampleMode::All,
        };
        options.plateaus = Some(plateaus);
    }
    if args.estimate_clock_offset {
        let mut timing = session.spec.timing.clone();
        timing.estimate_clock_offset = true;
        options.timing = Some(timing);
    }
    let mut result = progress::calibrate(&session, &options)
        .with_context(|| args.session.display().to_string())?;
    let counts = session.spec.vector.units == Some(Units::Counts);
    for entry in &mut result.file.sensors {
        entry.sensor = args
            .solver
            .checked_profile(declared)
            .map(|p| p.name().to_string());
        entry.units = counts.then_some(Units::Counts);
    }
    print_summary(&result);
    if let Some(dir) = &args.report {
        let session_file = std::path::absolute(&args.session).unwrap_or(args.session.clone());
        crate::report::write(dir, &session_file, &session, &result, args.force)?;
    }
    result.file.save(&args.out, args.force)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// Stops a session whose reference units are not declared and whose median field lies outside
/// 1 000–100 000 nT, naming the unit it looks like (values are converted where they are read).
fn check_units(path: &Path, session: &Session) -> Result<()> {
    let (Some(scalar), Some(reference)) = (&session.spec.scalar, &session.reference) else {
        return Ok(());
    };
    if scalar.units.is_some() || reference.field_nt.is_empty() {
        return Ok(());
    }
    let mut sorted = reference.field_nt.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let Some(guess) = Units::guess(median) else {
        return Ok(());
    };
    let (lo, hi) = PLAUSIBLE_FIELD_NT;
    anyhow::bail!(
        "{}: the reference's median field is {median}, outside {lo}–{hi} nT (Earth's field is 22 000–67 000 nT); it looks like {guess}: declare it in the session description (scalar: (…, units: {guess})), and the vector file's units likewise",
        path.display()
    )
}

/// Loads a session, with a progress bar on a terminal only (never in piped output or CI logs).
pub fn load_with_bar(path: &Path) -> Result<Session> {
    let stage = Stage::new("reading", Unit::Bytes);
    let session = load_session_with_progress(path, &mut |done, total| stage.set(done, total));
    drop(stage);
    Ok(session?)
}

/// One row per probe.
pub fn print_summary(result: &SessionCalibration) {
    let r = &result.prepare;
    println!(
        "samples read {}, dropped: {} outside the reference, {} in reference gaps, {} moving, \
         {} spikes ({} reference spikes removed); {} plateaus found; {} samples fitted per probe \
         ({:?}); clock offset {:.3} s",
        r.samples_read,
        r.dropped_outside_reference,
        r.dropped_reference_gap,
        r.dropped_moving,
        r.dropped_spikes,
        r.reference_spikes,
        r.plateaus_found,
        r.samples_fitted,
        r.mode,
        r.clock_offset_s
    );
    if let Some(choice) = &r.mode_choice {
        println!("{}", choice.reason());
    }
    if let Some(c) = &result.clock_offset {
        println!(
            "estimated clock offset {:.3} ± {:.3} s",
            c.offset_s, c.std_error_s
        );
    }
    println!(
        "{:<8} {:>6} {:>11} {:>11} {:>10} {:>10} {:>8} {:>5} {:>24}",
        "sensor",
        "n",
        "before rms",
        "before max",
        "after rms",
        "after max",
        "σ",
        "iter",
        "alignment"
    );
    println!(
        "{:<8} {:>6} {:>11} {:>11} {:>10} {:>10} {:>8} {:>5} {:>24}",
        "", "", "nT", "nT", "nT", "nT", "nT", "", "angle ± σ (mrad)"
    );
    for (i, (entry, fit)) in result.file.sensors.iter().zip(&result.fits).enumerate() {
        // mrad, as in the report (docs/report.md); σ to two significant digits.
        let align = match &result.alignment {
            Some(a) if a.reference != i => {
                let (angle, sigma) = (
                    1e3 * fluxcal::align::rotation_angle(&a.rotations[i]),
                    1e3 * a.sigma_rad[i],
                );
                let decimals = if sigma > 0.0 && sigma.is_finite() {
                    (1 - sigma.log10().floor() as i32).clamp(0, 12) as usize
                } else {
                    4
                };
                format!("{angle:.decimals$} ± {sigma:.decimals$}")
            }
            Some(_) => "reference".into(),
            None => "-".into(),
        };
        println!(
            "{:<8} {:>6} {:>11.3} {:>11.3} {:>10.4} {:>10.4} {:>8.4} {:>5} {:>24}",
            entry.name,
            fit.n_samples,
            fit.before.rms_nt,
            fit.before.max_nt,
            fit.after.rms_nt,
            fit.after.max_nt,
            fit.sigma_nt,
            fit.convergence.iterations,
            align
        );
    }
    if let Some(a) = &result.alignment {
        for (i, entry) in result.file.sensors.iter().enumerate() {
            if i != a.reference {
                println!(
                    "  |{} − {}| before alignment: rms {:.2} nT, max {:.2} nT; after: rms {:.3} nT, max {:.3} nT",
                    entry.name,
                    result.file.sensors[a.reference].name,
                    a.before[i].rms_nt,
                    a.before[i].max_nt,
                    a.after[i].rms_nt,
                    a.after[i].max_nt
                );
            }
        }
    }
}
