//! Data shared by the benches: a seeded generator of paired samples, the sizes, and the
//! accuracy measures printed next to the timings.
//!
//! The generator is the same model as `benches/gen_paired.py` (which writes the CSV for the
//! whole-process runs): uniformly distributed directions in a 50 000 nT field that drifts by a
//! few nT, read by a sensor with the errors of [`truth`], 0.1 nT Gaussian noise on each vector
//! axis, and a noise-free per-sample reference.
#![allow(dead_code)] // each bench uses part of this module

use fluxcal::ErrorModel;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// The sample counts every bench is run at.
pub const SIZES: [usize; 4] = [1_000, 10_000, 100_000, 1_000_000];

/// Per-axis noise of the simulated readings, nT.
pub const NOISE_NT: f64 = 0.1;

/// The fixed seed of every generated data set.
pub const SEED: u64 = 20_240_611;

/// The sensor behind the generated readings: errors of the size a real fluxgate has
/// (the seed paper's Table 1 scaled to a 50 000 nT field).
pub fn truth() -> ErrorModel {
    ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    }
}

/// `n` paired samples: readings (nT) and the reference magnitude (nT) at each.
pub struct Paired {
    pub vector_nt: Vec<[f64; 3]>,
    pub reference_nt: Vec<f64>,
}

/// Generates `n` paired samples with the fixed seed.
pub fn paired(n: usize) -> Paired {
    paired_with(n, &truth(), NOISE_NT, SEED)
}

/// Generates `n` paired samples of `model` with `noise_nt` per vector axis.
pub fn paired_with(n: usize, model: &ErrorModel, noise_nt: f64, seed: u64) -> Paired {
    // The ambient field drifts by ±3 nT over the record (as in the laboratory simulation).
    let drift =
        |i: usize, n: usize| 50_000.0 + 3.0 * (std::f64::consts::TAU * i as f64 / n as f64).sin();
    paired_in(n, model, noise_nt, seed, &drift, 1.0)
}

/// [`paired_with`] in the field `field_nt(i, n)` at sample `i` of `n`, with the
/// directions' z component uniform in `±max_z` (1: the whole sphere; less: a band about the
/// sensor's x–y plane).
pub fn paired_in(
    n: usize,
    model: &ErrorModel,
    noise_nt: f64,
    seed: u64,
    field_nt: &dyn Fn(usize, usize) -> f64,
    max_z: f64,
) -> Paired {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, noise_nt).expect("a finite, non-negative noise");
    let mut vector_nt = Vec::with_capacity(n);
    let mut reference_nt = Vec::with_capacity(n);
    for i in 0..n {
        // A uniform direction on the sphere (or its band |z| ≤ max_z).
        let z: f64 = max_z * (2.0 * rng.random::<f64>() - 1.0);
        let phi = std::f64::consts::TAU * rng.random::<f64>();
        let r = (1.0 - z * z).sqrt();
        let f = field_nt(i, n);
        let bt = [f * r * phi.cos(), f * r * phi.sin(), f * z];
        let mut bm = model.measure(&bt);
        for x in &mut bm {
            *x += noise.sample(&mut rng);
        }
        vector_nt.push(bm);
        reference_nt.push(f);
    }
    Paired {
        vector_nt,
        reference_nt,
    }
}

/// Largest absolute errors of an estimate against `truth()`: scale (ppm), angles (µrad),
/// offsets (nT).
pub fn parameter_errors(estimate: &ErrorModel) -> [f64; 3] {
    let t = truth();
    let max = |a: [f64; 3], b: [f64; 3], unit: f64| {
        (0..3)
            .map(|i| (a[i] - b[i]).abs() * unit)
            .fold(0.0, f64::max)
    };
    [
        max(estimate.scale, t.scale, 1e6),
        max(estimate.theta, t.theta, 1e6),
        max(estimate.offset, t.offset, 1.0),
    ]
}

/// A label for a sample count: `1e3`, `1e4`, ...
pub fn label(n: usize) -> String {
    format!("1e{}", (n as f64).log10().round() as i32)
}

