//! The field mistakes that must never pass silently, through the binary: a probe wired with two
//! axes swapped or one inverted, a wrong clock offset, gradients from an unaligned calibration,
//! a survey probe that disagrees with the others in `apply`, malformed rows in a large file, and outputs that cannot be written or would destroy an input.
//! Sessions are simulated in the test (`fluxcal simulate lab`: four probes, 50 plateaus).

use std::path::{Path, PathBuf};

use crate::common::{fluxcal, identity_sensor, listing, refused, stderr, stdout, tmp};
use fluxcal::CalibrationFile;

const AXES: [&str; 3] = ["x", "y", "z"];

/// A simulated four-probe lab session in `dir/lab` (fluxgates.csv, scalar.csv, session.ron).
fn lab(dir: &Path) -> PathBuf {
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    dir.join("lab")
}

/// The vector file's lines, split into fields.
fn vector_rows(lab: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(lab.join("fluxgates.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect()
}

fn write_rows(path: &Path, rows: &[Vec<String>]) {
    let text: String = rows.iter().map(|r| r.join(",") + "\n").collect();
    std::fs::write(path, text).unwrap();
}

/// `session.ron` with its vector file replaced by `vector` (and `edit` applied), saved as `name`.
fn spec_with(lab: &Path, name: &str, vector: &str, edit: impl Fn(String) -> String) {
    let text = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    let text = edit(text.replace("\"fluxgates.csv\"", &format!("\"{vector}\"")));
    std::fs::write(lab.join(name), text).unwrap();
}

/// A copy of the vector file in which column `a` holds what column `b` held and vice versa: the
/// two wires of a probe crossed.
fn swap_columns(lab: &Path, file: &str, a: &str, b: &str) {
    let mut rows = vector_rows(lab);
    let header = &mut rows[0];
    let (i, j) = (
        header.iter().position(|h| h == a).unwrap(),
        header.iter().position(|h| h == b).unwrap(),
    );
    header.swap(i, j);
    write_rows(&lab.join(file), &rows);
}

/// A copy of the vector file with column `a` negated: an axis wired inverted.
fn invert_column(lab: &Path, file: &str, a: &str) {
    let mut rows = vector_rows(lab);
    let i = rows[0].iter().position(|h| h == a).unwrap();
    for row in rows.iter_mut().skip(1) {
        let v: f64 = row[i].parse().unwrap();
        row[i] = format!("{:?}", -v);
    }
    write_rows(&lab.join(file), &rows);
}

/// The mapping a wiring refusal proposes (`x = 'p3_y', y = 'p3_x'`), applied to probe `probe`'s
/// columns of the description `name`, saved as `fixed`.
fn apply_mapping(lab: &Path, message: &str, name: &str, fixed: &str) {
    let mapping = message
        .split("map ")
        .nth(1)
        .and_then(|m| m.split(" in the session description").next())
        .unwrap_or_else(|| panic!("no mapping in: {message}"));
    let mut text = std::fs::read_to_string(lab.join(name)).unwrap();
    let mut replacements = Vec::new();
    for part in mapping.split(", ") {
        let (axis, column) = part.split_once(" = ").unwrap();
        let column = column.trim_matches('\'');
        // The simulated description names probe p's columns `p_x`, `p_y`, `p_z`, one per line.
        let probe = column.trim_start_matches('-').split('_').next().unwrap();
        replacements.push((
            format!("{axis}: \"{probe}_{axis}\""),
            format!("{axis}: \"{column}\""),
        ));
    }
    for (old, new) in replacements {
        assert!(text.contains(&old), "{old} not in {name}");
        text = text.replace(&old, &new);
    }
    std::fs::write(lab.join(fixed), text).unwrap();
}

fn first_line(message: &str) -> &str {
    message.lines().next().unwrap_or_default()
}

fn calibration(lab: &Path, file: &str) -> CalibrationFile {
    CalibrationFile::load(&lab.join(file)).unwrap()
}

// ---------------------------------------------------------------------------------------------
// 1. Handedness and wiring.

/// `wired.csv` (already written) calibrated through `wired.ron` is refused with `expected` on a
/// short first line; both files are then removed for the next case.
fn refused_as_wired(lab: &Path, expected: &str) {
    spec_with(lab, "wired.ron", "wired.csv", |t| t);
    let msg = refused(
        &["calibrate", "wired.ron", "--out", "c.json"],
        lab,
        &[expected],
    );
    assert!(first_line(&msg).chars().count() <= 160, "{msg}");
    std::fs::remove_file(lab.join("wired.csv")).unwrap();
    std::fs::remove_file(lab.join("wired.ron")).unwrap();
}

#[test]
fn every_single_swap_on_probe_p3_is_refused_with_the_mapping_that_fixes_it() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        let (ca, cb) = (format!("p3_{}", AXES[a]), format!("p3_{}", AXES[b]));
        swap_columns(&lab, "wired.csv", &ca, &cb);
        let (xa, xb) = (AXES[a], AXES[b]);
        refused_as_wired(
            &lab,
            &format!(
                "probe p3 looks wired with {xa} and {xb} swapped: map {xa} = '{cb}', {xb} = '{ca}'"
            ),
        );
    }
}

