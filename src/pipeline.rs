//! Calibrating a whole session: every probe in parallel against the common reference, the clock
//! offset on request, then the aligner. This is what `fluxcal calibrate` runs; library users call
//! [`calibrate_session`] directly.
//!
//! In `Plateaus` mode each fit's σ takes its noise level from inside the plateaus (`row_noise`:
//! `fluxcal-prep` measures each row's noise, the solver's `with_row_noise` makes the covariance).
//! It is scaled up by the Birge factor `max(1, χ²/ν)` only when the residuals fail the χ² test at
//! 1 % ([`BirgeRule::WhenInconsistent`], the default), so a fit whose residuals the measured noise
//! explains may have a σ below the residual σ̂'s; [`BirgeRule::Always`] scales every fit and keeps
//! its σ at or above σ̂'s. Where that noise cannot be measured the fit keeps σ̂, and the
//! calibration file's `sigma_source` says which (docs/plateaus.md, "The σ of a plateau fit").
//!
//! The aligner's own σ sees only the scatter of the plateau means about the fitted rotation. Each
//! probe's calibration errors (θ errors tilt the calibrated frame, from the probe's own noise and
//! from the reference noise shared by all probes) move the rotation without showing in that
//! scatter, so the pipeline replaces it: in `Plateaus` mode by every probe's calibration
//! covariance propagated through the alignment ([`alignment_sigma`]), otherwise by a bootstrap of
//! fit and alignment together ([`CalibrateOptions::bootstrap_replicates`], method in
//! `docs/alignment.md`).
//!
//! A session with too few plateaus (rotated continuously) is fitted sample by sample when its mode
//! is `auto` (the default); the probes are then aligned on their synchronous calibrated samples and
//! the bootstrap draws blocks of time instead of plateaus (`synchronous`).

use fluxcal_align::{AlignOptions, Alignment, SplitMix64, align, rotation_spread};
use fluxcal_calfile::CalibrationFile;
use fluxcal_model::ErrorModel;
use fluxcal_model::Mat3;
use fluxcal_model::linalg::norm;
use fluxcal_prep::{
    ClockOffsetEstimate, FitSamples, NoNoiseEstimate, PlateauSpec, PrepareReport, SampleMode,
    Session, TimingSpec, WithinPlateauNoise, estimate_clock_offset, median_step, plural,
    prepare_fit_samples, series_spikes, vector_spikes, without_reference_spikes,
};
use fluxcal_solve::{
    BirgeRule, CheckedFitOptions, Fit, FitOptions, Reference, Samples, fit_checked,
};
use rayon::prelude::*;

pub mod alignment_sigma;
mod consistency;
mod joint;
pub use joint::{AlignmentMethod, JointError};
mod row_noise;
pub use row_noise::sigma_source_line;
pub(crate) mod synchronous;
pub use synchronous::SampleBootstrap;
pub(crate) mod thermal;

/// What can stop a session calibration.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The samples could not be prepared (no reference, no plateaus, alignment of the streams).
    #[error(transparent)]
    Prepare(#[from] fluxcal_prep::PrepareError),
    /// One probe could not be calibrated. The solver's error is in the message, not a `source`,
    /// so a printer of the error chain does not repeat it.
    #[error("sensor {probe:?}: {error}")]
    Fit {
        /// The probe's name.
        probe: String,
        /// Why (boxed: the solver's error carries the gate's numbers).
        error: Box<fluxcal_solve::SolveError>,
    },
    /// The clock offset was asked to be estimated but the data do not determine it.
    #[error("clock offset: {0}")]
    ClockOffset(#[from] fluxcal_prep::ClockOffsetError),
    /// The probes could not be aligned.
    #[error("alignment: {0}")]
    Align(#[from] fluxcal_align::AlignError),
    /// The declared clock offset is contradicted by the data (`crate::clock_check`).
    #[error(transparent)]
    ClockOffsetMismatch(#[from] crate::clock_check::ClockOffsetFault),
    /// A probe looks wired with its axes swapped or inverted, or does not align at all
    /// (`crate::wiring`; boxed: it carries the numbers of the message).
    #[error(transparent)]
    Wiring(Box<crate::wiring::WiringFault>),
    /// Too few static plateaus (with a reference) for the model: the turntable's dwells were not
    /// found with these plateau settings, or the session has too few attitudes.
    /// The settings are in [`Self::details`].
    #[error(
        "{} ({with_reference} with a reference), at least {needed} needed: check the plateaus \
         settings (docs/plateaus.md) or record more attitudes",
        plural(*plateaus_found, "static plateau")
    )]
    TooFewPlateaus {
        /// Plateaus detected.
        plateaus_found: usize,
        /// Of those, with a reference value (the rows fitted).
        with_reference: usize,
        /// Rows the model needs.
        needed: usize,
        /// The detector's window, s.
        window_s: f64,
        /// The detector's threshold, nT.
        max_std_nt: f64,
        /// The shortest plateau kept, s.
        min_duration_s: f64,
    },
    /// A fit failed after the default mode (`auto`) chose every sample for want of plateaus.
    #[error(
        "sensor {probe:?}: {error} (every sample was fitted: {} with a reference, fewer than {minimum})",
        plural(*plateaus_with_reference, "static plateau")
    )]
    FitOfEverySample {
        /// The probe's name.
        probe: String,
        /// Why (boxed: the solver's error carries the gate's numbers).
        error: Box<fluxcal_solve::SolveError>,
        /// Plateaus with a reference found.
        plateaus_with_reference: usize,
        /// The fewest with which `auto` fits plateau rows.
        minimum: usize,
    },
    /// The reference sensor named in the session is not one of its probes.
    #[error("reference_sensor {0:?} is not one of the session's sensors")]
    UnknownReference(String),
    /// A thermal model was asked for but the session names no temperature columns.
    #[error(
        "--model {model} needs each probe's temperature: name its column in the session (sensors[].temperature: \"p1_T\", docs/formats.md), or fit with --model full"
    )]
    NoTemperatures {
        /// The model asked for, as `--model` spells it.
        model: &'static str,
    },
    /// The joint fit of `--alignment joint` could not run.
    #[error("joint alignment: {0}")]
    Joint(#[from] JointError),
    /// A solver option is out of range ([`FitOptions::check`]).
    #[error("solver options: {0}")]
    Options(Box<fluxcal_solve::SolveError>),
}

