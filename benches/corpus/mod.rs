//! The solver corpus: calibration problems with their truth, generated from fixed seeds (nothing
//! large in git), and the real recordings of tests/data/real with the independent fit's residual
//! as the bar. `benches/solvers.rs` times every method on every case; `examples/solver_table.rs`
//! prints their accuracy (docs/solvers.md).
#![allow(dead_code)] // the bench and the example use different parts

use std::path::PathBuf;

use fluxcal::ErrorModel;
use fluxcal::model::Units;
use fluxcal::read::{PairedColumns, read_paired_in};
use fluxcal::sim::{LabConfig, PaperConfig, simulate_lab, simulate_paper};
use fluxcal::solve::solver::Problem;
use fluxcal::solve::{FitOptions, Reference, Samples, SensorProfile};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::common::{paired_in, truth};

/// What a case's estimate is judged against.
#[derive(Clone, Debug)]
pub enum Truth {
    /// The model the data were simulated with.
    Model(ErrorModel),
    /// A real recording: the independent fit's rms residual (the file's units), the bar.
    IndependentRms(f64),
}

/// One calibration problem.
pub struct Case {
    /// Short name for the tables.
    pub name: &'static str,
    /// What it tests.
    pub about: &'static str,
    pub vector_nt: Vec<[f64; 3]>,
    pub reference_nt: Vec<f64>,
    /// A constant reference (one known field) instead of `reference_nt`.
    pub constant_nt: Option<f64>,
    pub cluster: Option<Vec<u32>>,
    pub truth: Truth,
    /// The sensor class whose plausibility limits apply.
    pub profile: SensorProfile,
}

impl Case {
    /// The problem every method is given: unweighted, the profile's limits.
    pub fn problem(&self) -> Problem<'_> {
        let reference = match self.constant_nt {
            Some(c) => Reference::Constant(c),
            None => Reference::PerSample(&self.reference_nt),
        };
        Problem {
            samples: Samples {
                vector_nt: &self.vector_nt,
                reference,
                cluster: self.cluster.as_deref(),
                temperature_c: None,
            },
            weights: None,
            options: FitOptions {
                plausibility: Some(self.profile.plausibility()),
                ..FitOptions::default()
            },
        }
    }
}

fn generated(
    name: &'static str,
    about: &'static str,
    data: crate::common::Paired,
    model: ErrorModel,
) -> Case {
    Case {
        name,
        about,
        vector_nt: data.vector_nt,
        reference_nt: data.reference_nt,
        constant_nt: None,
        cluster: None,
        truth: Truth::Model(model),
        profile: SensorProfile::Fluxgate,
    }
}

fn paper(name: &'static str, about: &'static str, vector_noise_nt: f64) -> Case {
    let config = PaperConfig {
        vector_noise_nt,
        seed: 23,
        ..PaperConfig::table1()
    };
    let sim = simulate_paper(&config).expect("Table 1 is a valid configuration");
    Case {
        name,
        about,
        vector_nt: sim.vector_nt,
        reference_nt: sim.reference_nt,
        constant_nt: Some(config.field_nt),
        cluster: None,
        truth: Truth::Model(sim.truth),
        profile: SensorProfile::Fluxgate,
    }
}

/// A MEMS-class sensor: offsets comparable to the field, gains off by per cent.
pub fn mems_model() -> ErrorModel {
    ErrorModel {
        scale: [1.05, 0.96, 1.02],
        theta: [0.03, -0.02, 0.015],
        offset: [12_000.0, -35_000.0, 8_000.0],
    }
}

/// The generated cases.
pub fn generated_cases() -> Vec<Case> {
    let field = |_: usize, _: usize| 50_000.0;
    let mut cases = vec![
        paper("table1-exact", "the paper's Table 1, noise-free", 0.0),
        paper("table1-noisy", "Table 1 with 1 nT per axis", 1.0),
        generated(
            "drifting-ref",
            "field ramping 49 000 → 51 000 nT, the reference follows",
            paired_in(
                400,
                &truth(),
                0.5,
                101,
                &|i, n| 49_000.0 + 2_000.0 * i as f64 / n as f64,
                1.0,
            ),
            truth(),
        ),
        spikes(),
        generated(
            "near-coplanar",
            "directions within ±11.5° of the x–y plane",
            paired_in(400, &truth(), 0.5, 103, &field, 0.2),
            truth(),
        ),
        two_cones(),
        Case {
            profile: SensorProfile::Mems,
            ..generated(
                "mems-offsets",
                "offsets up to 0.7 × the field, gains off by 5 %, 100 nT noise",
                paired_in(1_000, &mems_model(), 100.0, 105, &field, 1.0),
                mems_model(),
            )
        },
    ];
    cases.extend(lab_cases());
    cases
}

