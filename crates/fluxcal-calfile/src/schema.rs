//! The calibration file schema (docs/formats.md). Fields are only ever added, as optional ones.

use std::path::Path;

use fluxcal_model::{
    Correction, ErrorModel, Mat3, ModelError, ModelKind, Parameter, ParameterMatrix,
    ParameterSigma, Rotation, SessionDate, ThermalModel, Units, Vec3,
};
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
    /// The day the session was recorded, `YYYY-MM-DD` (from the data's date-time stamps or the
    /// session description's `date`; absent when neither gives one): `fluxcal compare` divides
    /// changes by the days between two files' dates.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "session_date_field"
    )]
    pub session_date: Option<SessionDate>,
}

fn session_date_field<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<SessionDate>, D::Error> {
    fluxcal_model::deserialize_optional_date(d, "session_date")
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
    pub std_error: ParameterSigma,
    /// Correlation matrix of the model's parameters in their order ([`ModelName::kind`]): for
    /// `full` and `offsets_only` the nine kx, ky, kz, θx, θy, θz, bx, by, bz.
    pub correlation: ParameterMatrix,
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
    /// The sensor profile whose plausibility limits the fit passed (`fluxgate` or `mems`; absent
    /// in files written before profiles existed, and when the check was switched off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<String>,
    /// `counts` when the readings were raw counts: then offsets, σ and residuals are in counts,
    /// not nT. Absent means nT.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<Units>,
    /// Where `std_error` took its noise level from (session calibrations; absent in files written
    /// before it was recorded, and for `fluxcal fit`: the residuals' scatter σ̂).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_source: Option<SigmaSourceEntry>,
    /// The temperature terms (`thermal` and `thermal_full` models only; docs/thermal.md): then
    /// `scale`, `theta` and `offset` are the values at `thermal.t0_c`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalEntry>,
}

/// A calibration's temperature terms: `k(T) = k (1 + α (T − t0_c))`, `b(T) = b + β (T − t0_c)`,
/// `θ(T) = θ + γ (T − t0_c)`, T the probe's own temperature, °C.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalEntry {
    /// The reference temperature, °C.
    pub t0_c: f64,
    /// The lowest and highest probe temperature of the fitted rows, °C.
    pub span_c: [f64; 2],
    /// `α`: relative change of each scale factor per °C, 1/°C.
    pub scale_per_c: Vec3,
    /// `β`: change of each offset per °C, nT/°C (true frame).
    pub offset_nt_per_c: Vec3,
    /// `γ`: change of each angle per °C, rad/°C (`thermal_full` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_rad_per_c: Option<Vec3>,
    /// One-σ standard errors of the terms, same units.
    pub std_error: ThermalSigma,
}

/// One-σ standard errors of the temperature terms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalSigma {
    /// Of `α`, 1/°C.
    pub scale_per_c: Vec3,
    /// Of `β`, nT/°C.
    pub offset_nt_per_c: Vec3,
    /// Of `γ`, rad/°C (`thermal_full` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta_rad_per_c: Option<Vec3>,
}

impl ThermalEntry {
    /// The model with temperature terms whose static part at `t0_c` is `at_t0`.
    pub fn model(&self, at_t0: ErrorModel) -> ThermalModel {
        ThermalModel {
            at_t0,
            t0_c: self.t0_c,
            scale_per_c: self.scale_per_c,
            offset_nt_per_c: self.offset_nt_per_c,
            theta_rad_per_c: self.theta_rad_per_c.unwrap_or([0.0; 3]),
        }
    }
}

