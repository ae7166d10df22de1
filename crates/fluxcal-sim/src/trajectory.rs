//! How the bar moves: the turntable's stop-and-go program, or a continuous trajectory with no
//! dwells — a smooth tumble that covers the sphere, or an aircraft's compensation pattern.
//!
//! Every motion is a bar-to-lab rotation `R(t)` (`B_lab = R B_bar`) over `[0, duration]`; only the
//! turntable has still windows (dwells). Continuous motions are written with the elementary
//! rotations of `crate::rotation`, so `R(t)` is smooth (no jump in angle or rate).

use std::f64::consts::{PI, TAU};

use fluxcal_model::Mat3;
use fluxcal_model::linalg::mat_mul;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, each_finite, finite, non_negative, positive};
use crate::lab::LabConfig;
use crate::rotation::{axis_angle, rot_y, rot_z};
use crate::schedule::{Schedule, TurntableConfig, shorter_way};

/// The text of `configs/lab-continuous.ron`, embedded: the default gradiometer tumbled
/// continuously (equal to [`LabConfig::continuous_gradiometer`]).
pub const LAB_CONTINUOUS_RON: &str = include_str!("../../../configs/lab-continuous.ron");

impl LabConfig {
    /// `configs/lab-continuous.ron`: the probes, field and noise of
    /// [`LabConfig::default_gradiometer`], tumbled for 600 s with no dwell
    /// ([`TumbleConfig::hand_tumble`]), the reference at 1 Hz.
    pub fn continuous_gradiometer() -> Self {
        let mut config = LabConfig::default_gradiometer();
        config.motion = Motion::Tumble(TumbleConfig::hand_tumble());
        config.reference.rate_hz = 1.0;
        config
    }

    /// The same gradiometer flown in a compensation pattern
    /// ([`AirborneConfig::compensation_pattern`], 570 s), the reference at 1 Hz.
    pub fn airborne_gradiometer() -> Self {
        let mut config = LabConfig::default_gradiometer();
        config.motion = Motion::Airborne(AirborneConfig::compensation_pattern());
        config.reference.rate_hz = 1.0;
        config
    }
}

/// How the bar moves during the session (`motion:` in a lab configuration).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    /// The turntable's dwell-and-move program of `turntable` (the default): static plateaus.
    #[default]
    Turntable,
    /// A continuous tumble with no dwell (by hand or on a gimbal): see [`TumbleConfig`].
    Tumble(TumbleConfig),
    /// An aircraft's compensation pattern, no dwell: see [`AirborneConfig`].
    Airborne(AirborneConfig),
}

/// A smooth tumble: `R(t) = Rz(ω_z t) · Ry(ω_y t) · Rx(ω_x t)`, every axis turning at a constant
/// rate. With rates that are not simple multiples of each other the field's direction in the bar
/// frame wanders over the whole sphere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TumbleConfig {
    /// Length of the session, s.
    pub duration_s: f64,
    /// Rates about lab z, bar y and bar x (in that order of the product), °/s.
    pub rates_deg_per_s: [f64; 3],
}

/// A compensation flight (the bar is the aircraft's long axis, a tail stinger): straight legs on
/// `headings_deg`, each flown as three equal parts — rolls, then pitches, then yaws of
/// `amplitude_deg`, each a sine of `period_s` tapered to zero at both ends of its part — joined by
/// flat turns of `turn_s` (cosine profile, the shorter way round).
/// `R(t) = Rz(heading + yaw) · Ry(pitch) · Rx(roll)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirborneConfig {
    /// Headings of the legs, in flight order, degrees from lab x towards lab y.
    pub headings_deg: Vec<f64>,
    /// Time on each leg, s.
    pub leg_s: f64,
    /// Time of each turn between legs, s.
    pub turn_s: f64,
    /// Peak roll, pitch and yaw of the manoeuvres, degrees (10–20° in a compensation flight).
    pub amplitude_deg: [f64; 3],
    /// Period of one manoeuvre, s.
    pub period_s: f64,
}