impl PipelineError {
    /// The numbers behind the verdict, for a verbose report (`None` when the first line says all).
    pub fn details(&self) -> Option<String> {
        match self {
            PipelineError::Prepare(e) => e.details(),
            PipelineError::Fit { error, .. } | PipelineError::FitOfEverySample { error, .. } => {
                error.details()
            }
            PipelineError::TooFewPlateaus {
                window_s,
                max_std_nt,
                min_duration_s,
                ..
            } => Some(format!(
                "plateaus.window_s = {window_s} s, max_std_nt = {max_std_nt} nT, min_duration_s = {min_duration_s} s"
            )),
            _ => None,
        }
    }
}

/// Options of [`calibrate_session`]; the session's own `timing` and `plateaus` are used unless
/// overridden here.
#[derive(Clone, Debug)]
pub struct CalibrateOptions {
    /// Solver options, the same for every probe.
    pub fit: FitOptions,
    /// Skip the aligner even when the session has several probes.
    pub no_align: bool,
    /// Replaces the session's `timing`.
    pub timing: Option<TimingSpec>,
    /// Replaces the session's `plateaus`.
    pub plateaus: Option<PlateauSpec>,
    /// Bootstrap replicates for the alignment σ (default [`DEFAULT_BOOTSTRAP_REPLICATES`]). 0
    /// switches every replacement of the aligner's noise-only σ off, the propagated one too, and
    /// keeps that σ, which is too small (see [`AlignmentUncertainty`]). In `Plateaus` mode the σ is
    /// propagated ([`AlignmentSigmaMethod::Propagated`]), not resampled: any count above 0 asks for
    /// it and the count itself is not used.
    pub bootstrap_replicates: usize,
    /// When a `Plateaus`-mode fit's σ from the within-plateau noise is scaled by its residuals'
    /// χ²/ν (default: only when they fail the χ² test; docs/plateaus.md).
    pub birge_rule: BirgeRule,
    /// With temperatures in the session and `fit.model` `Full`, fit the thermal model when its
    /// gate passes (default true; `--model full` clears it). `fit.model` `Thermal` or
    /// `ThermalFull` asks for the thermal model whatever this says.
    pub thermal_default: bool,
    /// Seed of the bootstrap (default 0). Replicate `b` draws from a generator seeded by
    /// `(bootstrap_seed, b)` alone, so results do not depend on the number of threads. Not used in
    /// `Plateaus` mode (nothing is drawn).
    pub bootstrap_seed: u64,
    /// Two-step (default) or the joint fit of every probe and rotation (docs/solvers.md).
    pub alignment: AlignmentMethod,
}

/// [`CalibrateOptions`] that passed [`CalibrateOptions::check`]: what
/// [`calibrate_session_checked`] takes; the numerical code does not check them again.
#[derive(Clone, Debug)]
pub struct CheckedCalibrateOptions {
    options: CalibrateOptions,
    fit: CheckedFitOptions,
}

impl CheckedCalibrateOptions {
    /// The options.
    pub fn get(&self) -> &CalibrateOptions {
        &self.options
    }
}

impl CalibrateOptions {
    /// Checks the options once (the solver's, [`FitOptions::check`]; the session parts are
    /// checked where the session is read).
    pub fn check(&self) -> Result<CheckedCalibrateOptions, PipelineError> {
        // The thermal kinds start from the nine-parameter fit of every probe.
        let nine = FitOptions {
            model: if self.fit.model.is_thermal() {
                fluxcal_model::ModelKind::Full
            } else {
                self.fit.model
            },
            ..self.fit
        };
        Ok(CheckedCalibrateOptions {
            fit: nine
                .check()
                .map_err(|e| PipelineError::Options(Box::new(e)))?,
            options: self.clone(),
        })
    }
}

/// The default number of bootstrap replicates for the alignment σ.
pub const DEFAULT_BOOTSTRAP_REPLICATES: usize = 200;

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            fit: FitOptions::default(),
            no_align: false,
            timing: None,
            plateaus: None,
            bootstrap_replicates: DEFAULT_BOOTSTRAP_REPLICATES,
            birge_rule: BirgeRule::default(),
            bootstrap_seed: 0,
            thermal_default: true,
            alignment: AlignmentMethod::default(),
        }
    }
}

