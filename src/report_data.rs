//! The report's input from a session calibration (feature `report`): per fitted sample the
//! total-field error before and after calibration and the direction of the corrected field, per
//! probe pair the differences before and after alignment, the gradients along the bar, the
//! parameter table and a summary row per probe; for a thermal calibration also the temperature
//! terms and each probe's residual against temperature after the nine-parameter and the thermal
//! fit. The residuals, directions and summary are those of the calibration written (the thermal
//! fit's when it was fitted). The report crate only draws and writes them
//! ([`crate::report::write_report`]).

use std::path::Path;

use fluxcal_calfile::SensorCalibration;
use fluxcal_model::linalg::{mat_vec, norm};
use fluxcal_prep::Session;
use fluxcal_report::{
    GradientSeries, PairSeries, ParameterRow, ProbeSeries, ReferenceNoiseLimit, ReportInput,
    SummaryRow, TemperatureResiduals, ThermalRow,
};

use crate::pipeline::SessionCalibration;
use crate::report_input::{
    after_residuals_nt, bar_gradients, corrected_rows_nt, nine_parameter_residuals_nt,
    plateau_times_s, reference_noise_check, row_times_s, session_start_s,
};

/// The report of `result`, the calibration of `session` read from `session_file`: what
/// `fluxcal calibrate --report DIR` draws.
pub fn report_input(
    session_file: &Path,
    session: &Session,
    result: &SessionCalibration,
) -> ReportInput {
    let origin_s = session_start_s(session);
    let row_times = row_times_s(result, origin_s);
    let plateau_times = plateau_times_s(result, origin_s);
    let after = after_residuals_nt(result);
    let corrected = corrected_rows_nt(result);
    let mut probes = Vec::new();
    let mut summary = Vec::new();
    for (i, (p, fit)) in result.samples.probes.iter().zip(&result.fits).enumerate() {
        let mut series = ProbeSeries {
            name: p.name.clone(),
            time_s: row_times.clone(),
            after_error_nt: after[i].clone(),
            ..Default::default()
        };
        for ((bm, b0), bt) in p.vector_nt.iter().zip(&p.reference_nt).zip(&corrected[i]) {
            let f = norm(bt);
            series.before_error_nt.push(norm(bm) - b0);
            series
                .direction_azimuth_deg
                .push(bt[1].atan2(bt[0]).to_degrees());
            series
                .direction_elevation_deg
                .push((bt[2] / f).clamp(-1.0, 1.0).asin().to_degrees());
        }
        probes.push(series);
        let thermal = result.thermal.as_ref().and_then(|t| t.get(i));
        // The calibration written: the thermal fit's numbers when it was fitted.
        let (after_stats, sigma_nt, iterations, from) = match thermal {
            Some(t) => (
                t.after,
                t.sigma_nt,
                t.iterations,
                "residual scatter σ̂".into(),
            ),
            None => (
                fit.after,
                fit.sigma_nt,
                fit.convergence.iterations,
                sigma_from(fit),
            ),
        };
        summary.push(SummaryRow {
            name: p.name.clone(),
            n_samples: fit.n_samples,
            before_rms_nt: fit.before.rms_nt,
            before_max_nt: fit.before.max_nt,
            after_rms_nt: after_stats.rms_nt,
            after_max_nt: after_stats.max_nt,
            sigma_nt,
            // The reference probe defines the common frame: no angle of its own ("—").
            alignment_angle_rad: result
                .alignment
                .as_ref()
                .filter(|a| a.reference != i)
                .map(|a| fluxcal_align::rotation_angle(&a.rotations[i])),
            alignment_sigma_rad: result
                .alignment
                .as_ref()
                .filter(|a| a.reference != i)
                .map(|a| a.sigma_rad[i]),
            extra: vec![
                ("iterations".into(), iterations.to_string()),
                ("σ from".into(), from),
            ],
        });
    }
    let mut inter_probe = Vec::new();
    if let Some(a) = &result.alignment {
        let means = &result.aligner_input_nt;
        let reference = &means[a.reference];
        for (i, probe) in means.iter().enumerate().filter(|(i, _)| *i != a.reference) {
            let name = format!(
                "{} − {}",
                result.samples.probes[i].name, result.samples.probes[a.reference].name
            );
            let mut pair = PairSeries {
                name,
                time_s: plateau_times.clone(),
                ..Default::default()
            };
            for (b, r) in probe.iter().zip(reference) {
                let aligned = mat_vec(&a.rotations[i], b);
                pair.before_nt
                    .push(norm(&[b[0] - r[0], b[1] - r[1], b[2] - r[2]]));
                pair.after_nt.push(norm(&[
                    aligned[0] - r[0],
                    aligned[1] - r[1],
                    aligned[2] - r[2],
                ]));
            }
            inter_probe.push(pair);
        }
    }
    let mut notes = vec![format!("session: {}", session_file.display())];
    let names = |pair: [usize; 2]| {
        let name = |i: usize| result.samples.probes[i].name.as_str();
        format!("{} − {}", name(pair[1]), name(pair[0]))
    };
    let gradients = match bar_gradients(result) {
        Ok(gradients) => gradients
            .into_iter()
            .map(|g| GradientSeries {
                name: names(g.pair),
                baseline_m: g.baseline_m,
                time_s: plateau_times.clone(),
                before_nt_per_m: g.before_nt_per_m,
                after_nt_per_m: g.after_nt_per_m,
                aligned: result.alignment.is_some(),
            })
            .collect(),
        Err(e) => {
            notes.push(format!(
                "no gradient figure: the sensors' positions in {} give no baselines ({e})",
                session_file.display()
            ));
            Vec::new()
        }
    };
    let check = reference_noise_check(session, result);
    if let Some(c) = &check {
        notes.push(format!(
            "reference noise at the fitted rows {:.4} nT; probes' residuals after calibration: \
             smallest correlation {:.2}, RMS {:.2}–{:.2} times the reference noise",
            c.reference_noise_nt, c.smallest_correlation, c.ratio_range.0, c.ratio_range.1
        ));
    }
    let reference_noise = check
        .filter(|c| c.sets_residual())
        .map(|c| ReferenceNoiseLimit {
            reference_noise_nt: c.reference_noise_nt,
            smallest_correlation: c.smallest_correlation,
            smallest_ratio: c.ratio_range.0,
            largest_ratio: c.ratio_range.1,
        });
    let r = &result.prepare;
    notes.extend([
        format!(
            "samples read {}; dropped {} outside the reference span, {} in reference gaps, {} while moving, {} as spikes; {} reference spikes removed",
            r.samples_read,
            r.dropped_outside_reference,
            r.dropped_reference_gap,
            r.dropped_moving,
            r.dropped_spikes,
            r.reference_spikes
        ),
        format!(
            "{} static plateaus found; {} samples fitted per probe (mode {}); clock offset {:.3} s",
            r.plateaus_found,
            r.samples_fitted,
            r.mode.name(),
            r.clock_offset_s
        ),
    ]);
    notes.extend(r.mode_choice.map(|c| c.reason()));
    notes.extend(crate::pipeline::sigma_source_line(result));
    ReportInput {
        title: "fluxcal calibration report".into(),
        summary,
        probes,
        inter_probe,
        notes,
        parameters: result.file.sensors.iter().map(parameter_row).collect(),
        gradients,
        reference_noise,
        thermal: thermal_rows(result),
        temperature_residuals: temperature_residuals(result, &after),
    }
}

