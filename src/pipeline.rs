//! Calibrating a whole session: every probe in parallel against the common reference, the clock
//! offset on request, then the aligner. This is what `fluxcal calibrate` runs; library users call
//! [`calibrate_session`] directly.

use fluxcal_align::{AlignOptions, Alignment, align};
use fluxcal_calfile::{CalibrationFile, SensorCalibration};
use fluxcal_model::ErrorModel;
use fluxcal_model::linalg::norm;
use fluxcal_session::{
    ClockOffsetEstimate, FitSamples, PlateauSpec, PrepareReport, Session, TimingSpec,
    estimate_clock_offset, prepare_fit_samples,
};
use fluxcal_solve::{Fit, FitOptions, Reference, Samples, fit};
use rayon::prelude::*;

/// What can stop a session calibration.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The samples could not be prepared (no reference, no plateaus, alignment of the streams).
    #[error(transparent)]
    Prepare(#[from] fluxcal_session::PrepareError),
    /// One probe could not be calibrated.
    #[error("sensor {probe:?}: {source}")]
    Fit {
        /// The probe's name.
        probe: String,
        /// Why.
        source: fluxcal_solve::SolveError,
    },
    /// The clock offset was asked to be estimated but the data do not determine it.
    #[error("clock offset: {0}")]
    ClockOffset(#[from] fluxcal_session::ClockOffsetError),
    /// The probes could not be aligned.
    #[error("alignment: {0}")]
    Align(#[from] fluxcal_align::AlignError),
    /// The reference sensor named in the session is not one of its probes.
    #[error("reference_sensor {0:?} is not one of the session's sensors")]
    UnknownReference(String),
}

/// Options of [`calibrate_session`]; the session's own `timing` and `plateaus` are used unless
/// overridden here.
#[derive(Clone, Debug, Default)]
pub struct CalibrateOptions {
    /// Solver options, the same for every probe.
    pub fit: FitOptions,
    /// Skip the aligner even when the session has several probes.
    pub no_align: bool,
    /// Replaces the session's `timing`.
    pub timing: Option<TimingSpec>,
    /// Replaces the session's `plateaus`.
    pub plateaus: Option<PlateauSpec>,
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
    /// Calibrated (not yet aligned) plateau-mean vectors per probe, nT: what the aligner saw.
    pub calibrated_plateau_means: Vec<Vec<[f64; 3]>>,
}

/// Calibrates every probe of `session` in parallel, estimates the clock offset if the session
/// asks for it, and aligns the probes into the reference probe's frame.
pub fn calibrate_session(
    session: &Session,
    options: &CalibrateOptions,
) -> Result<SessionCalibration, PipelineError> {
    let mut timing = options
        .timing
        .clone()
        .unwrap_or_else(|| session.spec.timing.clone());
    let plateaus = options
        .plateaus
        .clone()
        .unwrap_or_else(|| session.spec.plateaus.clone());
    let reference_index = reference_index(session)?;

    let mut samples = prepare_fit_samples(session, &timing, &plateaus)?;
    let mut fits = fit_all(&samples, &options.fit)?;
    let mut clock_offset = None;
    if timing.estimate_clock_offset {
        let estimate = estimate_offset(
            session,
            reference_index,
            &fits[reference_index].model,
            &timing,
        )?;
        timing.clock_offset_s = estimate.offset_s;
        samples = prepare_fit_samples(session, &timing, &plateaus)?;
        fits = fit_all(&samples, &options.fit)?;
        clock_offset = Some(estimate);
    }

    let calibrated_plateau_means = calibrated_plateau_means(&samples, &fits);
    let alignment = if session.vector.probes.len() > 1 && !options.no_align {
        let slices: Vec<&[[f64; 3]]> = calibrated_plateau_means.iter().map(Vec::as_slice).collect();
        Some(align(&slices, reference_index, &AlignOptions::default())?)
    } else {
        None
    };

    let file = calibration_file(
        session,
        &samples,
        &fits,
        alignment.as_ref(),
        reference_index,
    );
    Ok(SessionCalibration {
        file,
        fits,
        prepare: samples.report,
        samples,
        clock_offset,
        alignment,
        calibrated_plateau_means,
    })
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

/// Fits every probe in parallel. Each fit is single-threaded and independent, so the results do
/// not depend on the number of threads.
fn fit_all(samples: &FitSamples, options: &FitOptions) -> Result<Vec<Fit>, PipelineError> {
    samples
        .probes
        .par_iter()
        .map(|p| {
            let s = Samples {
                vector_nt: &p.vector_nt,
                reference: Reference::PerSample(&p.reference_nt),
                cluster: p.cluster.as_deref(),
            };
            fit(&s, options).map_err(|source| PipelineError::Fit {
                probe: p.name.clone(),
                source,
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
) -> Result<ClockOffsetEstimate, PipelineError> {
    let reference = session
        .reference
        .as_ref()
        .ok_or(fluxcal_session::PrepareError::NoReference)?;
    let Some(probe) = session.vector.probes.get(probe_index) else {
        return Err(PipelineError::UnknownReference(format!("#{probe_index}")));
    };
    let modulus: Vec<f64> = probe
        .field_nt
        .iter()
        .map(|bm| norm(&model.correct(bm)))
        .collect();
    // Search a window of ± 5 reference periods around the declared offset.
    let period = median_step(&reference.time_s).max(1e-3);
    let search = (
        timing.clock_offset_s - 5.0 * period,
        timing.clock_offset_s + 5.0 * period,
    );
    Ok(estimate_clock_offset(
        &session.vector.time_s,
        &modulus,
        reference,
        search,
    )?)
}

fn median_step(t: &[f64]) -> f64 {
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return 0.0;
    }
    steps.sort_by(f64::total_cmp);
    steps[steps.len() / 2]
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
            let mut entry = SensorCalibration::from_fit(p.name.clone(), f);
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
    }
}
