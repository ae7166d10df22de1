//! What a survey's numbers can say about their own plausibility, as `warning:` lines (never a
//! refusal: a survey in a coil or a shield is real): a corrected field no place on Earth has (a
//! gain or units mistake), and probe positions that disagree with the calibration's (gradients
//! scale with 1 / baseline).

use fluxcal_calfile::CalibrationFile;
use fluxcal_prep::significant;

use crate::apply::ChunkBuffers;

/// Earth's total field at the surface, nT: about 22 000 (South Atlantic) to 67 000 (magnetic
/// poles); a survey's corrected median outside it is a gain, units or calibration mistake.
pub const EARTH_FIELD_NT: (f64, f64) = (20_000.0, 70_000.0);

/// A baseline of the survey may differ from the calibration's by this fraction before it is
/// named: the positions are one bar's, typed twice, so any difference beyond rounding is a typo
/// or another unit (cm for m gives 100×).
pub const BASELINE_TOLERANCE: f64 = 0.01;

/// One warning per probe whose median corrected total field (over `buffers`, the survey's first
/// chunk) lies outside [`EARTH_FIELD_NT`].
pub fn field_warnings(names: &[String], buffers: &ChunkBuffers) -> Vec<String> {
    let (lo, hi) = EARTH_FIELD_NT;
    (0..names.len())
        .filter_map(|probe| {
            let median_nt = fluxcal_model::median(&mut buffers.total_nt(probe).to_vec());
            (median_nt.is_finite() && !(lo..=hi).contains(&median_nt)).then(|| {
                format!(
                    "probe {}'s corrected field has median {} nT, outside Earth's 20 000–70 000 nT: \
                     a gain or units mistake in the survey's readings, or a calibration that is not \
                     this sensor's? (in a coil or a shield, ignore this)",
                    names[probe],
                    significant(median_nt, 5)
                )
            })
        })
        .collect()
}

/// One warning per consecutive pair of probes whose distance in the survey differs from the
/// calibration's (its entries' `position`) by more than [`BASELINE_TOLERANCE`].
pub fn position_warnings(
    calibration: &CalibrationFile,
    names: &[&str],
    positions_m: &[[f64; 3]],
) -> Vec<String> {
    let calibrated: Vec<Option<[f64; 3]>> = names
        .iter()
        .map(|n| calibration.sensor(n).and_then(|s| s.position))
        .collect();
    let distance = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let mut warnings = Vec::new();
    for i in 1..names.len().min(positions_m.len()) {
        let (Some(a), Some(b)) = (calibrated[i - 1], calibrated[i]) else {
            continue;
        };
        let survey_m = distance(&positions_m[i - 1], &positions_m[i]);
        let calibration_m = distance(&a, &b);
        if calibration_m > 0.0
            && survey_m.is_finite()
            && (survey_m / calibration_m - 1.0).abs() > BASELINE_TOLERANCE
        {
            warnings.push(format!(
                "probes {} – {} are {} m apart in the survey, {} m in the calibration ({}×): \
                 the gradients scale by 1 / distance; check sensors[].position (m) in the survey",
                names[i - 1],
                names[i],
                significant(survey_m, 4),
                significant(calibration_m, 4),
                significant(survey_m / calibration_m, 3)
            ));
        }
    }
    warnings
}