/// How the alignment σ was obtained.
///
/// In `Plateaus` mode ([`AlignmentSigmaMethod::Propagated`]) nothing is resampled: every probe's
/// calibration covariance, their correlation through the shared reference noise, and the aligner's
/// own scatter are propagated through the linearised alignment ([`alignment_sigma`]; a plateau
/// bootstrap refits nine parameters on ~63 % distinct plateaus and is ~4.5× too large at 20
/// plateaus). In `All` mode ([`AlignmentSigmaMethod::TimeBlockBootstrap`]) the bootstrap draws blocks of
/// consecutive rows and refits every probe on them ([`SampleBootstrap`], docs/alignment.md). In
/// `StaticSamples` mode it resamples the plateaus with replacement, refits every probe's
/// calibration on the resampled plateau-mean rows (the `Plateaus`-mode rows), realigns on the
/// resampled plateaus, and takes the spread of each replicate rotation about the centre:
/// `δ_b = rotation_vector(R_b R̂ᵀ)` (common frame, the aligner's convention),
/// `cov = Σ_b δ_b δ_bᵀ / B`, `σ = √tr cov`. Resampling whole plateaus keeps every source of error
/// together: each probe's vector noise, the reference noise shared by all probes' fits, and the
/// aligner's own residual scatter.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignmentUncertainty {
    /// How the σ was obtained: propagated, or what was resampled.
    pub method: AlignmentSigmaMethod,
    /// Replicates drawn (0 when propagated).
    pub replicates: usize,
    /// Replicates whose fit or alignment failed (left out of the spread).
    pub replicates_failed: usize,
    /// The σ per probe, rad (0 for the reference probe): also in
    /// `SessionCalibration::alignment.sigma_rad` and the calibration file.
    pub sigma_rad: Vec<f64>,
    /// The covariance of the rotation vector per probe, rad², common frame.
    pub covariance: Vec<Mat3>,
    /// The aligner's own σ (residual scatter only), rad: a lower bound.
    pub noise_only_sigma_rad: Vec<f64>,
    /// The aligner's own covariance, rad².
    pub noise_only_covariance: Vec<Mat3>,
}

/// How the alignment σ was obtained: propagated from the calibrations, or by a bootstrap (and
/// what it resampled).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlignmentSigmaMethod {
    /// Not resampled: every probe's calibration covariance propagated through the linearised
    /// alignment, plus the aligner's own scatter (`Plateaus` mode, [`alignment_sigma`]).
    Propagated,
    /// A bootstrap drawing whole plateaus with replacement (`StaticSamples` mode).
    PlateauBootstrap,
    /// A bootstrap drawing blocks of consecutive rows in time, this many (`All` mode, see
    /// [`SampleBootstrap`]).
    TimeBlockBootstrap(usize),
    /// Not resampled: the joint fit's covariance (`--alignment joint`).
    Joint,
    /// The delete-one-plateau jackknife, every probe refitted with its temperature model on the
    /// other plateaus (a thermal session in `Plateaus` mode).
    Jackknife,
}

/// Everything a session calibration produced.
#[derive(Clone, Debug)]
pub struct SessionCalibration {
    /// The calibration file to write.
    pub file: CalibrationFile,
    /// Each probe's fit, in session order.
    pub fits: Vec<Fit>,
    /// The samples that were fitted (after the final clock offset).
    pub samples: FitSamples,
    /// How the samples were chosen.
    pub prepare: PrepareReport,
    /// The estimated clock offset, when asked for.
    pub clock_offset: Option<ClockOffsetEstimate>,
    /// The alignment, for sessions of several probes.
    pub alignment: Option<Alignment>,
    /// Calibrated (not yet aligned) vectors per probe, nT: what the aligner saw — plateau means,
    /// or in `All` mode every fitted sample.
    pub aligner_input_nt: Vec<Vec<[f64; 3]>>,
    /// The bootstrap behind the alignment σ, when it ran.
    pub alignment_uncertainty: Option<AlignmentUncertainty>,
    /// In `All` mode, the block bootstrap over time of fit and alignment, when it ran.
    pub sample_bootstrap: Option<SampleBootstrap>,
    /// The noise measured inside the plateaus that the fits' σ came from (each fit's
    /// `sigma_source` says whether it was used), or why it could not be measured and the fits
    /// kept their residual σ̂ (docs/plateaus.md, "The σ of a plateau fit").
    pub within_plateau_noise: Result<WithinPlateauNoise, NoNoiseEstimate>,
    /// Doubts about the result that did not refuse it (one line each, without a `warning:` prefix).
    pub warnings: Vec<String>,
    /// The thermal fits, one per probe in session order, when the thermal model was fitted:
    /// then the calibration file's entries are theirs, and `fits` holds the nine-parameter fits
    /// they started from.
    pub thermal: Option<Vec<fluxcal_solve::ThermalFit>>,
}

/// Calibrates every probe of `session` in parallel, estimates the clock offset if the session
/// asks for it, and aligns the probes into the reference probe's frame.
///
/// The options are checked first ([`CalibrateOptions::check`]).
pub fn calibrate_session(
    session: &Session,
    options: &CalibrateOptions,
) -> Result<SessionCalibration, PipelineError> {
    calibrate_session_checked(session, &options.check()?)
}

