//! The predicted uncertainty of a calibration made at given attitudes (docs/planning.md).
//!
//! `fluxcal calibrate` fits one row per plateau, `r = |L Bm − b| − F`, by unweighted least squares
//! and reports `σ̂² (JᵀJ)⁻¹`. At the probe's approximate errors the row's gradient is
//! `x = ûᵀ ∂Bt/∂p` and its noise is the mean of the plateau's raw reference samples
//! (`σ_ref² / m`, shared by every probe) plus the time-matched fluxgate mean projected on the field
//! (`σ_v² |Lᵀû|² / n`). The prediction is the covariance of that estimator,
//! `(XᵀX)⁻¹ (Σ σ_k² x_k x_kᵀ) (XᵀX)⁻¹`, and, from the same rows, each alignment rotation's: the
//! first-order Procrustes error from every probe's calibration error (correlated through the
//! shared reference noise) and from the plateau means' own noise.
//!
//! On a thermal configuration the rows are those of the thermal fit: every plateau of the whole
//! program (the attitudes once per chamber level), each at its predicted probe temperature, and
//! `x` over the kind's parameters from `ThermalModel::correct_with_jacobian` (the solver's
//! thermal Jacobian). The matrices are sized by the kind ([`Prediction::kind`]).

use fluxcal_model::linalg::{mat_mul, mat_t_vec, norm, transpose};
use fluxcal_model::{ErrorModel, Mat3, ModelKind, ParameterMatrix, ThermalModel, Vec3};
use fluxcal_sim::Attitude;

use crate::error::{PlanError, Result};
use crate::experiment::{Experiment, PlateauTemperatures, Slot};
use crate::linalg::{add_outer, mul, skew_t, spd_inverse};

/// Fewest plateaus the nine-parameter fit accepts (`fluxcal_solve::MIN_SAMPLES`).
pub const MIN_ATTITUDES: usize = 10;

/// The static model, whose nine parameters `fluxcal calibrate` fits by default: the planner's
/// criterion (the attitudes are chosen on them, thermal configurations included).
pub const PLANNED_KIND: ModelKind = ModelKind::Full;
/// The number of its parameters: the size of the criterion's per-row gradients.
pub(crate) const P: usize = PLANNED_KIND.count();

/// One probe's predicted uncertainty.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbePrediction {
    /// The probe's name.
    pub name: String,
    /// Covariance of the parameters of [`Prediction::kind`], in its order (for the static model
    /// `kx, ky, kz, θx, θy, θz, bx, by, bz`; units 1, rad, nT).
    pub covariance: ParameterMatrix,
    /// Standard errors, same order and units.
    pub std_error: Vec<f64>,
    /// The probe's predicted plateau temperatures: lowest and highest, °C (thermal kinds only).
    pub temperature_span_c: Option<[f64; 2]>,
    /// Covariance of the alignment's rotation vector, rad², common frame (gradiometers only;
    /// zero for the reference probe).
    pub rotation_covariance: Option<Mat3>,
    /// `√tr` of it, rad: the RMS total angle error, as `fluxcal calibrate` reports it.
    pub rotation_sigma_rad: Option<f64>,
}

/// The predicted uncertainty of a whole session.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// The model predicted for: its parameters index each probe's covariance.
    pub kind: ModelKind,
    /// The attitudes, in the order visited.
    pub attitudes: Vec<Attitude>,
    /// Per probe, in session order.
    pub probes: Vec<ProbePrediction>,
    /// The nominal field, nT: the scale of `θ` and `k` errors in [`Prediction::worst`].
    pub field_nt: f64,
    /// The predicted residual σ of a row (the `σ` `fluxcal calibrate` prints), nT, per probe.
    pub row_sigma_nt: Vec<f64>,
    /// The thermal fit's reference temperature T0 (the median plateau temperature), °C
    /// (thermal kinds only).
    pub t0_c: Option<f64>,
    /// Plateaus of the whole session: the attitudes times the chamber's runs.
    pub plateaus: usize,
}

/// The largest predicted σ of the nine static parameters, as the field error it makes (nT):
/// `σ_k · F`, `σ_θ · F`, `σ_b` (the temperature terms are predicted, not part of the criterion).
#[derive(Clone, Debug, PartialEq)]
pub struct Worst {
    /// Probe index.
    pub probe: usize,
    /// Parameter index (into [`Prediction::kind`]'s parameters).
    pub parameter: usize,
    /// The σ in nT at the field.
    pub sigma_nt: f64,
}

