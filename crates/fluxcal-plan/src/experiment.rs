//! What the planner takes from a lab configuration: the field, the probes' approximate errors and
//! mountings, the turntable's timing and both noise models; and where the plateaus of a planned
//! session will be, which sets how much each plateau mean averages; on a thermal configuration
//! also the chamber program, each probe's temperature terms and the plateaus' temperatures.

use fluxcal_model::linalg::mat_t_vec;
use fluxcal_model::{ErrorModel, Mat3, ModelKind, ThermalModel, Vec3, median};
use fluxcal_sim::{AmbientConfig, Attitude, LabConfig, ThermalConfig};

use crate::error::{PlanError, Result};

/// The pipeline's default `plateaus.window_s`, s (docs/plateaus.md); the simulator writes the
/// default plateau settings into every session, so planned sessions are detected with it.
pub const PLATEAU_WINDOW_S: f64 = 1.0;
/// The pipeline's default `plateaus.min_duration_s`, s: shorter plateaus are dropped.
pub const PLATEAU_MIN_DURATION_S: f64 = 2.0;

/// One probe as the planner sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbePrior {
    /// The probe's name.
    pub name: String,
    /// Its approximate errors (the config's model, or a calibration's estimates).
    pub model: ErrorModel,
    /// `Q`: probe frame → bar frame.
    pub mounting: Mat3,
}

/// A checked lab configuration, reduced to what the prediction needs.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// The ambient field: nominal magnitude and drift, nT.
    pub ambient: AmbientConfig,
    /// Unit direction of the field, lab frame.
    pub direction_lab: Vec3,
    /// The probes, in session order; the first is the alignment's reference.
    pub probes: Vec<ProbePrior>,
    /// Still time per attitude, s.
    pub dwell_s: f64,
    /// Time per move, s.
    pub move_s: f64,
    /// Vector sampling rate, Hz.
    pub fluxgate_rate_hz: f64,
    /// Per-axis noise of one fluxgate sample, nT.
    pub fluxgate_noise_nt: f64,
    /// Reference sampling rate, Hz.
    pub reference_rate_hz: f64,
    /// Noise of one reference sample, nT (shared by every probe's fit).
    pub reference_noise_nt: f64,
    /// Reference clock offset, s (a sample stamped `t` was taken at vector time `t − offset`).
    pub clock_offset_s: f64,
    /// The chamber program and the probes' temperature terms (thermal configurations only).
    pub thermal: Option<ThermalConfig>,
    /// The model predicted for: [`ModelKind::Full`] without a thermal schedule (what
    /// `fluxcal calibrate` fits), [`ModelKind::Thermal`] with one (its default there), and
    /// [`ModelKind::ThermalFull`] when a probe's angles move with temperature (`γ` ≠ 0, which
    /// `--model thermal-full` fits).
    pub kind: ModelKind,
}

/// The temperatures of a thermal session's plateaus, as the fit will see them.
#[derive(Clone, Debug, PartialEq)]
pub struct PlateauTemperatures {
    /// Per probe and plateau (schedule order), the mean true probe temperature over the plateau's
    /// time-matched samples, °C (the samples the row's field averages).
    pub probe_c: Vec<Vec<f64>>,
    /// The fit's reference temperature T0: the median over every probe's plateaus, °C.
    pub t0_c: f64,
    /// Per probe, the lowest and highest plateau temperature, °C.
    pub span_c: Vec<[f64; 2]>,
}

/// What one plateau of the planned session averages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slot {
    /// Raw reference samples inside the plateau (their mean is the row's reference).
    pub reference_samples: usize,
    /// Vector samples in the time-matched mean the fit uses.
    pub matched_samples: usize,
    /// Vector samples in the whole-plateau mean the aligner uses.
    pub plateau_samples: usize,
    /// Mid time of the reference samples, vector clock, s.
    pub time_s: f64,
    /// Index of the first vector sample of the time-matched mean (sample `k` is at `k / rate`).
    pub matched_first: usize,
}

impl Experiment {
    /// Checks `config` (as the simulator does) and takes what the planner needs.
    pub fn from_config(config: &LabConfig) -> Result<Self> {
        config.validate()?;
        let probes = config
            .probes
            .iter()
            .map(|p| ProbePrior {
                name: p.name.clone(),
                model: p.model,
                mounting: p.mounting.matrix(),
            })
            .collect();
        let experiment = Experiment {
            ambient: config.ambient.clone(),
            direction_lab: config.ambient.direction_lab(),
            probes,
            dwell_s: config.turntable.dwell_s,
            move_s: config.turntable.move_s,
            fluxgate_rate_hz: config.fluxgate.rate_hz,
            fluxgate_noise_nt: config.fluxgate.noise_nt,
            reference_rate_hz: config.reference.rate_hz,
            reference_noise_nt: config.reference.noise_nt,
            clock_offset_s: config.reference.clock_offset_s,
            thermal: config.thermal.clone(),
            kind: predicted_kind(config.thermal.as_ref()),
        };
        experiment.check_plateaus()?;
        Ok(experiment)
    }

