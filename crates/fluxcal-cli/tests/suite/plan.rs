//! `fluxcal plan` as a user runs it: a planned configuration that `simulate lab` and `calibrate`
//! accept, the prediction file, the continuation, and refusals that write nothing.

use std::path::Path;

use crate::common::{fluxcal, stderr, stdout, tmp};

fn lab_config(dir: &Path) {
    let text = include_str!("../../../../configs/lab-gradiometer.ron");
    std::fs::write(dir.join("lab.ron"), text).unwrap();
}

fn prediction(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_planned_session_simulates_and_calibrates_as_predicted() {
    let (_guard, dir) = tmp();
    lab_config(&dir);
    let o = fluxcal(
        &[
            "plan",
            "lab.ron",
            "--attitudes",
            "20",
            "--out",
            "planned.ron",
            "--prediction",
            "pred.json",
            "--step-deg",
            "20",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("planned 20 attitudes") && out.contains("rotation"),
        "{out}"
    );
    assert!(out.contains("Spiral(count: 20)"), "{out}");
    let planned = fluxcal::sim::LabConfig::from_ron_file(&dir.join("planned.ron")).unwrap();
    assert_eq!(planned.turntable.attitudes.len(), 20);
    let pred = prediction(&dir.join("pred.json"));
    assert_eq!(pred["sensors"].as_array().unwrap().len(), 4);

    let o = fluxcal(
        &[
            "simulate",
            "lab",
            "--config",
            "planned.ron",
            "--out-dir",
            "session",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fluxcal(
        &["calibrate", "session/session.ron", "--out", "cal.json"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let cal = fluxcal::calfile::CalibrationFile::load(&dir.join("cal.json")).unwrap();
    for (s, p) in cal.sensors.iter().zip(pred["sensors"].as_array().unwrap()) {
        assert_eq!(s.name, p["name"].as_str().unwrap());
        let predicted = p["std_error"]["offset"][0].as_f64().unwrap();
        let ratio = s.std_error.offset[0] / predicted;
        // One fit's σ̂ has 11 degrees of freedom here: ±21 % (1σ) about the prediction.
        assert!(
            (0.5..=1.6).contains(&ratio),
            "{}: reported / predicted {ratio}",
            s.name
        );
    }

    // Continue the planned session by five attitudes.
    let o = fluxcal(
        &[
            "plan",
            "planned.ron",
            "--from",
            "cal.json",
            "--attitudes",
            "5",
            "--out",
            "next.ron",
            "--step-deg",
            "20",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("recorded"), "{}", stdout(&o));
    let next = fluxcal::sim::LabConfig::from_ron_file(&dir.join("next.ron")).unwrap();
    let attitudes = next.turntable.attitudes.attitudes();
    assert_eq!(attitudes.len(), 25);
    assert_eq!(attitudes[..20], planned.turntable.attitudes.attitudes()[..]);
}

/// The done-when run of issue #14, as a user types it (the configuration's seed, 2024): every
/// estimate within 4.5 σ of the simulator's truth, every reported σ — the nine parameters' and the
/// rotations' — within 0.8–1.25 of the prediction.
#[test]
fn the_issue_14_run_lands_within_its_predicted_sigma() {
    let (_guard, dir) = tmp();
    lab_config(&dir);
    for command in [
        "plan lab.ron --attitudes 20 --out planned.ron --prediction pred.json",
        "simulate lab --config planned.ron --out-dir session",
        "calibrate session/session.ron --out cal.json",
    ] {
        let args: Vec<&str> = command.split(' ').collect();
        let o = fluxcal(&args, &dir);
        assert!(o.status.success(), "{command}: {}", stderr(&o));
    }
    // The simulation is deterministic: the same configuration gives the truth of session/.
    let planned = fluxcal::sim::LabConfig::from_ron_file(&dir.join("planned.ron")).unwrap();
    let truth = fluxcal::sim::simulate_lab(&planned).unwrap().truth;
    let wanted = truth.true_rotations(0);
    let cal = fluxcal::calfile::CalibrationFile::load(&dir.join("cal.json")).unwrap();
    let pred = prediction(&dir.join("pred.json"));
    let sensors = pred["sensors"].as_array().unwrap();
    for (((entry, probe), p), want) in cal
        .sensors
        .iter()
        .zip(&truth.probes)
        .zip(sensors)
        .zip(&wanted)
    {
        let s = &entry.std_error;
        let got = [entry.scale, entry.theta, entry.offset].concat();
        let sigma = [s.scale, s.theta, s.offset].concat();
        let predicted: Vec<f64> = ["scale", "theta", "offset"]
            .iter()
            .flat_map(|k| {
                p["std_error"][k]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
            })
            .collect();
        let truth = probe.model.to_params();
        let ratios: Vec<f64> = (0..9).map(|j| sigma[j] / predicted[j]).collect();
        let worst_z = (0..9)
            .map(|j| ((got[j] - truth[j]) / sigma[j]).abs())
            .fold(0.0f64, f64::max);
        println!(
            "{}: reported σ / predicted {:.3}–{:.3}, largest |z| {worst_z:.2}; {:?}",
            entry.name,
            ratios.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
            ratios.iter().fold(0.0f64, |a, &b| a.max(b)),
            entry.sigma_source
        );
        for j in 0..9 {
            let z = (got[j] - truth[j]) / sigma[j];
            assert!(z.abs() <= 4.5, "{} parameter {j}: z = {z}", entry.name);
            let ratio = sigma[j] / predicted[j];
            assert!(
                (0.8..=1.25).contains(&ratio),
                "{} parameter {j}: reported / predicted {ratio}",
                entry.name
            );
        }
        if entry.name != "p1" {
            let error = fluxcal::align::angle_between(&entry.alignment.unwrap(), want);
            let sigma = entry.alignment_sigma_rad.unwrap();
            let ratio = sigma / p["alignment_sigma_rad"].as_f64().unwrap();
            println!(
                "{}: rotation error {:.2} σ, reported σ {sigma:.3e} rad, ÷ predicted {ratio:.3}",
                entry.name,
                error / sigma
            );
            assert!(
                error <= 4.5 * sigma,
                "{}: {error:e} rad, σ {sigma:e}",
                entry.name
            );
            assert!(
                (0.8..=1.25).contains(&ratio),
                "{}: rotation σ reported / predicted {ratio}",
                entry.name
            );
        }
    }
}

#[test]
fn bad_requests_are_refused_and_write_nothing() {
    let (_guard, dir) = tmp();
    lab_config(&dir);
    let refused = |command: &str, needle: &str| {
        let args: Vec<&str> = command.split_whitespace().collect();
        let o = fluxcal(&args, &dir);
        assert_eq!(o.status.code(), Some(2), "{command}: {}", stdout(&o));
        let msg = stderr(&o);
        assert!(
            msg.contains(needle),
            "{command}: {msg:?} should mention {needle:?}"
        );
        assert!(msg.lines().count() == 1, "{msg}");
        assert!(!dir.join("p.ron").exists() && !dir.join("p.json").exists());
    };
    let config = include_str!("../../../../configs/lab-gradiometer.ron");
    std::fs::write(
        dir.join("broken.ron"),
        "(\n  ambient: (field_nt: \"x\"),\n)",
    )
    .unwrap();
    std::fs::write(
        dir.join("short.ron"),
        config.replace("dwell_s: 12.0", "dwell_s: 3.0"),
    )
    .unwrap();
    std::fs::write(dir.join("cal.json"), "{\"sensors\": []}").unwrap();
    std::fs::write(dir.join("bad.json"), "{\"sensors\": [}").unwrap();
    // A session description where the lab configuration belongs.
    let o = fluxcal(&["simulate", "lab", "--out-dir", "s"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    for (command, needle) in [
        (
            "plan s/session.ron --attitudes 20 --out p.ron",
            "is a session description",
        ),
        ("plan lab.ron --attitudes 8 --out p.ron", "--attitudes 8"),
        (
            "plan lab.ron --attitudes 501 --out p.ron",
            "--attitudes 501",
        ),
        (
            "plan lab.ron --attitudes 20 --step-deg 0 --out p.ron",
            "--step-deg 0",
        ),
        ("plan missing.ron --attitudes 20 --out p.ron", "missing.ron"),
        ("plan lab.ron --attitudes 20 --out p.json", "*.ron"),
        (
            "plan lab.ron --attitudes 20 --out p.ron --prediction p.ron",
            "*.json",
        ),
        (
            "plan broken.ron --attitudes 20 --out p.ron",
            "broken.ron:2:",
        ),
        (
            "plan short.ron --attitudes 20 --out p.ron",
            "turntable.dwell_s",
        ),
        (
            "plan lab.ron --from cal.json --attitudes 5 --out p.ron",
            "cal.json",
        ),
        (
            "plan lab.ron --from bad.json --attitudes 5 --out p.ron",
            "bad.json",
        ),
    ] {
        refused(command, needle);
    }
    std::fs::write(dir.join("p.ron"), "keep").unwrap();
    let o = fluxcal(
        &["plan", "lab.ron", "--attitudes", "12", "--out", "p.ron"],
        &dir,
    );
    assert!(
        !o.status.success() && stderr(&o).contains("--force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(dir.join("p.ron")).unwrap(), "keep");
}

/// The fixtures of tests/data/plan: the outputs of the nine-parameter planner.
fn fixture(name: &str) -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/plan")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_nine_parameter_plan_is_byte_identical_to_the_fixture() {
    let (_guard, dir) = tmp();
    lab_config(&dir);
    let o = fluxcal(
        &[
            "plan",
            "lab.ron",
            "--attitudes",
            "30",
            "--out",
            "planned.ron",
            "--prediction",
            "pred.json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        o.stdout == fixture("gradiometer-30.txt"),
        "terminal output changed:\n{}",
        stdout(&o)
    );
    for (written, want) in [
        ("planned.ron", "gradiometer-30.ron"),
        ("pred.json", "gradiometer-30.json"),
    ] {
        let got = std::fs::read(dir.join(written)).unwrap();
        assert!(got == fixture(want), "{written} differs from {want}");
    }
    let pred = prediction(&dir.join("pred.json"));
    assert!(pred["sensors"][0].get("thermal").is_none());
}

#[test]
fn a_thermal_plan_predicts_the_temperature_terms() {
    let (_guard, dir) = tmp();
    let text = include_str!("../../../../configs/lab-thermal.ron");
    std::fs::write(dir.join("lab.ron"), text).unwrap();
    let o = fluxcal(
        &[
            "plan",
            "lab.ron",
            "--attitudes",
            "16",
            "--out",
            "planned.ron",
            "--prediction",
            "pred.json",
            "--step-deg",
            "30",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("4 × 16 = 64 plateaus") && out.contains("αx") && out.contains("nT/°C"),
        "{out}"
    );
    let pred = prediction(&dir.join("pred.json"));
    for sensor in pred["sensors"].as_array().unwrap() {
        let thermal = &sensor["thermal"];
        let alpha = thermal["std_error"]["scale_per_c"].as_array().unwrap();
        let beta = thermal["std_error"]["offset_nt_per_c"].as_array().unwrap();
        assert_eq!((alpha.len(), beta.len()), (3, 3), "{sensor}");
        // ppm/°C-level α and hundredths of a nT/°C: a 45 °C span and 0.13 nT rows.
        assert!(
            alpha
                .iter()
                .all(|a| (1e-8..1e-5).contains(&a.as_f64().unwrap())),
            "{alpha:?}"
        );
        assert!(
            beta.iter()
                .all(|b| (1e-4..0.1).contains(&b.as_f64().unwrap())),
            "{beta:?}"
        );
        assert!(thermal["std_error"].get("theta_rad_per_c").is_none());
        let span = thermal["span_c"].as_array().unwrap();
        assert!(
            span[1].as_f64().unwrap() - span[0].as_f64().unwrap() > 40.0,
            "{span:?}"
        );
    }
    // A chamber program too narrow for the thermal fit is refused, naming the fix.
    let narrow = text.replace(
        "Levels([-5.0, 10.0, 25.0, 40.0])",
        "Levels([20.0, 22.0, 24.0, 26.0])",
    );
    std::fs::write(dir.join("narrow.ron"), narrow).unwrap();
    let o = fluxcal(
        &[
            "plan",
            "narrow.ron",
            "--attitudes",
            "16",
            "--out",
            "n.ron",
            "--step-deg",
            "30",
        ],
        &dir,
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("thermal.chamber") && err.contains("°C"),
        "{err}"
    );
    assert!(!dir.join("n.ron").exists());
}
