//! The calibration file schema (docs/formats.md). Fields are only ever added, as optional ones.

use std::path::Path;

use fluxcal_model::{ErrorModel, Mat3, Vec3};
use fluxcal_solve::{Fit, ModelKind, ResidualStats};
use serde::{Deserialize, Serialize};

use crate::error::{CalfileError, Result};

/// A calibration file: one entry per probe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
    /// The probes, in session order.
    pub sensors: Vec<SensorCalibration>,
    /// The probe whose frame is the common frame (gradiometers only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_sensor: Option<String>,
}

/// One probe's calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorCalibration {
    /// The probe's name.
    pub name: String,
    /// Scale factors (kx, ky, kz), dimensionless.
    pub scale: Vec3,
    /// Non-orthogonality angles (θx, θy, θz), rad (paper Eq. 2).
    pub theta: Vec3,
    /// Offsets (bx, by, bz), nT, in the true frame (`Bm = A K (Bt + b)`).
    pub offset: Vec3,
    /// One-σ standard errors of the parameters, same units.
    pub std_error: StdErrors,
    /// Correlation matrix of the nine parameters in the order kx, ky, kz, θx, θy, θz, bx, by, bz.
    pub correlation: [[f64; 9]; 9],
    /// Total-field error after correction, `| |Bt| − B0 |` over the fitted samples.
    pub residual: ErrorStats,
    /// Total-field error of the raw readings, `| |Bm| − B0 |` over the fitted samples.
    pub before: ErrorStats,
    /// Number of samples fitted.
    pub n_samples: usize,
    /// Which parameters were estimated.
    pub model: ModelName,
    /// Residual standard deviation σ̂ of the fit, nT.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_nt: Option<f64>,
    /// How the refinement stopped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub convergence: Option<ConvergenceEntry>,
    /// Position of the probe on the bar, m (sessions only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<Vec3>,
    /// Rotation into the common frame, row-major: `B_common = R · B_probe_calibrated`
    /// (identity for the reference probe; gradiometers only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<Mat3>,
    /// One-σ angular uncertainty of `alignment`, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment_sigma_rad: Option<f64>,
    /// Fraction of samples down-weighted by the robust fit (robust fits only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub downweighted_fraction: Option<f64>,
}

/// Standard errors of the three parameter groups.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StdErrors {
    /// Of the scale factors, dimensionless.
    pub scale: Vec3,
    /// Of the angles, rad.
    pub theta: Vec3,
    /// Of the offsets, nT.
    pub offset: Vec3,
}

/// RMS and maximum of a total-field error, nT.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Root mean square, nT.
    pub rms_nt: f64,
    /// Largest absolute value, nT.
    pub max_nt: f64,
}

/// How the Gauss-Newton refinement ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceEntry {
    /// Iterations taken.
    pub iterations: usize,
    /// Why it stopped.
    pub stop: String,
}

/// Which parameters a calibration estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelName {
    /// All nine parameters of `Bm = A K (Bt + b)`.
    Full,
    /// The offsets only, with `K = I` and `θ = 0` held fixed.
    OffsetsOnly,
}

/// An entry of the alignment: rotation and its σ (a convenience view of two fields).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlignmentEntry {
    /// `B_common = rotation · B_probe_calibrated`, row-major.
    pub rotation: Mat3,
    /// One-σ angular uncertainty, rad.
    pub sigma_rad: f64,
}

impl From<ResidualStats> for ErrorStats {
    fn from(r: ResidualStats) -> Self {
        ErrorStats {
            rms_nt: r.rms_nt,
            max_nt: r.max_nt,
        }
    }
}

impl SensorCalibration {
    /// The entry for a solver result.
    pub fn from_fit(name: impl Into<String>, fit: &Fit) -> Self {
        let m = &fit.model;
        let s = &fit.std_error;
        SensorCalibration {
            name: name.into(),
            scale: m.scale,
            theta: m.theta_rad,
            offset: m.offset_nt,
            std_error: StdErrors {
                scale: [s[0], s[1], s[2]],
                theta: [s[3], s[4], s[5]],
                offset: [s[6], s[7], s[8]],
            },
            correlation: fit.correlation,
            residual: fit.after.into(),
            before: fit.before.into(),
            n_samples: fit.n_samples,
            model: match fit.model_kind {
                ModelKind::Full => ModelName::Full,
                ModelKind::OffsetsOnly => ModelName::OffsetsOnly,
            },
            sigma_nt: Some(fit.sigma_nt),
            convergence: Some(ConvergenceEntry {
                iterations: fit.convergence.iterations,
                stop: format!("{:?}", fit.convergence.stop),
            }),
            position: None,
            alignment: None,
            alignment_sigma_rad: None,
            downweighted_fraction: fit.robust.as_ref().map(|r| r.downweighted_fraction),
        }
    }

    /// The error model of this probe.
    pub fn error_model(&self) -> ErrorModel {
        ErrorModel {
            scale: self.scale,
            theta_rad: self.theta,
            offset_nt: self.offset,
        }
    }

    /// The alignment, if the file has one.
    pub fn alignment_entry(&self) -> Option<AlignmentEntry> {
        self.alignment.map(|rotation| AlignmentEntry {
            rotation,
            sigma_rad: self.alignment_sigma_rad.unwrap_or(f64::NAN),
        })
    }

    /// Checks that the entry can be applied: a valid error model and, if present, a proper rotation.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let invalid = |reason: String| CalfileError::InvalidSensor {
            path: path.to_path_buf(),
            sensor: self.name.clone(),
            reason,
        };
        self.error_model()
            .validate()
            .map_err(|e| invalid(e.to_string()))?;
        if let Some(r) = &self.alignment {
            check_rotation(r).map_err(invalid)?;
        }
        Ok(())
    }
}

/// A rotation must be orthonormal with determinant +1 (to 1e-6, the precision a file keeps).
fn check_rotation(r: &Mat3) -> std::result::Result<(), String> {
    use fluxcal_model::linalg::{det3, mat_mul, transpose};
    if r.iter().flatten().any(|v| !v.is_finite()) {
        return Err("alignment has a non-finite entry".into());
    }
    let rtr = mat_mul(&transpose(r), r);
    for (i, row) in rtr.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            let want = if i == j { 1.0 } else { 0.0 };
            if (v - want).abs() > 1e-6 {
                return Err("alignment is not an orthonormal matrix".into());
            }
        }
    }
    if det3(r) <= 0.0 {
        return Err("alignment is a reflection (determinant −1), not a rotation".into());
    }
    Ok(())
}

impl CalibrationFile {
    /// The entry of the probe named `name`.
    pub fn sensor(&self, name: &str) -> Option<&SensorCalibration> {
        self.sensors.iter().find(|s| s.name == name)
    }

    /// The entry of `name`, or an error naming what the file has.
    pub fn require(&self, name: &str, path: &Path) -> Result<&SensorCalibration> {
        self.sensor(name)
            .ok_or_else(|| CalfileError::MissingSensor {
                path: path.to_path_buf(),
                sensor: name.to_string(),
                available: self
                    .sensors
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}
