//! Planning a session, or its continuation, from a lab configuration.

use fluxcal_calfile::{CalibrationFile, ModelName, ParameterSigma, ThermalSigma};
use fluxcal_model::ErrorModel;
use fluxcal_sim::{Attitude, AttitudeSchedule, LabConfig, Motion};
use serde::{Deserialize, Serialize};

use crate::error::{PlanError, Result};
use crate::exchange::Problem;
use crate::experiment::Experiment;
use crate::predict::{
    MIN_ATTITUDES, P, Prediction, ProbePrediction, RowModel, field_scale, gradient, predict,
};

/// How the candidates are laid out.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanOptions {
    /// Step of the candidate grid on both turntable axes, degrees (default 10: 36 azimuths ×
    /// 36 tilts). Both axes are taken to turn freely through a full turn, as the simulator's
    /// turntable does (docs/simulation.md).
    pub candidate_step_deg: f64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            candidate_step_deg: 10.0,
        }
    }
}

/// A planned schedule with its prediction and the one it is compared with.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Every attitude of the session, in order: for a continuation, the recorded ones first.
    pub attitudes: Vec<Attitude>,
    /// Index of the first attitude the planner chose (0 for a new session).
    pub first_new: usize,
    /// The predicted uncertainty of a calibration of the whole session.
    pub prediction: Prediction,
    /// The same for the schedule it is compared with (same number of attitudes and session time).
    pub baseline: Prediction,
    /// What the baseline is, in words.
    pub baseline_name: String,
    /// For a continuation: the prediction for the attitudes already recorded (when there are
    /// enough of them for a prediction).
    pub recorded: Option<Prediction>,
}

/// The predicted σ in the calibration file's shape (docs/formats.md): what `--prediction` writes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictionFile {
    /// One entry per probe, in session order.
    pub sensors: Vec<PredictedSensor>,
}

/// One probe's predicted σ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictedSensor {
    /// The probe's name.
    pub name: String,
    /// Predicted one-σ standard errors (scale 1, theta rad, offset nT).
    pub std_error: ParameterSigma,
    /// Predicted one-σ angle of the alignment rotation, rad (gradiometers only; 0 for the
    /// reference probe).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment_sigma_rad: Option<f64>,
    /// The temperature terms' predicted σ (thermal configurations only), in the calibration
    /// file's `thermal` block shape.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<PredictedThermal>,
}

/// One probe's predicted temperature terms: where the thermal fit will refer them and their σ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictedThermal {
    /// The predicted reference temperature T0 (median plateau temperature), °C.
    pub t0_c: f64,
    /// The predicted lowest and highest plateau temperature of the probe, °C.
    pub span_c: [f64; 2],
    /// Predicted one-σ standard errors of α (1/°C), β (nT/°C) and, for `thermal_full`, γ
    /// (rad/°C).
    pub std_error: ThermalSigma,
}

impl Prediction {
    /// The prediction in the calibration file's shape.
    pub fn to_file(&self) -> PredictionFile {
        PredictionFile {
            sensors: self
                .probes
                .iter()
                .map(|p| PredictedSensor {
                    name: p.name.clone(),
                    std_error: ParameterSigma::from_slice(&p.std_error).unwrap_or_default(),
                    alignment_sigma_rad: p.rotation_sigma_rad,
                    thermal: self.thermal_entry(p),
                })
                .collect(),
        }
    }

    /// Probe `p`'s temperature terms in the file's shape (`None` for the static kinds).
    fn thermal_entry(&self, p: &ProbePrediction) -> Option<PredictedThermal> {
        if !self.kind.is_thermal() {
            return None;
        }
        // The terms follow the static nine in the kind's order: α, β, then γ.
        let three = |term: usize| -> Option<[f64; 3]> {
            let from = ErrorModel::N_PARAMETERS + 3 * term;
            let s = p.std_error.get(from..from + 3)?;
            Some([s[0], s[1], s[2]])
        };
        Some(PredictedThermal {
            t0_c: self.t0_c?,
            span_c: p.temperature_span_c?,
            std_error: ThermalSigma {
                scale_per_c: three(0)?,
                offset_nt_per_c: three(1)?,
                theta_rad_per_c: if self.kind.has_angle_terms() {
                    Some(three(2)?)
                } else {
                    None
                },
            },
        })
    }
}

