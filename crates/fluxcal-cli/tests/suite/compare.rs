//! `fluxcal compare`: two calibrations of the same simulated probes, with and without a change,
//! dated by the session description or by the data's own date-time stamps.

use std::path::{Path, PathBuf};

use fluxcal::calfile::CalibrationFile;

use crate::common::{fluxcal, refused, stderr, stdout, tmp};

fn lab_config() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/lab-gradiometer.ron");
    std::fs::read_to_string(path).unwrap()
}

/// Simulates the lab session of `config` with `seed` into `dir/name`, declares `date` in its
/// description (if any) and calibrates it; returns the calibration's path.
fn calibrated(dir: &Path, name: &str, config: &str, seed: u64, date: Option<&str>) -> PathBuf {
    let config_path = dir.join(format!("{name}.ron"));
    std::fs::write(&config_path, config).unwrap();
    let out = dir.join(name);
    let o = fluxcal(
        &[
            "simulate",
            "lab",
            "--config",
            config_path.to_str().unwrap(),
            "--seed",
            &seed.to_string(),
            "--out-dir",
            out.to_str().unwrap(),
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    if let Some(date) = date {
        declare_date(&out.join("session.ron"), date);
    }
    let cal = dir.join(format!("{name}.json"));
    let o = fluxcal(
        &[
            "calibrate",
            out.join("session.ron").to_str().unwrap(),
            "--out",
            cal.to_str().unwrap(),
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    cal
}

/// Adds `date: "…"` as the last field of a session description.
fn declare_date(session: &Path, date: &str) {
    let text = std::fs::read_to_string(session).unwrap();
    let end = text.trim_end().strip_suffix(')').unwrap();
    std::fs::write(session, format!("{end}    date: \"{date}\",\n)\n")).unwrap();
}

fn comparison(dir: &Path, old: &Path, new: &Path) -> (String, serde_json::Value) {
    let json = dir.join(format!(
        "changes-{}-{}.json",
        old.file_stem().unwrap().to_string_lossy(),
        new.file_stem().unwrap().to_string_lossy()
    ));
    let o = fluxcal(
        &[
            "compare",
            old.to_str().unwrap(),
            new.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (stdout(&o), value)
}

fn changes(value: &serde_json::Value) -> Vec<(String, serde_json::Value)> {
    value["probes"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|p| {
            let probe = p["name"].as_str().unwrap().to_owned();
            p["parameters"].as_array().unwrap().iter().map(move |c| {
                (
                    format!("{probe} {}", c["name"].as_str().unwrap()),
                    c.clone(),
                )
            })
        })
        .collect()
}

#[test]
fn another_seed_changes_nothing_and_a_shifted_offset_is_found_with_its_rate() {
    let (_guard, dir) = tmp();
    let config = lab_config();
    let march_1 = calibrated(&dir, "march-1", &config, 11, Some("2026-03-01"));
    let march_15 = calibrated(&dir, "march-15", &config, 12, Some("2026-03-15"));
    let shifted_config = config.replace(
        "offset: (-23.2, -44.7, -170.9)",
        "offset: (-18.2, -44.7, -170.9)",
    );
    assert_ne!(shifted_config, config);
    let shifted = calibrated(&dir, "shifted", &shifted_config, 13, Some("2026-03-15"));
    let text = std::fs::read_to_string(&march_1).unwrap();
    assert!(text.contains("\"session_date\": \"2026-03-01\""), "{text}");

    // The same probes, new noise: every one of the 36 changes within 3 σ.
    let (out, value) = comparison(&dir, &march_1, &march_15);
    assert_eq!(value["days"], 14);
    assert_eq!(value["significant_sigmas"], 3.0);
    let all = changes(&value);
    assert_eq!(all.len(), 4 * 9);
    for (name, c) in &all {
        assert_eq!(c["significant"], false, "{name}: {c}");
        let sigma = c["sigma"].as_f64().unwrap();
        assert!(sigma > 0.0, "{name}: {c}");
        let change = c["change"].as_f64().unwrap();
        assert!(
            (c["change_per_day"].as_f64().unwrap() - change / 14.0).abs()
                <= 1e-12 * change.abs().max(1e-300),
            "{name}: {c}"
        );
    }
    assert!(out.contains("|Δ| > 3 σ"), "{out}");
    assert!(out.contains("14 days apart"), "{out}");
    assert!(
        out.contains("no significant change (36 parameters compared)"),
        "{out}"
    );

    // p1's bx moved by +5 nT (the offset is in the true frame): found, alone, at 5/14 nT a day.
    let (out, value) = comparison(&dir, &march_1, &shifted);
    let significant: Vec<_> = changes(&value)
        .into_iter()
        .filter(|(_, c)| c["significant"] == true)
        .collect();
    let names: Vec<&str> = significant.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["p1 bx"], "{out}");
    let bx = &significant[0].1;
    let change = bx["change"].as_f64().unwrap();
    let sigma = bx["sigma"].as_f64().unwrap();
    assert!((change - 5.0).abs() < 4.0 * sigma, "{bx}");
    assert!(change > 30.0 * sigma, "{bx}");
    let per_day = bx["change_per_day"].as_f64().unwrap();
    assert!((per_day - change / 14.0).abs() < 1e-12, "{bx}");
    assert!(
        (bx["sigma_per_day"].as_f64().unwrap() - sigma / 14.0).abs() < 1e-12,
        "{bx}"
    );
    assert!(
        out.contains("1 of 36 changes significant: p1 bx +5.0"),
        "{out}"
    );
    assert!(out.contains("nT/day"), "{out}");

    // Undated: the same verdict, no rate.
    let mut undated = CalibrationFile::load(&shifted).unwrap();
    undated.session_date = None;
    let undated_path = dir.join("undated.json");
    undated.save(&undated_path, false).unwrap();
    let (out, value) = comparison(&dir, &march_1, &undated_path);
    assert!(value["days"].is_null());
    assert!(
        changes(&value)
            .iter()
            .all(|(_, c)| c["change_per_day"].is_null())
    );
    assert!(out.contains("no session_date"), "{out}");
    assert!(out.contains("1 of 36 changes significant: p1 bx"), "{out}");

    // A probe missing from one file and another only in the other: said, the rest compared.
    let mut fewer = CalibrationFile::load(&march_15).unwrap();
    fewer.sensors.retain(|s| s.name != "p3");
    fewer.sensors[0].name = "p9".into();
    fewer.reference_sensor = Some("p2".into());
    fewer.sensors[0].alignment = None;
    let fewer_path = dir.join("fewer.json");
    fewer.save(&fewer_path, false).unwrap();
    let (out, value) = comparison(&dir, &march_1, &fewer_path);
    assert_eq!(value["only_in_old"], serde_json::json!(["p1", "p3"]));
    assert_eq!(value["only_in_new"], serde_json::json!(["p9"]));
    assert_eq!(changes(&value).len(), 2 * 9);
    assert!(out.contains("probes only in"), "{out}");
    assert!(out.contains(": p1, p3"), "{out}");
}

#[test]
fn date_time_stamps_date_the_session_and_must_agree_with_a_declared_date() {
    let (_guard, dir) = tmp();
    let lab = dir.join("lab");
    let o = fluxcal(
        &["simulate", "lab", "--out-dir", lab.to_str().unwrap()],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // The same session with its times as ISO date-times from 2026-03-01T23:55:00Z: it runs
    // past midnight into 2026-03-02.
    for file in ["fluxgates.csv", "scalar.csv"] {
        let text = std::fs::read_to_string(lab.join(file)).unwrap();
        let mut lines = text.lines();
        let mut out = format!("{}\n", lines.next().unwrap());
        for line in lines {
            let (t, rest) = line.split_once(',').unwrap();
            let t: f64 = t.parse().unwrap();
            out.push_str(&format!("{},{rest}\n", iso(23 * 3600 + 55 * 60, t)));
        }
        std::fs::write(lab.join(file), out).unwrap();
    }
    let session = lab.join("session.ron");
    let cal = dir.join("cal.json");
    let args = [
        "calibrate",
        session.to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
    ];
    let o = fluxcal(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let file = CalibrationFile::load(&cal).unwrap();
    assert_eq!(file.session_date.unwrap().to_string(), "2026-03-01");
    std::fs::remove_file(&cal).unwrap();

    // A declared date on a day the stamps cover is kept; one they do not cover is refused.
    let original = std::fs::read_to_string(&session).unwrap();
    declare_date(&session, "2026-03-02");
    let o = fluxcal(&args, &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let file = CalibrationFile::load(&cal).unwrap();
    assert_eq!(file.session_date.unwrap().to_string(), "2026-03-02");
    std::fs::remove_file(&cal).unwrap();
    std::fs::write(&session, &original).unwrap();
    declare_date(&session, "2026-03-05");
    let msg = refused(
        &args,
        &dir,
        &[
            "fluxgates.csv",
            "2026-03-05",
            "from 2026-03-01 to 2026-03-02",
            "remove it",
        ],
    );
    assert!(msg.contains("date"), "{msg}");
}

/// `base_s` seconds into 2026-03-01 plus `t` seconds, as an ISO-8601 UTC date-time (ms).
fn iso(base_s: u64, t: f64) -> String {
    let ms = (base_s as f64 * 1000.0 + t * 1000.0).round() as u64;
    let (day, ms) = (ms / 86_400_000, ms % 86_400_000);
    let (h, m, s, frac) = (ms / 3_600_000, ms / 60_000 % 60, ms / 1000 % 60, ms % 1000);
    format!("2026-03-{:02}T{h:02}:{m:02}:{s:02}.{frac:03}Z", 1 + day)
}

#[test]
fn bad_files_and_dates_are_refused_with_the_file_and_field() {
    let (_guard, dir) = tmp();
    let lab = dir.join("lab");
    let o = fluxcal(
        &["simulate", "lab", "--out-dir", lab.to_str().unwrap()],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let session = lab.join("session.ron");
    let original = std::fs::read_to_string(&session).unwrap();
    for bad in ["2026-02-30", "1.3.2026", "2026-03-01T10:00"] {
        std::fs::write(&session, &original).unwrap();
        declare_date(&session, bad);
        refused(
            &["calibrate", "lab/session.ron", "--out", "cal.json"],
            &dir,
            &["session.ron", "date", bad, "YYYY-MM-DD"],
        );
    }
    std::fs::write(&session, &original).unwrap();
    let o = fluxcal(&["calibrate", "lab/session.ron", "--out", "cal.json"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.join("cal.json")).unwrap();
    assert!(!text.contains("session_date"), "no date, no field");

    // A calibration with a date that is not one.
    let dated = text.replacen("{\n", "{\n  \"session_date\": \"2026-13-01\",\n", 1);
    std::fs::write(dir.join("bad-date.json"), dated).unwrap();
    refused(
        &["compare", "cal.json", "bad-date.json"],
        &dir,
        &["bad-date.json", "session_date", "2026-13-01", "YYYY-MM-DD"],
    );
    refused(
        &["compare", "cal.json", "missing.json"],
        &dir,
        &["missing.json", "no such file"],
    );
    std::fs::write(dir.join("not.json"), "{\"sensors\": 3}").unwrap();
    refused(&["compare", "not.json", "cal.json"], &dir, &["not.json"]);
    // No probe in common.
    let mut other = CalibrationFile::load(&dir.join("cal.json")).unwrap();
    for (i, s) in other.sensors.iter_mut().enumerate() {
        s.name = format!("q{i}");
    }
    other.reference_sensor = Some("q0".into());
    other.save(&dir.join("other.json"), false).unwrap();
    refused(
        &["compare", "cal.json", "other.json"],
        &dir,
        &["no probe in common", "p1, p2, p3, p4 against q0"],
    );
    // The JSON output is checked before anything is read.
    refused(
        &["compare", "cal.json", "cal.json", "--json", "out.txt"],
        &dir,
        &["out.txt", "*.json"],
    );
    refused(
        &[
            "compare",
            "cal.json",
            "other.json",
            "--json",
            "cal.json",
            "--force",
        ],
        &dir,
        &["--json", "cal.json"],
    );
}