/// [`calibrate_session`] with options already checked.
pub fn calibrate_session_checked(
    session: &Session,
    checked: &CheckedCalibrateOptions,
) -> Result<SessionCalibration, PipelineError> {
    calibrate_session_with_steps(session, checked, &mut |_| {})
}

/// A step of a session calibration, reported as it starts (for a progress display).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Step {
    /// Spike test, plateau detection, time alignment of vector and reference.
    Preparing,
    /// Every probe's fit.
    Fitting,
    /// The clock offset's search, then preparing and fitting again with it.
    ClockOffset,
    /// The alignment of the probes into the reference probe's frame.
    Aligning,
    /// The alignment σ: propagated from the calibrations in `Plateaus` mode, a bootstrap of fit
    /// and alignment otherwise.
    AlignmentSigma,
}

impl Step {
    /// The step in a word or two, as a progress line shows it.
    pub fn label(self) -> &'static str {
        match self {
            Step::Preparing => "preparing",
            Step::Fitting => "fitting",
            Step::ClockOffset => "estimating the clock offset",
            Step::Aligning => "aligning",
            Step::AlignmentSigma => "alignment σ",
        }
    }
}

/// [`calibrate_session_checked`], calling `on_step` as each [`Step`] starts; the result is the
/// same.
///
/// The steps: prepare and fit every probe, with the clock offset when asked for
/// (`prepare_and_fit`); the fits' σ from the within-plateau noise; the aligner on the
/// calibrated plateau means (or samples) (`align_probes`); the alignment σ that replaces the
/// aligner's own (`replace_alignment_sigma`); the calibration file and its warnings.
pub fn calibrate_session_with_steps(
    session: &Session,
    checked: &CheckedCalibrateOptions,
    on_step: &mut dyn FnMut(Step),
) -> Result<SessionCalibration, PipelineError> {
    let options = checked.get();
    let plateaus = options
        .plateaus
        .clone()
        .unwrap_or_else(|| session.spec.plateaus.clone());
    let reference_index = reference_index(session)?;
    let fitted = prepare_and_fit(session, checked, &plateaus, reference_index, on_step)?;
    let (samples, mut fits, clock_offset, mut warnings) = (
        fitted.samples,
        fitted.fits,
        fitted.clock_offset,
        fitted.warnings,
    );

    let within_plateau_noise = row_noise::apply(&samples, &mut fits, options.birge_rule);
    let thermal_outcome = thermal::fit_session(
        &samples,
        &fits,
        &options.fit,
        options.thermal_default,
        session.spec.thermal.as_ref().and_then(|t| t.t0_c),
    )?;
    warnings.extend(thermal_outcome.warnings);
    let thermal_fits = thermal_outcome.fits;

    // Without plateaus (`All` mode) the probes are compared sample by sample.
    let every_sample = samples.report.mode == SampleMode::All;
    if every_sample {
        synchronous::widen_cluster_covariance(&mut fits, &samples);
    }
    let aligner_input_nt = match &thermal_fits {
        Some(t) if every_sample => thermal::calibrated_samples(&samples, t),
        Some(t) => thermal::calibrated_plateau_means(&samples, t),
        None if every_sample => synchronous::calibrated_samples(&samples, &fits),
        None => calibrated_plateau_means(&samples, &fits),
    };
    let mut alignment = align_probes(
        session,
        options,
        &fits,
        &aligner_input_nt,
        reference_index,
        &mut warnings,
        on_step,
    )?;
    let (alignment_uncertainty, sample_bootstrap) = match &thermal_fits {
        None => replace_alignment_sigma(
            &samples,
            &fits,
            alignment.as_mut(),
            within_plateau_noise.as_ref().ok(),
            reference_index,
            checked,
            on_step,
        ),
        Some(t) => {
            let uncertainty =
                thermal_alignment_sigma(&samples, t, alignment.as_mut(), checked, on_step);
            if uncertainty.is_none() && alignment.is_some() && options.bootstrap_replicates > 0 {
                warnings.push(
                    "the alignment σ of this thermal session is the aligner's own (the scatter of \
                     the calibrated vectors about the rotations), a lower bound: the \
                     temperature terms are refitted for it only in the plateau mode"
                        .into(),
                );
            }
            (uncertainty, None)
        }
    };
    // The joint fit refines nine parameters: a thermal session keeps the two-step result.
    if thermal_fits.is_some() && options.alignment == AlignmentMethod::Joint {
        return Err(JointError::Model.into());
    }
    let alignment_uncertainty = joint::after_two_step(
        options.alignment,
        &samples,
        &mut fits,
        alignment.as_mut(),
        alignment_uncertainty,
        &mut warnings,
    )?;

    let mut file = calibration_file(
        session,
        &samples,
        &fits,
        alignment.as_ref(),
        reference_index,
    );
    for (entry, fit) in file.sensors.iter_mut().zip(&fits) {
        entry.sigma_source = Some(row_noise::sigma_source_entry(fit, &within_plateau_noise));
        crate::paired::mark_entry(entry, &options.fit, session.spec.vector.units);
    }
    if let Some(t) = &thermal_fits {
        thermal::thermal_entries(&mut file, t);
    }
    let names: Vec<&str> = file.sensors.iter().map(|s| s.name.as_str()).collect();
    if thermal_fits.is_none() {
        warnings.extend(row_noise::model_error_warnings(&fits, &names));
    }
    if every_sample {
        // The σ̂ of the model each probe was calibrated with: the thermal one where fitted.
        let sigma_nt: Vec<f64> = match &thermal_fits {
            Some(t) => t.iter().map(|f| f.sigma_nt).collect(),
            None => fits.iter().map(|f| f.sigma_nt).collect(),
        };
        warnings.extend(consistency::all_mode_warnings(&sigma_nt, &names));
    }
    Ok(SessionCalibration {
        file,
        fits,
        prepare: samples.report,
        samples,
        clock_offset,
        alignment,
        aligner_input_nt,
        alignment_uncertainty,
        sample_bootstrap,
        within_plateau_noise,
        warnings,
        thermal: thermal_fits,
    })
}

