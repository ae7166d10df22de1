//! The laboratory experiment of the paper's §5: an inline gradiometer of several probes on a
//! two-axis turntable in a uniform, slowly drifting field, with a scalar reference on its own clock.
//!
//! Frames: probe `i` is mounted with the rotation `Q_i` (probe frame → bar frame,
//! `B_bar = Q_i B_probe`), the turntable's attitude `R(t)` maps the bar frame to the lab frame,
//! so the probe's true field in its own orthogonal frame is `B_probe = Q_iᵀ R(t)ᵀ B_lab(t)` and its
//! reading is `model_i.measure(B_probe)` plus noise.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use fluxcal_model::linalg::{mat_mul, mat_t_vec, transpose};
use fluxcal_model::{ErrorModel, Mat3, Vec3};
use fluxcal_prep::{
    PlateauSpec, ProbeStream, ReferenceStream, ScalarSource, SensorSpec, Session, SessionSpec,
    ThermalSpec, TimingSpec, VectorSource, VectorStream,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, each_finite, finite, non_negative, positive, usable_data};
use crate::noise::Gaussian;
use crate::rotation::axis_angle;
use crate::schedule::{Attitude, AttitudeSchedule, TurntableConfig};
use crate::thermal::{ThermalConfig, ThermalTruth};
use crate::trajectory::{Motion, Trajectory};

/// The text of `configs/lab-gradiometer.ron`, embedded: the default laboratory session
/// (equal to [`LabConfig::default_gradiometer`]).
pub const LAB_GRADIOMETER_RON: &str = include_str!("../../../configs/lab-gradiometer.ron");

/// File names a written laboratory session uses.
pub const VECTOR_FILE: &str = "fluxgates.csv";
/// The scalar reference's file.
pub const SCALAR_FILE: &str = "scalar.csv";
/// The session description.
pub const SESSION_FILE: &str = "session.ron";
/// What the simulator knows and the pipeline must find: models, mountings, clock offset, dwells.
pub const TRUTH_FILE: &str = "truth.ron";

/// Refuse sessions whose vector stream would not fit comfortably in memory (values, not bytes).
const MAX_VECTOR_VALUES: f64 = 3.0e8;

/// A laboratory calibration session of an inline gradiometer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabConfig {
    /// The uniform ambient field (same at every probe and at the reference).
    pub ambient: AmbientConfig,
    /// The probes along the bar, in order; the first is the gradiometer's reference probe.
    pub probes: Vec<ProbeConfig>,
    /// The turntable's program (used when `motion` is `Turntable`, the default).
    #[serde(default = "default_turntable")]
    pub turntable: TurntableConfig,
    /// How the bar moves: the turntable's stop-and-go program (default) or a continuous motion.
    #[serde(default)]
    pub motion: Motion,
    /// The vector logger.
    pub fluxgate: FluxgateConfig,
    /// The scalar reference magnetometer.
    pub reference: ReferenceConfig,
    /// Seed of the noise generators.
    pub seed: u64,
    /// The chamber's temperature program and each probe's temperature terms (default: none,
    /// every probe at its `model` throughout and no thermometer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalConfig>,
}

/// The ambient field: fixed direction, magnitude with a slow drift.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmbientConfig {
    /// Nominal magnitude, nT.
    pub field_nt: f64,
    /// Angle of the field below the lab's horizontal plane, degrees (lab z is up).
    pub inclination_deg: f64,
    /// Angle of the field's horizontal part from lab x towards lab y, degrees.
    pub declination_deg: f64,
    /// The drift of the magnitude.
    #[serde(default)]
    pub drift: DriftConfig,
}

/// Drift of the ambient magnitude: `trend_nt_per_s · t + sine_amplitude_nt · sin(2π t /
/// sine_period_s + sine_phase_deg)`, added to `field_nt`, the same at every sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriftConfig {
    /// Linear trend, nT/s.
    pub trend_nt_per_s: f64,
    /// Amplitude of the sinusoid, nT.
    pub sine_amplitude_nt: f64,
    /// Period of the sinusoid, s.
    pub sine_period_s: f64,
    /// Phase of the sinusoid at t = 0, degrees.
    pub sine_phase_deg: f64,
}

impl Default for DriftConfig {
    /// No drift.
    fn default() -> Self {
        DriftConfig {
            trend_nt_per_s: 0.0,
            sine_amplitude_nt: 0.0,
            sine_period_s: 1.0,
            sine_phase_deg: 0.0,
        }
    }
}

/// One probe of the gradiometer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// Name; also the prefix of the probe's columns (`{name}_x`, …). Letters, digits, `_`, `-`.
    pub name: String,
    /// Position in the bar frame, m (the bar runs along x).
    pub position_m: [f64; 3],
    /// The probe's errors, in its own orthogonal frame.
    pub model: ErrorModel,
    /// How the probe's orthogonal frame sits on the bar.
    pub mounting: MountingRotation,
}

/// A rotation given as an axis and an angle: probe frame → bar frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountingRotation {
    /// Rotation axis in the bar frame (any non-zero length).
    pub axis: [f64; 3],
    /// Rotation angle, degrees (right-handed about `axis`).
    pub angle_deg: f64,
}

