//! From the library's typed causes to the command line's words: which flag fixes what.
//!
//! The library says what is wrong in its own terms (the offsets-only model, a robust fit, the
//! plausibility check); this module adds the flag that does it (`--model offsets`,
//! `--robust huber`, `--no-plausibility-check`, …), and warns about doubtful answers that were not
//! refused. Numbers behind a refusal go to the lines after the first, under `--verbose`.

use fluxcal::calfile::CalfileError;
use fluxcal::pipeline::PipelineError;
use fluxcal::prep::PrepareError;
use fluxcal::read::SessionError;
use fluxcal::solve::{Degeneracy, Fit, MAX_CONDITION, ModelKind, SolveError};
use fluxcal::wiring::WiringFault;
use fluxcal::{ApplyError, Error};

/// What the command line adds to an error: hints (flags), and details for `--verbose`.
#[derive(Default)]
pub struct Advice {
    /// `hint:` lines, each naming a flag that addresses the cause.
    pub hints: Vec<String>,
    /// Numbers and details behind the verdict (printed under `--verbose`).
    pub details: Vec<String>,
}

/// The command that failed: a hint names only flags that command has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Door {
    /// `fluxcal fit`: the solver's flags, `--field`, `--reference`, `--units`, `--skip-invalid`.
    Fit,
    /// `fluxcal calibrate`: the solver's flags, `--mode`, `--no-align`, `--skip-invalid`.
    Calibrate,
    /// `fluxcal apply`: `--skip-invalid`, `--allow-unaligned`.
    Apply,
    /// `simulate`, `demo`, `plan`: no flag fixes their data; only the causes are said.
    Other,
}

impl Door {
    /// Whether the command has the solver's flags (`--model`, `--robust`, `--max-iterations`, …).
    fn fits(self) -> bool {
        matches!(self, Door::Fit | Door::Calibrate)
    }
}

/// The advice for an error and its chain, from the command `door`.
pub fn for_error(err: &anyhow::Error, door: Door) -> Advice {
    let mut advice = Advice::default();
    for cause in err.chain() {
        if let Some(e) = cause.downcast_ref::<SolveError>() {
            solve(e, door, &mut advice);
        } else if let Some(e) = cause.downcast_ref::<PipelineError>() {
            pipeline(e, door, &mut advice);
        } else if let Some(e) = cause.downcast_ref::<PrepareError>() {
            advice.details.extend(e.details());
        } else if let Some(e) = cause.downcast_ref::<SessionError>() {
            session(e, door, &mut advice);
        } else if let Some(e) = cause.downcast_ref::<CalfileError>() {
            calfile(e, &mut advice);
        } else if let Some(e) = cause.downcast_ref::<ApplyError>() {
            apply(e, door, &mut advice);
        } else if let Some(e) = cause.downcast_ref::<fluxcal::CommonScale>() {
            common_scale(e, door, &mut advice);
        } else if let Some(e) = cause.downcast_ref::<Error>() {
            umbrella(e, door, &mut advice);
        }
    }
    advice.hints.dedup();
    advice
}

/// Through the umbrella error to the crate's own.
fn umbrella(e: &Error, door: Door, advice: &mut Advice) {
    match e {
        Error::Solve(e) => solve(e, door, advice),
        Error::Pipeline(e) => pipeline(e, door, advice),
        Error::Prepare(e) => advice.details.extend(e.details()),
        Error::Read(e) => session(e, door, advice),
        Error::Apply(e) => apply(e, door, advice),
        Error::Calfile(e) => calfile(e, advice),
        Error::CommonScale(e) => common_scale(e, door, advice),
        _ => {}
    }
}

fn pipeline(e: &PipelineError, door: Door, advice: &mut Advice) {
    if door != Door::Calibrate {
        advice.details.extend(e.details());
        return;
    }
    match e {
        PipelineError::Fit { error, .. } | PipelineError::Options(error) => {
            solve(error, door, advice)
        }
        PipelineError::FitOfEverySample { error, .. } => {
            solve(error, door, advice);
            advice
                .hints
                .push("--mode plateaus fits one row per static plateau instead".into());
        }
        PipelineError::TooFewPlateaus { .. } => {
            advice.details.extend(e.details());
            advice
                .hints
                .push("--mode all fits every sample instead of plateau rows".into());
        }
        PipelineError::Prepare(e) => advice.details.extend(e.details()),
        PipelineError::Wiring(fault) if matches!(**fault, WiringFault::NotARotation { .. }) => {
            advice
                .hints
                .push("--no-align calibrates each probe without aligning them".into())
        }
        _ => {}
    }
}

