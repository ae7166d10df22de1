//! The temperature model in a session calibration (docs/thermal.md): which model each probe
//! gets, the thermal fits started from the nine-parameter ones, and the warning when a
//! nine-parameter fit's residual follows the temperature.
//!
//! With temperatures in the session the thermal model is the default: it is fitted when the
//! gate of [`fluxcal_solve::fit_thermal`] passes for every probe, and the nine-parameter fits
//! are kept (with the gate's reason as a warning) when it does not. `--model thermal` or
//! `thermal-full` asks for it and a refusal stops the calibration; `--model full` forces nine
//! parameters.

use fluxcal_model::{ModelKind, median};
use fluxcal_prep::FitSamples;
use fluxcal_solve::{
    Fit, FitOptions, Reference, Samples, SolveError, ThermalFit, ThermalOptions, fit_thermal,
};
use rayon::prelude::*;

use super::PipelineError;

/// A thermal fit is worth naming when it leaves less than this fraction of the nine-parameter
/// fit's residual RMS.
const FOLLOWS_TEMPERATURE_RATIO: f64 = 0.5;

/// What the session's temperatures gave.
pub(crate) struct ThermalOutcome {
    /// The thermal fits, one per probe in session order, when the thermal model was fitted.
    pub fits: Option<Vec<ThermalFit>>,
    /// Lines for the user (no `warning:` prefix).
    pub warnings: Vec<String>,
}

/// Every probe has a temperature for every row.
fn temperatures(samples: &FitSamples) -> Option<Vec<&[f64]>> {
    samples
        .probes
        .iter()
        .map(|p| p.temperature_c.as_deref())
        .collect()
}

/// The session's reference temperature: declared, else the median probe temperature of the
/// fitted rows (all probes together), °C.
fn session_t0_c(declared: Option<f64>, temperatures: &[&[f64]]) -> f64 {
    declared.unwrap_or_else(|| {
        let mut all: Vec<f64> = temperatures
            .iter()
            .flat_map(|t| t.iter().copied())
            .collect();
        median(&mut all)
    })
}

/// The thermal fits of every probe (in parallel), with `kind` and the reference temperature
/// `t0_c`.
fn fit_all_thermal(
    samples: &FitSamples,
    temperatures: &[&[f64]],
    kind: ModelKind,
    t0_c: f64,
    fit: &FitOptions,
) -> Vec<Result<ThermalFit, SolveError>> {
    let options = thermal_options(kind, t0_c, fit);
    samples
        .probes
        .par_iter()
        .zip(temperatures)
        .map(|(p, t)| {
            let s = Samples {
                vector_nt: &p.vector_nt,
                reference: Reference::PerSample(&p.reference_nt),
                // The thermal fit takes independent rows: every row its own cluster.
                cluster: None,
                temperature_c: Some(t),
            };
            fit_thermal(&s, &options)
        })
        .collect()
}

/// The options of every probe's thermal fit: `kind` at `t0_c`, started from a plain
/// nine-parameter fit with the session's solver options.
fn thermal_options(kind: ModelKind, t0_c: f64, fit: &FitOptions) -> ThermalOptions {
    ThermalOptions {
        kind,
        t0_c: Some(t0_c),
        fit: FitOptions {
            model: ModelKind::Full,
            robust: None,
            ..*fit
        },
    }
}

/// The options that refit the session's thermal model on other rows (the alignment bootstrap):
/// the kind and T0 of `fits`, the solver options of the session.
pub(crate) fn refit_options(fits: &[ThermalFit], fit: &FitOptions) -> Option<ThermalOptions> {
    let first = fits.first()?;
    Some(thermal_options(first.kind, first.model.t0_c, fit))
}