impl MountingRotation {
    /// No rotation.
    pub const NONE: MountingRotation = MountingRotation {
        axis: [0.0, 0.0, 1.0],
        angle_deg: 0.0,
    };

    /// The matrix `Q` with `B_bar = Q B_probe`.
    pub fn matrix(&self) -> Mat3 {
        axis_angle(&self.axis, self.angle_deg.to_radians())
    }
}

/// The vector logger: all probes sampled together.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluxgateConfig {
    /// Sampling rate, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian noise of each axis, nT.
    pub noise_nt: f64,
}

/// The scalar reference (the paper: an HE-1 helium magnetometer, 1 nT, 0.5 Hz).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Sampling rate, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian noise, nT.
    pub noise_nt: f64,
    /// Offset of the reference's clock, s: a sample stamped `t_ref` was taken at vector time
    /// `t_ref − clock_offset_s`.
    pub clock_offset_s: f64,
    /// Write the true clock offset into `session.ron` (`timing.clock_offset_s`); when false it is
    /// left at 0 and the pipeline must find it.
    #[serde(default = "yes")]
    pub declare_clock_offset: bool,
    /// Ask the pipeline to estimate the clock offset (`timing.estimate_clock_offset`).
    #[serde(default)]
    pub estimate_clock_offset: bool,
}

fn yes() -> bool {
    true
}

fn default_turntable() -> TurntableConfig {
    LabConfig::default_gradiometer().turntable
}

/// A simulated laboratory session: the streams as a loader would return them, and the truth.
#[derive(Clone, Debug, PartialEq)]
pub struct LabSimulation {
    /// The session, in memory; its spec names the files [`crate::write_lab_session`] writes and
    /// its `base_dir` is `"."`.
    pub session: Session,
    /// Everything the calibration should recover.
    pub truth: LabTruth,
}

/// The simulator's truth about a laboratory session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabTruth {
    /// The probes, in session order.
    pub probes: Vec<ProbeTruth>,
    /// The true clock offset of the reference, s (whether or not the session declares it).
    pub clock_offset_s: f64,
    /// The still windows, one per attitude, in order (none for a continuous motion).
    pub dwells: Vec<DwellWindow>,
    /// Unit direction of the ambient field in the lab frame.
    pub field_direction_lab: [f64; 3],
    /// The ambient field's magnitude and drift.
    pub ambient: AmbientConfig,
    /// Per-axis noise of the fluxgates, nT.
    pub fluxgate_noise_nt: f64,
    /// Noise of the reference, nT.
    pub reference_noise_nt: f64,
    /// The seed the session was made with.
    pub seed: u64,
    /// The probes' temperature terms and temperatures (thermal sessions only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalTruth>,
}

/// The truth about one probe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeTruth {
    /// The probe's name.
    pub name: String,
    /// Its error model, in its own orthogonal frame.
    pub model: ErrorModel,
    /// `Q`: probe frame → bar frame (`B_bar = Q B_probe`), row-major.
    pub mounting_rotation: [[f64; 3]; 3],
    /// Position in the bar frame, m.
    pub position_m: [f64; 3],
}

/// The turntable still at one attitude.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DwellWindow {
    /// Start, vector time, s.
    pub start_s: f64,
    /// End, vector time, s.
    pub end_s: f64,
    /// The attitude.
    pub attitude: Attitude,
    /// `R`: bar frame → lab frame during the dwell, row-major.
    pub bar_to_lab: [[f64; 3]; 3],
}

impl AmbientConfig {
    /// The field's magnitude at vector time `t_s`, nT.
    pub fn magnitude_nt(&self, t_s: f64) -> f64 {
        let d = &self.drift;
        let phase = std::f64::consts::TAU * t_s / d.sine_period_s + d.sine_phase_deg.to_radians();
        self.field_nt + d.trend_nt_per_s * t_s + d.sine_amplitude_nt * phase.sin()
    }

    /// The field's unit direction in the lab frame (x, y horizontal, z up).
    pub fn direction_lab(&self) -> Vec3 {
        let (si, ci) = self.inclination_deg.to_radians().sin_cos();
        let (sd, cd) = self.declination_deg.to_radians().sin_cos();
        [ci * cd, ci * sd, -si]
    }
}

impl LabTruth {
    /// The rotations the aligner should find, per probe: `R_i = Q_refᵀ Q_i` takes probe `i`'s
    /// calibrated frame into the frame of probe `reference` (identity for that probe).
    pub fn true_rotations(&self, reference: usize) -> Vec<Mat3> {
        let q_ref = transpose(&self.probes[reference].mounting_rotation);
        self.probes
            .iter()
            .map(|p| mat_mul(&q_ref, &p.mounting_rotation))
            .collect()
    }

    /// The ambient field in the lab frame at vector time `t_s`, nT.
    pub fn field_lab_nt(&self, t_s: f64) -> Vec3 {
        let f = self.ambient.magnitude_nt(t_s);
        self.field_direction_lab.map(|u| f * u)
    }

    /// The true field in probe `probe`'s orthogonal frame during dwell `dwell`, at vector time
    /// `t_s`, nT: `Q_iᵀ Rᵀ B_lab(t)`.
    pub fn probe_field_nt(&self, probe: usize, dwell: usize, t_s: f64) -> Vec3 {
        let bar = mat_t_vec(&self.dwells[dwell].bar_to_lab, &self.field_lab_nt(t_s));
        mat_t_vec(&self.probes[probe].mounting_rotation, &bar)
    }
}

