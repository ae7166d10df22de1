//! Not a benchmark: writes the input files of the whole-process measurements in
//! `docs/performance.md`.
//!
//! ```sh
//! cargo bench --bench fixtures -- target/perf
//! ```
//!
//! writes
//! - `DIR/lab/`: the default 4-probe, 50-attitude gradiometer session stretched to 35 000 vector
//!   samples per probe (`LabConfig::default_gradiometer().with_samples_per_probe(35_000)`), as
//!   CSV with `session.ron` (sample mode `Plateaus`, the default) and `session-static.ron` (the
//!   same files, sample mode `StaticSamples`: every static sample is fitted);
//! - `DIR/survey/`: a 4-probe survey of 10⁶ epochs as Parquet (`survey.parquet`, `survey.ron`)
//!   and its calibration `calibration.json`, for `fluxcal apply`.
//!
//! With `--scale` it writes instead the sessions of the scale measurements (issue #12), each as
//! a Parquet vector file, `scalar.csv`, `session.ron` and `truth.ron`, from
//! `configs/lab-gradiometer-16.ron` (16 probes, 250 Hz, 50 attitudes, 70 s dwells, 10 s moves):
//! - `DIR/lab16/`: the whole configuration, 997 500 samples per probe (367 MB);
//! - `DIR/lab{4,8,16}-1e{5,6}/`: its first 4, 8 or 16 probes, stretched to 10⁵ or 10⁶ samples.
//!
//! - `DIR/survey16/`: a 16-probe survey of 10⁷ epochs (Parquet, about 3.9 GB) with its
//!   calibration, for `fluxcal apply` at survey scale.
//!
//! ```sh
//! cargo bench --profile release --bench fixtures -- target/perf --scale
//! cargo bench --profile release --bench fixtures -- target/perf --survey16
//! ```
//!
//! `--decode-only SESSION.ron` reads a session's vector file chunk by chunk (65 536 rows, as
//! `fluxcal apply` does) and does nothing else, printing the time: the decoder's speed that
//! `apply` is measured against.
//!
//! The one-million-row paired CSV of `fluxcal fit` is written by `benches/gen_paired.py`.
//! Run bare (as `cargo bench` does, with only `--bench`), it does nothing.

mod common;

use std::path::PathBuf;

use std::path::Path;

use fluxcal::prep::SampleMode;
use fluxcal::read::{read_spec, write_parquet};
use fluxcal::sim::{LabConfig, VectorFormat, simulate_lab, write_lab_session};

/// The 16-probe configuration of the scale measurements.
const LAB16_RON: &str = include_str!("../configs/lab-gradiometer-16.ron");

fn main() {
    let Some(dir) = std::env::args().skip(1).find(|a| !a.starts_with("--")) else {
        println!("fixtures: nothing to do (give a directory: cargo bench --bench fixtures -- DIR)");
        return;
    };
    let dir = PathBuf::from(dir);
    if std::env::args().any(|a| a == "--decode-only") {
        decode_only(&dir);
        return;
    }
    if std::env::args().any(|a| a == "--scale") {
        write_scale_sessions(&dir);
        return;
    }
    if std::env::args().any(|a| a == "--survey16") {
        let spec = common::write_survey_streamed(
            &dir.join("survey16"),
            10_000_000,
            &common::lab16_models(),
        );
        println!("wrote {} (10^7 epochs, 16 probes)", spec.display());
        return;
    }

    let config = LabConfig::default_gradiometer().with_samples_per_probe(35_000);
    let lab = simulate_lab(&config).expect("a valid configuration");
    let lab_dir = dir.join("lab");
    let session = write_lab_session(&lab_dir, &lab, VectorFormat::Csv).expect("written");
    let mut spec = read_spec(&session).expect("reads back");
    spec.plateaus.mode = SampleMode::StaticSamples;
    let text = ron::ser::to_string_pretty(&spec, ron::ser::PrettyConfig::default())
        .expect("the description serialises");
    std::fs::write(lab_dir.join("session-static.ron"), text).expect("written");
    println!(
        "wrote {} ({} samples per probe, {} probes) and session-static.ron",
        session.display(),
        lab.session.vector.time_s.len(),
        lab.session.vector.probes.len()
    );

    let survey_dir = dir.join("survey");
    let survey = common::survey(1_000_000);
    let spec = common::write_survey(&survey_dir, &survey);
    let cal = survey_dir.join("calibration.json");
    common::survey_calibration()
        .save(&cal, true)
        .expect("the calibration is written");
    println!("wrote {} and {}", spec.display(), cal.display());
}

/// The sessions of the scale measurements (see the module's comment).
fn write_scale_sessions(dir: &Path) {
    let full = LabConfig::from_ron_str(LAB16_RON).expect("the 16-probe configuration parses");
    write_parquet_session(&dir.join("lab16"), &full);
    for probes in [4, 8, 16] {
        for samples in [100_000, 1_000_000] {
            let mut config = full.clone().with_samples_per_probe(samples);
            config.probes.truncate(probes);
            let name = format!("lab{probes}-1e{}", (samples as f64).log10().round());
            write_parquet_session(&dir.join(name), &config);
        }
    }
}

/// Simulates `config` and writes it with the vector stream as Parquet (`fluxgates.parquet`).
fn write_parquet_session(dir: &Path, config: &LabConfig) {
    let mut lab = simulate_lab(config).expect("a valid configuration");
    let session = write_lab_session(dir, &lab, VectorFormat::Csv).expect("written");
    let csv = dir.join(&lab.session.spec.vector.path);
    lab.session.spec.vector.path = "fluxgates.parquet".into();
    let spec = &lab.session.spec;
    let vector = &lab.session.vector;
    let component = |p: usize, c: usize| -> Vec<f64> {
        vector.probes[p].field_nt.iter().map(|v| v[c]).collect()
    };
    let values: Vec<(String, Vec<f64>)> = spec
        .sensors
        .iter()
        .enumerate()
        .flat_map(|(p, s)| {
            [
                (s.x.clone(), component(p, 0)),
                (s.y.clone(), component(p, 1)),
                (s.z.clone(), component(p, 2)),
            ]
        })
        .collect();
    let mut columns: Vec<(&str, &[f64])> = vec![(spec.vector.time.as_str(), &vector.time_s)];
    columns.extend(values.iter().map(|(n, v)| (n.as_str(), v.as_slice())));
    write_parquet(&dir.join("fluxgates.parquet"), &columns).expect("the Parquet file is written");
    std::fs::remove_file(&csv).expect("the CSV copy is removed");
    let text = ron::ser::to_string_pretty(spec, ron::ser::PrettyConfig::default())
        .expect("the description serialises");
    std::fs::write(&session, text).expect("written");
    println!(
        "wrote {} ({} samples per probe, {} probes, Parquet)",
        session.display(),
        vector.time_s.len(),
        vector.probes.len()
    );
}

/// Streams the vector file of the session description `spec` and reports the time taken.
fn decode_only(spec: &Path) {
    let start = std::time::Instant::now();
    let mut rows = 0usize;
    for chunk in fluxcal::read::vector_chunks_from_file(spec, 65_536).expect("the session opens") {
        let chunk = chunk.expect("a chunk reads");
        rows += chunk.time_s.len();
        std::hint::black_box(&chunk);
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "decode only: {rows} rows in {wall:.3} s wall ({:.2} M rows/s)",
        rows as f64 / wall / 1e6
    );
}