/// The schedule a plan of `count` attitudes is compared with: the configuration's own attitudes
/// when it has `count` of them, otherwise the simulator's well-spread `Spiral(count)`.
pub fn default_attitudes(config: &LabConfig, count: usize) -> (Vec<Attitude>, String) {
    if config.turntable.attitudes.len() == count {
        (
            config.turntable.attitudes.attitudes(),
            format!("the configuration's {count} attitudes"),
        )
    } else {
        (
            AttitudeSchedule::Spiral { count }.attitudes(),
            format!("Spiral(count: {count})"),
        )
    }
}

/// A plan is of turntable attitudes and predicts their stop-and-go session: a configuration whose
/// bar moves continuously (`motion: Tumble(…)`, `Airborne(…)`) would run its motion, not the
/// plan, so the prediction would be for a schedule that never runs.
fn refuse_continuous(config: &LabConfig) -> Result<()> {
    let motion = match config.motion {
        Motion::Turntable => return Ok(()),
        Motion::Tumble(_) => "Tumble",
        Motion::Airborne(_) => "Airborne",
    };
    Err(PlanError::Unplannable {
        parameter: format!("motion: {motion}"),
        reason: "moves the bar continuously, not through the planned attitudes: plan a \
                 configuration without motion (the turntable's stop and go)"
            .into(),
    })
}

/// Chooses `count` attitudes for a new session of `config` that minimise the worst predicted σ
/// (docs/planning.md), and predicts it next to the default schedule of the same size.
pub fn plan(config: &LabConfig, count: usize, options: &PlanOptions) -> Result<Plan> {
    refuse_continuous(config)?;
    let experiment = Experiment::from_config(config)?;
    check_count(count)?;
    if count < MIN_ATTITUDES {
        return Err(PlanError::TooFewAttitudes {
            asked: count,
            needed: MIN_ATTITUDES,
        });
    }
    let (baseline_attitudes, baseline_name) = default_attitudes(config, count);
    let baseline = predict(&experiment, &baseline_attitudes)?;
    let chosen = choose(&experiment, &[], &baseline_attitudes, count, options)?;
    let prediction = best_of(&experiment, &[], chosen, &baseline)?;
    Ok(Plan {
        attitudes: prediction.attitudes.clone(),
        first_new: 0,
        prediction,
        baseline,
        baseline_name,
        recorded: None,
    })
}

/// Proposes the next `count` attitudes after the session `config` describes, calibrated into
/// `calibration`, that most reduce the worst σ of the calibration of the whole, continued session.
///
/// The calibration file does not record attitudes: the recorded ones are the configuration's.
/// Its estimates replace the configuration's approximate errors, probe by probe (by name).
pub fn plan_continuation(
    config: &LabConfig,
    calibration: &CalibrationFile,
    count: usize,
    options: &PlanOptions,
) -> Result<Plan> {
    refuse_continuous(config)?;
    if config.thermal.is_some() {
        return Err(PlanError::Unplannable {
            parameter: "thermal".into(),
            reason: "is a chamber program, and a chamber session is planned whole (a continuation \
                     starts from a calibration's nine parameters and adds attitudes, not levels): \
                     plan the whole session again without --from"
                .into(),
        });
    }
    let mut experiment = Experiment::from_config(config)?;
    for probe in &mut experiment.probes {
        let entry = calibration
            .sensors
            .iter()
            .find(|s| s.name == probe.name)
            .ok_or_else(|| PlanError::ProbeNotCalibrated {
                probe: probe.name.clone(),
            })?;
        if entry.model != ModelName::Full {
            return Err(PlanError::UnusableCalibration {
                probe: probe.name.clone(),
                reason: "the calibration holds the offsets only".into(),
            });
        }
        let model = entry.error_model();
        model
            .validate()
            .map_err(|e| PlanError::UnusableCalibration {
                probe: probe.name.clone(),
                reason: e.to_string(),
            })?;
        probe.model = model;
    }
    check_count(count)?;
    if count == 0 {
        return Err(PlanError::InvalidOption {
            option: "the number of new attitudes".into(),
            reason: "is 0; ask for at least one".into(),
        });
    }
    let recorded = config.turntable.attitudes.attitudes();
    let total = recorded.len() + count;
    if total < MIN_ATTITUDES {
        return Err(PlanError::TooFewAttitudes {
            asked: total,
            needed: MIN_ATTITUDES,
        });
    }
    let extension = AttitudeSchedule::Spiral { count }.attitudes();
    let mut baseline_attitudes = recorded.clone();
    baseline_attitudes.extend(&extension);
    let baseline = predict(&experiment, &baseline_attitudes)?;
    let chosen = choose(&experiment, &recorded, &extension, count, options)?;
    let prediction = best_of(&experiment, &recorded, chosen, &baseline)?;
    let recorded_prediction = if recorded.len() >= MIN_ATTITUDES {
        predict(&experiment, &recorded).ok()
    } else {
        None
    };
    Ok(Plan {
        attitudes: prediction.attitudes.clone(),
        first_new: recorded.len(),
        prediction,
        baseline,
        baseline_name: format!("the recorded attitudes, then Spiral(count: {count})"),
        recorded: recorded_prediction,
    })
}