/// What `prepare_and_fit` gives: the samples fitted (after the final clock offset), every
/// probe's fit, the clock offset's estimate when asked for, and the clock checks' warnings.
struct Fitted {
    samples: FitSamples,
    fits: Vec<Fit>,
    clock_offset: Option<ClockOffsetEstimate>,
    warnings: Vec<String>,
}

/// Prepares the samples and fits every probe; when the session asks for it, estimates the clock
/// offset from the reference probe's fit and prepares and fits again with it. A declared offset
/// is checked against the data before the fit, an estimated one after.
fn prepare_and_fit(
    session: &Session,
    checked: &CheckedCalibrateOptions,
    plateaus: &PlateauSpec,
    reference_index: usize,
    on_step: &mut dyn FnMut(Step),
) -> Result<Fitted, PipelineError> {
    let (options, fit_options) = (checked.get(), &checked.fit);
    let mut timing = options
        .timing
        .clone()
        .unwrap_or_else(|| session.spec.timing.clone());
    on_step(Step::Preparing);
    let mut samples = prepare_fit_samples(session, &timing, plateaus)?;
    // The check compares nine-parameter fits at other offsets; where the residual is the
    // temperature's (a thermal session) it would pick an offset for the wrong reason.
    let thermal_expected = session
        .vector
        .probes
        .iter()
        .all(|p| p.temperature_c.is_some())
        && (options.fit.model.is_thermal()
            || (options.thermal_default && options.fit.model == fluxcal_model::ModelKind::Full));
    let check_clock = |samples: &FitSamples, timing: &TimingSpec, estimated: bool| {
        if !timing.check_clock_offset || thermal_expected {
            return Ok(None);
        }
        crate::clock_check::check_clock_offset(
            session,
            samples,
            timing,
            plateaus,
            reference_index,
            estimated,
        )
    };
    let mut warnings: Vec<String> = crate::readings_check::constant_reference_warning(session)
        .into_iter()
        .collect();
    // A declared offset is checked before the fit: a wrong one can leave so few plateaus inside
    // the reference that the fit would refuse them for their attitudes, not for the clock.
    if !timing.estimate_clock_offset {
        warnings.extend(check_clock(&samples, &timing, false)?);
        if samples.report.mode == SampleMode::All && timing.check_clock_offset {
            warnings.extend(crate::overlap_check::overlap_warning(
                session,
                &timing,
                &samples.report,
            ));
        }
    }
    on_step(Step::Fitting);
    let mut fits =
        fit_all(&samples, fit_options).map_err(|e| explain_fit_error(e, &samples, plateaus))?;
    let mut clock_offset = None;
    if timing.estimate_clock_offset {
        on_step(Step::ClockOffset);
        let estimate = match estimate_offset(
            session,
            reference_index,
            &fits[reference_index].model,
            &timing,
            plateaus,
        ) {
            // The estimate searches a few reference periods around the declared offset; the check
            // scans the whole session, so a declared offset far off is refused naming one that fits.
            Err(
                boundary @ PipelineError::ClockOffset(
                    fluxcal_prep::ClockOffsetError::AtSearchBoundary { .. },
                ),
            ) => {
                check_clock(&samples, &timing, false)?;
                return Err(boundary);
            }
            other => other?,
        };
        timing.clock_offset_s = estimate.offset_s;
        samples = prepare_fit_samples(session, &timing, plateaus)?;
        fits =
            fit_all(&samples, fit_options).map_err(|e| explain_fit_error(e, &samples, plateaus))?;
        clock_offset = Some(estimate);
        warnings.extend(check_clock(&samples, &timing, true)?);
    }
    Ok(Fitted {
        samples,
        fits,
        clock_offset,
        warnings,
    })
}

/// The alignment of a session of several probes (unless switched off), on the calibrated
/// vectors the aligner sees, after the wiring checks (a refusal, or warnings added).
fn align_probes(
    session: &Session,
    options: &CalibrateOptions,
    fits: &[Fit],
    aligner_input_nt: &[Vec<[f64; 3]>],
    reference_index: usize,
    warnings: &mut Vec<String>,
    on_step: &mut dyn FnMut(Step),
) -> Result<Option<Alignment>, PipelineError> {
    if session.vector.probes.len() <= 1 || options.no_align {
        return Ok(None);
    }
    on_step(Step::Aligning);
    crate::wiring::check_wiring(
        &session.spec.sensors,
        fits,
        aligner_input_nt,
        reference_index,
    )
    .map_err(PipelineError::Wiring)?;
    warnings.extend(crate::wiring::rotation_suspicions(
        &session.spec.sensors,
        fits,
        aligner_input_nt,
        reference_index,
    ));
    let slices: Vec<&[[f64; 3]]> = aligner_input_nt.iter().map(Vec::as_slice).collect();
    Ok(Some(align(
        &slices,
        reference_index,
        &AlignOptions::default(),
    )?))
}