impl AirborneConfig {
    /// Four legs on headings 0°, 90°, 180° and 270° (lab x is magnetic north at declination 0),
    /// 120 s each, 30 s turns, ±15° rolls, ±15° pitches and ±15° yaws of 8 s period: 570 s.
    pub fn compensation_pattern() -> Self {
        AirborneConfig {
            headings_deg: vec![0.0, 90.0, 180.0, 270.0],
            leg_s: 120.0,
            turn_s: 30.0,
            amplitude_deg: [15.0, 15.0, 15.0],
            period_s: 8.0,
        }
    }

    fn duration_s(&self) -> f64 {
        let n = self.headings_deg.len() as f64;
        n * self.leg_s + (n - 1.0) * self.turn_s
    }

    /// Roll, pitch and heading + yaw at `t`, rad.
    fn angles_rad_at(&self, t: f64) -> [f64; 3] {
        let period = self.leg_s + self.turn_s;
        // No underflow: `Trajectory::new` refuses an empty list of headings.
        let last = self.headings_deg.len() - 1;
        let t = t.clamp(0.0, self.duration_s());
        let i = ((t / period).floor() as usize).min(last);
        let into = t - i as f64 * period;
        let heading = self.headings_deg[i];
        if into > self.leg_s {
            // A flat turn to the next heading.
            let next = self.headings_deg[(i + 1).min(last)];
            let progress = ((into - self.leg_s) / self.turn_s).min(1.0);
            let ease = 0.5 * (1.0 - (PI * progress).cos());
            let turned = heading + ease * shorter_way(heading, next);
            return [0.0, 0.0, turned.to_radians()];
        }
        let part_s = self.leg_s / 3.0;
        let part = ((into / part_s).floor() as usize).min(2);
        let s = into - part as f64 * part_s;
        let taper = (PI * s / part_s).sin().powi(2);
        let swing = (TAU * s / self.period_s).sin() * taper;
        let mut angles = [0.0, 0.0, heading.to_radians()];
        angles[part] += (self.amplitude_deg[part] * swing).to_radians();
        angles
    }
}

impl TumbleConfig {
    /// Ten minutes at 7.3, 11.9 and 4.1 °/s (about lab z, bar y, bar x).
    pub fn hand_tumble() -> Self {
        TumbleConfig {
            duration_s: 600.0,
            rates_deg_per_s: [7.3, 11.9, 4.1],
        }
    }
}

/// A checked motion, ready to be sampled.
#[derive(Clone, Debug)]
pub(crate) enum Trajectory {
    StopAndGo(Schedule),
    Tumble(TumbleConfig),
    Airborne(AirborneConfig),
}

impl Trajectory {
    pub(crate) fn new(motion: &Motion, turntable: &TurntableConfig) -> Result<Self> {
        let trajectory = match motion {
            Motion::Turntable => Trajectory::StopAndGo(Schedule::new(turntable)?),
            Motion::Tumble(c) => {
                positive("motion.Tumble.duration_s", c.duration_s)?;
                each_finite("motion.Tumble.rates_deg_per_s", &c.rates_deg_per_s)?;
                if c.rates_deg_per_s.iter().filter(|r| r.abs() > 0.0).count() < 2 {
                    return Err(SimError::invalid(
                        "motion.Tumble.rates_deg_per_s",
                        "turns about fewer than two axes, which cannot cover the sphere; give two or three non-zero rates",
                    ));
                }
                Trajectory::Tumble(c.clone())
            }
            Motion::Airborne(c) => {
                if c.headings_deg.is_empty() {
                    return Err(SimError::NoAttitudes {
                        parameter: "motion.Airborne.headings_deg".into(),
                    });
                }
                each_finite("motion.Airborne.headings_deg", &c.headings_deg)?;
                positive("motion.Airborne.leg_s", c.leg_s)?;
                non_negative("motion.Airborne.turn_s", c.turn_s)?;
                each_finite("motion.Airborne.amplitude_deg", &c.amplitude_deg)?;
                positive("motion.Airborne.period_s", c.period_s)?;
                Trajectory::Airborne(c.clone())
            }
        };
        finite("motion: the session's duration", trajectory.duration_s())?;
        Ok(trajectory)
    }