/// 2 % of the readings hit by a 500 nT spike on one axis.
fn spikes() -> Case {
    let mut data = paired_in(500, &truth(), 0.5, 102, &|_, _| 50_000.0, 1.0);
    let mut rng = StdRng::seed_from_u64(1102);
    for v in &mut data.vector_nt {
        if rng.random::<f64>() < 0.02 {
            let axis = rng.random_range(0..3);
            v[axis] += if rng.random::<bool>() { 500.0 } else { -500.0 };
        }
    }
    generated(
        "spikes",
        "2 % of the readings with a ±500 nT spike",
        data,
        truth(),
    )
}

/// Directions on two cones: a turntable axis at two tilts (the gate's `TwoCones`).
fn two_cones() -> Case {
    let model = truth();
    let mut vector_nt = Vec::new();
    for (tilt, half_angle) in [(0.0f64, 60.0f64), (35.0, 60.0)] {
        let (st, ct) = tilt.to_radians().sin_cos();
        let (sb, cb) = half_angle.to_radians().sin_cos();
        for k in 0..60 {
            let phi = std::f64::consts::TAU * k as f64 / 60.0;
            // The cone about z, then the axis tilted about x.
            let d = [sb * phi.cos(), sb * phi.sin(), cb];
            let d = [d[0], ct * d[1] - st * d[2], st * d[1] + ct * d[2]];
            vector_nt.push(model.measure(&d.map(|x| 50_000.0 * x)));
        }
    }
    let n = vector_nt.len();
    Case {
        name: "two-cones",
        about: "a turntable axis at two tilts: 120 directions on two cones",
        vector_nt,
        reference_nt: vec![50_000.0; n],
        constant_nt: None,
        cluster: None,
        truth: Truth::Model(model),
        profile: SensorProfile::Fluxgate,
    }
}

/// The first probe of the simulated laboratory sessions: the default gradiometer's plateau rows
/// and the continuously tumbled gradiometer's samples, as the pipeline prepares them.
fn lab_cases() -> Vec<Case> {
    let sessions = [
        (
            "lab-plateaus",
            "the default lab session's plateau rows (first probe)",
            LabConfig::default_gradiometer().with_seed(2026),
        ),
        (
            "continuous",
            "a continuously tumbled gradiometer, every sample (first probe)",
            LabConfig::continuous_gradiometer()
                .with_samples_per_probe(2_500)
                .with_seed(2026),
        ),
    ];
    sessions
        .into_iter()
        .map(|(name, about, config)| {
            let sim = simulate_lab(&config).expect("a valid lab configuration");
            let spec = &sim.session.spec;
            let rows =
                fluxcal::prep::prepare_fit_samples(&sim.session, &spec.timing, &spec.plateaus)
                    .expect("the simulated session prepares");
            let probe = rows.probes.into_iter().next().expect("one probe at least");
            Case {
                name,
                about,
                vector_nt: probe.vector_nt,
                reference_nt: probe.reference_nt,
                constant_nt: None,
                cluster: probe.cluster,
                truth: Truth::Model(sim.truth.probes[0].model),
                profile: SensorProfile::Fluxgate,
            }
        })
        .collect()
}

/// The real recordings of tests/data/real and the independent fit's rms after calibration
/// (tests/data/real/README.md), in the file's units.
pub const REAL: [(&str, &str, f64); 4] = [
    ("real-broad", "broad_02_slow_rotation_avg10.csv", 546.8),
    ("real-ck", "ck_acc_mag_log.csv", 387.9),
    ("real-bazhin", "bazhin_mag_out_counts.csv", 3.55),
    ("real-broad-full", "broad_02_slow_rotation.csv", 772.5),
];

/// The real recordings, read as `fluxcal fit` reads them (a constant `F` is one known field).
pub fn real_cases() -> Vec<Case> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/real");
    REAL.iter()
        .map(|&(name, file, bar)| {
            let units = if file.contains("counts") {
                Units::Counts
            } else {
                Units::NanoTesla
            };
            let columns = PairedColumns {
                x: "x".into(),
                y: "y".into(),
                z: "z".into(),
                reference: Some("F".into()),
                temperature: None,
            };
            let table = read_paired_in(&dir.join(file), &columns, false, units)
                .unwrap_or_else(|e| panic!("{file}: {e}"));
            let reference_nt = table.reference_nt.expect("an F column");
            let constant_nt = match fluxcal::column_reference(&reference_nt) {
                Reference::Constant(c) => Some(c),
                Reference::PerSample(_) => None,
            };
            Case {
                name,
                about: file,
                vector_nt: table.vector_nt,
                reference_nt,
                constant_nt,
                cluster: None,
                truth: Truth::IndependentRms(bar),
                profile: SensorProfile::Mems,
            }
        })
        .collect()
}

/// Every case: the generated ones, then the real recordings.
pub fn all_cases() -> Vec<Case> {
    let mut cases = generated_cases();
    cases.extend(real_cases());
    cases
}