fn apply(e: &ApplyError, door: Door, advice: &mut Advice) {
    match e {
        ApplyError::Calibration(e) => calfile(e, advice),
        ApplyError::Read(e) => session(e, door, advice),
        ApplyError::Unaligned { .. } => advice.hints.extend([
            "calibrate without --no-align aligns the probes".to_string(),
            "--allow-unaligned writes the gradients anyway, marked UNALIGNED".to_string(),
        ]),
        ApplyError::Disagreement(d) if d.later.is_some() => advice.hints.push(
            "--allow-disagreement writes the whole survey anyway, the failed part included".into(),
        ),
        ApplyError::Disagreement(_) => advice.hints.push(
            "--allow-disagreement writes the output anyway, if the probes really see fields that different"
                .into(),
        ),
        _ => {}
    }
}

fn calfile(e: &CalfileError, advice: &mut Advice) {
    if let CalfileError::Exists { .. } = e {
        advice.hints.push("pass --force to overwrite it".into());
    }
}

fn solve(e: &SolveError, door: Door, advice: &mut Advice) {
    if let Some(details) = e.details() {
        advice.details.push(details);
    }
    if !door.fits() {
        return;
    }
    if let SolveError::PoorFit {
        accepting_profile: Some(profile),
        ..
    }
    | SolveError::Implausible {
        accepting_profile: Some(profile),
        ..
    } = e
    {
        advice.hints.push(format!(
            "--sensor {} accepts this fit, if the sensor is one",
            profile.name()
        ));
    }
    match e {
        // Offered only where the offsets-only problem is itself determined (not, for example,
        // for samples that are all the same reading).
        SolveError::Unidentifiable {
            reason: Degeneracy::OneDirection | Degeneracy::IllConditioned,
            model: ModelKind::Full,
            offsets_condition_number,
            ..
        } if offsets_condition_number.is_nan() || *offsets_condition_number <= MAX_CONDITION => {
            advice
                .hints
                .push("--model offsets fits the offsets-only model".into())
        }
        // Two cones still fix the three offsets (tests `gate_two_cones.rs`); not more iterations.
        SolveError::Unidentifiable {
            reason: Degeneracy::TwoCones,
            model: ModelKind::Full,
            ..
        } => advice.hints.push(
            "--model offsets fits the offsets-only model, which two cones still determine".into(),
        ),
        SolveError::PoorFit {
            robust_scale_nt: Some(_),
            ..
        } => {
            advice
                .hints
                .push("--robust huber down-weights the outliers".into());
            plausibility_off(advice);
        }
        SolveError::PoorFit { .. } | SolveError::Implausible { .. } => {
            advice.hints.push(if door == Door::Fit {
                "check --field (or --reference) and the units of the columns (--units)".into()
            } else {
                "check the sensors' columns and the units: of the vector and scalar sources in the session file".into()
            });
            plausibility_off(advice);
        }
        SolveError::NotConverged { .. } => advice
            .hints
            .push("raise --max-iterations, or --no-plausibility-check to accept it".into()),
        _ => {}
    }
}

fn common_scale(e: &fluxcal::CommonScale, door: Door, advice: &mut Advice) {
    // A gain of 1.5 or 10 is a unit; a few per cent is the field given.
    let unit_like = (e.factor - 1.0).abs() > 0.25;
    match door {
        Door::Fit | Door::Calibrate if !unit_like => {}
        Door::Fit => advice
            .hints
            .push("--units counts fits raw counts as they are".into()),
        Door::Calibrate => advice
            .hints
            .push("units: counts on the vector source fits raw counts as they are".into()),
        Door::Apply | Door::Other => return,
    }
    plausibility_off(advice);
}

fn plausibility_off(advice: &mut Advice) {
    advice
        .hints
        .push("--no-plausibility-check accepts it for an unusual sensor".into());
}

fn session(e: &SessionError, door: Door, advice: &mut Advice) {
    if door == Door::Other {
        return;
    }
    match e {
        SessionError::FieldCount { .. }
        | SessionError::Unparsable { .. }
        | SessionError::NonFinite { .. }
        | SessionError::OutOfRange { .. } => advice
            .hints
            .push("--skip-invalid drops such rows and counts them".into()),
        SessionError::MissingColumn { .. } if door == Door::Fit => advice
            .hints
            .push("--x, --y, --z and --reference name the columns to read".into()),
        SessionError::DiskFull { .. } => {}
        _ => {}
    }
}

/// `warning:` lines for a fit that was accepted but looks doubtful.
pub fn fit_warnings(name: &str, fit: &Fit) -> Vec<String> {
    let mut warnings = Vec::new();
    if fit.heavy_tailed() {
        warnings.push(format!(
            "warning: sensor {name}: heavy-tailed residuals (σ̂ {:.3} nT, robust scale {:.3} nT): a few outliers dominate the fit; try --robust huber",
            fit.sigma_nt, fit.residual_scale_nt
        ));
    }
    warnings
}

/// The model as the flag spells it.
pub fn model_name(kind: ModelKind) -> &'static str {
    kind.flag_name()
}