/// The four probes of the simulated surveys: the error models of the default laboratory session.
pub fn survey_models() -> Vec<(String, ErrorModel, [f64; 3])> {
    fluxcal::sim::LabConfig::default_gradiometer()
        .probes
        .into_iter()
        .map(|p| (p.name, p.model, p.position_m))
        .collect()
}

/// A survey of `n` epochs of four probes: time (s) and each probe's readings.
pub struct Survey {
    pub time_s: Vec<f64>,
    pub probes: Vec<Vec<[f64; 3]>>,
}

/// Generates a survey of `n` epochs at 100 Hz (fixed seed; probe i uses seed `SEED + i`).
pub fn survey(n: usize) -> Survey {
    let probes = survey_models()
        .iter()
        .enumerate()
        .map(|(i, (_, model, _))| paired_with(n, model, NOISE_NT, SEED + i as u64).vector_nt)
        .collect();
    Survey {
        time_s: (0..n).map(|i| i as f64 * 0.01).collect(),
        probes,
    }
}

/// The calibration of the four survey probes (each fitted on 10⁴ generated samples), with a
/// small alignment rotation on the non-reference probes so the corrector's matrix is full.
pub fn survey_calibration() -> fluxcal::CalibrationFile {
    calibration_for(survey_models())
}

/// The calibration of `models` (each fitted on 10⁴ generated samples), as [`survey_calibration`].
pub fn calibration_for(models: Vec<(String, ErrorModel, [f64; 3])>) -> fluxcal::CalibrationFile {
    use fluxcal::solve::{FitOptions, Reference, Samples};
    let sensors = models
        .into_iter()
        .enumerate()
        .map(|(i, (name, model, position))| {
            let data = paired_with(10_000, &model, NOISE_NT, SEED + 100 + i as u64);
            let samples = Samples {
                vector_nt: &data.vector_nt,
                reference: Reference::PerSample(&data.reference_nt),
                cluster: None,
                temperature_c: None,
            };
            let f = fluxcal::fit(&samples, &FitOptions::default()).expect("a determined fit");
            let mut entry = fluxcal::calibration_entry(name, &f);
            entry.position = Some(position);
            if i > 0 {
                let a = 1e-3 * i as f64; // rad, about z then x
                let (s, c) = a.sin_cos();
                entry.alignment = Some([[c, -s, 0.0], [s * c, c * c, -s], [s * s, s * c, c]]);
                entry.alignment_sigma_rad = Some(1e-5);
            }
            entry
        })
        .collect();
    fluxcal::CalibrationFile {
        sensors,
        reference_sensor: Some("p1".into()),
        session_date: None,
    }
}

/// Writes the survey as `survey.parquet` (columns `t`, `p1_x` … `p4_z`) and its session
/// description `survey.ron` (no scalar reference) into `dir`; returns the description's path.
pub fn write_survey(dir: &std::path::Path, survey: &Survey) -> std::path::PathBuf {
    use fluxcal::prep::{SensorSpec, SessionSpec, VectorSource};
    use fluxcal::read::write_parquet;
    let models = survey_models();
    let mut names = vec!["t".to_string()];
    let mut values: Vec<Vec<f64>> = vec![survey.time_s.clone()];
    for ((name, _, _), readings) in models.iter().zip(&survey.probes) {
        for (c, axis) in ["x", "y", "z"].iter().enumerate() {
            names.push(format!("{name}_{axis}"));
            values.push(readings.iter().map(|v| v[c]).collect());
        }
    }
    let columns: Vec<(&str, &[f64])> = names
        .iter()
        .map(String::as_str)
        .zip(values.iter().map(Vec::as_slice))
        .collect();
    std::fs::create_dir_all(dir).expect("a writable directory");
    write_parquet(&dir.join("survey.parquet"), &columns).expect("the survey is written");
    let spec = SessionSpec {
        vector: VectorSource {
            path: "survey.parquet".into(),
            time: "t".into(),
            units: None,
        },
        skip_invalid: false,
        date: None,
        temperatures: None,
        thermal: None,
        scalar: None,
        sensors: models
            .iter()
            .map(|(name, _, position)| SensorSpec {
                name: name.clone(),
                x: format!("{name}_x"),
                y: format!("{name}_y"),
                z: format!("{name}_z"),
                position: *position,
                temperature: None,
            })
            .collect(),
        timing: Default::default(),
        plateaus: Default::default(),
        reference_sensor: None,
        sensor: None,
    };
    let path = dir.join("survey.ron");
    let text = ron::ser::to_string_pretty(&spec, ron::ser::PrettyConfig::default())
        .expect("the description serialises");
    std::fs::write(&path, text).expect("the description is written");
    path
}

