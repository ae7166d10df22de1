//! Hostile cases of plausibility, through the binary: probe names whose output columns clash,
//! numbers no fluxgate reads (a survey at 1.5× the gain, scale factors that share a factor, probe
//! positions that disagree with the calibration's), calibration files edited into what they
//! cannot hold, and a plan for a schedule that never runs.

use std::path::{Path, PathBuf};

use crate::common::{fluxcal, grid, paired_csv, refused, stderr, tmp};

/// A simulated lab session in `dir/lab`, calibrated into `lab/c.json`.
fn calibrated_lab(dir: &Path) -> PathBuf {
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    let o = fluxcal(&["calibrate", "session.ron", "--out", "c.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    lab
}

/// The vector file with every reading multiplied by `gain`, as `name`, and a session reading it.
fn vector_times(lab: &Path, gain: f64, name: &str, session: &str) {
    let text = std::fs::read_to_string(lab.join("fluxgates.csv")).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let mut fields = line.split(',');
        let t = fields.next().unwrap();
        let rest: Vec<String> = fields
            .map(|v| format!("{:?}", v.parse::<f64>().unwrap() * gain))
            .collect();
        out.push_str(&format!("{t},{}\n", rest.join(",")));
    }
    std::fs::write(lab.join(name), out).unwrap();
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    std::fs::write(
        lab.join(session),
        spec.replace("\"fluxgates.csv\"", &format!("\"{name}\"")),
    )
    .unwrap();
}

fn apply(lab: &Path, cal: &str, session: &str, out: &str) -> std::process::Output {
    fluxcal(&["apply", cal, "--session", session, "--out", out], lab)
}

/// The calibration file `c.json` with `edit` applied to its JSON, saved as `name`.
fn edited_calibration(lab: &Path, name: &str, edit: impl Fn(&mut serde_json::Value)) {
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lab.join("c.json")).unwrap()).unwrap();
    edit(&mut json);
    std::fs::write(lab.join(name), serde_json::to_string_pretty(&json).unwrap()).unwrap();
}

#[test]
fn survey_and_calibration_plausibility_through_apply() {
    let (_g, dir) = tmp();
    let lab = calibrated_lab(&dir);

    // The survey as calibrated: no warning.
    let o = apply(&lab, "c.json", "session.ron", "o.csv");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));

    // Read at 1.5× the gain: every probe agrees with the others, the units check passes
    // (75 000 nT is inside 1 000–100 000 nT), and Earth has no such field.
    vector_times(&lab, 1.5, "gain.csv", "gain.ron");
    let o = apply(&lab, "c.json", "gain.ron", "gain-out.csv");
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains("warning: probe p1's corrected field has median 7")
            && msg.contains("outside Earth's 20 000–70 000 nT"),
        "{msg}"
    );

    // Positions 10× the calibration's: the gradients would be 10× off.
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    let far = spec
        .replace("position: (0.33, 0.0, 0.0)", "position: (3.3, 0.0, 0.0)")
        .replace("position: (0.67, 0.0, 0.0)", "position: (6.7, 0.0, 0.0)")
        .replace("position: (1.0, 0.0, 0.0)", "position: (10.0, 0.0, 0.0)");
    std::fs::write(lab.join("far.ron"), far).unwrap();
    let o = apply(&lab, "c.json", "far.ron", "far-out.csv");
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains(
            "warning: probes p1 – p2 are 3.3 m apart in the survey, 0.33 m in the calibration (10×)"
        ),
        "{msg}"
    );

    // Names whose gradient columns clash: refused before any work.
    let names = [("p1", "a"), ("p2", "b_c"), ("p3", "a_b"), ("p4", "c")];
    let mut renamed = spec.clone();
    for (from, to) in names {
        renamed = renamed.replace(&format!("name: \"{from}\""), &format!("name: \"{to}\""));
    }
    std::fs::write(lab.join("names.ron"), renamed).unwrap();
    edited_calibration(&lab, "names.json", |json| {
        for (sensor, (_, to)) in json["sensors"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .zip(names)
        {
            sensor["name"] = (*to).into();
        }
        json["reference_sensor"] = "a".into();
    });
    refused(
        &[
            "apply",
            "names.json",
            "--session",
            "names.ron",
            "--out",
            "n.csv",
        ],
        &lab,
        &[
            "the gradient a – b_c and the gradient a_b – c both give the column grad_a_b_c_x",
            "names without '_' never clash",
            "(sensors[].name, also in the calibration",
        ],
    );

    // Calibration files edited into what they cannot hold.
    edited_calibration(&lab, "ut.json", |json| {
        json["sensors"][1]["units"] = "uT".into();
    });
    refused(
        &[
            "apply",
            "ut.json",
            "--session",
            "session.ron",
            "--out",
            "u.csv",
        ],
        &lab,
        &["ut.json", "p2", "units \"uT\": a calibration holds nT"],
    );
    edited_calibration(&lab, "offsets.json", |json| {
        json["sensors"][0]["model"] = "offsets_only".into();
    });
    refused(
        &[
            "apply",
            "offsets.json",
            "--session",
            "session.ron",
            "--out",
            "u.csv",
        ],
        &lab,
        &[
            "offsets.json",
            "p1",
            "model offsets_only with scale ≠ 1 or theta ≠ 0",
        ],
    );
}

#[test]
fn scale_factors_that_share_a_factor_are_refused_for_a_fluxgate() {
    let (_g, dir) = tmp();
    paired_csv(&dir.join("p.csv"), &grid(), 50_000.0);
    // The same readings in a coil's units (1.5 per nT): counts, undeclared.
    let text = std::fs::read_to_string(dir.join("p.csv")).unwrap();
    let mut lines = text.lines();
    let mut gain = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        gain.push_str(&format!(
            "{:?},{:?},{:?},{:?}\n",
            1.5 * v[0],
            1.5 * v[1],
            1.5 * v[2],
            v[3]
        ));
    }
    std::fs::write(dir.join("gain.csv"), gain).unwrap();
    refused(
        &["fit", "gain.csv", "--out", "c.json"],
        &dir,
        &["share a factor 1.5", "raw counts", "hint: --units counts"],
    );
    // Declared as counts, or a MEMS sensor: not judged.
    for extra in [&["--units", "counts"][..], &["--sensor", "mems"][..]] {
        let mut args = vec!["fit", "gain.csv", "--out", "k.json", "--force"];
        args.extend_from_slice(extra);
        let o = fluxcal(&args, &dir);
        assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
    }
    // --field 5 % above the field the readings show.
    let msg = refused(
        &["fit", "p.csv", "--field", "52500", "--out", "c.json"],
        &dir,
        &["is the field (reference or --field) 1.05× the readings'?"],
    );
    assert!(!msg.contains("--units counts"), "{msg}");
    // The right field: accepted.
    let o = fluxcal(
        &["fit", "p.csv", "--field", "50000", "--out", "c.json"],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_session_read_at_another_gain_is_refused_by_calibrate() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    vector_times(&lab, 1.5, "gain.csv", "gain.ron");
    refused(
        &["calibrate", "gain.ron", "--out", "c.json"],
        &lab,
        &["sensor p1", "share a factor 1.5", "units: counts"],
    );
}

#[test]
fn plan_refuses_a_configuration_whose_schedule_is_not_the_planned_one() {
    let (_g, dir) = tmp();
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/lab-continuous.ron"
    );
    std::fs::copy(config, dir.join("cont.ron")).unwrap();
    refused(
        &["plan", "cont.ron", "--attitudes", "24", "--out", "p.ron"],
        &dir,
        &["motion: Tumble moves the bar continuously"],
    );
}
