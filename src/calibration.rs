//! From a solver result to a calibration file entry: the one place that knows both shapes.

use fluxcal_calfile::{ConvergenceEntry, ErrorStats, ModelName, SensorCalibration};
use fluxcal_solve::{Fit, ResidualStats};

/// The calibration file entry of probe `name` for the solver result `fit`: the estimate, its
/// standard errors and correlation, the total-field error before and after, σ̂, how the
/// iteration stopped and (robust fits) the down-weighted fraction. Position and alignment are
/// left for the caller (sessions only).
pub fn calibration_entry(name: impl Into<String>, fit: &Fit) -> SensorCalibration {
    let kind = ModelName::of(fit.model_kind);
    let stats = |r: ResidualStats| ErrorStats {
        rms_nt: r.rms_nt,
        max_nt: r.max_nt,
    };
    let mut entry = SensorCalibration::new(
        name,
        &fit.model,
        kind,
        fit.std_error,
        fit.correlation.clone(),
        fit.n_samples,
        stats(fit.before),
        stats(fit.after),
    );
    entry.sigma_nt = Some(fit.sigma_nt);
    entry.convergence = Some(ConvergenceEntry {
        iterations: fit.convergence.iterations,
        stop: format!("{:?}", fit.convergence.stop),
    });
    entry.downweighted_fraction = fit.robust.as_ref().map(|r| r.downweighted_fraction);
    entry
}