/// The sixteen probes of `configs/lab-gradiometer-16.ron`: name, error model, position (m).
pub fn lab16_models() -> Vec<(String, ErrorModel, [f64; 3])> {
    fluxcal::sim::LabConfig::from_ron_str(include_str!("../../configs/lab-gradiometer-16.ron"))
        .expect("the 16-probe configuration parses")
        .probes
        .into_iter()
        .map(|p| (p.name, p.model, p.position_m))
        .collect()
}

/// Writes a survey of `epochs` epochs at 100 Hz of `models` as `survey.parquet` (row groups of
/// `fluxcal::read::ROW_GROUP_ROWS`), chunk by chunk so that it never is in memory whole, its
/// description `survey.ron` and its calibration `calibration.json`; returns the description.
/// Chunk k of probe i is drawn with seed `SEED + 1000 k + i`.
pub fn write_survey_streamed(
    dir: &std::path::Path,
    epochs: usize,
    models: &[(String, ErrorModel, [f64; 3])],
) -> std::path::PathBuf {
    use fluxcal::prep::{SensorSpec, SessionSpec, VectorSource};
    use fluxcal::read::TableWriter;
    const CHUNK: usize = 65_536;
    std::fs::create_dir_all(dir).expect("a writable directory");
    let mut names = vec!["t".to_string()];
    for (name, _, _) in models {
        names.extend(["x", "y", "z"].map(|a| format!("{name}_{a}")));
    }
    let path = dir.join("survey.parquet");
    let file = std::fs::File::create(&path).expect("the survey file is created");
    let mut writer = TableWriter::new(file, &path, &names).expect("a Parquet writer");
    for (k, start) in (0..epochs).step_by(CHUNK).enumerate() {
        let rows = CHUNK.min(epochs - start);
        let mut values: Vec<Vec<f64>> =
            vec![(start..start + rows).map(|i| i as f64 * 0.01).collect()];
        for (i, (_, model, _)) in models.iter().enumerate() {
            let seed = SEED + 1000 * k as u64 + i as u64;
            let readings = paired_with(rows, model, NOISE_NT, seed).vector_nt;
            values.extend((0..3).map(|c| readings.iter().map(|v| v[c]).collect()));
        }
        let columns: Vec<&[f64]> = values.iter().map(Vec::as_slice).collect();
        writer.write_chunk(&columns).expect("a chunk is written");
    }
    writer.finish().expect("the survey is complete");
    let spec = SessionSpec {
        vector: VectorSource {
            path: "survey.parquet".into(),
            time: "t".into(),
            units: None,
        },
        skip_invalid: false,
        date: None,
        temperatures: None,
        thermal: None,
        scalar: None,
        sensors: models
            .iter()
            .map(|(name, _, position)| SensorSpec {
                name: name.clone(),
                x: format!("{name}_x"),
                y: format!("{name}_y"),
                z: format!("{name}_z"),
                position: *position,
                temperature: None,
            })
            .collect(),
        timing: Default::default(),
        plateaus: Default::default(),
        reference_sensor: None,
        sensor: None,
    };
    let spec_path = dir.join("survey.ron");
    let text = ron::ser::to_string_pretty(&spec, ron::ser::PrettyConfig::default())
        .expect("the description serialises");
    std::fs::write(&spec_path, text).expect("the description is written");
    calibration_for(models.to_vec())
        .save(&dir.join("calibration.json"), true)
        .expect("the calibration is written");
    spec_path
}

/// Criterion without its plots: the plotters backend needs system fonts and panics
/// (`FontUnavailable`) on a machine without them, as the reference machine is; the timings are
/// printed and saved under `target/criterion` either way.
pub fn criterion() -> criterion::Criterion {
    criterion::Criterion::default().without_plots()
}