/// The alignment σ that replaces the aligner's noise-only one (written into `alignment`): a
/// block bootstrap over time in `All` mode (also returned, with the fits' σ), the calibrations'
/// covariance propagated in `Plateaus` mode (the plateau bootstrap where that fails), the plateau
/// bootstrap otherwise; nothing with `bootstrap_replicates` 0 or without an alignment.
fn replace_alignment_sigma(
    samples: &FitSamples,
    fits: &[Fit],
    alignment: Option<&mut Alignment>,
    noise: Option<&WithinPlateauNoise>,
    reference_index: usize,
    checked: &CheckedCalibrateOptions,
    on_step: &mut dyn FnMut(Step),
) -> (Option<AlignmentUncertainty>, Option<SampleBootstrap>) {
    let options = checked.get();
    let Some(a) = alignment else {
        return (None, None);
    };
    if options.bootstrap_replicates == 0 {
        return (None, None);
    }
    on_step(Step::AlignmentSigma);
    let (uncertainty, sample_bootstrap) = match samples.report.mode {
        SampleMode::All => {
            let sample_bootstrap = synchronous::block_bootstrap(
                samples,
                fits,
                Some((&a.rotations, reference_index)),
                &checked.fit,
                options.bootstrap_replicates,
                options.bootstrap_seed,
            );
            let uncertainty = sample_bootstrap.as_ref().map(|b| AlignmentUncertainty {
                method: AlignmentSigmaMethod::TimeBlockBootstrap(b.blocks),
                replicates: b.replicates,
                replicates_failed: b.replicates_failed,
                sigma_rad: b.rotation_sigma_rad.clone(),
                covariance: b.rotation_covariance.clone(),
                noise_only_sigma_rad: a.sigma_rad.clone(),
                noise_only_covariance: a.rotation_covariance.clone(),
            });
            (uncertainty, sample_bootstrap)
        }
        // A design too poor to propagate through cannot have been fitted; the bootstrap stays
        // as the fallback all the same.
        SampleMode::Plateaus => (
            Some(
                alignment_sigma::propagated_uncertainty(samples, fits, a, noise)
                    .unwrap_or_else(|| bootstrap_alignment(samples, a, reference_index, checked)),
            ),
            None,
        ),
        _ => (
            Some(bootstrap_alignment(samples, a, reference_index, checked)),
            None,
        ),
    };
    if let Some(u) = &uncertainty {
        a.sigma_rad.clone_from(&u.sigma_rad);
        a.rotation_covariance.clone_from(&u.covariance);
    }
    (uncertainty, sample_bootstrap)
}

/// The alignment σ of a thermal session in `Plateaus` mode: the delete-one-plateau jackknife,
/// every probe's thermal model refitted without each plateau in turn (the propagation linearises
/// the nine-parameter fit only). In the sample modes the aligner's own σ stays, a lower bound
/// (docs/thermal.md).
fn thermal_alignment_sigma(
    samples: &FitSamples,
    fits: &[fluxcal_solve::ThermalFit],
    alignment: Option<&mut Alignment>,
    checked: &CheckedCalibrateOptions,
    on_step: &mut dyn FnMut(Step),
) -> Option<AlignmentUncertainty> {
    let a = alignment?;
    if checked.get().bootstrap_replicates == 0 || samples.report.mode != SampleMode::Plateaus {
        return None;
    }
    on_step(Step::AlignmentSigma);
    let options = thermal::refit_options(fits, &checked.get().fit)?;
    let sigma = alignment_sigma::jackknife(samples, a, &checked.fit, Some(&options))?;
    let u = AlignmentUncertainty {
        method: AlignmentSigmaMethod::Jackknife,
        replicates: samples.plateau_means.len(),
        replicates_failed: 0,
        sigma_rad: sigma.sigma_rad,
        covariance: sigma.covariance,
        noise_only_sigma_rad: a.sigma_rad.clone(),
        noise_only_covariance: a.rotation_covariance.clone(),
    };
    a.sigma_rad.clone_from(&u.sigma_rad);
    a.rotation_covariance.clone_from(&u.covariance);
    Some(u)
}