impl LabConfig {
    /// The default session of `configs/lab-gradiometer.ron` (see [`LAB_GRADIOMETER_RON`]): four
    /// probes at 0, 0.33, 0.67 and 1.0 m, 50 000 nT at 60° inclination, 50 attitudes (12 s dwell,
    /// 4 s move), fluxgates at 25 Hz (0.1 nT), reference at 0.5 Hz (0.3 nT, clock 0.4 s late).
    pub fn default_gradiometer() -> Self {
        let probe = |name: &str, x: f64, scale, theta, offset, axis, angle_deg| ProbeConfig {
            name: name.into(),
            position_m: [x, 0.0, 0.0],
            model: ErrorModel {
                scale,
                theta,
                offset,
            },
            mounting: MountingRotation { axis, angle_deg },
        };
        LabConfig {
            ambient: AmbientConfig {
                field_nt: 50_000.0,
                inclination_deg: 60.0,
                declination_deg: 0.0,
                drift: DriftConfig {
                    trend_nt_per_s: 0.005,
                    sine_amplitude_nt: 3.0,
                    sine_period_s: 180.0,
                    sine_phase_deg: 0.0,
                },
            },
            probes: vec![
                probe(
                    "p1",
                    0.0,
                    [1.0027, 0.9968, 1.003],
                    [0.021, 0.0019, -0.0044],
                    [-23.2, -44.7, -170.9],
                    [0.3, -0.5, 1.0],
                    0.3,
                ),
                probe(
                    "p2",
                    0.33,
                    [0.9953, 1.0041, 0.9989],
                    [-0.0087, 0.0124, 0.0016],
                    [152.3, -88.1, 61.7],
                    [1.0, 0.0, 0.0],
                    0.8,
                ),
                probe(
                    "p3",
                    0.67,
                    [1.0049, 0.9971, 1.0012],
                    [0.0031, -0.0263, 0.0098],
                    [-131.6, 197.4, -12.5],
                    [0.0, 1.0, 0.0],
                    1.2,
                ),
                probe(
                    "p4",
                    1.0,
                    [0.9982, 1.0036, 0.9957],
                    [0.0168, 0.0052, -0.0011],
                    [64.9, 23.8, 188.2],
                    [1.0, 1.0, -1.0],
                    0.6,
                ),
            ],
            turntable: TurntableConfig {
                attitudes: AttitudeSchedule::Grid {
                    tilt_deg: vec![-144.0, -72.0, 0.0, 72.0, 144.0],
                    azimuth_deg: (0..10).map(|i| f64::from(i) * 36.0).collect(),
                },
                dwell_s: 12.0,
                move_s: 4.0,
            },
            motion: Motion::Turntable,
            fluxgate: FluxgateConfig {
                rate_hz: 25.0,
                noise_nt: 0.1,
            },
            reference: ReferenceConfig {
                rate_hz: 0.5,
                noise_nt: 0.3,
                clock_offset_s: 0.4,
                declare_clock_offset: true,
                estimate_clock_offset: false,
            },
            seed: 2024,
            thermal: None,
        }
    }

    /// Parses a configuration from RON text; errors carry line and column.
    pub fn from_ron_str(text: &str) -> Result<Self> {
        ron::from_str(text).map_err(|e| SimError::parse("<string>", e))
    }