#[test]
fn every_single_inversion_on_probe_p3_is_refused_with_the_mapping_that_fixes_it() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    for axis in AXES {
        invert_column(&lab, "wired.csv", &format!("p3_{axis}"));
        refused_as_wired(
            &lab,
            &format!("probe p3 looks wired with {axis} inverted: map {axis} = '-p3_{axis}'"),
        );
    }
}

#[test]
fn the_proposed_mapping_gives_back_the_calibration_of_the_probe_wired_right() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    // Without alignment (fast): the fits alone must come out identical.
    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--no-align",
            "--out",
            "clean.json",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let clean = calibration(&lab, "clean.json");

    swap_columns(&lab, "swapped.csv", "p3_x", "p3_y");
    spec_with(&lab, "swapped.ron", "swapped.csv", |t| t);
    invert_column(&lab, "inverted.csv", "p3_z");
    spec_with(&lab, "inverted.ron", "inverted.csv", |t| t);
    for name in ["swapped", "inverted"] {
        let ron = format!("{name}.ron");
        let o = fluxcal(&["calibrate", &ron, "--out", "c.json"], &lab);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let fixed = format!("{name}-fixed.ron");
        apply_mapping(&lab, &stderr(&o), &ron, &fixed);
        let out = format!("{name}.json");
        let o = fluxcal(&["calibrate", &fixed, "--no-align", "--out", &out], &lab);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        // The mapping undoes the fault exactly: the same numbers reach the fit.
        assert_eq!(calibration(&lab, &out), clean, "{name}");
    }
    // And the aligner, which refused the probe as wired, takes it so mapped.
    let o = fluxcal(
        &["calibrate", "inverted-fixed.ron", "--out", "aligned.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let p3 = calibration(&lab, "aligned.json").sensors[2].clone();
    let angle = fluxcal::align::rotation_angle(&p3.alignment.unwrap());
    // The simulated mounting of p3 is 1.2° (plus the calibrated frame's own small tilt).
    assert!((angle.to_degrees() - 1.2).abs() < 0.5, "{angle} rad");
}

#[test]
fn a_miswired_reference_probe_is_named_itself() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    swap_columns(&lab, "wired.csv", "p1_y", "p1_z");
    spec_with(&lab, "wired.ron", "wired.csv", |t| t);
    refused(
        &["calibrate", "wired.ron", "--out", "c.json"],
        &lab,
        &["probe p1 looks wired with y and z swapped: map y = 'p1_z', z = 'p1_y'"],
    );
}

// ---------------------------------------------------------------------------------------------
// 2. Clock offset.

/// The description with `timing.clock_offset_s` set to `offset_s` (the truth is 0.4 s).
fn with_offset(lab: &Path, name: &str, offset_s: &str) {
    spec_with(lab, name, "fluxgates.csv", |t| {
        t.replace(
            "clock_offset_s: 0.4,",
            &format!("clock_offset_s: {offset_s},"),
        )
    });
}

/// The offset a refusal suggests, checked to lie within a reference period (2 s) of the truth
/// (0.4 s): the estimate refines it.
fn suggested_offset_s(msg: &str) -> f64 {
    let suggested: f64 = msg
        .split("set timing.clock_offset_s = ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no suggested offset in: {msg}"));
    assert!((suggested - 0.4).abs() <= 2.0, "{suggested} s: {msg}");
    suggested
}

#[test]
fn a_clock_offset_300_s_wrong_is_refused_with_one_that_fits() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    with_offset(&lab, "wrong.ron", "300");
    let msg = refused(
        &["calibrate", "wrong.ron", "--out", "c.json"],
        &lab,
        &["timing.clock_offset_s = 300 s does not fit the data"],
    );
    assert!(first_line(&msg).chars().count() <= 160, "{msg}");
    let suggested = suggested_offset_s(&msg);
    // Asking for the estimate instead: its search around 300 s cannot reach the truth, and the
    // refusal names the offset that fits rather than the search interval.
    let estimated = refused(
        &[
            "calibrate",
            "wrong.ron",
            "--estimate-clock-offset",
            "--out",
            "c.json",
        ],
        &lab,
        &["timing.clock_offset_s = 300 s does not fit the data"],
    );
    assert_eq!(suggested_offset_s(&estimated), suggested, "{estimated}");
    with_offset(&lab, "right.ron", &format!("{suggested:?}"));
    let o = fluxcal(
        &["calibrate", "right.ron", "--no-align", "--out", "c.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning:"), "{}", stderr(&o));
}