/// Each parameter's scale: the field error (nT) one unit of it makes at field `field_nt` (a
/// relative or angular parameter times the field, an offset in nT as it is).
pub fn field_scale(field_nt: f64) -> [f64; P] {
    let parameters = PLANNED_KIND.parameters();
    std::array::from_fn(|j| {
        if parameters[j].unit == "nT" {
            1.0
        } else {
            field_nt
        }
    })
}

impl Prediction {
    /// The worst static parameter over every probe, in nT at the field.
    pub fn worst(&self) -> Worst {
        let s = field_scale(self.field_nt);
        let mut worst = Worst {
            probe: 0,
            parameter: 0,
            sigma_nt: 0.0,
        };
        for (i, p) in self.probes.iter().enumerate() {
            for (j, (sigma, scale)) in p.std_error.iter().zip(s).enumerate() {
                let v = sigma * scale;
                if v > worst.sigma_nt {
                    worst = Worst {
                        probe: i,
                        parameter: j,
                        sigma_nt: v,
                    };
                }
            }
        }
        worst
    }

    /// The largest predicted rotation σ, rad (0 for a single probe).
    pub fn worst_rotation_rad(&self) -> f64 {
        self.probes
            .iter()
            .filter_map(|p| p.rotation_sigma_rad)
            .fold(0.0, f64::max)
    }
}

/// One plateau row of one probe, over the `Q` parameters of the predicted kind: the residual's
/// gradient, the calibrated field's Jacobian and the row's noise variance.
pub(crate) struct Row<const Q: usize> {
    pub(crate) x: [f64; Q],
    pub(crate) jacobian: [[f64; Q]; 3],
    pub(crate) true_field_nt: Vec3,
    pub(crate) variance: f64,
    pub(crate) reference_variance: f64,
}

/// A probe's approximate errors at one row.
#[derive(Clone, Copy)]
pub(crate) enum RowModel<'a> {
    /// The static model.
    Static(&'a ErrorModel),
    /// The model with temperature terms, at the row's probe temperature (°C).
    Thermal(&'a ThermalModel, f64),
}

/// The residual's gradient `ûᵀ ∂Bt/∂p` and `∂Bt/∂p` at the reading of the true field `bt`, over
/// the first `Q` parameters (`Q` at most the model's: nine static, eighteen thermal), and
/// `|Lᵀû|²`.
pub(crate) fn gradient<const Q: usize>(
    model: RowModel,
    bt: &Vec3,
) -> ([f64; Q], [[f64; Q]; 3], f64) {
    let (corrected, jacobian, correction) = match model {
        RowModel::Static(m) => {
            let (c, j) = m.correct_with_jacobian(&m.measure(bt));
            (c, first_columns(&j), m.correction_matrix())
        }
        RowModel::Thermal(m, t_c) => {
            let (c, j) = m.correct_with_jacobian(&m.measure(bt, t_c), t_c);
            (c, first_columns(&j), m.at(t_c).correction_matrix())
        }
    };
    let magnitude = norm(&corrected);
    let u = corrected.map(|c| c / magnitude);
    let x = std::array::from_fn(|j| (0..3).map(|i| u[i] * jacobian[i][j]).sum());
    let ltu = mat_t_vec(&correction, &u);
    (x, jacobian, ltu.iter().map(|v| v * v).sum())
}

/// The first `Q` columns of a Jacobian (zero beyond its own).
fn first_columns<const Q: usize, const N: usize>(j: &[[f64; N]; 3]) -> [[f64; Q]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|c| j[i].get(c).copied().unwrap_or(0.0)))
}