    /// Reads a configuration from a RON file; errors name the file, line and column.
    pub fn from_ron_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(SimError::io(path))?;
        ron::from_str(&text).map_err(|e| SimError::parse(path.display().to_string(), e))
    }

    /// The same session with `count` probes. The first probes keep their settings; new ones get
    /// error models and mountings drawn (from `count` and their index, not the seed) in the
    /// ranges of the default. Unless `count` is the current number, the probes are re-spaced
    /// evenly over the bar's current length (1 m when it has none).
    pub fn with_probe_count(mut self, count: usize) -> Self {
        if count == self.probes.len() {
            return self;
        }
        let length_m = self
            .probes
            .iter()
            .map(|p| p.position_m[0])
            .fold(0.0, f64::max);
        let length_m = if length_m > 0.0 { length_m } else { 1.0 };
        self.probes.truncate(count);
        let mut rng = StdRng::seed_from_u64(0xF1C0_A1E5 ^ count as u64);
        while self.probes.len() < count {
            let i = self.probes.len();
            let mut draw3 =
                |half_width: f64| [0; 3].map(|_| half_width * (2.0 * rng.random::<f64>() - 1.0));
            let scale = draw3(0.005).map(|d| 1.0 + d);
            let theta = draw3(0.03);
            let offset = draw3(200.0);
            let axis = draw3(1.0);
            let axis = if axis.iter().all(|a| a.abs() < 1e-3) {
                [0.0, 0.0, 1.0]
            } else {
                axis
            };
            let angle_deg = 0.3 + 0.9 * rng.random::<f64>();
            self.probes.push(ProbeConfig {
                name: format!("p{}", i + 1),
                position_m: [0.0; 3],
                model: ErrorModel {
                    scale,
                    theta,
                    offset,
                },
                mounting: MountingRotation { axis, angle_deg },
            });
        }
        let spacing = if count > 1 {
            length_m / (count - 1) as f64
        } else {
            0.0
        };
        for (i, p) in self.probes.iter_mut().enumerate() {
            p.position_m = [i as f64 * spacing, 0.0, 0.0];
        }
        self
    }

    /// The same session with `count` attitudes from [`AttitudeSchedule::Spiral`] (dwell and move
    /// times unchanged; the turntable's program, used when `motion` is `Turntable`).
    pub fn with_attitude_count(mut self, count: usize) -> Self {
        self.turntable.attitudes = AttitudeSchedule::Spiral { count };
        self
    }

    /// The same session stretched or shrunk in time (dwell and move scaled together) so that
    /// each probe has `samples` vector samples (give at least one per attitude).
    /// A continuous motion is stretched instead: its legs and turns, or the tumble's length.
    pub fn with_samples_per_probe(mut self, samples: usize) -> Self {
        let target_s = samples as f64 / self.fluxgate.rate_hz;
        if self.motion != Motion::Turntable {
            if let Ok(unit) = self.duration_s() {
                self.motion.stretched(target_s / unit);
            }
            return self;
        }
        let n = self.program().attitudes.len() as f64;
        let unit = n * self.turntable.dwell_s + (n - 1.0) * self.turntable.move_s;
        let factor = target_s / unit;
        self.turntable.dwell_s *= factor;
        self.turntable.move_s *= factor;
        self
    }

    /// The turntable's program as run: with a thermal `Levels` program, the attitudes once per
    /// level.
    pub fn program(&self) -> TurntableConfig {
        let runs = self.thermal.as_ref().map_or(1, |t| t.chamber.runs());
        if runs <= 1 {
            return self.turntable.clone();
        }
        let once = self.turntable.attitudes.attitudes();
        TurntableConfig {
            attitudes: AttitudeSchedule::List(
                (0..runs).flat_map(|_| once.iter().copied()).collect(),
            ),
            ..self.turntable.clone()
        }
    }

    /// The same session with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The session's length from the first dwell's start to the last dwell's end, s.
    pub fn duration_s(&self) -> Result<f64> {
        Ok(Trajectory::new(&self.motion, &self.program())?.duration_s())
    }

    /// The number of vector samples per probe: `round(duration_s · rate_hz)`, at `k / rate_hz`.
    pub fn samples_per_probe(&self) -> Result<usize> {
        let rate = positive("fluxgate.rate_hz", self.fluxgate.rate_hz)?;
        let n = (self.duration_s()? * rate).round();
        if n * (3 * self.probes.len().max(1)) as f64 > MAX_VECTOR_VALUES {
            return Err(SimError::invalid(
                "turntable",
                format!(
                    "makes {n:e} samples per probe, more than this simulator holds in memory \
                     ({MAX_VECTOR_VALUES:e} values in all); shorten the dwell or lower the rate"
                ),
            ));
        }
        Ok(n as usize)
    }

    /// Checks every value; [`simulate_lab`] calls it first.
    pub fn validate(&self) -> Result<()> {
        self.checked().map(|_| ())
    }

    /// The bar-to-lab rotation `R` at vector time `t_s` (`B_lab = R B_bar`), row-major.
    pub fn bar_to_lab(&self, t_s: f64) -> Result<Mat3> {
        Ok(Trajectory::new(&self.motion, &self.program())?.bar_to_lab_at(t_s))
    }

    fn checked(&self) -> Result<Trajectory> {
        let a = &self.ambient;
        positive("ambient.field_nt", a.field_nt)?;
        finite("ambient.inclination_deg", a.inclination_deg)?;
        finite("ambient.declination_deg", a.declination_deg)?;
        finite("ambient.drift.trend_nt_per_s", a.drift.trend_nt_per_s)?;
        finite("ambient.drift.sine_amplitude_nt", a.drift.sine_amplitude_nt)?;
        positive("ambient.drift.sine_period_s", a.drift.sine_period_s)?;
        finite("ambient.drift.sine_phase_deg", a.drift.sine_phase_deg)?;
        if self.probes.is_empty() {
            return Err(SimError::invalid(
                "probes",
                "is empty; give at least one probe",
            ));
        }
        let mut names = HashSet::new();
        for (i, p) in self.probes.iter().enumerate() {
            let at = |field: &str| format!("probes[{i}].{field}");
            let column_safe = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
            if p.name.is_empty() || !p.name.chars().all(column_safe) {
                return Err(SimError::invalid(
                    at("name"),
                    format!("is {:?}; use letters, digits, '_' or '-' only", p.name),
                ));
            }
            if !names.insert(p.name.as_str()) {
                return Err(SimError::invalid(
                    at("name"),
                    format!("{:?} is used twice", p.name),
                ));
            }
            each_finite(&at("position_m"), &p.position_m)?;
            p.model
                .validate()
                .map_err(|source| SimError::InvalidModel {
                    sensor: p.name.clone(),
                    source,
                })?;
            each_finite(&at("mounting.axis"), &p.mounting.axis)?;
            if fluxcal_model::linalg::norm(&p.mounting.axis) < 1e-12 {
                return Err(SimError::invalid(
                    at("mounting.axis"),
                    "is zero; give a direction",
                ));
            }
            finite(&at("mounting.angle_deg"), p.mounting.angle_deg)?;
        }
        if let Some(thermal) = &self.thermal {
            thermal.check(self.probes.len())?;
            if thermal.chamber.runs() > 1 && self.motion != Motion::Turntable {
                return Err(SimError::invalid(
                    "thermal.chamber",
                    "Levels runs the turntable's program once per level; with a continuous motion give a Ramp",
                ));
            }
        }
        let schedule = Trajectory::new(&self.motion, &self.program())?;
        positive("fluxgate.rate_hz", self.fluxgate.rate_hz)?;
        non_negative("fluxgate.noise_nt", self.fluxgate.noise_nt)?;
        positive("reference.rate_hz", self.reference.rate_hz)?;
        non_negative("reference.noise_nt", self.reference.noise_nt)?;
        finite("reference.clock_offset_s", self.reference.clock_offset_s)?;
        if self.samples_per_probe()? == 0 {
            let (what, fix) = match self.motion {
                Motion::Turntable => ("turntable", "lengthen the dwell"),
                _ => ("motion", "lengthen it"),
            };
            return Err(SimError::invalid(
                what,
                format!("is shorter than one fluxgate sample; {fix}"),
            ));
        }
        let reference_samples =
            (schedule.duration_s() + self.reference_span_s()) * self.reference.rate_hz;
        if reference_samples > MAX_VECTOR_VALUES {
            return Err(SimError::invalid(
                "reference.rate_hz",
                format!("makes {reference_samples:e} reference samples; lower the rate"),
            ));
        }
        // The drift must not turn the field around: a magnitude is positive.
        let d = &a.drift;
        let worst = d.trend_nt_per_s.abs() * (schedule.duration_s() + self.reference_span_s())
            + d.sine_amplitude_nt.abs();
        if worst >= a.field_nt {
            return Err(SimError::invalid(
                "ambient.drift",
                format!(
                    "can reach {worst} nT, more than field_nt; the magnitude must stay positive"
                ),
            ));
        }
        Ok(schedule)
    }

    /// How far the reference's samples reach outside the vector span, s.
    fn reference_span_s(&self) -> f64 {
        self.reference.clock_offset_s.abs() + 1.0 / self.reference.rate_hz
    }
}

