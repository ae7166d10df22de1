//! The σ of a `Plateaus`-mode fit from the noise measured inside the plateaus (docs/plateaus.md,
//! "The σ of a plateau fit"): `fluxcal-prep` measures each row's noise, the solver turns it into
//! the covariance, scaled up by the Birge factor when the residuals scatter more. Without a
//! measurement (other modes, too few raw reference values in the plateaus) or for a robust fit,
//! the fit keeps its residual σ̂.

use fluxcal_calfile::{SigmaFrom, SigmaSourceEntry};
use fluxcal_prep::{FitSamples, NoNoiseEstimate, WithinPlateauNoise, within_plateau_noise};
use fluxcal_solve::{Fit, Reference, RowNoise, Samples, SigmaSource, with_row_noise};

/// Replaces each fit's covariance by the one from the within-plateau noise where it can be
/// measured; returns the measurement, or why there is none.
pub(crate) fn apply(
    samples: &FitSamples,
    fits: &mut [Fit],
) -> Result<WithinPlateauNoise, NoNoiseEstimate> {
    let noise = within_plateau_noise(samples)?;
    for (i, (fit, probe)) in fits.iter_mut().zip(&samples.probes).enumerate() {
        let rows = Samples {
            vector_nt: &probe.vector_nt,
            reference: Reference::PerSample(&probe.reference_nt),
            cluster: probe.cluster.as_deref(),
        };
        let row_noise = RowNoise {
            reference_variance_nt2: &noise.row_reference_variance_nt2,
            vector_variance_nt2: &noise.row_vector_variance_nt2[i],
        };
        // A robust fit (or a design singular at the solution) keeps its own covariance.
        if let Ok(with_noise) = with_row_noise(fit, &rows, &row_noise) {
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
                birge_factor,
            },
            _,
        ) => SigmaSourceEntry {
            from: SigmaFrom::WithinPlateauNoise,
            within_plateau_sigma_nt: Some(noise_sigma_nt),
            chi2_per_dof: Some(chi2_per_dof),
            birge_factor: Some(birge_factor),
            reason: None,
        },
        (SigmaSource::RowScatter, Err(why)) => row_scatter(why.to_string()),
        (SigmaSource::RowScatter, Ok(_)) if fit.robust.is_some() => {
            row_scatter("a robust fit (--robust) keeps its own σ".into())
        }
        (SigmaSource::RowScatter, Ok(_)) => {
            row_scatter("the design was singular at the solution".into())
        }
    }
}

fn row_scatter(reason: String) -> SigmaSourceEntry {
    SigmaSourceEntry {
        from: SigmaFrom::RowScatter,
        within_plateau_sigma_nt: None,
        chi2_per_dof: None,
        birge_factor: None,
        reason: Some(reason),
    }
}

/// One line for a summary: where the `Plateaus`-mode σ came from (`None` in the other modes, whose
/// σ is the residual scatter as always).
pub fn sigma_source_line(cal: &super::SessionCalibration) -> Option<String> {
    if cal.samples.report.mode != fluxcal_prep::SampleMode::Plateaus {
        return None;
    }
    let noise = match &cal.within_plateau_noise {
        Ok(noise) => noise,
        Err(why) => {
            return Some(format!(
                "σ from the residuals' scatter (σ̂, {} degrees of freedom): {why}",
                cal.prepare.samples_fitted.saturating_sub(9)
            ));
        }
    };
    let factors: Vec<f64> = cal
        .fits
        .iter()
        .filter_map(|f| match f.sigma_source {
            SigmaSource::RowNoise { birge_factor, .. } => Some(birge_factor),
            SigmaSource::RowScatter => None,
        })
        .collect();
    if factors.is_empty() {
        return Some("σ from the residuals' scatter (σ̂): a robust fit keeps its own".into());
    }
    let (lo, hi) = factors
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    // Below 1.005 the factor only evens out unequal row weights (module docs of the solver's
    // `with_row_noise`): not worth a clause.
    let raised = if hi >= 1.005 {
        format!(
            "; the plateau residuals' χ²/ν (Birge factor) {lo:.2}–{hi:.2}: where above 1, they \
             scatter more than that noise explains and the σ grew by √(χ²/ν), up to {:.2}×",
            hi.sqrt()
        )
    } else {
        "; the plateau residuals' χ²/ν (Birge factor) at most 1: they scatter no more than \
         that noise explains"
            .into()
    };
    Some(format!(
        "σ from the noise inside the plateaus (reference {:.3} nT per value, {} degrees of \
         freedom; probes' vector noise pooled over {} per axis){raised}",
        noise.reference_variance_nt2.sqrt(),
        noise.reference_dof,
        noise.vector_dof
    ))
}
