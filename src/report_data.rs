//! The report's input from a session calibration (feature `report`): per fitted sample the
//! total-field error before and after calibration and the direction of the corrected field, per
//! probe pair the differences before and after alignment, and a summary row per probe. The
//! report crate only draws and writes them ([`crate::report::write_report`]).

use fluxcal_model::linalg::{mat_vec, norm};
use fluxcal_prep::Session;
use fluxcal_report::{PairSeries, ProbeSeries, ReportInput, SummaryRow};

use crate::pipeline::SessionCalibration;

/// The report of `result`, the calibration of `session`: what `fluxcal calibrate --report DIR`
/// draws.
pub fn report_input(session: &Session, result: &SessionCalibration) -> ReportInput {
    let mut probes = Vec::new();
    let mut summary = Vec::new();
    for (i, (p, fit)) in result.samples.probes.iter().zip(&result.fits).enumerate() {
        let mut series = ProbeSeries {
            name: p.name.clone(),
            ..Default::default()
        };
        for (bm, b0) in p.vector_nt.iter().zip(&p.reference_nt) {
            let bt = fit.model.correct(bm);
            let f = norm(&bt);
            series.before_error_nt.push(norm(bm) - b0);
            series.after_error_nt.push(f - b0);
            series
                .direction_azimuth_deg
                .push(bt[1].atan2(bt[0]).to_degrees());
            series
                .direction_elevation_deg
                .push((bt[2] / f).clamp(-1.0, 1.0).asin().to_degrees());
        }
        probes.push(series);
        summary.push(SummaryRow {
            name: p.name.clone(),
            n_samples: fit.n_samples,
            before_rms_nt: fit.before.rms_nt,
            before_max_nt: fit.before.max_nt,
            after_rms_nt: fit.after.rms_nt,
            after_max_nt: fit.after.max_nt,
            sigma_nt: fit.sigma_nt,
            alignment_angle_rad: result
                .alignment
                .as_ref()
                .map(|a| fluxcal_align::rotation_angle(&a.rotations[i])),
            alignment_sigma_rad: result.alignment.as_ref().map(|a| a.sigma_rad[i]),
            extra: vec![("iterations".into(), fit.convergence.iterations.to_string())],
        });
    }
    let mut inter_probe = Vec::new();
    if let Some(a) = &result.alignment {
        let means = &result.calibrated_plateau_means;
        let reference = &means[a.reference];
        for (i, probe) in means.iter().enumerate().filter(|(i, _)| *i != a.reference) {
            let name = format!(
                "{} − {}",
                result.samples.probes[i].name, result.samples.probes[a.reference].name
            );
            let mut pair = PairSeries {
                name,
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
    let r = &result.prepare;
    let mut notes = vec![
        format!("session: {}", session.base_dir.display()),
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
            "{} static plateaus found; {} samples fitted per probe (mode {:?}); clock offset {:.3} s",
            r.plateaus_found, r.samples_fitted, r.mode, r.clock_offset_s
        ),
    ];
    notes.extend(r.mode_choice.map(|c| c.reason()));
    ReportInput {
        title: "fluxcal calibration report".into(),
        summary,
        probes,
        inter_probe,
        notes,
    }
}