/// Runs a laboratory session: the vector stream of every probe at `k / fluxgate.rate_hz`, the
/// reference stamped `j / reference.rate_hz` on its own clock, and the truth.
pub fn simulate_lab(config: &LabConfig) -> Result<LabSimulation> {
    let schedule = config.checked()?;
    let truth = lab_truth(config, &schedule);
    let mut master = StdRng::seed_from_u64(config.seed);
    // Separate streams, so changing one noise level leaves the other's samples unchanged.
    let mut vector_rng = StdRng::from_rng(&mut master);
    let mut reference_rng = StdRng::from_rng(&mut master);

    let n = config.samples_per_probe()?;
    let rate = config.fluxgate.rate_hz;
    let time_s: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
    let vector_noise = Gaussian::new(config.fluxgate.noise_nt);
    let mountings_t: Vec<Mat3> = truth
        .probes
        .iter()
        .map(|p| transpose(&p.mounting_rotation))
        .collect();
    let mut fields: Vec<Vec<[f64; 3]>> = config
        .probes
        .iter()
        .map(|_| Vec::with_capacity(n))
        .collect();
    let true_temperatures = config
        .thermal
        .as_ref()
        .map(|t| t.probe_temperatures(&time_s, schedule.duration_s()));
    for (k, &t) in time_s.iter().enumerate() {
        let bar = mat_t_vec(&schedule.bar_to_lab_at(t), &truth.field_lab_nt(t));
        for (i, ((probe, q_t), out)) in config
            .probes
            .iter()
            .zip(&mountings_t)
            .zip(&mut fields)
            .enumerate()
        {
            let b_probe = fluxcal_model::linalg::mat_vec(q_t, &bar);
            let mut bm = match (&config.thermal, &true_temperatures) {
                (Some(thermal), Some(temperatures)) => thermal
                    .probe_model(i, probe.model)
                    .measure(&b_probe, temperatures[i][k]),
                _ => probe.model.measure(&b_probe),
            };
            for c in &mut bm {
                *c += vector_noise.sample(&mut vector_rng);
            }
            out.push(bm);
        }
    }
    // The thermometers' noise has its own stream: a thermal session's vector noise is that of
    // the same session without temperatures.
    let mut thermometer_rng = StdRng::from_rng(&mut master);
    let read_temperatures =
        config
            .thermal
            .as_ref()
            .zip(true_temperatures.as_ref())
            .map(|(thermal, temperatures)| {
                let noise = Gaussian::new(thermal.thermometer_noise_c);
                temperatures
                    .iter()
                    .map(|probe| {
                        probe
                            .iter()
                            .map(|t| t + noise.sample(&mut thermometer_rng))
                            .collect::<Vec<f64>>()
                    })
                    .collect::<Vec<_>>()
            });
    let mut read_temperatures = read_temperatures.map(Vec::into_iter);
    let probes = config
        .probes
        .iter()
        .zip(fields)
        .map(|(p, field_nt)| ProbeStream {
            name: p.name.clone(),
            position_m: p.position_m,
            field_nt,
            temperature_c: read_temperatures.as_mut().and_then(Iterator::next),
        })
        .collect::<Vec<ProbeStream>>();
    let mut truth = truth;
    if let (Some(thermal), Some(temperatures)) = (&config.thermal, &true_temperatures) {
        truth.thermal = Some(ThermalTruth {
            t0_c: thermal.t0_c,
            probes: config
                .probes
                .iter()
                .enumerate()
                .map(|(i, p)| thermal.probe_model(i, p.model))
                .collect(),
            span_c: temperatures
                .iter()
                .map(|t| {
                    let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    [lo, hi]
                })
                .collect(),
            thermometer_noise_c: thermal.thermometer_noise_c,
        });
    }

    let reference = simulate_reference(config, &truth, schedule.duration_s(), &mut reference_rng);
    for probe in &probes {
        usable_data(
            "vector readings",
            3,
            probe.field_nt.iter().flatten().copied(),
        )?;
    }
    usable_data("reference", 1, reference.field_nt.iter().copied())?;
    let session = Session {
        spec: session_spec(config),
        base_dir: PathBuf::from("."),
        vector: VectorStream { time_s, probes },
        reference: Some(reference),
    };
    Ok(LabSimulation { session, truth })
}

