//! The residual consistency test of a session without plateaus (`All` mode): there is no noise
//! measured inside plateaus to test the residuals against, but every probe sees the same reference
//! and has the same kind of noise, so the probe with the smallest residual σ̂ bounds what the
//! reference and the noise explain. A probe whose σ̂ is several times that (a field gradient
//! across the bar while it turns, temperature drift, a loose probe) is named, as the plateau test
//! names it in `Plateaus` mode: its σ is its own scatter's and misses what the rows share.

use fluxcal_prep::significant;
use fluxcal_solve::Fit;

/// A probe's σ̂ above this multiple of the session's smallest is named: probes of one kind
/// against one reference scatter alike.
pub const MAX_SIGMA_RATIO: f64 = 3.0;

/// One warning per probe whose residual σ̂ exceeds [`MAX_SIGMA_RATIO`] × the smallest of the
/// session (two probes or more).
pub(crate) fn all_mode_warnings(fits: &[Fit], names: &[&str]) -> Vec<String> {
    let Some((best, best_fit)) = fits
        .iter()
        .enumerate()
        .filter(|(_, f)| f.sigma_nt.is_finite() && f.sigma_nt > 0.0)
        .min_by(|a, b| a.1.sigma_nt.total_cmp(&b.1.sigma_nt))
    else {
        return Vec::new();
    };
    if fits.len() < 2 {
        return Vec::new();
    }
    fits.iter()
        .zip(names)
        .filter(|(f, _)| f.sigma_nt > MAX_SIGMA_RATIO * best_fit.sigma_nt)
        .map(|(f, name)| {
            format!(
                "{name}'s residuals scatter {}× more than {}'s (σ̂ {} against {} nT), which the \
                 common reference and the noise do not explain: look for a field gradient across \
                 the bar, temperature drift, or a probe loose in its mount; its σ does not cover it",
                significant(f.sigma_nt / best_fit.sigma_nt, 2),
                names.get(best).copied().unwrap_or_default(),
                significant(f.sigma_nt, 3),
                significant(best_fit.sigma_nt, 3)
            )
        })
        .collect()
}