/// The most attitudes planned at once: 500 dwells of the default timing are 2.2 hours, and the
/// exchange's cost grows with the count times the candidates.
pub const MAX_PLANNED_ATTITUDES: usize = 500;

fn check_count(count: usize) -> Result<()> {
    if count > MAX_PLANNED_ATTITUDES {
        return Err(PlanError::InvalidOption {
            option: "the number of attitudes".into(),
            reason: format!("is {count}; plan at most {MAX_PLANNED_ATTITUDES} at once"),
        });
    }
    Ok(())
}

/// `config` with its turntable visiting `attitudes` (an explicit list), nothing else changed.
pub fn planned_config(config: &LabConfig, attitudes: &[Attitude]) -> LabConfig {
    let mut planned = config.clone();
    planned.turntable.attitudes = AttitudeSchedule::List(attitudes.to_vec());
    planned
}

/// The RON text of [`planned_config`], opened by a comment saying where it came from.
pub fn planned_config_ron(
    config: &LabConfig,
    plan: &Plan,
    source: &str,
) -> std::result::Result<String, ron::Error> {
    let planned = planned_config(config, &plan.attitudes);
    let pretty = ron::ser::PrettyConfig::new().depth_limit(4);
    let body = ron::ser::to_string_pretty(&planned, pretty)?;
    let worst = plan.prediction.worst();
    let mut header = format!(
        "// {} attitudes planned by `fluxcal plan` from {source}: worst predicted σ {:.4} nT at \
         the field ({} of {}), against {:.4} nT for {}.\n",
        plan.attitudes.len(),
        worst.sigma_nt,
        plan.prediction.kind.parameters()[worst.parameter].name,
        plan.prediction
            .probes
            .get(worst.probe)
            .map_or("no probe", |p| p.name.as_str()),
        plan.baseline.worst().sigma_nt,
        plan.baseline_name,
    );
    if plan.first_new > 0 {
        header.push_str(&format!(
            "// Attitudes 1–{} are the recorded ones; {}–{} are new.\n",
            plan.first_new,
            plan.first_new + 1,
            plan.attitudes.len()
        ));
    }
    Ok(header + &body + "\n")
}

/// The attitude grid the planner chooses from: every `step` degrees of azimuth in [0, 360) and
/// of tilt in (−180, 180].
pub fn candidate_attitudes(step_deg: f64) -> Result<Vec<Attitude>> {
    if !(1.0..=90.0).contains(&step_deg) {
        return Err(PlanError::InvalidOption {
            option: "candidate step".into(),
            reason: format!("is {step_deg}°; give 1–90 degrees"),
        });
    }
    let n = (360.0 / step_deg).round() as usize;
    let step = 360.0 / n as f64;
    let mut out = Vec::with_capacity(n * n);
    for t in 1..=n {
        for a in 0..n {
            out.push(Attitude {
                azimuth_deg: a as f64 * step,
                tilt_deg: -180.0 + t as f64 * step,
            });
        }
    }
    Ok(out)
}