    /// The field in probe `probe`'s orthogonal frame at `attitude`, nT (`Qᵀ Rᵀ B_lab`), at
    /// magnitude `field_nt`.
    pub(crate) fn probe_field_nt(&self, probe: usize, attitude: &Attitude, field_nt: f64) -> Vec3 {
        let bar = mat_t_vec(&attitude.bar_to_lab(), &self.direction_lab);
        let p = mat_t_vec(&self.probes[probe].mounting, &bar);
        p.map(|c| c * field_nt)
    }

    /// The plateau of schedule position `index` in a session of `count` attitudes.
    ///
    /// The detector keeps the samples whose centred window (`PLATEAU_WINDOW_S`) saw no motion and
    /// trims half a window at both ends: a dwell `[s, e]` gives the plateau `[s + w, e − w]`
    /// (`[s + w/2, …]` at the stream's start, where the window is clipped, and likewise at its end).
    pub fn slot(&self, index: usize, count: usize) -> Slot {
        let w = PLATEAU_WINDOW_S;
        let start = index as f64 * (self.dwell_s + self.move_s);
        let end = start + self.dwell_s;
        let from = start + if index == 0 { 0.5 * w } else { w };
        let to = end - if index + 1 == count { 0.5 * w } else { w };
        let rate = self.fluxgate_rate_hz;
        // Vector samples at k / rate inside [from, to]: their first and last times bound the plateau.
        let first = (from * rate - 1e-9).ceil().max(0.0);
        let last = (to * rate + 1e-9).floor();
        let (t0, t1) = (first / rate, last / rate);
        let plateau_samples = if last >= first {
            (last - first) as usize + 1
        } else {
            0
        };
        // Reference stamps j / rate_ref taken at vector time j / rate_ref − offset.
        let rr = self.reference_rate_hz;
        let j0 = ((t0 + self.clock_offset_s) * rr - 1e-9).ceil();
        let j1 = ((t1 + self.clock_offset_s) * rr + 1e-9).floor();
        let reference_samples = if j1 >= j0 { (j1 - j0) as usize + 1 } else { 0 };
        let time_s = 0.5 * (j0 + j1) / rr - self.clock_offset_s;
        let half = (time_s - t0).min(t1 - time_s).max(0.0);
        let k0 = ((time_s - half) * rate - 1e-9).ceil().max(first);
        let k1 = ((time_s + half) * rate + 1e-9).floor().min(last);
        let matched_samples = if k1 >= k0 { (k1 - k0) as usize + 1 } else { 1 };
        Slot {
            reference_samples,
            matched_samples,
            plateau_samples,
            matched_first: k0.max(0.0) as usize,
            time_s: if reference_samples > 0 {
                time_s
            } else {
                0.5 * (t0 + t1)
            },
        }
    }

    /// How many times the turntable's program runs in a session: once per chamber level (a
    /// thermal `Levels` program), else once.
    pub fn runs(&self) -> usize {
        self.thermal.as_ref().map_or(1, |t| t.chamber.runs())
    }

    /// The attitudes in the order a session visits them: `attitudes` once per run (as the
    /// simulator's `LabConfig::program`).
    pub fn program(&self, attitudes: &[Attitude]) -> Vec<Attitude> {
        (0..self.runs())
            .flat_map(|_| attitudes.iter().copied())
            .collect()
    }

    /// The plateau temperatures of a session whose plateaus are `slots` (its whole program), from
    /// the simulator's own temperature model (chamber program, each probe's lag and offset);
    /// `None` without a thermal schedule or plateaus.
    pub fn plateau_temperatures(&self, slots: &[Slot]) -> Option<PlateauTemperatures> {
        let thermal = self.thermal.as_ref()?;
        if slots.is_empty() {
            return None;
        }
        let count = slots.len() as f64;
        // The stop-and-go session's length and the simulator's sample times `k / rate`.
        let duration_s = count * self.dwell_s + (count - 1.0).max(0.0) * self.move_s;
        let samples = (duration_s * self.fluxgate_rate_hz).round() as usize;
        let time_s: Vec<f64> = (0..samples)
            .map(|k| k as f64 / self.fluxgate_rate_hz)
            .collect();
        let probe_c: Vec<Vec<f64>> = thermal
            .probe_temperatures(&time_s, duration_s)
            .iter()
            .map(|t| {
                slots
                    .iter()
                    .map(|slot| {
                        // The matched window, clipped to the session (the last sample at most).
                        let from = slot.matched_first.min(t.len().saturating_sub(1));
                        let to = (from + slot.matched_samples.max(1)).min(t.len());
                        let window = t.get(from..to).unwrap_or_default();
                        window.iter().sum::<f64>() / window.len().max(1) as f64
                    })
                    .collect()
            })
            .collect();
        let mut all: Vec<f64> = probe_c.iter().flatten().copied().collect();
        let t0_c = median(&mut all);
        let span_c = probe_c
            .iter()
            .map(|t| {
                let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                [lo, hi]
            })
            .collect();
        Some(PlateauTemperatures {
            probe_c,
            t0_c,
            span_c,
        })
    }

