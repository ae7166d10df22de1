//! From a solver result to a calibration file entry: the one place that knows both shapes.

use fluxcal_calfile::{
    ConvergenceEntry, ErrorStats, ModelName, SensorCalibration, SigmaFrom, SigmaSourceEntry,
    ThermalEntry, ThermalSigma,
};
use fluxcal_model::ParameterSigma;
use fluxcal_solve::{Fit, ResidualStats, ThermalFit};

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

/// Turns `entry` (a probe's nine-parameter entry) into the entry of its thermal fit: the static
/// values at `t0_c`, the temperature terms, σ and the correlation of all the kind's parameters,
/// the residual after the thermal correction. Position, alignment, profile and units are kept.
pub fn thermal_entry(entry: &mut SensorCalibration, fit: &ThermalFit) {
    let m = &fit.model;
    entry.scale = m.at_t0.scale;
    entry.theta = m.at_t0.theta;
    entry.offset = m.at_t0.offset;
    entry.std_error = ParameterSigma::from_slice(&fit.std_error).unwrap_or_default();
    entry.correlation = fit.correlation.clone();
    entry.model = ModelName::of(fit.kind);
    entry.residual = ErrorStats {
        rms_nt: fit.after.rms_nt,
        max_nt: fit.after.max_nt,
    };
    entry.sigma_nt = Some(fit.sigma_nt);
    // The thermal iteration does not record why it stopped.
    entry.convergence = None;
    entry.sigma_source = Some(SigmaSourceEntry {
        from: SigmaFrom::RowScatter,
        within_plateau_sigma_nt: None,
        chi2_per_dof: None,
        chi2_p_value: None,
        sigma_scaling: None,
        birge_factor: None,
        reason: Some("the thermal fit's σ is its residual scatter's".into()),
    });
    let three = |at: usize| -> [f64; 3] {
        std::array::from_fn(|i| fit.std_error.get(at + i).copied().unwrap_or(f64::NAN))
    };
    let angles = fit.kind.has_angle_terms();
    entry.thermal = Some(ThermalEntry {
        t0_c: m.t0_c,
        span_c: fit.gate.span_c,
        scale_per_c: m.scale_per_c,
        offset_nt_per_c: m.offset_nt_per_c,
        theta_rad_per_c: angles.then_some(m.theta_rad_per_c),
        std_error: ThermalSigma {
            scale_per_c: three(9),
            offset_nt_per_c: three(12),
            theta_rad_per_c: angles.then(|| three(15)),
        },
    });
}