/// The thermal model for the session, as `fit.model` and `thermal_default` ask (module docs).
/// `nine` are the nine-parameter fits, for the warning when `--model full` is forced.
pub(crate) fn fit_session(
    samples: &FitSamples,
    nine: &[Fit],
    fit: &FitOptions,
    thermal_default: bool,
    declared_t0_c: Option<f64>,
) -> Result<ThermalOutcome, PipelineError> {
    let mut outcome = ThermalOutcome {
        fits: None,
        warnings: Vec::new(),
    };
    let asked = fit.model.is_thermal();
    let Some(temperatures) = temperatures(samples) else {
        if asked {
            return Err(PipelineError::NoTemperatures {
                model: fit.model.flag_name(),
            });
        }
        return Ok(outcome);
    };
    if !asked && fit.model != ModelKind::Full {
        return Ok(outcome);
    }
    let t0_c = session_t0_c(declared_t0_c, &temperatures);
    let kind = if asked { fit.model } else { ModelKind::Thermal };
    let results = fit_all_thermal(samples, &temperatures, kind, t0_c, fit);
    let names = samples.probes.iter().map(|p| p.name.clone());
    if asked {
        let fits = results
            .into_iter()
            .zip(names)
            .map(|(r, probe)| {
                r.map_err(|error| PipelineError::Fit {
                    probe,
                    error: Box::new(error),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        outcome.fits = Some(fits);
        return Ok(outcome);
    }
    if thermal_default {
        // The default: thermal when every probe passes the gate.
        let mut fits = Vec::with_capacity(results.len());
        for (r, probe) in results.iter().zip(names.clone()) {
            match r {
                Ok(f) => fits.push(f.clone()),
                Err(SolveError::ThermalUndetermined { reason }) => {
                    let why = reason
                        .split(": the temperature terms")
                        .next()
                        .unwrap_or(reason);
                    outcome.warnings.push(format!(
                        "sensor {probe:?}: nine parameters fitted, the temperatures do not determine the thermal model ({why})"
                    ));
                    return Ok(outcome);
                }
                Err(error) => {
                    return Err(PipelineError::Fit {
                        probe,
                        error: Box::new(error.clone()),
                    });
                }
            }
        }
        outcome.fits = Some(fits);
        return Ok(outcome);
    }
    // `--model full` forced: say where the thermal model would have done much better.
    for ((r, probe), nine) in results.iter().zip(names).zip(nine) {
        if let Ok(t) = r
            && t.after.rms_nt < FOLLOWS_TEMPERATURE_RATIO * nine.after.rms_nt
        {
            outcome.warnings.push(follows_temperature(&probe, nine, t));
        }
    }
    Ok(outcome)
}

/// The warning of a nine-parameter fit whose residual the temperature terms explain.
fn follows_temperature(probe: &str, nine: &Fit, thermal: &ThermalFit) -> String {
    let [lo, hi] = thermal.gate.span_c;
    format!(
        "sensor {probe:?}: the residual follows the probe temperature ({lo:.1}–{hi:.1} °C): the \
         nine-parameter fit leaves {:.3} nT RMS, temperature terms would leave {:.3} nT; fit \
         with --model thermal",
        nine.after.rms_nt, thermal.after.rms_nt
    )
}

/// Each probe's rows corrected by its thermal model at the row's temperature (`All` mode: what
/// the aligner compares sample by sample).
pub(crate) fn calibrated_samples(samples: &FitSamples, fits: &[ThermalFit]) -> Vec<Vec<[f64; 3]>> {
    samples
        .probes
        .iter()
        .zip(fits)
        .map(|(p, f)| {
            let t = p.temperature_c.as_deref().unwrap_or_default();
            p.vector_nt
                .iter()
                .zip(t)
                .map(|(bm, &t_c)| f.model.correct(bm, t_c))
                .collect()
        })
        .collect()
}

/// Each plateau's mean vector corrected by the probe's thermal model at the plateau's mean
/// temperature (what the aligner compares).
pub(crate) fn calibrated_plateau_means(
    samples: &FitSamples,
    fits: &[ThermalFit],
) -> Vec<Vec<[f64; 3]>> {
    fits.iter()
        .enumerate()
        .map(|(probe, f)| {
            samples
                .plateau_means
                .iter()
                .filter_map(|m| {
                    let t_c = m.temperature_c.as_ref()?.get(probe).copied()?;
                    Some(f.model.correct(m.vector_nt.get(probe)?, t_c))
                })
                .collect()
        })
        .collect()
}

/// The calibration file's entries of a thermal session: each probe's thermal fit in place of
/// its nine-parameter one (position, alignment and profile kept).
pub(crate) fn thermal_entries(file: &mut fluxcal_calfile::CalibrationFile, fits: &[ThermalFit]) {
    for (entry, fit) in file.sensors.iter_mut().zip(fits) {
        crate::calibration::thermal_entry(entry, fit);
    }
}
