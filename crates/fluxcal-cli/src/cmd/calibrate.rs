//! `fluxcal calibrate SESSION.ron --out CAL.json`: every probe of a session, in parallel, aligned.

use crate::terminal::{say, tell};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use fluxcal::model::Units;
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration};
use fluxcal::prep::{SampleMode, SensorClass, Session, SessionSpec};
use fluxcal::read::{LoadReport, load_session_from_spec, read_spec};
use fluxcal::solve::{BirgeRule, SensorProfile};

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

/// When a plateau fit's σ is scaled by its residuals' χ²/ν.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SigmaScalingArg {
    /// Only when the residuals fail the χ² test at 1 %: they scatter more than the noise inside
    /// the plateaus explains (default).
    WhenInconsistent,
    /// Always by max(1, χ²/ν): never below the residuals' own σ̂, and as noisy as it.
    Always,
}

/// How a gradiometer's probes are calibrated and aligned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AlignmentArg {
    /// Each probe's fit, then the rotations from the calibrated vectors (default).
    TwoStep,
    /// Every probe's parameters and the rotations in one Gauss-Newton over the scalar rows and
    /// the synchronous vector differences, started from the two-step result (docs/solvers.md).
    Joint,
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
    /// How the probes are calibrated and aligned: `two-step` (each probe's fit, then the
    /// rotations) or `joint` (all of them in one fit, started from the two-step result).
    #[arg(long, value_enum, default_value_t = AlignmentArg::TwoStep)]
    pub alignment: AlignmentArg,
    /// Samples to fit (default: the session file's `plateaus.mode`, itself `Auto` by default).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// When a plateau fit's σ (from the noise measured inside the plateaus) is scaled by its
    /// residuals' χ²/ν: `when-inconsistent` only when they fail the χ² test at 1 %; `always` by
    /// max(1, χ²/ν), never below the residuals' σ̂ (one fit's σ then scatters ±21 % at 20
    /// plateaus).
    #[arg(long, value_enum, default_value_t = SigmaScalingArg::WhenInconsistent)]
    pub sigma_scaling: SigmaScalingArg,
    /// Estimate the clock offset between the vector logger and the reference from the data.
    #[arg(long)]
    pub estimate_clock_offset: bool,
    #[command(flatten)]
    pub solver: SolverArgs,
    /// Drop malformed rows of the data files (counted by reason) instead of stopping at the first
    /// (also `skip_invalid: true` in the session description).
    #[arg(long)]
    pub skip_invalid: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal calibrate`.
pub fn run(args: &CalibrateArgs) -> Result<()> {
    // Every output is checked before any work: not there (or --force), writable, not an input.
    output::check_calibration_output(&args.out, args.force)?;
    if let Some(dir) = &args.report {
        crate::collide::refuse_same_outputs(&[("--out", &args.out), ("--report", dir)])?;
        crate::report::check_destination(dir, args.force)?;
    }
    let mut spec = read_spec(&args.session)?;
    spec.skip_invalid |= args.skip_invalid;
    let inputs = output::session_inputs(&args.session, &spec);
    output::refuse_input("--out", &args.out, &inputs)?;
    output::check_writable("--out", &args.out)?;
    if let Some(dir) = &args.report {
        output::refuse_input("--report", dir, &inputs)?;
        let parent = crate::staging::check_destination(dir)?;
        output::check_writable_dir("--report", dir, &parent)?;
        if dir.is_dir() {
            output::check_writable_dir("--report", dir, dir)?;
        }
    }
    let base_dir = args.session.parent().map(PathBuf::from).unwrap_or_default();
    let vector_file = base_dir.join(&spec.vector.path);
    let scalar_file = spec.scalar.as_ref().map(|s| base_dir.join(&s.path));
    let (session, skipped) = load_spec_with_bar(spec, &base_dir)?;
    output::report_skipped_in(&vector_file, &skipped.vector_skipped);
    if let Some(file) = &scalar_file {
        output::report_skipped_in(file, &skipped.reference_skipped);
    }
    check_units(&args.session, &session)?;
    fluxcal::check_session_readings(&session)
        .with_context(|| args.session.display().to_string())?;
    let declared = match session.spec.sensor {
        Some(SensorClass::Mems) => SensorProfile::Mems,
        Some(SensorClass::Fluxgate) | None => SensorProfile::Fluxgate,
    };
    let mut options = CalibrateOptions {
        fit: *args.solver.options_for(declared)?.get(),
        no_align: args.no_align,
        alignment: match args.alignment {
            AlignmentArg::TwoStep => fluxcal::pipeline::AlignmentMethod::TwoStep,
            AlignmentArg::Joint => fluxcal::pipeline::AlignmentMethod::Joint,
        },
        birge_rule: match args.sigma_scaling {
            SigmaScalingArg::WhenInconsistent => BirgeRule::WhenInconsistent,
            SigmaScalingArg::Always => BirgeRule::Always,
        },
        // `--model full` forces nine parameters; without --model a session with temperatures
        // gets the thermal model when they determine it.
        thermal_default: args.solver.model.is_none(),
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
    let result = progress::calibrate(&session, &options)
        .with_context(|| args.session.display().to_string())?;
    let counts = session.spec.vector.units == Some(Units::Counts);
    if args.solver.checked_profile(declared) == Some(SensorProfile::Fluxgate) && !counts {
        for (entry, fit) in result.file.sensors.iter().zip(&result.fits) {
            fluxcal::check_common_scale(&entry.name, fit.model.scale)
                .with_context(|| args.session.display().to_string())?;
        }
    }
    print_summary(&result);
    commit(args, &session, &result)
}

/// Writes the calibration and the report together: the calibration into a temporary file beside
/// `--out` and the report into a staging directory first; once both are complete and the summary
/// is printed, the calibration takes its name, then the report (a run stopped between the two
/// leaves a calibration without its report, never a report without its calibration).
fn commit(args: &CalibrateArgs, session: &Session, result: &SessionCalibration) -> Result<()> {
    let _graceful = crate::interrupt::Graceful::new();
    let format = fluxcal::calfile::Format::from_path(&args.out)?;
    let text = result.file.to_text(format)?;
    let tmp = output::stage_file(&args.out, text.as_bytes())?;
    let report = match &args.report {
        Some(dir) => {
            let session_file = std::path::absolute(&args.session).unwrap_or(args.session.clone());
            let staging = crate::report::stage(dir, &session_file, session, result, args.force)?;
            say!(
                "wrote report: {} files in {}",
                staging.planned()?.len(),
                dir.display()
            );
            Some((dir, staging))
        }
        None => None,
    };
    say!("wrote {}", args.out.display());
    output::commit_files(vec![(tmp, args.out.as_path())], args.force)?;
    if let Some((dir, staging)) = report {
        staging.commit().with_context(|| {
            format!(
                "{} is written, the report in {} is not",
                args.out.display(),
                dir.display()
            )
        })?;
    }
    Ok(())
}

/// Stops a session whose units cannot be right (the library's check), naming the file.
fn check_units(path: &Path, session: &Session) -> Result<()> {
    fluxcal::check_session_units(session)
        .map_err(|fault| anyhow::Error::new(fault).context(path.display().to_string()))
}

/// Loads a session, with a progress bar on a terminal only (never in piped output or CI logs).
pub fn load_with_bar(path: &Path) -> Result<Session> {
    let spec = read_spec(path)?;
    let base_dir = path.parent().map(PathBuf::from).unwrap_or_default();
    Ok(load_spec_with_bar(spec, &base_dir)?.0)
}

/// [`load_with_bar`] of a description already read (paths relative to `base_dir`), with what
/// loading dropped.
pub fn load_spec_with_bar(spec: SessionSpec, base_dir: &Path) -> Result<(Session, LoadReport)> {
    let stage = Stage::new("reading", Unit::Bytes);
    let loaded = load_session_from_spec(spec, base_dir, &mut |done, total| stage.set(done, total));
    drop(stage);
    Ok(loaded?)
}

/// One row per probe.
pub fn print_summary(result: &SessionCalibration) {
    for warning in &result.warnings {
        tell!("warning: {warning}");
    }
    let r = &result.prepare;
    say!(
        "samples read {}, dropped: {} outside the reference, {} in reference gaps, {} moving, \
         {} spikes ({} reference spikes removed); {} plateaus found; {} samples fitted per probe \
         (--mode {}); clock offset {:.3} s",
        r.samples_read,
        r.dropped_outside_reference,
        r.dropped_reference_gap,
        r.dropped_moving,
        r.dropped_spikes,
        r.reference_spikes,
        r.plateaus_found,
        r.samples_fitted,
        r.mode.name(),
        r.clock_offset_s
    );
    if let Some(choice) = &r.mode_choice {
        if choice.chosen == SampleMode::All {
            say!("{}; --mode plateaus forces plateau rows", choice.reason());
        } else {
            say!("{}", choice.reason());
        }
    }
    if let Some(line) = fluxcal::pipeline::sigma_source_line(result) {
        say!("{line}");
    }
    if let Some(c) = &result.clock_offset {
        say!(
            "estimated clock offset {:.3} ± {:.3} s",
            c.offset_s,
            c.std_error_s
        );
    }
    say!(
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
    say!(
        "{:<8} {:>6} {:>11} {:>11} {:>10} {:>10} {:>8} {:>5} {:>24}",
        "",
        "",
        "nT",
        "nT",
        "nT",
        "nT",
        "nT",
        "",
        "angle ± σ (mrad)"
    );
    let thermal = result.thermal.as_deref();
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
        // A thermal calibration's numbers are its own, not those of the fit it started from.
        let (after, sigma_nt, iterations) = match thermal.and_then(|t| t.get(i)) {
            Some(t) => (t.after, t.sigma_nt, t.iterations),
            None => (fit.after, fit.sigma_nt, fit.convergence.iterations),
        };
        say!(
            "{:<8} {:>6} {:>11.3} {:>11.3} {:>10.4} {:>10.4} {:>8.4} {:>5} {:>24}",
            entry.name,
            fit.n_samples,
            fit.before.rms_nt,
            fit.before.max_nt,
            after.rms_nt,
            after.max_nt,
            sigma_nt,
            iterations,
            align
        );
    }
    if let Some(fits) = thermal {
        print_thermal(result, fits);
    } else {
        for (entry, fit) in result.file.sensors.iter().zip(&result.fits) {
            for warning in crate::advice::fit_warnings(&entry.name, fit) {
                tell!("{warning}");
            }
        }
    }
    if let Some(a) = &result.alignment {
        for (i, entry) in result.file.sensors.iter().enumerate() {
            if i != a.reference {
                say!(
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

/// The temperature terms of a thermal calibration, per probe: α in ppm/°C, β in nT/°C, ± 1 σ.
fn print_thermal(result: &SessionCalibration, fits: &[fluxcal::solve::ThermalFit]) {
    let Some(first) = fits.first() else {
        return;
    };
    say!(
        "--model {}: T0 {:.2} °C; nine-parameter fit's after rms in brackets",
        first.kind.flag_name(),
        first.model.t0_c
    );
    for (entry, fit) in result.file.sensors.iter().zip(fits) {
        let s = &fit.std_error;
        let terms = |values: &[f64; 3], at: usize, factor: f64, decimals: usize| -> String {
            (0..3)
                .map(|i| {
                    format!(
                        "{:.decimals$} ± {:.decimals$}",
                        factor * values[i],
                        factor * s[at + i]
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let [lo, hi] = fit.gate.span_c;
        say!(
            "  {}: {lo:.1}–{hi:.1} °C; α ({}) ppm/°C; β ({}) nT/°C [{:.4} nT]",
            entry.name,
            terms(&fit.model.scale_per_c, 9, 1e6, 2),
            terms(&fit.model.offset_nt_per_c, 12, 1.0, 4),
            fit.start.after.rms_nt
        );
    }
}