fn rows<const Q: usize>(
    experiment: &Experiment,
    probe: usize,
    program: &[Attitude],
    slots: &[Slot],
    thermal: Option<(&ThermalModel, &[f64])>,
) -> Vec<Row<Q>> {
    let model = &experiment.probes[probe].model;
    let reference_variance_one = experiment.reference_noise_nt.powi(2);
    let vector_variance_one = experiment.fluxgate_noise_nt.powi(2);
    program
        .iter()
        .zip(slots)
        .enumerate()
        .map(|(k, (a, slot))| {
            let field = experiment.ambient.magnitude_nt(slot.time_s);
            let bt = experiment.probe_field_nt(probe, a, field);
            let at = match thermal {
                Some((m, temperatures)) => RowModel::Thermal(m, temperatures[k]),
                None => RowModel::Static(model),
            };
            let (x, jacobian, ltu2) = gradient::<Q>(at, &bt);
            let reference_variance = reference_variance_one / slot.reference_samples as f64;
            Row {
                x,
                jacobian,
                true_field_nt: bt,
                variance: reference_variance
                    + vector_variance_one * ltu2 / slot.matched_samples as f64,
                reference_variance,
            }
        })
        .collect()
}

/// The plateaus of a session visiting `attitudes` in order.
pub(crate) fn slots(experiment: &Experiment, count: usize) -> Result<Vec<Slot>> {
    let slots: Vec<Slot> = (0..count).map(|k| experiment.slot(k, count)).collect();
    if slots.iter().any(|s| s.reference_samples == 0) {
        return Err(PlanError::Unplannable {
            parameter: "turntable.dwell_s".into(),
            reason: "leaves a plateau without a raw reference sample; lengthen the dwell".into(),
        });
    }
    Ok(slots)
}

/// Predicts the uncertainty of `fluxcal calibrate` on a session of `experiment` visiting
/// `attitudes` in order (one plateau each; once per chamber level on a thermal configuration),
/// for the parameters of [`Experiment::kind`].
pub fn predict(experiment: &Experiment, attitudes: &[Attitude]) -> Result<Prediction> {
    match experiment.kind {
        ModelKind::Full | ModelKind::OffsetsOnly => {
            predict_sized::<{ ModelKind::Full.count() }>(experiment, attitudes)
        }
        ModelKind::Thermal => {
            predict_sized::<{ ModelKind::Thermal.count() }>(experiment, attitudes)
        }
        ModelKind::ThermalFull => {
            predict_sized::<{ ModelKind::ThermalFull.count() }>(experiment, attitudes)
        }
    }
}

/// [`predict`] with `Q`, the kind's parameter count, as the matrices' size.
fn predict_sized<const Q: usize>(
    experiment: &Experiment,
    attitudes: &[Attitude],
) -> Result<Prediction> {
    if attitudes.len() < MIN_ATTITUDES {
        return Err(PlanError::TooFewAttitudes {
            asked: attitudes.len(),
            needed: MIN_ATTITUDES,
        });
    }
    let program = experiment.program(attitudes);
    let n = program.len();
    let slots = slots(experiment, n)?;
    let temperatures = experiment.plateau_temperatures(&slots);
    if temperatures.is_some() && n <= Q {
        return Err(PlanError::ThermalUndetermined {
            probe: experiment
                .probes
                .first()
                .map_or_else(String::new, |p| p.name.clone()),
            reason: format!(
                "{n} plateaus cannot determine the {Q} parameters of --model {} (the fit needs \
                 more rows than parameters); ask for more attitudes",
                experiment.kind.flag_name()
            ),
        });
    }
    let thermal_models: Option<Vec<ThermalModel>> = temperatures.as_ref().map(|t| {
        (0..experiment.probes.len())
            .filter_map(|i| experiment.thermal_prior(i, t.t0_c))
            .collect()
    });
    let all_rows: Vec<Vec<Row<Q>>> = (0..experiment.probes.len())
        .map(|i| {
            let thermal = thermal_models
                .as_ref()
                .zip(temperatures.as_ref())
                .map(|(m, t)| (&m[i], t.probe_c[i].as_slice()));
            rows(experiment, i, &program, &slots, thermal)
        })
        .collect();
    let mut normal_inverse = Vec::with_capacity(all_rows.len());
    let mut probes = Vec::with_capacity(all_rows.len());
    let mut row_sigma_nt = Vec::with_capacity(all_rows.len());
    let mut covariances = Vec::with_capacity(all_rows.len());
    for (i, rows) in all_rows.iter().enumerate() {
        let mut normal = [[0.0; Q]; Q];
        let mut meat = [[0.0; Q]; Q];
        for r in rows {
            add_outer(&mut normal, 1.0, &r.x, &r.x);
            add_outer(&mut meat, r.variance, &r.x, &r.x);
        }
        let name = &experiment.probes[i].name;
        let inverse = spd_inverse(&normal);
        if let Some(t) = &temperatures {
            check_thermal_gate(name, t, i, inverse.as_ref(), &normal)?;
        }
        let inverse = inverse.ok_or_else(|| PlanError::Undetermined {
            probe: name.clone(),
        })?;
        let covariance = mul(&mul(&inverse, &meat), &inverse);
        probes.push(ProbePrediction {
            name: name.clone(),
            covariance: ParameterMatrix::from_array(&covariance),
            std_error: covariance
                .iter()
                .enumerate()
                .map(|(j, row)| row[j].max(0.0).sqrt())
                .collect(),
            temperature_span_c: temperatures.as_ref().map(|t| t.span_c[i]),
            rotation_covariance: None,
            rotation_sigma_rad: None,
        });
        row_sigma_nt.push((rows.iter().map(|r| r.variance).sum::<f64>() / n as f64).sqrt());
        normal_inverse.push(inverse);
        covariances.push(covariance);
    }
    if experiment.probes.len() > 1 {
        let rotations =
            rotation_covariances(experiment, &all_rows, &normal_inverse, &covariances, &slots);
        for (p, cov) in probes.iter_mut().zip(rotations) {
            p.rotation_sigma_rad = Some((cov[0][0] + cov[1][1] + cov[2][2]).max(0.0).sqrt());
            p.rotation_covariance = Some(cov);
        }
    }
    Ok(Prediction {
        kind: experiment.kind,
        attitudes: attitudes.to_vec(),
        probes,
        field_nt: experiment.ambient.field_nt,
        row_sigma_nt,
        t0_c: temperatures.as_ref().map(|t| t.t0_c),
        plateaus: n,
    })
}