    /// From the start to the end of the motion, s.
    pub(crate) fn duration_s(&self) -> f64 {
        match self {
            Trajectory::StopAndGo(s) => s.duration_s(),
            Trajectory::Tumble(c) => c.duration_s,
            Trajectory::Airborne(c) => c.duration_s(),
        }
    }

    /// The turntable's program, when the motion has dwells.
    pub(crate) fn schedule(&self) -> Option<&Schedule> {
        match self {
            Trajectory::StopAndGo(s) => Some(s),
            _ => None,
        }
    }

    /// The bar-to-lab rotation at vector time `t`, s.
    pub(crate) fn bar_to_lab_at(&self, t: f64) -> Mat3 {
        match self {
            Trajectory::StopAndGo(s) => s.bar_to_lab_at(t),
            Trajectory::Tumble(c) => {
                let [z, y, x] = c.rates_deg_per_s.map(|r| (r * t).to_radians());
                mat_mul(&mat_mul(&rot_z(z), &rot_y(y)), &rot_x(x))
            }
            Trajectory::Airborne(c) => {
                let [roll, pitch, heading] = c.angles_rad_at(t);
                mat_mul(&mat_mul(&rot_z(heading), &rot_y(pitch)), &rot_x(roll))
            }
        }
    }
}

impl Motion {
    /// The same motion stretched in time by `factor` (rates kept, legs and turns lengthened).
    pub(crate) fn stretched(&mut self, factor: f64) {
        match self {
            Motion::Turntable => {}
            Motion::Tumble(c) => c.duration_s *= factor,
            Motion::Airborne(c) => {
                c.leg_s *= factor;
                c.turn_s *= factor;
            }
        }
    }
}