/// The plateau bootstrap of fit + alignment (see [`AlignmentUncertainty`]).
///
/// Replicates run in parallel; each one is sequential and seeded by its index alone, and the sums
/// are taken in index order afterwards, so the result is the same for every thread count.
fn bootstrap_alignment(
    samples: &FitSamples,
    alignment: &Alignment,
    reference: usize,
    checked: &CheckedCalibrateOptions,
) -> AlignmentUncertainty {
    let (options, fit_options) = (checked.get(), &checked.fit);
    let plateaus = samples.plateau_means.len();
    let identity: Vec<usize> = (0..plateaus).collect();
    // The centre: the estimate of the plateau-row procedure on the full data. In `Plateaus` mode
    // it is the pipeline's own estimate; in the sample modes the bootstrap measures the spread of
    // the plateau-row estimator about its own full-data value.
    let centre = if samples.report.mode == fluxcal_prep::SampleMode::Plateaus {
        Some(alignment.rotations.clone())
    } else {
        replicate_rotations(samples, &identity, reference, fit_options, None)
    };
    let replicates: Vec<Option<Vec<Mat3>>> = (0..options.bootstrap_replicates)
        .into_par_iter()
        .map(|b| {
            let mut rng = SplitMix64::new(options.bootstrap_seed, b as u64);
            let rows: Vec<usize> = (0..plateaus).map(|_| rng.below(plateaus)).collect();
            replicate_rotations(samples, &rows, reference, fit_options, None)
        })
        .collect();

    let spread = centre
        .as_ref()
        .and_then(|c| rotation_spread(c, &replicates, reference));
    let (used, sigma_rad, covariance) = match spread {
        Some(s) => (s.used, s.sigma_rad, s.covariance),
        // No replicate succeeded: keep the aligner's own values.
        None => (
            0,
            alignment.sigma_rad.clone(),
            alignment.rotation_covariance.clone(),
        ),
    };
    AlignmentUncertainty {
        method: AlignmentSigmaMethod::PlateauBootstrap,
        replicates: options.bootstrap_replicates,
        replicates_failed: options.bootstrap_replicates - used,
        sigma_rad,
        covariance,
        noise_only_sigma_rad: alignment.sigma_rad.clone(),
        noise_only_covariance: alignment.rotation_covariance.clone(),
    }
}

/// One replicate: fits every probe on the plateau-mean rows `rows` (indices into
/// `samples.plateau_means`, repeats allowed; plateaus without a reference are not fitted) and
/// aligns the calibrated means of the same plateaus. With `thermal` the probes are refitted with
/// the session's temperature model, each row at its mean probe temperature. `None` when a fit or
/// the alignment fails.
fn replicate_rotations(
    samples: &FitSamples,
    rows: &[usize],
    reference: usize,
    fit_options: &CheckedFitOptions,
    thermal: Option<&fluxcal_solve::ThermalOptions>,
) -> Option<Vec<Mat3>> {
    let means = &samples.plateau_means;
    let fitted: Vec<usize> = rows
        .iter()
        .copied()
        .filter(|&k| means[k].reference.is_some())
        .collect();
    let reference_nt: Vec<f64> = fitted
        .iter()
        .filter_map(|&k| means[k].reference.map(|r| r.field_nt))
        .collect();
    let mut calibrated = Vec::with_capacity(samples.probes.len());
    for probe in 0..samples.probes.len() {
        // The rows of the main fit in `Plateaus` mode: time-matched means against the reference.
        let vector_nt: Vec<[f64; 3]> = fitted
            .iter()
            .map(|&k| means[k].matched_vector_nt[probe])
            .collect();
        // The fit pairs the matched window's means, the aligner the whole plateau's.
        let matched_temperature = |k: usize| -> Option<f64> {
            means[k].matched_temperature_c.as_ref()?.get(probe).copied()
        };
        let temperature =
            |k: usize| -> Option<f64> { means[k].temperature_c.as_ref()?.get(probe).copied() };
        let model = match thermal {
            None => {
                let s = Samples {
                    vector_nt: &vector_nt,
                    reference: Reference::PerSample(&reference_nt),
                    cluster: None,
                    temperature_c: None,
                };
                let model = fit_checked(&s, fit_options).ok()?.model;
                RowModel::Static(model)
            }
            Some(options) => {
                let temperature_c: Vec<f64> = fitted
                    .iter()
                    .map(|&k| matched_temperature(k))
                    .collect::<Option<_>>()?;
                let s = Samples {
                    vector_nt: &vector_nt,
                    reference: Reference::PerSample(&reference_nt),
                    cluster: None,
                    temperature_c: Some(&temperature_c),
                };
                RowModel::Thermal(fluxcal_solve::fit_thermal(&s, options).ok()?.model)
            }
        };
        calibrated.push(
            rows.iter()
                .map(|&k| model.correct(&means[k].vector_nt[probe], temperature(k)))
                .collect::<Option<Vec<_>>>()?,
        );
    }
    let slices: Vec<&[[f64; 3]]> = calibrated.iter().map(Vec::as_slice).collect();
    align(&slices, reference, &AlignOptions::default())
        .ok()
        .map(|a| a.rotations)
}

/// A replicate's model of one probe: static, or corrected at the row's temperature.
enum RowModel {
    Static(ErrorModel),
    Thermal(fluxcal_model::ThermalModel),
}

impl RowModel {
    /// The corrected vector, nT; `None` for a thermal model without the row's temperature.
    fn correct(&self, vector_nt: &[f64; 3], temperature_c: Option<f64>) -> Option<[f64; 3]> {
        match self {
            RowModel::Static(m) => Some(m.correct(vector_nt)),
            RowModel::Thermal(m) => Some(m.correct(vector_nt, temperature_c?)),
        }
    }
}

fn reference_index(session: &Session) -> Result<usize, PipelineError> {
    match &session.spec.reference_sensor {
        None => Ok(0),
        Some(name) => session
            .vector
            .probes
            .iter()
            .position(|p| &p.name == name)
            .ok_or_else(|| PipelineError::UnknownReference(name.clone())),
    }
}

