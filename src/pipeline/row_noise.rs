//! The σ of a `Plateaus`-mode fit from the noise measured inside the plateaus (docs/plateaus.md,
//! "The σ of a plateau fit"): `fluxcal-prep` measures each row's noise, the solver turns it into
//! the covariance, scaled up by the Birge factor when the residuals scatter more. Without a
//! measurement (other modes, too few raw reference values in the plateaus) or for a robust fit,
//! the fit keeps its residual σ̂.

use fluxcal_calfile::{SigmaFrom, SigmaScaling, SigmaSourceEntry};
use fluxcal_prep::{FitSamples, NoNoiseEstimate, WithinPlateauNoise, within_plateau_noise};
use fluxcal_solve::{
    BirgeRule, CONSISTENCY_LEVEL, Fit, Reference, RowNoise, Samples, SigmaSource, with_row_noise,
};

/// Replaces each fit's covariance by the one from the within-plateau noise where it can be
/// measured; returns the measurement, or why there is none.
pub(crate) fn apply(
    samples: &FitSamples,
    fits: &mut [Fit],
    rule: BirgeRule,
) -> Result<WithinPlateauNoise, NoNoiseEstimate> {
    let noise = within_plateau_noise(samples)?;
    for (i, (fit, probe)) in fits.iter_mut().zip(&samples.probes).enumerate() {
        let rows = Samples {
            vector_nt: &probe.vector_nt,
            reference: Reference::PerSample(&probe.reference_nt),
            cluster: probe.cluster.as_deref(),
            temperature_c: None,
        };
        let row_noise = RowNoise {
            reference_variance_nt2: &noise.row_reference_variance_nt2,
            vector_variance_nt2: &noise.row_vector_variance_nt2[i],
            reference_dof: noise.reference_dof as f64,
            vector_dof: noise.vector_dof as f64,
        };
        // A robust fit (or a design singular at the solution) keeps its own covariance.
        if let Ok(with_noise) = with_row_noise(fit, &rows, &row_noise, rule) {
            *fit = with_noise;
        }
    }
    Ok(noise)
}

/// The calibration file's record of where `fit`'s σ came from, in a session whose within-plateau
/// noise is `noise`.
pub(crate) fn sigma_source_entry(
    fit: &Fit,
    noise: &Result<WithinPlateauNoise, NoNoiseEstimate>,
) -> SigmaSourceEntry {
    match (fit.sigma_source, noise) {
        (
            SigmaSource::RowNoise {
                noise_sigma_nt,
                chi2_per_dof,
                p_value,
                rule,
                birge_factor,
            },
            _,
        ) => SigmaSourceEntry {
            from: SigmaFrom::WithinPlateauNoise,
            within_plateau_sigma_nt: Some(noise_sigma_nt),
            chi2_per_dof: Some(chi2_per_dof),
            chi2_p_value: Some(p_value),
            sigma_scaling: Some(match rule {
                BirgeRule::WhenInconsistent => SigmaScaling::WhenInconsistent,
                BirgeRule::Always => SigmaScaling::Always,
            }),
            birge_factor: Some(birge_factor),
            reason: None,
        },
        (SigmaSource::RowScatter, Err(why)) => row_scatter(why.to_string()),
        (SigmaSource::RowScatter, Ok(_)) if fit.robust.is_some() => {
            row_scatter("a robust (Huber) fit keeps its own σ".into())
        }
        (SigmaSource::RowScatter, Ok(_)) => {
            row_scatter("the design was singular at the solution".into())
        }
    }
}

/// One warning per fit whose plateau residuals scatter significantly more than the noise
/// measured inside the plateaus: something the noise does not see is in the rows.
pub(crate) fn model_error_warnings(fits: &[Fit], names: &[&str]) -> Vec<String> {
    fits.iter()
        .zip(names)
        .filter_map(|(f, name)| match f.sigma_source {
            SigmaSource::RowNoise {
                chi2_per_dof,
                p_value,
                ..
            } if p_value < CONSISTENCY_LEVEL => Some(format!(
                "{name}'s plateau means scatter {:.2}× more than the noise inside the plateaus \
                 explains (χ²/ν {chi2_per_dof:.2}, p = {p_value:.1e}): its σ is scaled up by \
                 that; look for a field gradient across the turntable, temperature drift, or a \
                 probe loose in its mount",
                chi2_per_dof.sqrt()
            )),
            _ => None,
        })
        .collect()
}