    /// Probe `probe`'s approximate errors with its temperature terms, referred to `t0_c` (the
    /// fit's T0: the static part is the configuration's model carried to `t0_c`); `None` without a
    /// thermal schedule.
    pub fn thermal_prior(&self, probe: usize, t0_c: f64) -> Option<ThermalModel> {
        let thermal = self.thermal.as_ref()?;
        let model = thermal.probe_model(probe, self.probes[probe].model);
        Some(ThermalModel {
            at_t0: model.at(t0_c),
            t0_c,
            ..model
        })
    }

    /// Refuses timings whose plateaus the pipeline would drop or could not pair with a raw
    /// reference sample (the planner's noise model is that of raw reference means).
    fn check_plateaus(&self) -> Result<()> {
        let kept = self.dwell_s - 2.0 * PLATEAU_WINDOW_S;
        if kept < PLATEAU_MIN_DURATION_S {
            return Err(PlanError::Unplannable {
                parameter: "turntable.dwell_s".into(),
                reason: format!(
                    "is {} s: a plateau keeps the dwell less {} s of detection window, and \
                     plateaus shorter than {} s are dropped; give at least {} s",
                    self.dwell_s,
                    2.0 * PLATEAU_WINDOW_S,
                    PLATEAU_MIN_DURATION_S,
                    PLATEAU_MIN_DURATION_S + 2.0 * PLATEAU_WINDOW_S
                ),
            });
        }
        // Slots repeat with the period dwell + move; look at enough of them to meet every phase of
        // the reference clock that matters.
        for index in 1..64 {
            let slot = self.slot(index, usize::MAX);
            if slot.reference_samples == 0 {
                return Err(PlanError::Unplannable {
                    parameter: "reference.rate_hz".into(),
                    reason: format!(
                        "is {} Hz: some plateaus of {kept} s would hold no reference sample; \
                         lengthen turntable.dwell_s beyond {} s",
                        self.reference_rate_hz,
                        2.0 * PLATEAU_WINDOW_S + 1.0 / self.reference_rate_hz
                    ),
                });
            }
        }
        Ok(())
    }
}

/// The model predicted for a configuration with `thermal` (see [`Experiment::kind`]).
fn predicted_kind(thermal: Option<&ThermalConfig>) -> ModelKind {
    match thermal {
        None => ModelKind::Full,
        Some(t)
            if t.probes
                .iter()
                .any(|p| p.theta_rad_per_c.iter().any(|g| *g != 0.0)) =>
        {
            ModelKind::ThermalFull
        }
        Some(_) => ModelKind::Thermal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_slots_hold_five_reference_samples() {
        let e = Experiment::from_config(&LabConfig::default_gradiometer()).unwrap();
        // Dwell 1: [16, 28] s, plateau [17, 27] s; reference at vector times 2j − 0.4 s:
        // 17.6, 19.6, …, 25.6 s (five), mean 21.6 s; matched half-window 4.6 s.
        let s = e.slot(1, 50);
        assert_eq!(s.reference_samples, 5);
        assert!((s.time_s - 21.6).abs() < 1e-9, "{s:?}");
        assert_eq!(s.plateau_samples, 251);
        assert_eq!(s.matched_samples, 231);
        let first = e.slot(0, 50);
        assert_eq!(first.plateau_samples, 263);
        let field = e.probe_field_nt(
            0,
            &Attitude {
                azimuth_deg: 10.0,
                tilt_deg: 20.0,
            },
            5e4,
        );
        assert!((fluxcal_model::linalg::norm(&field) - 5e4).abs() < 1e-9);
    }

    #[test]
    fn short_dwells_are_refused_by_name() {
        let mut c = LabConfig::default_gradiometer();
        c.turntable.dwell_s = 3.5;
        let err = Experiment::from_config(&c).unwrap_err().to_string();
        assert!(err.contains("turntable.dwell_s"), "{err}");
        let mut c = LabConfig::default_gradiometer();
        c.turntable.dwell_s = 4.5;
        c.reference.rate_hz = 0.2;
        let err = Experiment::from_config(&c).unwrap_err().to_string();
        assert!(err.contains("reference.rate_hz"), "{err}");
    }
}