/// In `Plateaus` mode a fit short of rows is short of plateaus: say so, with the settings. When
/// `auto` chose every sample, say why.
fn explain_fit_error(
    error: PipelineError,
    samples: &FitSamples,
    plateaus: &PlateauSpec,
) -> PipelineError {
    if let (PipelineError::Fit { probe, error }, Some(choice)) =
        (&error, samples.report.mode_choice)
        && choice.chosen == SampleMode::All
    {
        return PipelineError::FitOfEverySample {
            probe: probe.clone(),
            error: error.clone(),
            plateaus_with_reference: choice.plateaus_with_reference,
            minimum: choice.minimum,
        };
    }
    match &error {
        PipelineError::Fit { error: e, .. } if samples.report.mode == SampleMode::Plateaus => {
            match **e {
                fluxcal_solve::SolveError::TooFewSamples { needed, .. } => {
                    PipelineError::TooFewPlateaus {
                        plateaus_found: samples.report.plateaus_found,
                        with_reference: samples.report.samples_fitted,
                        needed,
                        window_s: plateaus.window_s,
                        max_std_nt: plateaus.max_std_nt,
                        min_duration_s: plateaus.min_duration_s,
                    }
                }
                _ => error,
            }
        }
        _ => error,
    }
}

/// Fits every probe in parallel. Each fit is single-threaded and independent, so the results do
/// not depend on the number of threads.
fn fit_all(samples: &FitSamples, options: &CheckedFitOptions) -> Result<Vec<Fit>, PipelineError> {
    samples
        .probes
        .par_iter()
        .map(|p| {
            let s = Samples {
                vector_nt: &p.vector_nt,
                reference: Reference::PerSample(&p.reference_nt),
                cluster: p.cluster.as_deref(),
                temperature_c: None,
            };
            fit_checked(&s, options).map_err(|error| PipelineError::Fit {
                probe: p.name.clone(),
                error: Box::new(error),
            })
        })
        .collect()
}

/// The clock offset from the reference probe's calibrated modulus at every vector sample.
fn estimate_offset(
    session: &Session,
    probe_index: usize,
    model: &ErrorModel,
    timing: &TimingSpec,
    plateaus: &PlateauSpec,
) -> Result<ClockOffsetEstimate, PipelineError> {
    let reference = session
        .reference
        .as_ref()
        .ok_or(fluxcal_prep::PrepareError::NoReference)?;
    let Some(probe) = session.vector.probes.get(probe_index) else {
        return Err(PipelineError::UnknownReference(format!("#{probe_index}")));
    };
    // Spikes would survive the estimator's smoothing as bumps of spike × (1 / kernel length).
    let spike_error = fluxcal_prep::PrepareError::Spike;
    let (reference, _) =
        without_reference_spikes(reference, &plateaus.spikes).map_err(spike_error)?;
    // The calibrated modulus hardly moves while the turntable does, so spikes that a rotation hides
    // in the components stand out in it.
    let spikes = vector_spikes(&session.vector, &plateaus.spikes).map_err(spike_error)?;
    let correct = model.corrector();
    let modulus: Vec<f64> = probe.field_nt.iter().map(|bm| norm(&correct(bm))).collect();
    let modulus_spikes =
        series_spikes(&session.vector.time_s, &modulus, &plateaus.spikes).map_err(spike_error)?;
    let clean: Vec<usize> = (0..spikes.len())
        .filter(|&i| !spikes[i] && !modulus_spikes[i])
        .collect();
    let time_s: Vec<f64> = clean.iter().map(|&i| session.vector.time_s[i]).collect();
    let modulus: Vec<f64> = clean.iter().map(|&i| modulus[i]).collect();
    // Search `timing.clock_offset_search_s` (default ± 5 reference periods) around the declared offset.
    let period = median_step(&reference.time_s).max(1e-3);
    let half = timing.clock_offset_search_s.unwrap_or(5.0 * period);
    let search = (timing.clock_offset_s - half, timing.clock_offset_s + half);
    Ok(estimate_clock_offset(
        &time_s, &modulus, &reference, search,
    )?)
}

fn calibrated_plateau_means(samples: &FitSamples, fits: &[Fit]) -> Vec<Vec<[f64; 3]>> {
    fits.iter()
        .enumerate()
        .map(|(probe, f)| {
            samples
                .plateau_means
                .iter()
                .filter_map(|m| m.vector_nt.get(probe))
                .map(|bm| f.model.correct(bm))
                .collect()
        })
        .collect()
}

fn calibration_file(
    session: &Session,
    samples: &FitSamples,
    fits: &[Fit],
    alignment: Option<&Alignment>,
    reference_index: usize,
) -> CalibrationFile {
    let sensors = samples
        .probes
        .iter()
        .zip(fits)
        .enumerate()
        .map(|(i, (p, f))| {
            let mut entry = crate::calibration_entry(p.name.clone(), f);
            entry.position = Some(p.position_m);
            if let Some(a) = alignment {
                entry.alignment = a.rotations.get(i).copied();
                entry.alignment_sigma_rad = a.sigma_rad.get(i).copied();
            }
            entry
        })
        .collect();
    CalibrationFile {
        sensors,
        reference_sensor: (session.vector.probes.len() > 1)
            .then(|| session.vector.probes[reference_index].name.clone()),
        session_date: session.spec.date,
    }
}