/// The thermal fit's gate (`fluxcal_solve::fit_thermal`) on the predicted rows: the plateaus'
/// temperature span, and each temperature term's share of information the constant parameters
/// cannot absorb (`1 / ((XᵀX)⁻¹_jj (XᵀX)_jj)`). A session it would refuse is not planned for the
/// thermal model.
fn check_thermal_gate<const Q: usize>(
    probe: &str,
    temperatures: &PlateauTemperatures,
    index: usize,
    inverse: Option<&[[f64; Q]; Q]>,
    normal: &[[f64; Q]; Q],
) -> Result<()> {
    let [lo, hi] = temperatures.span_c[index];
    let refuse = |reason: String| PlanError::ThermalUndetermined {
        probe: probe.to_string(),
        reason,
    };
    if !(hi - lo >= fluxcal_solve::MIN_SPAN_C) {
        return Err(refuse(format!(
            "its plateaus would cover {lo:.1}–{hi:.1} °C, less than the {:.0} °C the temperature \
             terms need",
            fluxcal_solve::MIN_SPAN_C
        )));
    }
    let statics = ErrorModel::N_PARAMETERS;
    let share = match inverse {
        Some(inv) => (statics..Q)
            .map(|j| 1.0 / (inv[j][j] * normal[j][j]))
            .fold(f64::INFINITY, f64::min),
        // Singular because the attitudes cannot determine the nine: said as such by the caller.
        None if !static_block_is_determined(normal) => return Ok(()),
        None => 0.0,
    };
    if !(share >= fluxcal_solve::MIN_THERMAL_SHARE) {
        return Err(refuse(format!(
            "its temperatures follow the attitudes (a temperature term keeps {share:.1e} of its \
             information, below {:.0e}): each attitude must be seen at several temperatures",
            fluxcal_solve::MIN_THERMAL_SHARE
        )));
    }
    Ok(())
}

/// Whether the static nine parameters' block of the information `normal` is invertible.
fn static_block_is_determined<const Q: usize>(normal: &[[f64; Q]; Q]) -> bool {
    const N: usize = ErrorModel::N_PARAMETERS;
    let block: [[f64; N]; N] =
        std::array::from_fn(|i| std::array::from_fn(|j| normal.get(i).map_or(0.0, |r| r[j])));
    spd_inverse(&block).is_some()
}

