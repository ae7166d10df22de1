//! The σ of a `Plateaus`-mode fit from the noise measured inside the plateaus (docs/plateaus.md,
//! "The σ of a plateau fit"): `fluxcal-prep` measures each row's noise, the solver turns it into
//! the covariance, scaled up by the Birge factor when the residuals scatter more. Without a
//! measurement (other modes, too few raw reference values in the plateaus) or for a robust fit,
//! the fit keeps its residual σ̂.

use fluxcal_prep::{FitSamples, NoNoiseEstimate, WithinPlateauNoise, within_plateau_noise};
use fluxcal_solve::{Fit, Reference, RowNoise, Samples, with_row_noise};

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