/// One fit's χ² test, for the summary line.
struct ChiSquareTest<'a> {
    probe: &'a str,
    chi2_per_dof: f64,
    /// Below [`CONSISTENCY_LEVEL`]: the residuals show more than the measured noise.
    failed: bool,
    /// Scaled whatever the test says (`--sigma-scaling always`).
    always: bool,
    birge_factor: f64,
}

fn row_scatter(reason: String) -> SigmaSourceEntry {
    SigmaSourceEntry {
        from: SigmaFrom::RowScatter,
        within_plateau_sigma_nt: None,
        chi2_per_dof: None,
        chi2_p_value: None,
        sigma_scaling: None,
        birge_factor: None,
        reason: Some(reason),
    }
}

/// One line for a summary: where the `Plateaus`-mode σ came from (`None` in the other modes, whose
/// σ is the residual scatter as always).
pub fn sigma_source_line(cal: &super::SessionCalibration) -> Option<String> {
    if let Some(Some(first)) = cal.thermal.as_ref().map(|t| t.first()) {
        return Some(format!(
            "σ of the thermal fits from their residuals' scatter (σ̂, {} degrees of freedom)",
            cal.prepare
                .samples_fitted
                .saturating_sub(first.kind.count())
        ));
    }
    if cal.samples.report.mode != fluxcal_prep::SampleMode::Plateaus {
        return None;
    }
    let noise = match &cal.within_plateau_noise {
        Ok(noise) => noise,
        Err(why) => {
            return Some(format!(
                "σ from the residuals' scatter (σ̂, {} degrees of freedom): {why}",
                cal.prepare
                    .samples_fitted
                    .saturating_sub(estimated_count(&cal.fits))
            ));
        }
    };
    let tests: Vec<ChiSquareTest> = cal
        .fits
        .iter()
        .zip(&cal.file.sensors)
        .filter_map(|(f, entry)| match f.sigma_source {
            SigmaSource::RowNoise {
                chi2_per_dof,
                p_value,
                rule,
                birge_factor,
                ..
            } => Some(ChiSquareTest {
                probe: entry.name.as_str(),
                chi2_per_dof,
                failed: p_value < CONSISTENCY_LEVEL,
                always: rule == BirgeRule::Always,
                birge_factor,
            }),
            SigmaSource::RowScatter => None,
        })
        .collect();
    if tests.is_empty() {
        return Some("σ from the residuals' scatter (σ̂): a robust fit keeps its own".into());
    }
    let (failed, agree): (Vec<&ChiSquareTest>, Vec<_>) = tests.iter().partition(|t| t.failed);
    let range = |set: &[&ChiSquareTest]| {
        let (lo, hi) = set.iter().fold((f64::INFINITY, 0.0f64), |(a, b), t| {
            (a.min(t.chi2_per_dof), b.max(t.chi2_per_dof))
        });
        if set.len() == 1 {
            format!("χ²/ν {lo:.2}")
        } else {
            format!("χ²/ν {lo:.2}–{hi:.2}")
        }
    };
    let largest_growth =
        |set: &[&ChiSquareTest]| set.iter().fold(1.0f64, |a, t| a.max(t.birge_factor)).sqrt();
    let mut verdict = String::new();
    if !failed.is_empty() {
        let names: Vec<&str> = failed.iter().map(|t| t.probe).collect();
        verdict += &format!(
            "; the plateau residuals of {} scatter more than that noise explains ({}, p < {}): \
             their σ grew by √(χ²/ν), up to {:.2}×",
            names.join(", "),
            range(&failed),
            CONSISTENCY_LEVEL,
            largest_growth(&failed)
        );
    }
    if !agree.is_empty() {
        verdict += &format!(
            "; {} agree with that noise ({}, p ≥ {})",
            if failed.is_empty() {
                "the plateau residuals"
            } else {
                "the others'"
            },
            range(&agree),
            CONSISTENCY_LEVEL
        );
        if agree.iter().any(|t| t.always) {
            verdict += &format!(
                ", and are scaled by max(1, χ²/ν) all the same (sigma_scaling: always), up to \
                 {:.2}×",
                largest_growth(&agree)
            );
        }
    }
    Some(format!(
        "σ from the noise inside the plateaus (reference {:.3} nT per value, {} degrees of \
         freedom; probes' vector noise pooled over {} per axis){verdict}",
        noise.reference_variance_nt2.sqrt(),
        noise.reference_dof,
        noise.vector_dof
    ))
}

/// The most parameters any of the fits estimated (the residuals' degrees of freedom lose them).
fn estimated_count(fits: &[fluxcal_solve::Fit]) -> usize {
    fits.iter()
        .map(|f| f.model_kind.estimated_count())
        .max()
        .unwrap_or(fluxcal_solve::ModelKind::Full.estimated_count())
}