/// Reference samples on the reference clock, covering the vector span `[0, duration_s]`.
fn simulate_reference(
    config: &LabConfig,
    truth: &LabTruth,
    duration_s: f64,
    rng: &mut StdRng,
) -> ReferenceStream {
    let (rate, offset) = (config.reference.rate_hz, config.reference.clock_offset_s);
    // Stamp t_ref was taken at vector time t_ref − offset: bracket [0, duration] in vector time.
    let first = (offset * rate).floor() as i64;
    let last = ((duration_s + offset) * rate).ceil() as i64;
    let noise = Gaussian::new(config.reference.noise_nt);
    let mut stream = ReferenceStream::default();
    for j in first..=last {
        let t_ref = j as f64 / rate;
        stream.time_s.push(t_ref);
        stream
            .field_nt
            .push(truth.ambient.magnitude_nt(t_ref - offset) + noise.sample(rng));
    }
    stream
}

fn lab_truth(config: &LabConfig, trajectory: &Trajectory) -> LabTruth {
    let probes = config
        .probes
        .iter()
        .map(|p| ProbeTruth {
            name: p.name.clone(),
            model: p.model,
            mounting_rotation: p.mounting.matrix(),
            position_m: p.position_m,
        })
        .collect();
    // A continuous motion has no dwell.
    let dwells = trajectory.schedule().map_or_else(Vec::new, |schedule| {
        schedule
            .attitudes
            .iter()
            .enumerate()
            .map(|(i, attitude)| {
                let (start_s, end_s) = schedule.dwell_window(i);
                DwellWindow {
                    start_s,
                    end_s,
                    attitude: *attitude,
                    bar_to_lab: attitude.bar_to_lab(),
                }
            })
            .collect()
    });
    LabTruth {
        probes,
        clock_offset_s: config.reference.clock_offset_s,
        dwells,
        field_direction_lab: config.ambient.direction_lab(),
        ambient: config.ambient.clone(),
        fluxgate_noise_nt: config.fluxgate.noise_nt,
        reference_noise_nt: config.reference.noise_nt,
        seed: config.seed,
        thermal: None,
    }
}

