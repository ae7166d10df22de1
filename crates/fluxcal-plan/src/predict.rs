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

use fluxcal_model::linalg::{mat_mul, mat_t_vec, norm, transpose};
use fluxcal_model::{ErrorModel, Mat3, ModelKind, ParameterMatrix, Vec3};
use fluxcal_sim::Attitude;

use crate::error::{PlanError, Result};
use crate::experiment::{Experiment, Slot};
use crate::linalg::{add_outer, mul, skew_t, spd_inverse};

/// Fewest plateaus the nine-parameter fit accepts (`fluxcal_solve::MIN_SAMPLES`).
pub const MIN_ATTITUDES: usize = 10;

/// The model the planner predicts for: the static one, whose nine parameters `fluxcal calibrate`
/// fits by default.
pub const PLANNED_KIND: ModelKind = ModelKind::Full;
/// The number of its parameters: the size of every per-row gradient and per-probe matrix.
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
}

/// The largest predicted σ, as the field error it makes (nT): `σ_k · F`, `σ_θ · F`, `σ_b`.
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
    /// The worst parameter over every probe, in nT at the field.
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

/// One plateau row of one probe: the residual's gradient, the calibrated field's Jacobian and
/// the row's noise variance.
pub(crate) struct Row {
    pub(crate) x: [f64; P],
    pub(crate) jacobian: [[f64; P]; 3],
    pub(crate) true_field_nt: Vec3,
    pub(crate) variance: f64,
    pub(crate) reference_variance: f64,
}

/// The residual's gradient `ûᵀ ∂Bt/∂p` and `∂Bt/∂p` at the reading of the true field `bt`.
pub(crate) fn gradient(model: &ErrorModel, bt: &Vec3) -> ([f64; P], [[f64; P]; 3], f64) {
    let bm = model.measure(bt);
    let (corrected, jacobian) = model.correct_with_jacobian(&bm);
    let magnitude = norm(&corrected);
    let u = corrected.map(|c| c / magnitude);
    let x = std::array::from_fn(|j| (0..3).map(|i| u[i] * jacobian[i][j]).sum());
    let ltu = mat_t_vec(&model.correction_matrix(), &u);
    (x, jacobian, ltu.iter().map(|v| v * v).sum())
}

fn rows(experiment: &Experiment, probe: usize, attitudes: &[Attitude], slots: &[Slot]) -> Vec<Row> {
    let model = &experiment.probes[probe].model;
    let reference_variance_one = experiment.reference_noise_nt.powi(2);
    let vector_variance_one = experiment.fluxgate_noise_nt.powi(2);
    attitudes
        .iter()
        .zip(slots)
        .map(|(a, slot)| {
            let field = experiment.ambient.magnitude_nt(slot.time_s);
            let bt = experiment.probe_field_nt(probe, a, field);
            let (x, jacobian, ltu2) = gradient(model, &bt);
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
/// `attitudes` in order (one plateau each).
pub fn predict(experiment: &Experiment, attitudes: &[Attitude]) -> Result<Prediction> {
    let n = attitudes.len();
    if n < MIN_ATTITUDES {
        return Err(PlanError::TooFewAttitudes {
            asked: n,
            needed: MIN_ATTITUDES,
        });
    }
    let slots = slots(experiment, n)?;
    let all_rows: Vec<Vec<Row>> = (0..experiment.probes.len())
        .map(|i| rows(experiment, i, attitudes, &slots))
        .collect();
    let mut normal_inverse = Vec::with_capacity(all_rows.len());
    let mut probes = Vec::with_capacity(all_rows.len());
    let mut row_sigma_nt = Vec::with_capacity(all_rows.len());
    let mut covariances = Vec::with_capacity(all_rows.len());
    for (i, rows) in all_rows.iter().enumerate() {
        let mut normal = [[0.0; P]; P];
        let mut meat = [[0.0; P]; P];
        for r in rows {
            add_outer(&mut normal, 1.0, &r.x, &r.x);
            add_outer(&mut meat, r.variance, &r.x, &r.x);
        }
        let inverse = spd_inverse(&normal).ok_or_else(|| PlanError::Undetermined {
            probe: experiment.probes[i].name.clone(),
        })?;
        let covariance = mul(&mul(&inverse, &meat), &inverse);
        probes.push(ProbePrediction {
            name: experiment.probes[i].name.clone(),
            covariance: ParameterMatrix::from_array(&covariance),
            std_error: covariance
                .iter()
                .enumerate()
                .map(|(j, row)| row[j].max(0.0).sqrt())
                .collect(),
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
        kind: PLANNED_KIND,
        attitudes: attitudes.to_vec(),
        probes,
        field_nt: experiment.ambient.field_nt,
        row_sigma_nt,
    })
}

/// The alignment rotations' covariances (docs/alignment.md, linearised): with `c_k` the reference
/// probe's calibrated plateau mean and `e_k = R_i G_ik δp_i − G_0k δp_0 + noise`, the Procrustes
/// error is `δ_i = J⁻¹ Σ_k [c_k]×ᵀ e_k`, `J = Σ_k (|c_k|² I − c_k c_kᵀ)`.
fn rotation_covariances(
    experiment: &Experiment,
    rows: &[Vec<Row>],
    normal_inverse: &[[[f64; P]; P]],
    covariances: &[[[f64; P]; P]],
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
    let sensitivity = |probe: usize| -> [[f64; P]; 3] {
        let r_i = mat_mul(&q0t, &experiment.probes[probe].mounting);
        let mut sum = [[0.0; P]; 3];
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
            let mut shared = [[0.0; P]; P];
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