/// Where a calibration's σ took its noise level from (docs/plateaus.md, "The σ of a plateau fit").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SigmaSourceEntry {
    /// `within_plateau_noise` or `row_scatter`.
    pub from: SigmaFrom,
    /// RMS over the fitted rows of each row's noise σ measured inside its plateau, nT
    /// (`within_plateau_noise` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub within_plateau_sigma_nt: Option<f64>,
    /// `Σ r² / σ_row² / (rows − parameters)`: near 1 when the measured noise explains the
    /// residuals (`within_plateau_noise` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chi2_per_dof: Option<f64>,
    /// The probability of a `chi2_per_dof` at least this large were the measured noise the rows'
    /// whole noise (F test; `within_plateau_noise` only, absent in files written before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chi2_p_value: Option<f64>,
    /// When the σ is scaled by the Birge factor: `when_inconsistent` (only when `chi2_p_value`
    /// is below 0.01) or `always` (`within_plateau_noise` only; absent in files written before
    /// it, which scaled always).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_scaling: Option<SigmaScaling>,
    /// The factor (≥ 1) the measured-noise covariance was multiplied by: with
    /// `when_inconsistent`, 1 while `chi2_p_value` is at least 0.01; otherwise (or always) at
    /// least `max(1, chi2_per_dof)`, so no σ is below the residual scatter's; the σ grew by its
    /// square root (`within_plateau_noise` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub birge_factor: Option<f64>,
    /// Why the within-plateau noise was not used (`row_scatter` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// When a calibration's measured-noise σ is scaled by its residuals' χ²/ν (docs/plateaus.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaScaling {
    /// Only when the residuals fail the χ² test at 1 % (`fluxcal calibrate`'s default).
    WhenInconsistent,
    /// Always by `max(1, χ²/ν)` (`--sigma-scaling always`).
    Always,
}

/// The noise level behind a calibration's σ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaFrom {
    /// Each plateau row's noise, measured inside the plateau (the reference's and the probe's
    /// scatter about the drift), scaled up by the Birge factor when the residuals scatter
    /// significantly more.
    WithinPlateauNoise,
    /// The residuals' scatter σ̂ (`sigma_nt`): `σ̂ √((JᵀJ)⁻¹)`, or its cluster-robust or robust
    /// form.
    RowScatter,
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
    /// The nine at `thermal.t0_c`, with `K(T)` and `b(T)` (the `thermal` block).
    Thermal,
    /// As `thermal`, with `θ(T)` too.
    ThermalFull,
}

impl ModelName {
    /// The model kind this name stands for: its parameters size the correlation matrix.
    pub fn kind(self) -> ModelKind {
        match self {
            ModelName::Full => ModelKind::Full,
            ModelName::OffsetsOnly => ModelKind::OffsetsOnly,
            ModelName::Thermal => ModelKind::Thermal,
            ModelName::ThermalFull => ModelKind::ThermalFull,
        }
    }

    /// The name as files spell it (`full`, `offsets_only`).
    pub fn as_str(self) -> &'static str {
        match self {
            ModelName::Full => "full",
            ModelName::OffsetsOnly => "offsets_only",
            ModelName::Thermal => "thermal",
            ModelName::ThermalFull => "thermal_full",
        }
    }

    /// The name of a model kind.
    pub fn of(kind: ModelKind) -> Self {
        match kind {
            ModelKind::Full => ModelName::Full,
            ModelKind::OffsetsOnly => ModelName::OffsetsOnly,
            ModelKind::Thermal => ModelName::Thermal,
            ModelKind::ThermalFull => ModelName::ThermalFull,
        }
    }
}

/// One parameter's value in a calibration file, with its standard error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParameterValue {
    /// Its name and unit.
    pub parameter: Parameter,
    /// The value, in its unit.
    pub value: f64,
    /// The one-σ standard error, same unit; `None` when the file holds none.
    pub sigma: Option<f64>,
}

/// An entry of the alignment: rotation and its σ (a convenience view of two fields).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlignmentEntry {
    /// `B_common = rotation · B_probe_calibrated`, row-major.
    pub rotation: Mat3,
    /// One-σ angular uncertainty, rad.
    pub sigma_rad: f64,
}

