//! The report as a calibration record, through the binary: the parameter table holds the
//! calibration file's numbers, angles are in mrad as on the terminal, the session file is named
//! where it is, the gradient figure exists, and the reference-noise sentence appears exactly when
//! the reference's noise sets the residual.

use std::path::Path;

use crate::common::{fluxcal, shows, stderr, stdout, table, tmp};
use fluxcal::calfile::CalibrationFile;

const SENTENCE: &str = "set by the scalar reference&#39;s noise";

fn rotation_angle_rad(r: &[[f64; 3]; 3]) -> f64 {
    ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn demo_report_is_a_calibration_record() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["demo", "--out-dir", "d"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("d");
    let file: CalibrationFile = serde_json::from_str(&read(&out.join("calibration.json"))).unwrap();
    let html = read(&out.join("report/index.html"));

    // Every probe's nine parameters ± σ, the file's numbers to the printed digits; θ in mrad.
    let rows = table(&html, "parameters");
    let names: Vec<&str> = file.sensors.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(rows[0][2..], names[..], "a column per probe");
    assert_eq!(rows[1][0], "model");
    assert!(rows[1][2..].iter().all(|m| m == "full"));
    assert_eq!(rows[2][0], "profile");
    assert!(
        rows[2][2..].iter().all(|p| p == "fluxgate"),
        "{:?}",
        rows[2]
    );
    assert_eq!(
        rows.len(),
        1 + 2 + 9,
        "header, model, profile, nine parameters"
    );
    for (j, sensor) in file.sensors.iter().enumerate() {
        let groups = [
            (sensor.scale, sensor.std_error.scale, 1.0, ""),
            (sensor.theta, sensor.std_error.theta, 1e3, "mrad"),
            (sensor.offset, sensor.std_error.offset, 1.0, "nT"),
        ];
        for (g, (value, sigma, factor, unit)) in groups.iter().enumerate() {
            for axis in 0..3 {
                let row = &rows[3 + 3 * g + axis];
                assert_eq!(row[1], *unit, "{row:?}");
                let cell = &row[2 + j];
                shows(cell, value[axis] * factor);
                shows(cell.split(" ± ").nth(1).unwrap(), sigma[axis] * factor);
            }
        }
    }

    // Alignment in mrad, the same text in the report and on the terminal.
    let summary = table(&html, "summary");
    let column = summary[0]
        .iter()
        .position(|h| h == "alignment angle ± σ (mrad)")
        .expect("alignment column");
    let terminal = stdout(&o);
    assert!(terminal.contains("angle ± σ (mrad)"), "{terminal}");
    assert!(
        !terminal.contains('°') && !terminal.contains("µrad"),
        "{terminal}"
    );
    for (sensor, row) in file.sensors.iter().zip(&summary[1..]) {
        let cell = &row[column];
        if Some(&sensor.name) == file.reference_sensor.as_ref() {
            assert_eq!(cell, "—");
            continue;
        }
        shows(cell, 1e3 * rotation_angle_rad(&sensor.alignment.unwrap()));
        shows(
            cell.split(" ± ").nth(1).unwrap(),
            1e3 * sensor.alignment_sigma_rad.unwrap(),
        );
        let line = terminal
            .lines()
            .find(|l| l.starts_with(&sensor.name))
            .unwrap();
        assert!(line.ends_with(cell.as_str()), "{line:?} vs {cell:?}");
    }

    // The session file where it is, not the staging directory it was simulated in.
    let session = std::path::absolute(out.join("session.ron")).unwrap();
    assert!(
        html.contains(&format!("<li>session: {}</li>", session.display())),
        "{html}"
    );
    assert!(!html.contains(".fluxcal-staging"));

    // The gradient figure, drawn.
    let svg = read(&out.join("report/gradient-along-the-bar.svg"));
    assert!(
        svg.contains("(nT/m)") && svg.contains("p2 − p1 (0.33 m)"),
        "{svg}"
    );
    assert!(svg.matches("<polyline").count() >= 6, "3 pairs × 2 panels");
    let png = std::fs::read(out.join("report/gradient-along-the-bar.png")).unwrap();
    assert!(png.len() > 20_000, "{} bytes", png.len());

    // Axes named for what they are.
    for name in ["probe1-p1-error-vs-time.svg", "inter-probe-differences.svg"] {
        let svg = read(&out.join("report").join(name));
        assert!(svg.contains("time (s)") && !svg.contains("index"), "{name}");
    }

    // Four probes with 0.1 nT fluxgates against a 0.3 nT reference: its noise sets the residual.
    assert!(html.contains(SENTENCE), "no reference-noise sentence");
}

#[test]
fn noisy_probes_get_no_reference_noise_sentence() {
    let (_g, dir) = tmp();
    // The demo's session with 2 nT fluxgates: the probes' own noise is as large as the
    // reference's at the plateau rows, and their residuals part ways.
    let config =
        read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/lab-gradiometer.ron"));
    let quiet = "fluxgate: (rate_hz: 25.0, noise_nt: 0.1)";
    assert!(
        config.contains(quiet),
        "the lab config changed: update this test"
    );
    std::fs::write(
        dir.join("noisy.ron"),
        config.replace(quiet, "fluxgate: (rate_hz: 25.0, noise_nt: 2.0)"),
    )
    .unwrap();
    let o = fluxcal(
        &[
            "simulate",
            "lab",
            "--config",
            "noisy.ron",
            "--out-dir",
            "lab",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fluxcal(
        &[
            "calibrate",
            "lab/session.ron",
            "--out",
            "c.json",
            "--report",
            "rep",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let html = read(&dir.join("rep/index.html"));
    assert!(!html.contains(SENTENCE), "sentence without cause");
    // The numbers behind the decision are in the notes: correlation below the 0.8 of the test.
    let note = html
        .lines()
        .find(|l| l.contains("smallest correlation"))
        .expect("the test's numbers in the notes");
    let correlation: f64 = note
        .split("smallest correlation ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!(correlation < 0.8, "{note}");
    assert!(dir.join("rep/gradient-along-the-bar.png").is_file());
}