/// The session description of the files [`crate::write_lab_session`] writes.
fn session_spec(config: &LabConfig) -> SessionSpec {
    let r = &config.reference;
    SessionSpec {
        vector: VectorSource {
            path: VECTOR_FILE.into(),
            time: "t".into(),
            units: None,
        },
        scalar: Some(ScalarSource {
            path: SCALAR_FILE.into(),
            time: "t".into(),
            field: "F".into(),
            units: None,
        }),
        sensors: config
            .probes
            .iter()
            .map(|p| SensorSpec {
                name: p.name.clone(),
                x: format!("{}_x", p.name),
                y: format!("{}_y", p.name),
                z: format!("{}_z", p.name),
                position: p.position_m,
                temperature: config.thermal.as_ref().map(|_| format!("{}_T", p.name)),
            })
            .collect(),
        timing: TimingSpec {
            clock_offset_s: if r.declare_clock_offset {
                r.clock_offset_s
            } else {
                0.0
            },
            estimate_clock_offset: r.estimate_clock_offset,
            ..TimingSpec::default()
        },
        plateaus: PlateauSpec::default(),
        reference_sensor: None,
        sensor: None,
        skip_invalid: false,
        date: None,
        temperatures: None,
        // The truth's coefficients hold at the config's t0_c: the fit is asked for the same.
        thermal: config
            .thermal
            .as_ref()
            .map(|t| ThermalSpec { t0_c: Some(t.t0_c) }),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use fluxcal_model::linalg::{mat_vec, norm};

    fn quiet(mut config: LabConfig) -> LabConfig {
        config.fluxgate.noise_nt = 0.0;
        config.reference.noise_nt = 0.0;
        config
    }

    /// Eigenvalues of a symmetric 3×3 matrix (cyclic Jacobi).
    pub(crate) fn symmetric_eigenvalues(mut a: Mat3) -> [f64; 3] {
        for _ in 0..50 {
            for (p, q) in [(0, 1), (0, 2), (1, 2)] {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = 0.5 * (2.0 * a[p][q]).atan2(a[q][q] - a[p][p]);
                let (s, c) = theta.sin_cos();
                let mut j = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
                j[p][p] = c;
                j[q][q] = c;
                j[p][q] = s;
                j[q][p] = -s;
                a = fluxcal_model::linalg::mat_mul(
                    &transpose(&j),
                    &fluxcal_model::linalg::mat_mul(&a, &j),
                );
            }
        }
        [a[0][0], a[1][1], a[2][2]]
    }

    /// Eigenvalues of the covariance of the field's bar-frame directions over the dwells.
    fn direction_spread(config: &LabConfig) -> [f64; 3] {
        let truth = simulate_lab(
            &config
                .clone()
                .with_samples_per_probe(config.turntable.attitudes.len()),
        )
        .unwrap()
        .truth;
        let dirs: Vec<Vec3> = truth
            .dwells
            .iter()
            .map(|d| mat_t_vec(&d.bar_to_lab, &truth.field_direction_lab))
            .collect();
        let n = dirs.len() as f64;
        let mean = [0, 1, 2].map(|i| dirs.iter().map(|d| d[i]).sum::<f64>() / n);
        let mut cov = [[0.0; 3]; 3];
        for d in &dirs {
            for i in 0..3 {
                for j in 0..3 {
                    cov[i][j] += (d[i] - mean[i]) * (d[j] - mean[j]) / n;
                }
            }
        }
        symmetric_eigenvalues(cov)
    }

    #[test]
    fn the_embedded_config_is_the_default() {
        assert_eq!(
            LabConfig::from_ron_str(LAB_GRADIOMETER_RON).unwrap(),
            LabConfig::default_gradiometer()
        );
        let config = LabConfig::default_gradiometer();
        assert_eq!(config.turntable.attitudes.len(), 50);
        assert_eq!(config.duration_s().unwrap(), 796.0);
        assert_eq!(config.samples_per_probe().unwrap(), 19_900);
    }

    #[test]
    fn the_attitudes_span_the_sphere() {
        let default = LabConfig::default_gradiometer();
        for config in [
            default.clone(),
            default.clone().with_attitude_count(50),
            default.with_attitude_count(12),
        ] {
            let eig = direction_spread(&config);
            println!(
                "{} attitudes: eigenvalues {eig:?}",
                config.turntable.attitudes.len()
            );
            assert!(eig.iter().all(|&e| e >= 0.05), "{eig:?}");
        }
    }

    #[test]
    fn same_seed_same_session() {
        let config = LabConfig::default_gradiometer().with_samples_per_probe(2000);
        let a = simulate_lab(&config).unwrap();
        assert_eq!(a, simulate_lab(&config).unwrap());
        let b = simulate_lab(&config.with_seed(1)).unwrap();
        assert_ne!(
            a.session.vector.probes[0].field_nt,
            b.session.vector.probes[0].field_nt
        );
        assert_eq!(a.session.vector.time_s, b.session.vector.time_s);
    }

    #[test]
    fn noise_free_readings_invert_to_the_lab_field() {
        let config = quiet(LabConfig::default_gradiometer().with_samples_per_probe(3000));
        let sim = simulate_lab(&config).unwrap();
        let truth = &sim.truth;
        let vector = &sim.session.vector;
        let mut checked = 0;
        for (d, dwell) in truth.dwells.iter().enumerate() {
            for (k, &t) in vector.time_s.iter().enumerate() {
                if t < dwell.start_s || t >= dwell.end_s {
                    continue;
                }
                for (i, probe) in vector.probes.iter().enumerate() {
                    let p = &truth.probes[i];
                    let b_probe = p.model.correct(&probe.field_nt[k]);
                    let b_lab =
                        mat_vec(&dwell.bar_to_lab, &mat_vec(&p.mounting_rotation, &b_probe));
                    let want = truth.field_lab_nt(t);
                    for c in 0..3 {
                        assert!((b_lab[c] - want[c]).abs() < 1e-8, "{b_lab:?} vs {want:?}");
                    }
                    let direct = truth.probe_field_nt(i, d, t);
                    assert!((norm(&direct) - norm(&want)).abs() < 1e-8);
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }

    #[test]
    fn readings_are_still_in_dwells_and_move_between() {
        let mut config = quiet(LabConfig::default_gradiometer());
        config.ambient.drift = DriftConfig::default();
        let sim = simulate_lab(&config).unwrap();
        let (t, p) = (
            &sim.session.vector.time_s,
            &sim.session.vector.probes[2].field_nt,
        );
        for (i, w) in sim.truth.dwells.iter().enumerate() {
            assert_eq!(w.end_s - w.start_s, 12.0);
            if let Some(next) = sim.truth.dwells.get(i + 1) {
                assert_eq!(next.start_s - w.end_s, 4.0);
            }
            let inside: Vec<usize> = (0..t.len())
                .filter(|&k| t[k] >= w.start_s && t[k] < w.end_s)
                .collect();
            assert_eq!(inside.len(), 300);
            let first = p[inside[0]];
            assert!(inside.iter().all(|&k| p[k] == first));
            // Half way through the move the field is elsewhere.
            if i + 1 < sim.truth.dwells.len() {
                let k = ((w.end_s + 2.0) * 25.0).round() as usize;
                assert!(norm(&[0, 1, 2].map(|c| p[k][c] - first[c])) > 100.0);
            }
        }
        assert_eq!(sim.truth.dwells.last().unwrap().end_s, 796.0);
    }

    #[test]
    fn the_reference_runs_on_its_own_clock() {
        let config = quiet(LabConfig::default_gradiometer().with_samples_per_probe(5000));
        let sim = simulate_lab(&config).unwrap();
        let reference = sim.session.reference.as_ref().unwrap();
        let duration = config.duration_s().unwrap();
        assert!(reference.time_s[0] - 0.4 <= 0.0);
        assert!(*reference.time_s.last().unwrap() - 0.4 >= duration);
        assert!(
            reference
                .time_s
                .windows(2)
                .all(|w| (w[1] - w[0] - 2.0).abs() < 1e-12)
        );
        for (t, f) in reference.time_s.iter().zip(&reference.field_nt) {
            assert_eq!(*f, sim.truth.ambient.magnitude_nt(t - 0.4));
        }
        assert_eq!(sim.session.spec.timing.clock_offset_s, 0.4);
        let mut hidden = config;
        hidden.reference.declare_clock_offset = false;
        let sim = simulate_lab(&hidden).unwrap();
        assert_eq!(sim.session.spec.timing.clock_offset_s, 0.0);
        assert_eq!(sim.truth.clock_offset_s, 0.4);
    }

    #[test]
    fn sessions_can_be_resized() {
        let config = LabConfig::default_gradiometer().with_samples_per_probe(35_000);
        assert_eq!(config.samples_per_probe().unwrap(), 35_000);
        let sim = simulate_lab(&config).unwrap();
        assert_eq!(sim.session.vector.time_s.len(), 35_000);
        for n in [1, 2, 7] {
            let config = LabConfig::default_gradiometer()
                .with_probe_count(n)
                .with_attitude_count(20);
            let sim = simulate_lab(&config.with_samples_per_probe(1000)).unwrap();
            assert_eq!(sim.session.vector.probes.len(), n);
            assert_eq!(sim.session.spec.sensors.len(), n);
            assert_eq!(sim.truth.dwells.len(), 20);
            assert_eq!(
                sim.session.vector.probes[n - 1].position_m[0],
                if n > 1 { 1.0 } else { 0.0 }
            );
        }
        assert_eq!(
            LabConfig::default_gradiometer().with_probe_count(4),
            LabConfig::default_gradiometer()
        );
    }

    #[test]
    fn bad_configs_are_refused_by_name() {
        let base = LabConfig::default_gradiometer();
        let expect = |config: LabConfig, needle: &str| {
            let err = simulate_lab(&config).unwrap_err().to_string();
            assert!(err.contains(needle), "{err:?} should mention {needle:?}");
        };
        let mut c = base.clone();
        c.ambient.field_nt = f64::INFINITY;
        expect(c, "ambient.field_nt");
        let mut c = base.clone();
        c.fluxgate.rate_hz = 0.0;
        expect(c, "fluxgate.rate_hz");
        let mut c = base.clone();
        c.reference.rate_hz = -0.5;
        expect(c, "reference.rate_hz");
        let mut c = base.clone();
        c.turntable.attitudes = AttitudeSchedule::List(vec![]);
        assert!(matches!(
            simulate_lab(&c),
            Err(SimError::NoAttitudes { .. })
        ));
        let mut c = base.clone();
        c.probes[1].model.theta[0] = 2.0;
        assert!(
            matches!(simulate_lab(&c), Err(SimError::InvalidModel { ref sensor, .. }) if sensor == "p2")
        );
        let mut c = base.clone();
        c.probes[3].name = "p1".into();
        expect(c, "probes[3].name");
        let mut c = base.clone();
        c.probes[0].name = "p 1,".into();
        expect(c, "probes[0].name");
        let mut c = base.clone();
        c.probes[2].mounting.axis = [0.0; 3];
        expect(c, "probes[2].mounting.axis");
        let mut c = base.clone();
        c.probes.clear();
        expect(c, "probes");
        let mut c = base.clone();
        c.turntable.dwell_s = 1e12;
        expect(c, "turntable");
        let mut c = base.clone();
        c.fluxgate.rate_hz = 1e-9;
        expect(c, "shorter than one fluxgate sample");
        let mut c = base.clone();
        c.ambient.drift.sine_amplitude_nt = 60_000.0;
        expect(c, "ambient.drift");
        let mut c = base.clone();
        c.turntable.attitudes = AttitudeSchedule::List(vec![Attitude {
            azimuth_deg: f64::NAN,
            tilt_deg: 0.0,
        }]);
        expect(c, "turntable.attitudes[0].azimuth_deg");
        let err = LabConfig::from_ron_str("(\n  ambient: (field_nt: \"x\"),\n)").unwrap_err();
        assert!(matches!(err, SimError::Parse { line: 2, .. }), "{err}");
        let err = LabConfig::from_ron_file(Path::new("/nonexistent/lab.ron"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent/lab.ron"), "{err}");
    }
}