/// The temperature table of a thermal calibration, from the calibration file's numbers; empty
/// for a nine-parameter one.
fn thermal_rows(result: &SessionCalibration) -> Vec<ThermalRow> {
    let Some(fits) = &result.thermal else {
        return Vec::new();
    };
    result
        .file
        .sensors
        .iter()
        .zip(fits)
        .filter_map(|(entry, fit)| {
            let t = entry.thermal.as_ref()?;
            Some(ThermalRow {
                name: entry.name.clone(),
                t0_c: t.t0_c,
                span_c: t.span_c,
                scale_per_c: t.scale_per_c,
                scale_per_c_sigma: t.std_error.scale_per_c,
                offset_nt_per_c: t.offset_nt_per_c,
                offset_nt_per_c_sigma: t.std_error.offset_nt_per_c,
                theta_rad_per_c: t.theta_rad_per_c.zip(t.std_error.theta_rad_per_c),
                nine_parameter_rms_nt: fit.start.after.rms_nt,
            })
        })
        .collect()
}

/// Each probe's residual against its temperature after the nine-parameter fit the thermal fit
/// started from and after the thermal fit (`after`); empty without a thermal calibration.
fn temperature_residuals(
    result: &SessionCalibration,
    after: &[Vec<f64>],
) -> Vec<TemperatureResiduals> {
    let Some(nine) = nine_parameter_residuals_nt(result) else {
        return Vec::new();
    };
    result
        .samples
        .probes
        .iter()
        .zip(nine)
        .zip(after)
        .map(|((p, nine), thermal)| TemperatureResiduals {
            name: p.name.clone(),
            temperature_c: p.temperature_c.clone().unwrap_or_default(),
            nine_parameter_nt: nine,
            thermal_nt: thermal.clone(),
        })
        .collect()
}

/// A calibration-file entry as the report's table row: the numbers written to the file.
fn parameter_row(entry: &SensorCalibration) -> ParameterRow {
    ParameterRow {
        name: entry.name.clone(),
        // The words of `--model`.
        model: entry.model.kind().flag_name().into(),
        // The profile whose limits the fit passed, as the calibration file records it.
        profile: entry.sensor.clone(),
        scale: entry.scale,
        scale_sigma: entry.std_error.scale,
        theta_rad: entry.theta,
        theta_sigma_rad: entry.std_error.theta,
        offset_nt: entry.offset,
        offset_sigma_nt: entry.std_error.offset,
    }
}

/// Where a fit's σ came from, for the summary table: the within-plateau noise (with the Birge
/// factor when it raised the σ) or the residuals' scatter σ̂.
fn sigma_from(fit: &fluxcal_solve::Fit) -> String {
    match fit.sigma_source {
        // Only a factor that shows at two decimals: "× √1.00" would say nothing.
        fluxcal_solve::SigmaSource::RowNoise { birge_factor, .. } if birge_factor >= 1.005 => {
            format!("plateau noise × √{birge_factor:.2}")
        }
        fluxcal_solve::SigmaSource::RowNoise { .. } => "plateau noise".into(),
        fluxcal_solve::SigmaSource::RowScatter => "residual scatter σ̂".into(),
    }
}
