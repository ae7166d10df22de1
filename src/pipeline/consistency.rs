//! The residual consistency test of a session without plateaus (`All` mode): there is no noise
//! measured inside plateaus to test the residuals against, but every probe sees the same reference
//! and has the same kind of noise, so the probe with the smallest residual σ̂ bounds what the
//! reference and the noise explain. A probe whose σ̂ is several times that (a field gradient
//! across the bar while it turns, temperature drift, a loose probe) is named, as the plateau test
//! names it in `Plateaus` mode: its σ is its own scatter's and misses what the rows share.

use fluxcal_prep::significant;

/// A probe's σ̂ above this multiple of the session's smallest is named: probes of one kind
/// against one reference scatter alike.
pub const MAX_SIGMA_RATIO: f64 = 3.0;

/// One warning per probe whose residual σ̂ (`sigma_nt`, nT, one per probe of the model that was
/// calibrated) exceeds [`MAX_SIGMA_RATIO`] × the smallest of the session (two probes or more).
pub(crate) fn all_mode_warnings(sigma_nt: &[f64], names: &[&str]) -> Vec<String> {
    let Some((best, &best_sigma)) = sigma_nt
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_finite() && **s > 0.0)
        .min_by(|a, b| a.1.total_cmp(b.1))
    else {
        return Vec::new();
    };
    if sigma_nt.len() < 2 {
        return Vec::new();
    }
    sigma_nt
        .iter()
        .zip(names)
        .filter(|(s, _)| **s > MAX_SIGMA_RATIO * best_sigma)
        .map(|(&s, name)| {
            format!(
                "{name}'s residuals scatter {}× more than {}'s (σ̂ {} against {} nT), which the \
                 common reference and the noise do not explain: look for a field gradient across \
                 the bar, temperature drift, or a probe loose in its mount; its σ does not cover it",
                significant(s / best_sigma, 2),
                names.get(best).copied().unwrap_or_default(),
                significant(s, 3),
                significant(best_sigma, 3)
            )
        })
        .collect()
}