/// Each probe's residual gradient at `attitude`, nominal field, in parameters scaled to nT.
fn scaled_rows(experiment: &Experiment, attitudes: &[Attitude]) -> Vec<Vec<[f64; P]>> {
    let field = experiment.ambient.field_nt;
    let s = field_scale(field);
    (0..experiment.probes.len())
        .map(|i| {
            attitudes
                .iter()
                .map(|a| {
                    let bt = experiment.probe_field_nt(i, a, field);
                    let (x, _, _) =
                        gradient::<P>(RowModel::Static(&experiment.probes[i].model), &bt);
                    std::array::from_fn(|j| x[j] / s[j])
                })
                .collect()
        })
        .collect()
}

fn same_attitude(a: &Attitude, b: &Attitude) -> bool {
    let close = |x: f64, y: f64| {
        let d = (x - y).rem_euclid(360.0);
        d.min(360.0 - d) < 1e-9
    };
    close(a.azimuth_deg, b.azimuth_deg) && close(a.tilt_deg, b.tilt_deg)
}

/// The candidate sets to compare: the exchange from a greedy start, and from `seed` (a
/// well-spread schedule, added to the candidates).
fn choose(
    experiment: &Experiment,
    recorded: &[Attitude],
    seed: &[Attitude],
    count: usize,
    options: &PlanOptions,
) -> Result<Vec<Vec<Attitude>>> {
    let mut candidates = candidate_attitudes(options.candidate_step_deg)?;
    let seed_start = candidates.len();
    candidates.extend_from_slice(seed);
    let forbidden: Vec<bool> = candidates
        .iter()
        .map(|c| recorded.iter().any(|r| same_attitude(c, r)))
        .collect();
    let available = forbidden.iter().filter(|f| !**f).count();
    if count > available {
        return Err(PlanError::TooManyAttitudes {
            asked: count,
            available,
            step_deg: options.candidate_step_deg,
        });
    }
    let rows = scaled_rows(experiment, &candidates);
    let fixed = scaled_rows(experiment, recorded);
    let problem = Problem {
        candidates: &rows,
        fixed: &fixed,
        forbidden: &forbidden,
    };
    let seeded: Vec<usize> = (seed_start..candidates.len())
        .filter(|&c| !forbidden[c])
        .take(count)
        .collect();
    let mut out = Vec::new();
    for start in [Vec::new(), seeded] {
        if let Some(chosen) = problem.solve(count, &start) {
            let mut attitudes: Vec<Attitude> = chosen.iter().map(|&c| candidates[c]).collect();
            // The turntable sweeps the azimuth at each tilt, as the default grid does.
            attitudes.sort_by(|a, b| {
                a.tilt_deg
                    .total_cmp(&b.tilt_deg)
                    .then(a.azimuth_deg.total_cmp(&b.azimuth_deg))
            });
            out.push(attitudes);
        }
    }
    Ok(out)
}

/// The prediction with the smallest worst σ among the choices and the baseline itself.
fn best_of(
    experiment: &Experiment,
    recorded: &[Attitude],
    choices: Vec<Vec<Attitude>>,
    baseline: &Prediction,
) -> Result<Prediction> {
    let mut best: Option<Prediction> = None;
    for new in choices {
        let mut attitudes = recorded.to_vec();
        attitudes.extend(new);
        let Ok(p) = predict(experiment, &attitudes) else {
            continue;
        };
        if best
            .as_ref()
            .is_none_or(|b| p.worst().sigma_nt < b.worst().sigma_nt)
        {
            best = Some(p);
        }
    }
    Ok(match best {
        Some(b) if b.worst().sigma_nt <= baseline.worst().sigma_nt => b,
        _ => baseline.clone(),
    })
}
