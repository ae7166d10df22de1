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
//! The one-million-row paired CSV of `fluxcal fit` is written by `benches/gen_paired.py`.
//! Run bare (as `cargo bench` does, with only `--bench`), it does nothing.

mod common;

use std::path::PathBuf;

use fluxcal::prep::SampleMode;
use fluxcal::read::read_spec;
use fluxcal::sim::{LabConfig, VectorFormat, simulate_lab, write_lab_session};

fn main() {
    let Some(dir) = std::env::args().skip(1).find(|a| !a.starts_with("--")) else {
        println!("fixtures: nothing to do (give a directory: cargo bench --bench fixtures -- DIR)");
        return;
    };
    let dir = PathBuf::from(dir);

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
