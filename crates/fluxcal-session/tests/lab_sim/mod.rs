//! A small simulator of a laboratory calibration session, for the timing and plateau tests only:
//! a two-axis turntable stepping through attitudes (dwell, smooth move, dwell, …), synchronous
//! fluxgate probes with known error models, and a slow scalar reference on its own clock.
#![allow(dead_code)]

use std::f64::consts::PI;
use std::path::PathBuf;

use fluxcal_model::ErrorModel;
use fluxcal_session::{
    PlateauSpec, ProbeStream, ReferenceStream, SensorSpec, Session, SessionSpec, TimingSpec,
    VectorSource, VectorStream,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// What to simulate.
#[derive(Clone, Debug)]
pub struct LabConfig {
    pub seed: u64,
    /// Number of turntable attitudes (dwells).
    pub attitudes: usize,
    /// Dwell length, uniform in this range, s.
    pub dwell_s: (f64, f64),
    /// Move length, uniform in this range, s.
    pub move_s: (f64, f64),
    /// Fluxgate sample rate, Hz.
    pub rate_hz: f64,
    /// Fluxgate noise per component, nT.
    pub vector_noise_nt: f64,
    /// Reference sample period, s.
    pub reference_period_s: f64,
    /// Reference noise, nT.
    pub reference_noise_nt: f64,
    /// True clock offset: a reference sample stamped t_ref was taken at vector time t_ref − offset.
    pub clock_offset_s: f64,
    /// Amplitude of the slow (10–20 min) drift of the ambient magnitude, nT.
    pub slow_drift_nt: f64,
    /// Amplitude of each of three faster (20–90 s) variations of the ambient magnitude, nT.
    pub fast_variation_nt: f64,
    /// Error model of each probe.
    pub probes: Vec<ErrorModel>,
    /// Reference starts this long after the vector stream and stops this long before its end, s.
    pub reference_margin_s: f64,
}

impl Default for LabConfig {
    fn default() -> Self {
        LabConfig {
            seed: 1,
            attitudes: 50,
            dwell_s: (10.0, 20.0),
            move_s: (3.0, 5.0),
            rate_hz: 25.0,
            vector_noise_nt: 0.2,
            reference_period_s: 2.0,
            reference_noise_nt: 0.3,
            clock_offset_s: 1.3,
            slow_drift_nt: 3.0,
            fast_variation_nt: 1.0,
            probes: vec![probe_a(), probe_b()],
            reference_margin_s: 5.0,
        }
    }
}

pub fn probe_a() -> ErrorModel {
    ErrorModel {
        scale: [1.012, 0.994, 1.003],
        theta_rad: [0.0021, -0.0012, 0.0017],
        offset_nt: [35.0, -22.0, 14.0],
    }
}

pub fn probe_b() -> ErrorModel {
    ErrorModel {
        scale: [0.991, 1.007, 0.998],
        theta_rad: [-0.0015, 0.0025, -0.0008],
        offset_nt: [-18.0, 41.0, -9.0],
    }
}

/// The ambient magnitude's variation, nT, as a function of true (vector-clock) time.
#[derive(Clone, Debug)]
pub struct Drift {
    terms: Vec<(f64, f64, f64)>, // (amplitude nT, period s, phase rad)
}

impl Drift {
    pub fn at(&self, t_s: f64) -> f64 {
        self.terms
            .iter()
            .map(|&(a, p, phi)| a * (2.0 * PI * t_s / p + phi).sin())
            .sum()
    }
}

/// A simulated session and its truth.
pub struct LabSession {
    pub session: Session,
    /// The true static intervals [start, end] of the turntable, s (vector clock).
    pub dwells: Vec<(f64, f64)>,
    /// Mean ambient magnitude, nT.
    pub ambient_nt: f64,
    pub drift: Drift,
    pub config: LabConfig,
}

impl LabSession {
    /// The true ambient magnitude at vector time `t_s`, nT.
    pub fn true_magnitude_nt(&self, t_s: f64) -> f64 {
        self.ambient_nt + self.drift.at(t_s)
    }
}

const AMBIENT_NT: [f64; 3] = [21_000.0, 1_500.0, 43_000.0];

pub fn simulate(config: &LabConfig) -> LabSession {
    let mut rng = StdRng::seed_from_u64(config.seed);
    let slow = (
        config.slow_drift_nt,
        rng.random_range(600.0..1200.0),
        rng.random_range(0.0..2.0 * PI),
    );
    let mut terms = vec![slow];
    for _ in 0..3 {
        terms.push((
            config.fast_variation_nt,
            rng.random_range(20.0..90.0),
            rng.random_range(0.0..2.0 * PI),
        ));
    }
    let drift = Drift { terms };
    let ambient_nt = norm(&AMBIENT_NT);
    let direction = AMBIENT_NT.map(|c| c / ambient_nt);

    // Schedule: dwell, move, dwell, …, dwell.
    let attitudes = turntable_attitudes(config.attitudes);
    let mut dwells = Vec::new();
    let mut moves = Vec::new();
    let mut t = 0.0;
    for i in 0..attitudes.len() {
        let dwell = rng.random_range(config.dwell_s.0..=config.dwell_s.1);
        dwells.push((t, t + dwell));
        t += dwell;
        if i + 1 < attitudes.len() {
            let length = rng.random_range(config.move_s.0..=config.move_s.1);
            moves.push((t, t + length));
            t += length;
        }
    }
    let end_s = t;
    let attitude_at = |t: f64| -> [f64; 4] {
        // Inside move k: smoothstep slerp from attitude k to k+1; otherwise the current dwell's.
        for (k, &(a, b)) in moves.iter().enumerate() {
            if t > a && t < b {
                let u = (t - a) / (b - a);
                return slerp(&attitudes[k], &attitudes[k + 1], u * u * (3.0 - 2.0 * u));
            }
        }
        let k = dwells.iter().rposition(|&(a, _)| a <= t).unwrap_or(0);
        attitudes[k]
    };

    let vector_noise = Normal::new(0.0, config.vector_noise_nt).unwrap();
    let n = (end_s * config.rate_hz).floor() as usize + 1;
    let time_s: Vec<f64> = (0..n).map(|i| i as f64 / config.rate_hz).collect();
    // Probe 0 defines the bar frame; the others are mounted a few mrad off.
    let mounts: Vec<[f64; 4]> = (0..config.probes.len())
        .map(|p| axis_angle(&[0.3, -0.5, 0.8], 0.004 * p as f64))
        .collect();
    let mut fields: Vec<Vec<[f64; 3]>> = vec![Vec::with_capacity(n); config.probes.len()];
    for &t in &time_s {
        let magnitude = ambient_nt + drift.at(t);
        let lab = direction.map(|c| c * magnitude);
        let body = rotate(&conjugate(&attitude_at(t)), &lab);
        for (p, model) in config.probes.iter().enumerate() {
            let bt = rotate(&conjugate(&mounts[p]), &body);
            let bm = model.measure(&bt);
            fields[p].push(bm.map(|c| c + vector_noise.sample(&mut rng)));
        }
    }
    let probes: Vec<ProbeStream> = fields
        .into_iter()
        .enumerate()
        .map(|(p, field_nt)| ProbeStream {
            name: format!("probe{p}"),
            position_m: [0.0, 0.0, 0.5 * p as f64],
            field_nt,
        })
        .collect();

    // Reference: true epochs on the vector clock, off its grid; stamped t + offset.
    let reference_noise = Normal::new(0.0, config.reference_noise_nt).unwrap();
    let mut reference = ReferenceStream::default();
    let mut t_true = config.reference_margin_s + 0.37;
    while t_true <= end_s - config.reference_margin_s {
        reference.time_s.push(t_true + config.clock_offset_s);
        reference
            .field_nt
            .push(ambient_nt + drift.at(t_true) + reference_noise.sample(&mut rng));
        t_true += config.reference_period_s;
    }

    let sensors = probes
        .iter()
        .map(|p| SensorSpec {
            name: p.name.clone(),
            x: format!("{}_x", p.name),
            y: format!("{}_y", p.name),
            z: format!("{}_z", p.name),
            position: p.position_m,
        })
        .collect();
    let spec = SessionSpec {
        vector: VectorSource {
            path: "sim.csv".into(),
            time: "t".into(),
            units: None,
        },
        scalar: None,
        sensors,
        timing: TimingSpec::default(),
        plateaus: PlateauSpec::default(),
        reference_sensor: None,
        sensor: None,
    };
    let session = Session {
        spec,
        base_dir: PathBuf::new(),
        vector: VectorStream { time_s, probes },
        reference: Some(reference),
    };
    LabSession {
        session,
        dwells,
        ambient_nt,
        drift,
        config: config.clone(),
    }
}

/// Attitudes of a two-axis turntable: azimuth about the lab z axis, then tilt about the rotated x.
fn turntable_attitudes(count: usize) -> Vec<[f64; 4]> {
    let tilts_deg = [-60.0, -25.0, 10.0, 45.0, 80.0];
    let per_tilt = count.div_ceil(tilts_deg.len()).max(1);
    (0..count)
        .map(|i| {
            let tilt = tilts_deg[(i / per_tilt) % tilts_deg.len()] * PI / 180.0;
            let az =
                (i % per_tilt) as f64 * 2.0 * PI / per_tilt as f64 + 0.1 * (i / per_tilt) as f64;
            multiply(
                &axis_angle(&[0.0, 0.0, 1.0], az),
                &axis_angle(&[1.0, 0.0, 0.0], tilt),
            )
        })
        .collect()
}

fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn axis_angle(axis: &[f64; 3], angle: f64) -> [f64; 4] {
    let s = (0.5 * angle).sin() / norm(axis);
    [(0.5 * angle).cos(), axis[0] * s, axis[1] * s, axis[2] * s]
}

fn multiply(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn conjugate(q: &[f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// Rotates `v` by unit quaternion `q`: q v q*.
fn rotate(q: &[f64; 4], v: &[f64; 3]) -> [f64; 3] {
    let p = multiply(&multiply(q, &[0.0, v[0], v[1], v[2]]), &conjugate(q));
    [p[1], p[2], p[3]]
}

fn slerp(a: &[f64; 4], b: &[f64; 4], u: f64) -> [f64; 4] {
    let mut dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let b = if dot < 0.0 {
        dot = -dot;
        b.map(|c| -c)
    } else {
        *b
    };
    if dot > 0.9995 {
        let q: [f64; 4] = std::array::from_fn(|i| a[i] + u * (b[i] - a[i]));
        let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        return q.map(|c| c / n);
    }
    let omega = dot.clamp(-1.0, 1.0).acos();
    let (wa, wb) = (
        ((1.0 - u) * omega).sin() / omega.sin(),
        (u * omega).sin() / omega.sin(),
    );
    std::array::from_fn(|i| wa * a[i] + wb * b[i])
}