fn rot_x(angle_rad: f64) -> Mat3 {
    axis_angle(&[1.0, 0.0, 0.0], angle_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_model::linalg::{mat_t_vec, mat_vec, transpose};

    fn turntable() -> TurntableConfig {
        LabConfig::default_gradiometer().turntable
    }

    /// Eigenvalues (ascending) of `Σ d dᵀ / n` over the bar-frame field directions every 0.5 s.
    fn direction_eigenvalues(config: &LabConfig) -> [f64; 3] {
        let t = Trajectory::new(&config.motion, &config.turntable).unwrap();
        let u = config.ambient.direction_lab();
        let n = (t.duration_s() / 0.5) as usize;
        let mut m = [[0.0; 3]; 3];
        for k in 0..n {
            let d = mat_t_vec(&t.bar_to_lab_at(k as f64 * 0.5), &u);
            for i in 0..3 {
                for j in 0..3 {
                    m[i][j] += d[i] * d[j] / n as f64;
                }
            }
        }
        symmetric_eigenvalues(m)
    }

    /// Eigenvalues of a symmetric 3×3 matrix, ascending.
    fn symmetric_eigenvalues(a: Mat3) -> [f64; 3] {
        let mut e = crate::lab::tests::symmetric_eigenvalues(a);
        e.sort_by(f64::total_cmp);
        e
    }

    #[test]
    fn the_embedded_config_is_the_continuous_gradiometer() {
        let config = LabConfig::from_ron_str(LAB_CONTINUOUS_RON).unwrap();
        assert_eq!(config, LabConfig::continuous_gradiometer());
        assert_eq!(config.duration_s().unwrap(), 600.0);
        assert_eq!(config.samples_per_probe().unwrap(), 15_000);
        let short = config.with_samples_per_probe(5000);
        assert_eq!(short.samples_per_probe().unwrap(), 5000);
        let air = LabConfig::airborne_gradiometer().with_samples_per_probe(2850);
        assert_eq!(air.duration_s().unwrap(), 114.0);
    }

    /// The tumble fills the sphere (a uniform cover gives 1/3 each); the airborne pattern sees
    /// the field on a wobbling cone about the vertical: its smallest eigenvalue is well below.
    #[test]
    fn the_tumble_covers_the_sphere_and_the_flight_does_not() {
        let tumble = direction_eigenvalues(&LabConfig::continuous_gradiometer());
        let air = direction_eigenvalues(&LabConfig::airborne_gradiometer());
        println!("bar-frame direction eigenvalues: tumble {tumble:.3?}, airborne {air:.3?}");
        assert!(tumble.iter().all(|&e| e > 0.25), "{tumble:?}");
        assert!(air[0] < 0.15 && air[2] > 0.5, "{air:?}");
    }

    fn max_step_rad(trajectory: &Trajectory, dt: f64) -> f64 {
        let steps = (trajectory.duration_s() / dt) as usize;
        let mut previous = trajectory.bar_to_lab_at(0.0);
        let mut worst: f64 = 0.0;
        for k in 1..=steps {
            let r = trajectory.bar_to_lab_at(k as f64 * dt);
            let d = mat_mul(&r, &transpose(&previous));
            let angle = ((d[0][0] + d[1][1] + d[2][2] - 1.0) / 2.0)
                .clamp(-1.0, 1.0)
                .acos();
            worst = worst.max(angle);
            previous = r;
        }
        worst
    }

    #[test]
    fn continuous_motions_do_not_jump() {
        for motion in [
            Motion::Tumble(TumbleConfig::hand_tumble()),
            Motion::Airborne(AirborneConfig::compensation_pattern()),
        ] {
            let t = Trajectory::new(&motion, &turntable()).unwrap();
            assert!(t.schedule().is_none());
            // Tumble: |ω| up to ≈ 16.5 °/s (the three rates add); airborne: a 15° sine of 8 s
            // peaks at ≈ 11.8 °/s, turns of 90° in 30 s at 7.4 °/s: never 1° in 40 ms.
            let step = max_step_rad(&t, 0.04);
            assert!(step < 1_f64.to_radians(), "{motion:?}: {step}");
        }
        assert_eq!(
            Trajectory::new(
                &Motion::Airborne(AirborneConfig::compensation_pattern()),
                &turntable()
            )
            .unwrap()
            .duration_s(),
            570.0
        );
    }

    #[test]
    fn airborne_legs_hold_their_heading_within_the_manoeuvres() {
        let c = AirborneConfig::compensation_pattern();
        let t = Trajectory::Airborne(c.clone());
        for (i, heading) in c.headings_deg.iter().enumerate() {
            let start = i as f64 * (c.leg_s + c.turn_s);
            let mut peak = [0.0f64; 3];
            for k in 0..=1200 {
                let a = c.angles_rad_at(start + k as f64 * c.leg_s / 1200.0);
                peak[0] = peak[0].max(a[0].abs());
                peak[1] = peak[1].max(a[1].abs());
                peak[2] = peak[2].max((a[2] - heading.to_radians()).abs());
            }
            for p in peak {
                assert!((p.to_degrees() - 15.0).abs() < 0.5, "{peak:?}");
            }
            // The nose (bar x) points along the heading at the start of the leg.
            let nose = mat_vec(&t.bar_to_lab_at(start), &[1.0, 0.0, 0.0]);
            let (s, co) = heading.to_radians().sin_cos();
            assert!((nose[0] - co).abs() < 1e-12 && (nose[1] - s).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_motions_are_refused_by_name() {
        let expect = |motion: Motion, needle: &str| {
            let err = Trajectory::new(&motion, &turntable())
                .unwrap_err()
                .to_string();
            assert!(err.contains(needle), "{err:?} should mention {needle:?}");
        };
        let mut tumble = TumbleConfig::hand_tumble();
        tumble.rates_deg_per_s = [0.0, 5.0, 0.0];
        expect(Motion::Tumble(tumble.clone()), "two or three");
        tumble.duration_s = f64::NAN;
        expect(Motion::Tumble(tumble), "motion.Tumble.duration_s");
        let mut air = AirborneConfig::compensation_pattern();
        air.period_s = 0.0;
        expect(Motion::Airborne(air.clone()), "motion.Airborne.period_s");
        air.headings_deg.clear();
        expect(Motion::Airborne(air), "motion.Airborne.headings_deg");
    }
}