impl SensorCalibration {
    /// The entry of one probe's estimate: the error model, which parameters were estimated, their
    /// standard errors and correlation (order of [`ModelName::kind`]'s parameters), the samples
    /// fitted and the total-field error before and after correction. The optional fields
    /// (`sigma_nt`, `convergence`, `position`, alignment, `downweighted_fraction`) start empty.
    #[allow(clippy::too_many_arguments)] // one argument per required field of the schema
    pub fn new(
        name: impl Into<String>,
        model: &ErrorModel,
        kind: ModelName,
        std_error: ParameterSigma,
        correlation: ParameterMatrix,
        n_samples: usize,
        before: ErrorStats,
        residual: ErrorStats,
    ) -> Self {
        SensorCalibration {
            name: name.into(),
            scale: model.scale,
            theta: model.theta,
            offset: model.offset,
            std_error,
            correlation,
            residual,
            before,
            n_samples,
            model: kind,
            sigma_nt: None,
            convergence: None,
            position: None,
            alignment: None,
            alignment_sigma_rad: None,
            downweighted_fraction: None,
            sensor: None,
            units: None,
            sigma_source: None,
            thermal: None,
        }
    }

    /// The error model of this probe.
    pub fn error_model(&self) -> ErrorModel {
        ErrorModel {
            scale: self.scale,
            theta: self.theta,
            offset: self.offset,
        }
    }

    /// Every parameter value this entry carries, with its one-σ standard error (`None` where
    /// the file holds none), in the order of the kinds' shared table
    /// ([`fluxcal_model::THERMAL_FULL_PARAMETERS`]): what `fluxcal compare` matches by name. The
    /// nine of `scale`, `theta` and `offset` (a parameter held fixed has σ 0), then for a thermal
    /// calibration `α`, `β` and (`thermal_full`) `γ`, the coefficients at its `t0_c`.
    pub fn parameter_values(&self) -> Vec<ParameterValue> {
        let mut values = self.error_model().to_params().to_vec();
        let mut sigmas = self.std_error.to_array().to_vec();
        if let Some(t) = &self.thermal {
            let terms = [
                Some((t.scale_per_c, t.std_error.scale_per_c)),
                Some((t.offset_nt_per_c, t.std_error.offset_nt_per_c)),
                t.theta_rad_per_c.zip(t.std_error.theta_rad_per_c),
            ];
            for (value, sigma) in terms.into_iter().map_while(|term| term) {
                values.extend(value);
                sigmas.extend(sigma);
            }
        }
        fluxcal_model::THERMAL_FULL_PARAMETERS
            .iter()
            .zip(values.iter().zip(sigmas))
            .map(|(&parameter, (&value, sigma))| ParameterValue {
                parameter,
                value,
                sigma: Some(sigma),
            })
            .collect()
    }

    /// The correction of this probe's readings into the common frame, `R (L bm − b)`, with `R`
    /// the alignment (identity when absent). Fails only for an alignment that is not a rotation,
    /// which [`crate::CalibrationFile::load`] refuses.
    pub fn correction(&self) -> std::result::Result<Correction, ModelError> {
        let rotation = match self.alignment {
            Some(m) => Rotation::from_matrix(m)?,
            None => Rotation::IDENTITY,
        };
        Ok(Correction::of_model(&self.error_model()).then_rotate(&rotation))
    }

    /// The model with its temperature terms (`thermal` and `thermal_full` calibrations).
    pub fn thermal_model(&self) -> Option<ThermalModel> {
        self.thermal.as_ref().map(|t| t.model(self.error_model()))
    }

    /// The correction at the probe temperature `t_c` (°C), into the common frame: for a thermal
    /// calibration the model at `t_c`, otherwise [`SensorCalibration::correction`].
    pub fn correction_at(&self, t_c: f64) -> std::result::Result<Correction, ModelError> {
        let Some(model) = self.thermal_model() else {
            return self.correction();
        };
        let rotation = match self.alignment {
            Some(m) => Rotation::from_matrix(m)?,
            None => Rotation::IDENTITY,
        };
        Ok(Correction::of_model(&model.at(t_c)).then_rotate(&rotation))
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
        check_physical(self).map_err(invalid)?;
        self.error_model()
            .validate()
            .map_err(|e| invalid(e.to_string()))?;
        if let Some(r) = &self.alignment {
            check_rotation(r).map_err(invalid)?;
        }
        Ok(())
    }
}

