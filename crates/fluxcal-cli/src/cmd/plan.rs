//! `fluxcal plan CONFIG.ron --attitudes N --out PLANNED.ron`: the attitudes that minimise the
//! predicted σ, and the prediction next to the default schedule's (numerics in `fluxcal::plan`).

use crate::terminal::{say, say_part};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use fluxcal::calfile::CalibrationFile;
use fluxcal::plan::{Plan, PlanError, PlanOptions, Prediction, plan, plan_continuation};
use fluxcal::prep::AUTO_MIN_PLATEAUS;
use fluxcal::sim::LabConfig;

use crate::output;

/// Arguments of `fluxcal plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The lab configuration (RON, like configs/lab-gradiometer.ron): field, turntable timing,
    /// noise, the probes' approximate errors.
    pub config: PathBuf,
    /// Attitudes to plan: the whole session, or with --from the new ones after it.
    #[arg(long, value_name = "N")]
    pub attitudes: usize,
    /// Where to write the configuration with the planned attitudes as a list (.ron).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the predicted σ in the calibration file's shape (.json).
    #[arg(long, value_name = "PRED.json")]
    pub prediction: Option<PathBuf>,
    /// Continue a session: its calibration (.json or .ron) gives the probes' errors; the
    /// attitudes already recorded are the configuration's.
    #[arg(long, value_name = "CAL.json")]
    pub from: Option<PathBuf>,
    /// Step of the candidate attitudes on both turntable axes, degrees.
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "DEG",
        allow_negative_numbers = true
    )]
    pub step_deg: f64,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fluxcal plan`.
pub fn run(args: &PlanArgs) -> Result<()> {
    check_outputs(args)?;
    let config = crate::cmd::simulate::lab_config(&args.config)?;
    let calibration = match &args.from {
        Some(path) => Some(CalibrationFile::load(path)?),
        None => None,
    };
    let options = PlanOptions {
        candidate_step_deg: args.step_deg,
    };
    let result = match &calibration {
        None => plan(&config, args.attitudes, &options),
        Some(cal) => plan_continuation(&config, cal, args.attitudes, &options),
    };
    let planned = result.map_err(|e| explain(e, args))?;
    print_plan(args, &config, &planned, calibration.as_ref());

    let text =
        fluxcal::plan::planned_config_ron(&config, &planned, &args.config.display().to_string())
            .context("cannot write the planned configuration as RON")?;
    let _graceful = crate::interrupt::Graceful::new();
    let mut staged = vec![(
        output::stage_file(&args.out, text.as_bytes())?,
        args.out.as_path(),
    )];
    if let Some(path) = &args.prediction {
        let json = serde_json::to_string_pretty(&planned.prediction.to_file())? + "\n";
        staged.push((output::stage_file(path, json.as_bytes())?, path.as_path()));
    }
    for (_, path) in &staged {
        say!("wrote {}", path.display());
    }
    output::commit_files(staged, args.force)
}

fn check_outputs(args: &PlanArgs) -> Result<()> {
    output::check_output(&args.out, args.force)?;
    if !has_extension(&args.out, "ron") {
        bail!(
            "{}: the planned configuration is RON; name it *.ron",
            args.out.display()
        );
    }
    if let Some(path) = &args.prediction {
        output::check_output(path, args.force)?;
        if !has_extension(path, "json") {
            bail!("{}: the prediction is JSON; name it *.json", path.display());
        }
        crate::collide::refuse_same_outputs(&[("--out", &args.out), ("--prediction", path)])?;
    }
    if args.config.is_dir() {
        bail!(
            "{} is a directory; give a lab configuration (.ron) like configs/lab-gradiometer.ron",
            args.config.display()
        );
    }
    // Even with --force, no output replaces the configuration or calibration it is planned from.
    let inputs: Vec<PathBuf> = std::iter::once(args.config.clone())
        .chain(args.from.clone())
        .collect();
    output::refuse_input("--out", &args.out, &inputs)?;
    if let Some(path) = &args.prediction {
        output::refuse_input("--prediction", path, &inputs)?;
    }
    output::check_writable("--out", &args.out)?;
    if let Some(path) = &args.prediction {
        output::check_writable("--prediction", path)?;
    }
    Ok(())
}

fn has_extension(path: &Path, extension: &str) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(extension))
}

/// The planner's refusals in the command line's words.
fn explain(error: PlanError, args: &PlanArgs) -> anyhow::Error {
    let config = args.config.display();
    match error {
        PlanError::TooFewAttitudes { asked, needed } if args.from.is_none() => anyhow::anyhow!(
            "--attitudes {asked}: a plateau fit of nine parameters needs at least {needed} attitudes \
             (one plateau each, more plateaus than parameters); ask for {needed} or more (with fewer, \
             `fluxcal calibrate` fits every sample, moves included, which the planner does not predict)"
        ),
        PlanError::TooManyAttitudes { .. } => {
            anyhow::anyhow!("--attitudes {}: {error}", args.attitudes)
        }
        PlanError::InvalidOption {
            ref option,
            ref reason,
        } => match option.as_str() {
            "candidate step" => anyhow::anyhow!("--step-deg {}: {reason}", args.step_deg),
            _ => anyhow::anyhow!("--attitudes {}: {option} {reason}", args.attitudes),
        },
        PlanError::ProbeNotCalibrated { .. } | PlanError::UnusableCalibration { .. } => {
            let from = args
                .from
                .as_deref()
                .unwrap_or(Path::new("--from"))
                .display();
            anyhow::anyhow!("{from}: {error} ({config})")
        }
        other => anyhow::Error::new(other).context(config.to_string()),
    }
}

fn print_plan(args: &PlanArgs, config: &LabConfig, planned: &Plan, cal: Option<&CalibrationFile>) {
    let n = planned.attitudes.len();
    let t = &config.turntable;
    let duration = n as f64 * t.dwell_s + (n as f64 - 1.0) * t.move_s;
    let plateaus = planned.prediction.plateaus;
    match cal {
        // A chamber program runs the attitudes once per level: the session is that much longer.
        None if plateaus > n => say!(
            "planned {n} attitudes for {} ({} probes; run once per chamber level: {plateaus} × {} s \
             dwell + {} × {} s moves = {} s)",
            args.config.display(),
            config.probes.len(),
            t.dwell_s,
            plateaus - 1,
            t.move_s,
            plateaus as f64 * t.dwell_s + (plateaus as f64 - 1.0) * t.move_s
        ),
        None => say!(
            "planned {n} attitudes for {} ({} probes; {n} × {} s dwell + {} × {} s moves = {duration} s)",
            args.config.display(),
            config.probes.len(),
            t.dwell_s,
            n - 1,
            t.move_s
        ),
        Some(cal) => {
            say!(
                "planned {} attitudes after the {} recorded ones of {} ({duration} s in all)",
                n - planned.first_new,
                planned.first_new,
                args.config.display()
            );
            if cal.sensors.iter().any(|s| s.n_samples != planned.first_new) {
                say!(
                    "note: the calibration fitted {} rows, the configuration has {} attitudes; the \
                     prediction takes the configuration's attitudes as the recorded ones",
                    cal.sensors.first().map_or(0, |s| s.n_samples),
                    planned.first_new
                );
            }
        }
    }
    if n < AUTO_MIN_PLATEAUS {
        say!(
            "note: with fewer than {AUTO_MIN_PLATEAUS} plateaus `fluxcal calibrate` fits every sample \
             (mode auto); the prediction is for one row per plateau: calibrate with --mode plateaus"
        );
    }
    let mut columns: Vec<(&str, &Prediction)> = Vec::new();
    if let Some(recorded) = &planned.recorded {
        columns.push(("recorded", recorded));
    }
    columns.push(("planned", &planned.prediction));
    columns.push(("default", &planned.baseline));
    say!(
        "predicted 1-σ standard errors of `fluxcal calibrate` (default: {})",
        planned.baseline_name
    );
    // The plan lowers the worst parameter, not each one: say so before the table, which
    // shows others rising.
    say!(
        "the plan minimises the worst σ as a field error (σ of k and θ × the field, σ of b; \
         nT), marked *; other parameters may rise"
    );
    if planned.prediction.kind.is_thermal() {
        print_thermal_note(config, &planned.prediction);
    }
    say_part!("{:<10} {:<9}", "sensor", "parameter");
    for (name, _) in &columns {
        say_part!(" {name:>12}");
    }
    say!("  unit");
    let worst: Vec<_> = columns.iter().map(|(_, p)| p.worst()).collect();
    for (i, probe) in planned.prediction.probes.iter().enumerate() {
        for (j, parameter) in planned.prediction.kind.parameters().iter().enumerate() {
            say_part!("{:<10} {:<9}", probe.name, parameter.name);
            for ((_, p), w) in columns.iter().zip(&worst) {
                let mark = if w.probe == i && w.parameter == j {
                    "*"
                } else {
                    " "
                };
                say_part!(" {:>11.3e}{mark}", p.probes[i].std_error[j]);
            }
            say!("  {}", parameter.unit);
        }
        if probe.rotation_sigma_rad.is_some() {
            say_part!("{:<10} {:<9}", probe.name, "rotation");
            for (_, p) in &columns {
                say_part!(
                    " {:>11.3e} ",
                    p.probes[i].rotation_sigma_rad.unwrap_or(f64::NAN)
                );
            }
            say!("  rad");
        }
    }
    for (name, p) in &columns {
        let w = p.worst();
        say!(
            "worst σ, {name}: {:.4} nT at the field ({} of {}); row σ {:.4} nT; worst rotation σ {:.3e} rad",
            w.sigma_nt,
            p.kind.parameters()[w.parameter].name,
            p.probes
                .get(w.probe)
                .map_or("no probe", |p| p.name.as_str()),
            p.row_sigma_nt.iter().fold(0.0, |a: f64, &b| a.max(b)),
            p.worst_rotation_rad()
        );
    }
}

/// What a thermal prediction is of: the whole chamber program and the temperatures the fit sees.
fn print_thermal_note(config: &LabConfig, p: &Prediction) {
    let runs = p.plateaus / p.attitudes.len().max(1);
    let sessions = if runs > 1 {
        format!(
            "the attitudes run once per chamber level, {runs} × {} = {} plateaus",
            p.attitudes.len(),
            p.plateaus
        )
    } else {
        format!("{} plateaus through the chamber's ramp", p.plateaus)
    };
    say!(
        "thermal configuration, --model {}: {sessions}; the temperature terms are predicted, not \
         optimised (the attitudes are chosen on the nine parameters)",
        p.kind.flag_name()
    );
    let spans: Vec<String> = p
        .probes
        .iter()
        .filter_map(|probe| {
            probe
                .temperature_span_c
                .map(|[lo, hi]| format!("{} {lo:.1}–{hi:.1} °C", probe.name))
        })
        .collect();
    say!(
        "predicted plateau temperatures: {}; T0 {:.2} °C (their median)",
        spans.join(", "),
        p.t0_c.unwrap_or(f64::NAN)
    );
    if config.probes.len() > 1 {
        say!(
            "the rotation σ propagates the thermal calibrations; `fluxcal calibrate` reports the \
             aligner's own σ for a thermal session (a lower bound)"
        );
    }
}