/// Seed 20038 of the default lab at 20 attitudes: a session whose residual σ is twice smaller at
/// 3 s than at the true 0.4 s by chance (11 degrees of freedom, hundreds of offsets scanned). With
/// fixed bars it was refused; the bar for few plateaus accepts it, while 300 s is still refused.
#[test]
fn a_chance_minimum_at_few_plateaus_does_not_refuse_the_true_offset() {
    let (_g, dir) = tmp();
    let config = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/lab-gradiometer.ron"
    ))
    .unwrap();
    let start = config.find("attitudes: Grid(").unwrap();
    let end = start + config[start..].find("),").unwrap() + 2;
    let config = format!(
        "{}attitudes: Spiral(count: 20),{}",
        &config[..start],
        &config[end..]
    );
    std::fs::write(dir.join("lab20.ron"), config).unwrap();
    let o = fluxcal(
        &[
            "simulate",
            "lab",
            "--config",
            "lab20.ron",
            "--seed",
            "20038",
            "--out-dir",
            "lab",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    let o = fluxcal(
        &["calibrate", "session.ron", "--out", "c.json", "--no-align"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("clock offset"), "{}", stderr(&o));
    with_offset(&lab, "wrong.ron", "300");
    // At 300 s most of this short session's plateaus fall outside the reference: named as such,
    // not blamed on the attitudes by the fit after it.
    let msg = refused(
        &["calibrate", "wrong.ron", "--out", "d.json", "--no-align"],
        &lab,
        &["timing.clock_offset_s = 300 s leaves", "puts 20 inside"],
    );
    suggested_offset_s(&msg);
}

#[test]
fn a_clock_offset_a_few_seconds_wrong_warns_and_the_true_one_does_not() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    with_offset(&lab, "off.ron", "3");
    let o = fluxcal(
        &["calibrate", "off.ron", "--out", "c.json", "--no-align"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let warning = stderr(&o)
        .lines()
        .find(|l| l.starts_with("warning:"))
        .map(String::from)
        .unwrap_or_else(|| panic!("no warning: {}", stderr(&o)));
    assert!(
        warning.contains("clock offset") && warning.contains("timing.clock_offset_s = 3 s"),
        "{warning}"
    );
    let o = fluxcal(
        &["calibrate", "session.ron", "--out", "d.json", "--no-align"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning:"), "{}", stderr(&o));
}

#[test]
fn the_estimate_names_the_field_that_widens_its_search_and_the_field_exists() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    // With the declared offset's check on, the estimate ending at its search's edge gives way to
    // the check's refusal naming 0.6 s (the 300 s test above); with it off, the estimate's own
    // message names the field that widens the search.
    with_offset(&lab, "far.ron", "30");
    let far = std::fs::read_to_string(lab.join("far.ron")).unwrap();
    assert!(far.contains("check_clock_offset: true"), "{far}");
    std::fs::write(
        lab.join("far.ron"),
        far.replace("check_clock_offset: true", "check_clock_offset: false"),
    )
    .unwrap();
    refused(
        &[
            "calibrate",
            "far.ron",
            "--estimate-clock-offset",
            "--out",
            "c.json",
        ],
        &lab,
        &["widen it with timing.clock_offset_search_s"],
    );
    // The field is read: a nonsensical value is refused naming it.
    spec_with(&lab, "bad.ron", "fluxgates.csv", |t| {
        t.replace(
            "clock_offset_s: 0.4,",
            "clock_offset_s: 0.4, clock_offset_search_s: -1.0,",
        )
    });
    refused(
        &[
            "calibrate",
            "bad.ron",
            "--estimate-clock-offset",
            "--out",
            "c.json",
        ],
        &lab,
        &["timing.clock_offset_search_s"],
    );
}

// ---------------------------------------------------------------------------------------------
// 3. Unaligned gradients.

fn identity_calibration(lab: &Path, file: &str, aligned: bool) {
    let sensors = ["p1", "p2", "p3", "p4"]
        .iter()
        .map(|n| {
            let mut s = identity_sensor(n);
            if aligned {
                s.alignment = Some([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
            }
            s
        })
        .collect();
    CalibrationFile {
        sensors,
        reference_sensor: Some("p1".into()),
        session_date: None,
    }
    .save(&lab.join(file), true)
    .unwrap();
}

#[test]
fn apply_refuses_gradients_from_an_unaligned_calibration_unless_asked() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let o = fluxcal(
        &["calibrate", "session.ron", "--no-align", "--out", "c.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let apply = [
        "apply",
        "c.json",
        "--session",
        "session.ron",
        "--out",
        "g.csv",
    ];
    let msg = refused(
        &apply,
        &lab,
        &["--no-align", "--allow-unaligned", "not aligned"],
    );
    assert!(first_line(&msg).chars().count() <= 160, "{msg}");
    let mut allowed = apply.to_vec();
    allowed.push("--allow-unaligned");
    let o = fluxcal(&allowed, &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("gradients UNALIGNED (--allow-unaligned"),
        "{}",
        stdout(&o)
    );
    // An aligned calibration needs no flag and gets no note.
    identity_calibration(&lab, "aligned.json", true);
    let o = fluxcal(
        &[
            "apply",
            "aligned.json",
            "--session",
            "session.ron",
            "--out",
            "h.csv",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stdout(&o).contains("UNALIGNED"), "{}", stdout(&o));
    identity_calibration(&lab, "unaligned.json", false);
    refused(
        &[
            "apply",
            "unaligned.json",
            "--session",
            "session.ron",
            "--out",
            "i.csv",
        ],
        &lab,
        &["probes p1, p2, p3, p4 are not aligned"],
    );
}

/// The median disagreement of probes p2, p3, p4 with p1 over `session` (corrected by `cal`), the
/// statistic `apply` judges, computed through the library without the check.
fn disagreements(lab: &Path, cal: &str, session: &str) -> Vec<f64> {
    let cal_path = lab.join(cal);
    let calibration = CalibrationFile::load(&cal_path).unwrap();
    let chunks =
        fluxcal::apply::apply_session(&calibration, &cal_path, &lab.join(session), 1 << 20)
            .unwrap()
            .without_agreement_check();
    let chunk = chunks.into_iter().next().unwrap().unwrap();
    (1..4)
        .map(|p| {
            fluxcal::agreement::median_disagreement(
                chunk.data.corrected_nt(p),
                chunk.data.corrected_nt(0),
            )
        })
        .collect()
}

#[test]
fn apply_refuses_a_survey_probe_with_an_axis_swapped_or_inverted_naming_the_fix() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let o = fluxcal(&["calibrate", "session.ron", "--out", "c.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    swap_columns(&lab, "swapped.csv", "p3_x", "p3_y");
    spec_with(&lab, "swapped.ron", "swapped.csv", |t| t);
    invert_column(&lab, "inverted.csv", "p3_z");
    spec_with(&lab, "inverted.ron", "inverted.csv", |t| t);
    let apply = |session: &str, out: &str, extra: &[&str]| {
        let mut args = vec!["apply", "c.json", "--session", session, "--out", out];
        args.extend(extra);
        args.iter().map(|a| a.to_string()).collect::<Vec<_>>()
    };
    let run = |args: &[String]| fluxcal(&args.iter().map(String::as_str).collect::<Vec<_>>(), &lab);

    // The statistic: wired right against miswired.
    let good = disagreements(&lab, "c.json", "session.ron");
    let swapped = disagreements(&lab, "c.json", "swapped.ron");
    let inverted = disagreements(&lab, "c.json", "inverted.ron");
    println!(
        "median |B_p − B_p1| / |B_p1| of p2, p3, p4: wired right {good:?}, p3 x/y swapped {swapped:?}, p3 z inverted {inverted:?}"
    );
    let bar = fluxcal::agreement::DISAGREEMENT_BAR;
    assert!(good.iter().all(|&g| g < 0.01), "{good:?}");
    assert!(
        swapped[1] > 2.0 * bar && inverted[1] > 2.0 * bar,
        "{swapped:?} {inverted:?}"
    );

    // Wired right: written, as before.
    let o = run(&apply("session.ron", "good.csv", &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(lab.join("good.csv").exists());

    // Miswired: refused naming the probe and the fix, nothing written (also when the window of
    // the check spans several chunks, which then went to the temporary file).
    for chunk_rows in ["65536", "1000"] {
        let args = apply("swapped.ron", "bad.csv", &["--chunk-rows", chunk_rows]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let msg = refused(
            &args,
            &lab,
            &[
                "error: p3 disagrees with p1 by ",
                "x and y swapped? map x = 'p3_y', y = 'p3_x' in swapped.ron",
                "hint: --allow-disagreement",
            ],
        );
        assert!(!lab.join("bad.csv").exists(), "{msg}");
    }
    let args = apply("inverted.ron", "bad.csv", &[]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(
        &args,
        &lab,
        &[
            "p3 disagrees with p1",
            "z inverted? map z = '-p3_z' in inverted.ron",
        ],
    );

    // The proposed mapping fixes it.
    let msg = stderr(&run(&apply("swapped.ron", "bad.csv", &[])));
    let mapping = msg
        .split("map ")
        .nth(1)
        .and_then(|m| m.split(" in swapped.ron").next())
        .unwrap();
    let text = std::fs::read_to_string(lab.join("swapped.ron")).unwrap();
    let fixed = mapping.split(", ").fold(text, |t, part| {
        let (axis, column) = part.split_once(" = ").unwrap();
        t.replace(
            &format!("{axis}: \"p3_{axis}\""),
            &format!("{axis}: \"{}\"", column.trim_matches('\'')),
        )
    });
    std::fs::write(lab.join("swapped-fixed.ron"), fixed).unwrap();
    let o = run(&apply("swapped-fixed.ron", "fixed.csv", &[]));
    assert!(o.status.success(), "{mapping}: {}", stderr(&o));

    // One probe: nothing to compare with.
    spec_with(&lab, "one.ron", "swapped.csv", |t| {
        let start = t.find("sensors: [").unwrap();
        let end = t.find("    timing:").unwrap();
        format!(
            "{}sensors: [\n        (name: \"p3\", x: \"p3_x\", y: \"p3_y\", z: \"p3_z\"),\n    ],\n{}",
            &t[..start],
            &t[end..]
        )
    });
    let o = fluxcal(
        &[
            "apply",
            "c.json",
            "--session",
            "one.ron",
            "--out",
            "one.csv",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));

    // A survey whose probes really differ that much: the flag writes it.
    let o = run(&apply(
        "swapped.ron",
        "allowed.csv",
        &["--allow-disagreement"],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(lab.join("allowed.csv").exists());
}

/// A calibration file whose alignment of p3 was transposed by hand (a file cannot show it: the
/// transpose is a rotation too) is refused by `apply` as turned, with the angle and the likely
/// cause, and writes nothing; the calibration as written passes; `--allow-disagreement` writes.
#[test]
fn apply_refuses_a_transposed_alignment_as_a_turned_probe() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let o = fluxcal(&["calibrate", "session.ron", "--out", "c.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut cal = calibration(&lab, "c.json");
    let p3 = cal.sensors.iter_mut().find(|s| s.name == "p3").unwrap();
    let a = p3.alignment.expect("p3 aligned");
    let angle_deg = ((a[0][0] + a[1][1] + a[2][2] - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    p3.alignment = Some(std::array::from_fn(|i| std::array::from_fn(|j| a[j][i])));
    cal.save(&lab.join("transposed.json"), true).unwrap();
    let apply = |cal: &str, out: &str, extra: &[&str]| {
        let mut args = vec!["apply", cal, "--session", "session.ron", "--out", out];
        args.extend(extra);
        fluxcal(&args, &lab)
    };
    let o = apply("c.json", "good.csv", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let msg = refused(
        &[
            "apply",
            "transposed.json",
            "--session",
            "session.ron",
            "--out",
            "bad.csv",
        ],
        &lab,
        &[
            "error: p3's field is turned ",
            "° from p1's at equal magnitudes: is p3's alignment in the calibration file transposed",
            "hint: --allow-disagreement",
        ],
    );
    println!("p3 mounted {angle_deg:.3}° from p1; the transposed file: {msg}");
    assert!(!lab.join("bad.csv").exists(), "{msg}");
    assert!(first_line(&msg).chars().count() <= 160, "{msg}");
    // The angle said is about twice the mounting's (the median over attitudes of the angle
    // between the two fields is below the rotation's own).
    let said: f64 = msg
        .split("turned ")
        .nth(1)
        .and_then(|m| m.split('°').next())
        .and_then(|m| m.parse().ok())
        .unwrap();
    assert!(
        said > 1.0 * angle_deg && said < 2.05 * angle_deg,
        "{said} against {angle_deg}"
    );
    let o = apply("transposed.json", "allowed.csv", &["--allow-disagreement"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The lab's vector file repeated five times end to end (99 500 epochs, 796 s each), with probe
/// p3's x axis reading 0 from epoch `dead_from` on (`None`: never).
fn long_survey(lab: &Path, file: &str, dead_from: Option<usize>) {
    let rows = vector_rows(lab);
    let column = rows[0].iter().position(|h| h == "p3_x").unwrap();
    let data = &rows[1..];
    let period_s = 0.04 * data.len() as f64;
    let mut out = vec![rows[0].clone()];
    for repeat in 0..5 {
        for row in data {
            let mut row = row.clone();
            let t: f64 = row[0].parse().unwrap();
            row[0] = format!("{}", t + repeat as f64 * period_s);
            if dead_from.is_some_and(|d| out.len() > d) {
                row[column] = "0".into();
            }
            out.push(row);
        }
    }
    write_rows(&lab.join(file), &out);
}

/// A probe that fails during the survey — its x axis reads 0 from epoch 70 000 on, after a first
/// window of 65 536 epochs that agreed — is refused naming when (the middle of the last window that
/// agreed as the last time known good), not a wiring fault, and nothing is written; the same survey
/// without the failure is written, and so is the failed one with `--allow-disagreement`.
#[test]
fn apply_refuses_a_probe_that_fails_during_the_survey_naming_when() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let o = fluxcal(&["calibrate", "session.ron", "--out", "c.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    long_survey(&lab, "long.csv", None);
    spec_with(&lab, "long.ron", "long.csv", |t| t);
    long_survey(&lab, "failed.csv", Some(70_000));
    spec_with(&lab, "failed.ron", "failed.csv", |t| t);
    let apply = |session: &'static str, extra: &[&'static str]| {
        let mut args = vec!["apply", "c.json", "--session", session, "--out", "out.csv"];
        args.extend(extra);
        args
    };

    let o = fluxcal(&apply("long.ron", &[]), &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_file(lab.join("out.csv")).unwrap();
    let time_after = |msg: &str, before: &str| -> f64 {
        msg.split(before)
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no time after {before:?} in: {msg}"))
    };
    // In chunks of the window's size, and in one chunk holding the whole survey (the second
    // window then begins inside it).
    for chunk_rows in [&[][..], &["--chunk-rows", "200000"][..]] {
        let msg = refused(
            &apply("failed.ron", chunk_rows),
            &lab,
            &[
                "error: p3 disagrees with p1 by ",
                "did a probe or its cable fail? end the vector file before t = ",
                "they agreed until t = ",
                "hint: --allow-disagreement writes the whole survey anyway",
            ],
        );
        println!("{msg}");
        assert!(!lab.join("out.csv").exists(), "{msg}");
        assert!(!msg.contains("swapped"), "{msg}");
        // The window that failed begins at epoch 65 536 (0.04 s apart); the one before agreed,
        // so the failure began after its middle epoch, 32 768.
        let from = time_after(&msg, "by t = ");
        assert!((from - 65_536.0 * 0.04).abs() < 0.01, "{from} s: {msg}");
        let until = time_after(&msg, "before t = ");
        assert!((until - 32_768.0 * 0.04).abs() < 0.01, "{until} s: {msg}");
        assert!(until < 70_000.0 * 0.04);
    }

    let o = fluxcal(&apply("failed.ron", &["--allow-disagreement"]), &lab);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn apply_skips_the_agreement_check_for_unaligned_probes() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    swap_columns(&lab, "swapped.csv", "p3_x", "p3_y");
    spec_with(&lab, "swapped.ron", "swapped.csv", |t| t);
    // Unaligned (`--no-align`, applied with `--allow-unaligned`): the frames differ by the
    // mountings, so the vectors are not compared.
    let o = fluxcal(
        &["calibrate", "session.ron", "--no-align", "--out", "c.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = fluxcal(
        &[
            "apply",
            "c.json",
            "--session",
            "swapped.ron",
            "--out",
            "u.csv",
            "--allow-unaligned",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.status.success(), "{}", stderr(&o));
}

// ---------------------------------------------------------------------------------------------
// 4. Bad rows.

/// The vector file with two malformed rows: line 101 unparsable, line 2001 short.
fn with_bad_rows(lab: &Path) {
    let mut rows = vector_rows(lab);
    rows[100][5] = "abc".into();
    rows[2000].truncate(4);
    write_rows(&lab.join("fluxgates.csv"), &rows);
}

#[test]
fn skip_invalid_drops_bad_rows_in_calibrate_and_apply_counted_by_reason() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    with_bad_rows(&lab);
    refused(
        &["calibrate", "session.ron", "--no-align", "--out", "c.json"],
        &lab,
        &["line 101", "--skip-invalid"],
    );
    let counted = "skipped 2 rows of lab/fluxgates.csv: 1 with the wrong number of fields (line 2001), \
                   1 unparsable (line 101)";
    let counted = counted.replace("lab/", "");
    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--no-align",
            "--skip-invalid",
            "--out",
            "c.json",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains(&counted), "{}", stderr(&o));
    assert!(stdout(&o).contains("samples read 19898"), "{}", stdout(&o));

    let apply = [
        "apply",
        "c.json",
        "--session",
        "session.ron",
        "--allow-unaligned",
        "--out",
        "g.csv",
    ];
    refused(&apply, &lab, &["line 101", "--skip-invalid"]);
    let mut skipping = apply.to_vec();
    skipping.push("--skip-invalid");
    let o = fluxcal(&skipping, &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains(&counted), "{}", stderr(&o));
    assert!(stdout(&o).contains("wrote 19898 samples"), "{}", stdout(&o));

    // The same from the session description.
    spec_with(&lab, "skipping.ron", "fluxgates.csv", |t| {
        t.replacen("(\n", "(\n    skip_invalid: true,\n", 1)
    });
    let o = fluxcal(
        &["calibrate", "skipping.ron", "--no-align", "--out", "d.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains(&counted), "{}", stderr(&o));
}

/// Every `--flag` that a message or help text of the library or the CLI names.
fn flags_named_in_sources() -> std::collections::BTreeSet<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut dirs = vec![root.join("src")];
    for entry in std::fs::read_dir(root.join("crates")).unwrap() {
        dirs.push(entry.unwrap().path().join("src"));
    }
    let mut flags = std::collections::BTreeSet::new();
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
                continue;
            }
            if path.extension().and_then(|e| e.to_str()) != Some("rs") {
                continue;
            }
            for line in std::fs::read_to_string(&path).unwrap().lines() {
                let code = line.trim_start();
                // Plain comments are no message; doc comments become `--help` text.
                if code.starts_with("//") && !code.starts_with("///") && !code.starts_with("//!") {
                    continue;
                }
                let mut rest = line;
                while let Some(i) = rest.find("--") {
                    let after = &rest[i + 2..];
                    let name: String = after
                        .chars()
                        .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '-')
                        .collect();
                    let before = rest[..i].chars().last();
                    if name.len() > 1
                        && name.starts_with(|c: char| c.is_ascii_lowercase())
                        && !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '-')
                    {
                        flags.insert(format!("--{}", name.trim_end_matches('-')));
                    }
                    rest = &after[name.len()..];
                }
            }
        }
    }
    flags
}

#[test]
fn every_flag_a_message_names_exists() {
    let (_g, dir) = tmp();
    // Every subcommand's help, found by walking the command tree from `fluxcal --help`.
    let mut help = String::new();
    let mut commands: Vec<Vec<String>> = vec![Vec::new()];
    while let Some(command) = commands.pop() {
        let mut args: Vec<&str> = command.iter().map(String::as_str).collect();
        args.push("--help");
        let o = fluxcal(&args, &dir);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let text = stdout(&o);
        let listed = text
            .split("Commands:")
            .nth(1)
            .and_then(|t| t.split("\n\n").next())
            .unwrap_or_default();
        for line in listed.lines() {
            if let Some(name) = line.split_whitespace().next().filter(|&n| n != "help") {
                let mut sub = command.clone();
                sub.push(name.to_owned());
                commands.push(sub);
            }
        }
        help.push_str(&text);
    }
    assert!(
        help.contains("--allow-unaligned") && help.contains("--step-deg"),
        "{help}"
    );
    let defined: std::collections::BTreeSet<&str> = help
        .split_whitespace()
        .filter(|w| w.starts_with("--"))
        .map(|w| w.trim_end_matches(|c: char| !(c.is_ascii_alphanumeric() || c == '-')))
        .collect();
    let named = flags_named_in_sources();
    assert!(
        named.contains("--skip-invalid") && named.contains("--allow-unaligned"),
        "the scan finds the flags: {named:?}"
    );
    let missing: Vec<&String> = named
        .iter()
        .filter(|f| !defined.contains(f.as_str()))
        .collect();
    assert!(missing.is_empty(), "named but not defined: {missing:?}");
}

// ---------------------------------------------------------------------------------------------
// 5. Outputs first.

#[test]
fn an_output_that_is_an_input_is_refused_before_any_work() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let before = std::fs::read(lab.join("session.ron")).unwrap();
    let before_vector = std::fs::read(lab.join("fluxgates.csv")).unwrap();
    identity_calibration(&lab, "aligned.json", true);
    let calibrate = [
        "calibrate",
        "session.ron",
        "--out",
        "session.ron",
        "--force",
    ];
    let apply = [
        "apply",
        "aligned.json",
        "--session",
        "session.ron",
        "--out",
        "fluxgates.csv",
        "--force",
    ];
    for (args, out) in [
        (&calibrate[..], "session.ron"),
        (&apply[..], "fluxgates.csv"),
    ] {
        let o = fluxcal(args, &lab);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("--out {out} is an input of this run")),
            "{}",
            stderr(&o)
        );
        assert!(stdout(&o).is_empty(), "work was done: {}", stdout(&o));
    }
    assert_eq!(
        std::fs::read(lab.join("fluxgates.csv")).unwrap(),
        before_vector
    );
    // Also through another name (a hard link).
    std::fs::hard_link(lab.join("session.ron"), lab.join("link.ron")).unwrap();
    let o = fluxcal(
        &["calibrate", "session.ron", "--out", "link.ron", "--force"],
        &lab,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is an input"), "{}", stderr(&o));
    assert_eq!(std::fs::read(lab.join("session.ron")).unwrap(), before);
}

#[test]
fn unwritable_outputs_are_refused_before_any_work_and_leave_no_report() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    // /proc takes no new files, not even from root.
    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--report",
            "R",
            "--out",
            "/proc/c.json",
        ],
        &lab,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--out /proc/c.json: cannot write in /proc"),
        "{}",
        stderr(&o)
    );
    assert!(stdout(&o).is_empty(), "work was done: {}", stdout(&o));
    assert!(!lab.join("R").exists());
    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--report",
            "/proc/R",
            "--out",
            "c.json",
        ],
        &lab,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--report /proc/R"), "{}", stderr(&o));
    assert!(stdout(&o).is_empty() && !lab.join("c.json").exists());
    identity_calibration(&lab, "id.json", true);
    let o = fluxcal(
        &[
            "apply",
            "id.json",
            "--session",
            "session.ron",
            "--out",
            "/proc/o.csv",
        ],
        &lab,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--out /proc/o.csv: cannot write"),
        "{}",
        stderr(&o)
    );
    assert!(stdout(&o).is_empty());
}

/// The pid of a process that has ended.
fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

#[test]
fn the_temporaries_of_a_killed_run_are_removed_by_the_next_one() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let dead = dead_pid();
    let live = std::process::id();
    let stale_file = format!(".fluxcal-{dead}-a1B2c3.tmp");
    let stale_dir = format!(".fluxcal-staging-{dead}-x9Y8z7");
    let kept = [
        format!(".fluxcal-{live}-a1B2c3.tmp"),
        ".fluxcal-notes.tmp".to_owned(),
        format!("fluxcal-{dead}-a1B2c3.tmp"),
    ];
    std::fs::write(lab.join(&stale_file), "partial").unwrap();
    std::fs::create_dir(lab.join(&stale_dir)).unwrap();
    std::fs::write(lab.join(&stale_dir).join("index.html"), "partial").unwrap();
    for k in &kept {
        std::fs::write(lab.join(k), "not stale").unwrap();
    }
    let o = fluxcal(
        &["calibrate", "session.ron", "--no-align", "--out", "c.json"],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let left = listing(&lab);
    assert!(!left.contains(Path::new(&stale_file)), "{left:?}");
    assert!(!left.contains(Path::new(&stale_dir)), "{left:?}");
    for k in &kept {
        assert!(left.contains(Path::new(k)), "{k} removed: {left:?}");
    }
}

#[test]
fn report_and_calibration_are_written_together() {
    let (_g, dir) = tmp();
    let lab = lab(&dir);
    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--no-align",
            "--report",
            "R",
            "--out",
            "c.json",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(lab.join("R/index.html").exists() && lab.join("c.json").exists());
    // Nothing of ours is left beside them.
    let temporaries: Vec<_> = listing(&lab)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".fluxcal-"))
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
}

// ---------------------------------------------------------------------------------------------
// Model error the noise inside the plateaus cannot see.

/// The scalar file with its field stepped while the turntable moves: plateau `k` (12 s dwells, 4 s
/// moves, the reference 0.4 s behind) shifted by its own 0.6 sin(2.4 k) nT, about 4× a row's noise.
fn scalar_stepped_between_plateaus(lab: &Path) {
    let text = std::fs::read_to_string(lab.join("scalar.csv")).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let (t, f) = line.split_once(',').unwrap();
        let (t, f): (f64, f64) = (t.parse().unwrap(), f.parse().unwrap());
        let k = ((t + 2.0) / 16.0).floor();
        out += &format!("{t},{}\n", f + 0.6 * (2.4 * k).sin());
    }
    std::fs::write(lab.join("scalar_steps.csv"), out).unwrap();
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    std::fs::write(
        lab.join("steps.ron"),
        spec.replace("\"scalar.csv\"", "\"scalar_steps.csv\""),
    )
    .unwrap();
}

/// Per probe: (χ²/ν, its p-value, the Birge factor, the scaling rule, the offsets' σ).
fn sigma_sources(lab: &Path, file: &str) -> Vec<(f64, f64, f64, String, [f64; 3])> {
    calibration(lab, file)
        .sensors
        .iter()
        .map(|s| {
            let src = s.sigma_source.as_ref().expect("a session calibration");
            (
                src.chi2_per_dof.unwrap(),
                src.chi2_p_value.unwrap(),
                src.birge_factor.unwrap(),
                serde_json::to_string(&src.sigma_scaling.unwrap()).unwrap(),
                s.std_error.offset,
            )
        })
        .collect()
}

/// A reference that steps between plateaus (a disturbance while the turntable moves, which the
/// scatter inside the plateaus cannot see) fails the χ² test: `calibrate` warns, naming every
/// probe and what to look for, and scales each σ by √(χ²/ν). The clean session passes the test and
/// keeps the measured-noise σ, unless `--sigma-scaling always` asks for the scaling regardless.
#[test]
fn a_reference_that_steps_between_plateaus_warns_and_scales_the_sigma() {
    let (_t, dir) = tmp();
    let lab = lab(&dir);
    let o = fluxcal(&["calibrate", "session.ron", "--out", "clean.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("scatter"), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("agree with that noise"),
        "{}",
        stdout(&o)
    );
    let clean = sigma_sources(&lab, "clean.json");
    for (chi2, p, birge, rule, _) in &clean {
        assert!(*p >= 0.01 && *birge == 1.0, "{chi2} {p} {birge}");
        assert_eq!(rule, "\"when_inconsistent\"");
    }

    scalar_stepped_between_plateaus(&lab);
    let o = fluxcal(&["calibrate", "steps.ron", "--out", "steps.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    for name in ["p1", "p2", "p3", "p4"] {
        assert!(
            err.contains(&format!("warning: {name}'s plateau means scatter")),
            "{err}"
        );
    }
    assert!(err.contains("look for a field gradient"), "{err}");
    crate::common::assert_user_words(&err);
    assert!(
        stdout(&o).contains("the plateau residuals of p1, p2, p3, p4 scatter more than that noise"),
        "{}",
        stdout(&o)
    );
    for ((chi2, p, birge, _, offset), clean) in sigma_sources(&lab, "steps.json").iter().zip(&clean)
    {
        assert!(
            *p < 1e-6 && *birge >= *chi2 && *chi2 > 4.0,
            "{chi2} {p} {birge}"
        );
        for (now, before) in offset.iter().zip(&clean.4) {
            let grown = now / before;
            assert!(grown > 0.8 * chi2.sqrt(), "{grown} against √{chi2}");
        }
    }

    let o = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--sigma-scaling",
            "always",
            "--out",
            "always.json",
        ],
        &lab,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Scaled, but the residuals pass the test: no warning, and the line says why it grew.
    assert!(!stderr(&o).contains("scatter"), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("scaled by max(1, χ²/ν) all the same (sigma_scaling: always)"),
        "{}",
        stdout(&o)
    );
    for ((chi2, _, birge, rule, offset), clean) in
        sigma_sources(&lab, "always.json").iter().zip(&clean)
    {
        assert_eq!(rule, "\"always\"");
        assert!(*birge >= chi2.max(1.0), "{chi2} {birge}");
        for (now, before) in offset.iter().zip(&clean.4) {
            assert!(*now >= before * (1.0 - 1e-12), "{now} {before}");
        }
    }
}
