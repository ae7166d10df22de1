//! Temperature in a laboratory session: a chamber program (levels or a ramp), each probe
//! following it with its own lag and offset, and each probe's model moving with its temperature
//! (`fluxcal_model::ThermalModel`). A probe's thermometer reads its temperature plus noise.
//!
//! With `Levels` the turntable's whole program runs once at each level, so every attitude is
//! seen at every temperature (what the thermal fit needs to tell a temperature term from a
//! constant one).

use fluxcal_model::{ErrorModel, ThermalModel, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, each_finite, finite, non_negative};

/// The chamber's program and the probes' thermal behaviour.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalConfig {
    /// The chamber temperature over the session.
    pub chamber: ChamberProgram,
    /// The temperature at which each probe's `model` holds, °C.
    pub t0_c: f64,
    /// Standard deviation of each thermometer reading, °C.
    #[serde(default)]
    pub thermometer_noise_c: f64,
    /// One entry per probe, in the order of `probes`.
    pub probes: Vec<ProbeThermalConfig>,
}

/// The chamber temperature over the session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ChamberProgram {
    /// The chamber at each level in turn, °C; the turntable's program is run once per level (the
    /// chamber steps at the start of each run).
    Levels(Vec<f64>),
    /// A linear ramp from `from_c` to `to_c` (°C) over the session, the turntable's program run
    /// once.
    Ramp {
        /// Temperature at the start, °C.
        from_c: f64,
        /// Temperature at the end, °C.
        to_c: f64,
    },
}

/// How one probe's errors move with its temperature, and how its temperature follows the
/// chamber.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeThermalConfig {
    /// `α`: relative change of each scale factor per °C, 1/°C.
    pub scale_per_c: Vec3,
    /// `β`: change of each offset per °C, nT/°C (true frame).
    pub offset_nt_per_c: Vec3,
    /// `γ`: change of each non-orthogonality angle per °C, rad/°C.
    #[serde(default)]
    pub theta_rad_per_c: Vec3,
    /// Time constant of the probe's first-order lag behind the chamber, s (0: none).
    #[serde(default)]
    pub time_constant_s: f64,
    /// The probe's steady temperature minus the chamber's, °C (self-heating, mounting).
    #[serde(default)]
    pub offset_c: f64,
}

impl ChamberProgram {
    /// How many times the turntable's program runs.
    pub fn runs(&self) -> usize {
        match self {
            ChamberProgram::Levels(levels) => levels.len(),
            ChamberProgram::Ramp { .. } => 1,
        }
    }

    /// The chamber temperature at `t_s` of a session of `duration_s`, °C.
    pub fn at(&self, t_s: f64, duration_s: f64) -> f64 {
        let f = if duration_s > 0.0 {
            (t_s / duration_s).clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self {
            ChamberProgram::Levels(levels) => {
                let k = ((f * levels.len() as f64) as usize).min(levels.len().saturating_sub(1));
                levels.get(k).copied().unwrap_or(0.0)
            }
            ChamberProgram::Ramp { from_c, to_c } => from_c + (to_c - from_c) * f,
        }
    }
}

impl ThermalConfig {
    /// Checks every value against `probes` probes.
    pub(crate) fn check(&self, probes: usize) -> Result<()> {
        finite("thermal.t0_c", self.t0_c)?;
        non_negative("thermal.thermometer_noise_c", self.thermometer_noise_c)?;
        match &self.chamber {
            ChamberProgram::Levels(levels) => {
                if levels.is_empty() {
                    return Err(SimError::invalid(
                        "thermal.chamber",
                        "has no level; give at least one temperature",
                    ));
                }
                each_finite("thermal.chamber", levels)?;
            }
            ChamberProgram::Ramp { from_c, to_c } => {
                finite("thermal.chamber.from_c", *from_c)?;
                finite("thermal.chamber.to_c", *to_c)?;
            }
        }
        if self.probes.len() != probes {
            return Err(SimError::invalid(
                "thermal.probes",
                format!(
                    "has {} entries for {probes} probes; give one per probe",
                    self.probes.len()
                ),
            ));
        }
        for (i, p) in self.probes.iter().enumerate() {
            let at = |field: &str| format!("thermal.probes[{i}].{field}");
            each_finite(&at("scale_per_c"), &p.scale_per_c)?;
            each_finite(&at("offset_nt_per_c"), &p.offset_nt_per_c)?;
            each_finite(&at("theta_rad_per_c"), &p.theta_rad_per_c)?;
            non_negative(&at("time_constant_s"), p.time_constant_s)?;
            finite(&at("offset_c"), p.offset_c)?;
        }
        Ok(())
    }

    /// Each probe's true temperature at every time of `time_s` (uniform steps), °C: a
    /// first-order lag behind chamber + offset, starting settled (the simulator's, and what the
    /// planner predicts a session's plateau temperatures from).
    pub fn probe_temperatures(&self, time_s: &[f64], duration_s: f64) -> Vec<Vec<f64>> {
        self.probes
            .iter()
            .map(|p| {
                let target = |t: f64| self.chamber.at(t, duration_s) + p.offset_c;
                let mut out = Vec::with_capacity(time_s.len());
                let mut current = time_s.first().map_or(0.0, |&t| target(t));
                let mut previous_t = time_s.first().copied().unwrap_or(0.0);
                for &t in time_s {
                    let dt = t - previous_t;
                    let keep = if p.time_constant_s > 0.0 {
                        (-dt / p.time_constant_s).exp()
                    } else {
                        0.0
                    };
                    current = target(t) + (current - target(t)) * keep;
                    previous_t = t;
                    out.push(current);
                }
                out
            })
            .collect()
    }

    /// Probe `probe`'s model with temperature terms, its static part `model` at `t0_c`.
    pub fn probe_model(&self, probe: usize, model: ErrorModel) -> ThermalModel {
        let p = &self.probes[probe];
        ThermalModel {
            at_t0: model,
            t0_c: self.t0_c,
            scale_per_c: p.scale_per_c,
            offset_nt_per_c: p.offset_nt_per_c,
            theta_rad_per_c: p.theta_rad_per_c,
        }
    }
}

/// The thermal truth of a session: each probe's model with its temperature terms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalTruth {
    /// The reference temperature of the models, °C.
    pub t0_c: f64,
    /// Per probe, in session order.
    pub probes: Vec<ThermalModel>,
    /// Per probe: the lowest and highest true temperature over the session, °C.
    pub span_c: Vec<[f64; 2]>,
    /// The thermometers' noise, °C.
    pub thermometer_noise_c: f64,
}
