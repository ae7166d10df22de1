//! What the planner takes from a lab configuration: the field, the probes' approximate errors and
//! mountings, the turntable's timing and both noise models; and where the plateaus of a planned
//! session will be, which sets how much each plateau mean averages.

use fluxcal_model::linalg::mat_t_vec;
use fluxcal_model::{ErrorModel, Mat3, Vec3};
use fluxcal_sim::{AmbientConfig, Attitude, LabConfig};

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
            time_s: if reference_samples > 0 {
                time_s
            } else {
                0.5 * (t0 + t1)
            },
        }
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