/// Scale factors a real probe can have, generously: beyond these the correction over- or
/// underflows (a scale of 5e-324 turns every reading into NaN).
pub const SCALE_RANGE: (f64, f64) = (1e-3, 1e3);

/// The values an applicable entry must have beyond a valid error model: scale factors in
/// [`SCALE_RANGE`], offsets within ±[`fluxcal_model::MAX_READING_NT`], and every number finite.
fn check_physical(s: &SensorCalibration) -> std::result::Result<(), String> {
    const AXES: [&str; 3] = ["x", "y", "z"];
    let mut numbers: Vec<(String, f64)> = Vec::new();
    let mut add = |field: &str, values: &[f64]| {
        numbers.extend(
            values
                .iter()
                .enumerate()
                .map(|(i, &v)| (format!("{field}[{i}]"), v)),
        );
    };
    add("scale", &s.scale);
    add("theta", &s.theta);
    add("offset", &s.offset);
    add("std_error.scale", &s.std_error.scale);
    add("std_error.theta", &s.std_error.theta);
    add("std_error.offset", &s.std_error.offset);
    let kind = s.model.kind();
    if s.correlation.dim() != kind.count() {
        let names: Vec<&str> = kind.names().collect();
        return Err(format!(
            "correlation is {n} × {n}; a {model} model's is {m} × {m} ({})",
            names.join(", "),
            n = s.correlation.dim(),
            m = kind.count(),
            model = s.model.as_str(),
        ));
    }
    for (i, row) in s.correlation.rows().enumerate() {
        add(&format!("correlation[{i}]"), row);
    }
    match (&s.thermal, kind.is_thermal()) {
        (None, true) => {
            return Err(format!(
                "model {} needs the thermal block (t0_c, span_c, scale_per_c, offset_nt_per_c, std_error)",
                s.model.as_str()
            ));
        }
        (Some(_), false) => {
            return Err(format!(
                "has a thermal block but model {}; write model \"thermal\" or drop the block",
                s.model.as_str()
            ));
        }
        (Some(t), true) => {
            if t.theta_rad_per_c.is_some() != kind.has_angle_terms() {
                return Err(format!(
                    "model {}: thermal.theta_rad_per_c is {} (only thermal_full has it)",
                    s.model.as_str(),
                    if kind.has_angle_terms() {
                        "missing"
                    } else {
                        "present"
                    }
                ));
            }
            add("thermal.t0_c", &[t.t0_c]);
            add("thermal.span_c", &t.span_c);
            add("thermal.scale_per_c", &t.scale_per_c);
            add("thermal.offset_nt_per_c", &t.offset_nt_per_c);
            add(
                "thermal.theta_rad_per_c",
                t.theta_rad_per_c.as_ref().map_or(&[][..], |v| &v[..]),
            );
            add("thermal.std_error.scale_per_c", &t.std_error.scale_per_c);
            add(
                "thermal.std_error.offset_nt_per_c",
                &t.std_error.offset_nt_per_c,
            );
        }
        (None, false) => {}
    }
    add("residual.rms_nt", &[s.residual.rms_nt]);
    add("residual.max_nt", &[s.residual.max_nt]);
    add("before.rms_nt", &[s.before.rms_nt]);
    add("before.max_nt", &[s.before.max_nt]);
    add("sigma_nt", s.sigma_nt.as_slice());
    add("position", s.position.as_ref().map_or(&[][..], |p| &p[..]));
    add("alignment_sigma_rad", s.alignment_sigma_rad.as_slice());
    add("downweighted_fraction", s.downweighted_fraction.as_slice());
    if let Some((field, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
        return Err(format!(
            "{field} is {v}; every value must be a finite number"
        ));
    }
    for (axis, &k) in s.scale.iter().enumerate() {
        if !(SCALE_RANGE.0..=SCALE_RANGE.1).contains(&k) {
            return Err(format!(
                "scale[{axis}] (axis {}) is {k:e}; a scale factor must lie in [{:e}, {:e}]",
                AXES[axis], SCALE_RANGE.0, SCALE_RANGE.1
            ));
        }
    }
    for (axis, &b) in s.offset.iter().enumerate() {
        if b.abs() > fluxcal_model::MAX_READING_NT {
            return Err(format!(
                "offset[{axis}] (axis {}) is {b:e} nT; an offset must lie within ±{:e} nT",
                AXES[axis],
                fluxcal_model::MAX_READING_NT
            ));
        }
    }
    // What the file cannot hold: values in another unit (offsets and σ are nT, or counts for a
    // fit of raw counts; `apply` would take µT or gauss for nT), and an offsets-only model whose
    // K or θ moved (the model holds them at 1 and 0; a hand edit that changes them is a mistake).
    if let Some(units) = s.units
        && !matches!(units, Units::NanoTesla | Units::Counts)
    {
        return Err(format!(
            "units \"{units}\": a calibration holds nT (units absent) or raw counts (\"counts\") \
             only; convert its offsets and σ to nT and remove units"
        ));
    }
    if s.model == ModelName::OffsetsOnly
        && (s.scale.iter().any(|&k| (k - 1.0).abs() > 1e-12)
            || s.theta.iter().any(|&t| t.abs() > 1e-12))
    {
        return Err(
            "model offsets_only with scale ≠ 1 or theta ≠ 0, which it holds at 1 and 0: restore \
             them, or say model full"
                .into(),
        );
    }
    for (axis, &t) in s.theta.iter().enumerate() {
        if t.abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(format!(
                "theta[{axis}] (axis {}) is {t} rad; a non-orthogonality angle must lie \
                 strictly within ±π/2 rad",
                AXES[axis]
            ));
        }
    }
    Ok(())
}

