//! End to end: what the simulator writes reads back exactly, and the shipped configs parse.

use std::path::{Path, PathBuf};

use fluxcal_prep::SessionSpec;
use fluxcal_sim::{
    LabConfig, LabTruth, PaperConfig, VectorFormat, simulate_lab, simulate_paper,
    write_lab_session, write_paired_csv,
};

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs")
}

/// Rows of a CSV with a header, every cell parsed as f64.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn shipped_configs_parse() {
    let paper = PaperConfig::from_ron_file(&configs_dir().join("paper-table1.ron")).unwrap();
    assert_eq!(paper, PaperConfig::table1());
    let lab = LabConfig::from_ron_file(&configs_dir().join("lab-gradiometer.ron")).unwrap();
    assert_eq!(lab, LabConfig::default_gradiometer());
}

#[test]
fn paired_csv_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = PaperConfig::table1();
    config.vector_noise_nt = 0.3;
    config.reference_noise_nt = 1.0;
    let sim = simulate_paper(&config).unwrap();
    let csv = dir.path().join("paper.csv");
    let truth_path = write_paired_csv(&csv, &sim).unwrap();
    assert_eq!(truth_path, dir.path().join("truth.ron"));

    let (header, rows) = read_csv(&csv);
    assert_eq!(header, ["x", "y", "z", "F"]);
    assert_eq!(rows.len(), 32);
    for (row, (bm, f)) in rows.iter().zip(sim.vector_nt.iter().zip(&sim.reference_nt)) {
        assert_eq!(row, &[bm[0], bm[1], bm[2], *f]);
    }
    let truth: fluxcal_model::ErrorModel =
        ron::from_str(&std::fs::read_to_string(truth_path).unwrap()).unwrap();
    assert_eq!(truth, sim.truth);
}

#[test]
fn lab_session_files_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let config = LabConfig::default_gradiometer().with_samples_per_probe(4000);
    let sim = simulate_lab(&config).unwrap();
    let session_path = write_lab_session(dir.path(), &sim, VectorFormat::Csv).unwrap();
    assert_eq!(session_path, dir.path().join("session.ron"));

    let spec: SessionSpec =
        ron::from_str(&std::fs::read_to_string(&session_path).unwrap()).unwrap();
    assert_eq!(spec, sim.session.spec);
    assert_eq!(spec.sensors.len(), 4);
    assert_eq!(spec.timing.clock_offset_s, 0.4);

    let truth: LabTruth =
        ron::from_str(&std::fs::read_to_string(dir.path().join("truth.ron")).unwrap()).unwrap();
    assert_eq!(truth, sim.truth);

    let (header, rows) = read_csv(&dir.path().join(&spec.vector.path));
    assert_eq!(header[..4], ["t", "p1_x", "p1_y", "p1_z"]);
    assert_eq!(header.len(), 1 + 3 * 4);
    let vector = &sim.session.vector;
    assert_eq!(rows.len(), vector.time_s.len());
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0], vector.time_s[k]);
        for (i, probe) in vector.probes.iter().enumerate() {
            assert_eq!(row[1 + 3 * i..4 + 3 * i], probe.field_nt[k]);
        }
    }

    let scalar = spec.scalar.as_ref().unwrap();
    let (header, rows) = read_csv(&dir.path().join(&scalar.path));
    assert_eq!(header, ["t", "F"]);
    let reference = sim.session.reference.as_ref().unwrap();
    assert_eq!(rows.len(), reference.time_s.len());
    for (row, (t, f)) in rows
        .iter()
        .zip(reference.time_s.iter().zip(&reference.field_nt))
    {
        assert_eq!(row, &[*t, *f]);
    }
}

#[test]
fn an_unwritable_directory_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, "").unwrap();
    let sim = simulate_lab(&LabConfig::default_gradiometer().with_samples_per_probe(100)).unwrap();
    let err = write_lab_session(&blocker.join("session"), &sim, VectorFormat::Csv).unwrap_err();
    assert!(err.to_string().contains("file/session"), "{err}");
}