/// The alignment rotations' covariances (docs/alignment.md, linearised): with `c_k` the reference
/// probe's calibrated plateau mean and `e_k = R_i G_ik δp_i − G_0k δp_0 + noise`, the Procrustes
/// error is `δ_i = J⁻¹ Σ_k [c_k]×ᵀ e_k`, `J = Σ_k (|c_k|² I − c_k c_kᵀ)`.
fn rotation_covariances<const Q: usize>(
    experiment: &Experiment,
    rows: &[Vec<Row<Q>>],
    normal_inverse: &[[[f64; Q]; Q]],
    covariances: &[[[f64; Q]; Q]],
    slots: &[Slot],
) -> Vec<Mat3> {
    let reference = 0;
    let q0t = transpose(&experiment.probes[reference].mounting);
    let mut j = [[0.0; 3]; 3];
    let mut noise = [[0.0; 3]; 3];
    let vector_variance_one = experiment.fluxgate_noise_nt.powi(2);
    for (r, slot) in rows[reference].iter().zip(slots) {
        let c = r.true_field_nt;
        let c2: f64 = c.iter().map(|v| v * v).sum();
        let v = 2.0 * vector_variance_one / slot.plateau_samples as f64;
        for a in 0..3 {
            for b in 0..3 {
                let term = if a == b { c2 } else { 0.0 } - c[a] * c[b];
                j[a][b] += term;
                noise[a][b] += v * term;
            }
        }
    }
    let Some(j_inverse) = spd_inverse(&j) else {
        return vec![[[f64::INFINITY; 3]; 3]; rows.len()];
    };
    // A_i = J⁻¹ Σ_k [c_k]×ᵀ R_i G_ik, with R_0 = I.
    let sensitivity = |probe: usize| -> [[f64; Q]; 3] {
        let r_i = mat_mul(&q0t, &experiment.probes[probe].mounting);
        let mut sum = [[0.0; Q]; 3];
        for (r0, ri) in rows[reference].iter().zip(&rows[probe]) {
            let s = mul(&skew_t(&r0.true_field_nt), &mul(&r_i, &ri.jacobian));
            for (row, add) in sum.iter_mut().zip(&s) {
                for (x, y) in row.iter_mut().zip(add) {
                    *x += y;
                }
            }
        }
        mul(&j_inverse, &sum)
    };
    let a0 = sensitivity(reference);
    let aligner_noise = mul(&mul(&j_inverse, &noise), &j_inverse);
    (0..rows.len())
        .map(|i| {
            if i == reference {
                return [[0.0; 3]; 3];
            }
            let ai = sensitivity(i);
            // Cross-covariance of probe i's and the reference probe's parameters: the shared
            // reference noise, C_i0 = N_i⁻¹ (Σ_k σ_ref,k² x_ik x_0kᵀ) N_0⁻¹.
            let mut shared = [[0.0; Q]; Q];
            for (ri, r0) in rows[i].iter().zip(&rows[reference]) {
                add_outer(&mut shared, ri.reference_variance, &ri.x, &r0.x);
            }
            let c_i0 = mul(
                &mul(&normal_inverse[i], &shared),
                &normal_inverse[reference],
            );
            let own = mul(&mul(&ai, &covariances[i]), &crate::linalg::transpose(&ai));
            let theirs = mul(
                &mul(&a0, &covariances[reference]),
                &crate::linalg::transpose(&a0),
            );
            let cross = mul(&mul(&ai, &c_i0), &crate::linalg::transpose(&a0));
            std::array::from_fn(|a| {
                std::array::from_fn(|b| {
                    own[a][b] + theirs[a][b] - cross[a][b] - cross[b][a] + aligner_noise[a][b]
                })
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_sim::{AttitudeSchedule, LabConfig};

    fn lab_thermal() -> LabConfig {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/lab-thermal.ron");
        LabConfig::from_ron_file(std::path::Path::new(path)).unwrap()
    }

    #[test]
    // The file's entry is a copy of the prediction's: equality is the point.
    #[allow(clippy::float_cmp)]
    fn a_thermal_configuration_predicts_every_parameter_of_its_kind() {
        let mut config = lab_thermal();
        config.turntable.attitudes = AttitudeSchedule::Spiral { count: 12 };
        let e = Experiment::from_config(&config).unwrap();
        assert_eq!(e.kind, ModelKind::Thermal);
        let p = predict(&e, &config.turntable.attitudes.attitudes()).unwrap();
        assert_eq!(p.plateaus, 48);
        assert_eq!(p.attitudes.len(), 12);
        for probe in &p.probes {
            assert_eq!(probe.std_error.len(), ModelKind::Thermal.count());
            assert!(probe.std_error.iter().all(|s| s.is_finite() && *s > 0.0));
            let [lo, hi] = probe.temperature_span_c.unwrap();
            assert!(lo < -2.0 && hi > 38.0, "{lo}–{hi}");
        }
        let t0 = p.t0_c.unwrap();
        assert!((-5.0..=40.0).contains(&t0), "{t0}");
        // The worst stays on the static nine: the criterion does not change with the kind.
        assert!(p.worst().parameter < ErrorModel::N_PARAMETERS);

        // A probe whose angles move: the eighteen parameters of thermal-full, γ in the file.
        let mut full = config.clone();
        if let Some(t) = &mut full.thermal {
            t.probes[1].theta_rad_per_c = [2e-6, 0.0, -1e-6];
        }
        let e = Experiment::from_config(&full).unwrap();
        assert_eq!(e.kind, ModelKind::ThermalFull);
        let p = predict(&e, &full.turntable.attitudes.attitudes()).unwrap();
        assert!(
            p.probes
                .iter()
                .all(|q| q.std_error.len() == ModelKind::ThermalFull.count())
        );
        let file = p.to_file();
        let thermal = file.sensors[0].thermal.as_ref().unwrap();
        let gamma = thermal.std_error.theta_rad_per_c.unwrap();
        assert!(gamma.iter().all(|g| *g > 0.0));
        assert_eq!(thermal.std_error.scale_per_c[0], p.probes[0].std_error[9]);
    }

    #[test]
    fn the_thermal_gate_refuses_what_the_fit_would() {
        // Four levels 2 °C apart: a span below the fit's 10 °C.
        let mut config = lab_thermal();
        config.turntable.attitudes = AttitudeSchedule::Spiral { count: 12 };
        if let Some(t) = &mut config.thermal {
            t.chamber = fluxcal_sim::ChamberProgram::Levels(vec![20.0, 22.0, 24.0, 26.0]);
        }
        let e = Experiment::from_config(&config).unwrap();
        let err = predict(&e, &config.turntable.attitudes.attitudes())
            .unwrap_err()
            .to_string();
        assert!(err.contains("less than the 10 °C"), "{err}");
        // One run of a ramp over 12 attitudes: fewer rows than the fifteen parameters.
        if let Some(t) = &mut config.thermal {
            t.chamber = fluxcal_sim::ChamberProgram::Ramp {
                from_c: 0.0,
                to_c: 40.0,
            };
        }
        let e = Experiment::from_config(&config).unwrap();
        let err = predict(&e, &config.turntable.attitudes.attitudes())
            .unwrap_err()
            .to_string();
        assert!(err.contains("12 plateaus cannot determine the 15"), "{err}");
        // Attitudes that cannot determine the nine are refused as such, not blamed on the
        // temperatures.
        let mut config = lab_thermal();
        let one = fluxcal_sim::Attitude {
            azimuth_deg: 0.0,
            tilt_deg: 0.0,
        };
        config.turntable.attitudes = AttitudeSchedule::List(vec![one; 12]);
        let e = Experiment::from_config(&config).unwrap();
        let err = predict(&e, &config.turntable.attitudes.attitudes())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("do not determine the nine parameters"),
            "{err}"
        );
    }

    #[test]
    fn without_a_thermal_block_the_nine_are_predicted_as_before() {
        let config = LabConfig::default_gradiometer();
        let e = Experiment::from_config(&config).unwrap();
        assert_eq!(e.kind, ModelKind::Full);
        let p = predict(&e, &config.turntable.attitudes.attitudes()).unwrap();
        assert_eq!(p.plateaus, config.turntable.attitudes.len());
        assert!(p.t0_c.is_none() && p.probes.iter().all(|q| q.std_error.len() == 9));
        assert!(p.to_file().sensors.iter().all(|s| s.thermal.is_none()));
    }
}