/// A rotation must be orthonormal with determinant +1 (to 1e-6, the precision a file keeps).
fn check_rotation(r: &Mat3) -> std::result::Result<(), String> {
    Rotation::from_matrix(*r).map(|_| ()).map_err(|e| {
        match e {
            ModelError::NotFinite { .. } => "alignment has a non-finite entry",
            ModelError::Reflection => "alignment is a reflection (determinant −1), not a rotation",
            _ => "alignment is not an orthonormal matrix",
        }
        .into()
    })
}

impl CalibrationFile {
    /// Checks the whole file: at least one sensor, unique names, every entry applicable, and a
    /// `reference_sensor` (if any) that names one of the sensors.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if self.sensors.is_empty() {
            return Err(CalfileError::Parse {
                path: path.to_path_buf(),
                reason: "it lists no sensors".into(),
            });
        }
        for (i, s) in self.sensors.iter().enumerate() {
            s.validate(path)?;
            if self.sensors[..i].iter().any(|o| o.name == s.name) {
                return Err(CalfileError::InvalidSensor {
                    path: path.to_path_buf(),
                    sensor: s.name.clone(),
                    reason: "the name appears twice; each sensor must have one entry".into(),
                });
            }
        }
        if let Some(reference) = &self.reference_sensor
            && self.sensor(reference).is_none()
        {
            return Err(CalfileError::Parse {
                path: path.to_path_buf(),
                reason: format!(
                    "reference_sensor {reference:?} is not one of its sensors ({})",
                    self.names()
                ),
            });
        }
        Ok(())
    }

    /// The sensors' names, comma separated.
    fn names(&self) -> String {
        self.sensors
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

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
                available: self.names(),
            })
    }
}
