//! Hostile cases of sessions and their σ, through the binary: a probe wired as a rotation of the
//! right axes, a wrong clock offset in a session without plateaus, rows whose reference errors are
//! shared by many rows (an interpolated slow reference, a known field that drifts), a reference
//! that reads one value throughout.

use std::path::Path;

use crate::common::{fluxcal, stderr, stdout, tmp};

#[test]
fn a_probe_wired_as_a_rotation_is_named_with_the_mapping_that_undoes_it() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    // p3's axes connected cyclically (x reads y, y reads z, z reads x): a proper rotation of 120°.
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    let cyclic = spec.replacen(
        "x: \"p3_x\",\n            y: \"p3_y\",\n            z: \"p3_z\",",
        "x: \"p3_y\",\n            y: \"p3_z\",\n            z: \"p3_x\",",
        1,
    );
    assert_ne!(cyclic, spec);
    std::fs::write(lab.join("cyclic.ron"), cyclic).unwrap();
    let o = fluxcal(&["calibrate", "cyclic.ron", "--out", "c.json"], &lab);
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains("warning: probe p3 aligns with p1 only turned by more than 45°")
            && msg.contains("map x = 'p3_x', y = 'p3_y', z = 'p3_z' in the session description"),
        "{msg}"
    );
    // Wired right: no such warning.
    let o = fluxcal(&["calibrate", "session.ron", "--out", "d.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("45°"), "{}", stderr(&o));
}

/// A short continuous session (no plateaus) in `dir/cont`.
fn continuous(dir: &Path) -> std::path::PathBuf {
    let config = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/lab-continuous.ron"
    ))
    .unwrap()
    .replace("duration_s: 600.0", "duration_s: 200.0")
    .replace("rate_hz: 25.0", "rate_hz: 10.0");
    std::fs::write(dir.join("cont.ron"), config).unwrap();
    let o = fluxcal(
        &[
            "simulate",
            "lab",
            "--config",
            "cont.ron",
            "--out-dir",
            "cont",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    dir.join("cont")
}

#[test]
fn a_wrong_clock_offset_without_plateaus_is_named() {
    let (_g, dir) = tmp();
    let cont = continuous(&dir);
    let spec = std::fs::read_to_string(cont.join("session.ron")).unwrap();
    let wrong = spec.replacen("clock_offset_s: 0.4,", "clock_offset_s: 100.0,", 1);
    assert_ne!(wrong, spec);
    std::fs::write(cont.join("wrong.ron"), wrong).unwrap();
    let o = fluxcal(
        &["calibrate", "wrong.ron", "--no-align", "--out", "c.json"],
        &cont,
    );
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    println!("{msg}");
    assert!(
        msg.contains("warning: timing.clock_offset_s = 100 s leaves 49% of the vector samples outside the reference, 0.55 s would leave 0%")
            && msg.contains("no plateaus"),
        "{msg}"
    );
    let o = fluxcal(
        &["calibrate", "session.ron", "--no-align", "--out", "d.json"],
        &cont,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("clock_offset_s"), "{}", stderr(&o));
}

/// A reproducible standard normal (LCG, Box-Muller).
fn gauss(state: &mut u64) -> f64 {
    let mut uniform = || {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let (u, v) = (uniform(), uniform());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// 6000 rows at 25 Hz of a continuously turned Table-1 sensor; `F` is the field plus `reference(i)`
/// and the sensor sees the field plus `field(i)`.
fn rows(path: &Path, reference: impl Fn(usize) -> f64, field: impl Fn(usize) -> f64) {
    let model = fluxcal::model::ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    };
    let mut state = 99;
    let mut text = String::from("x,y,z,F\n");
    for i in 0..6000 {
        let t = i as f64 / 25.0;
        let a1 = 60f64.to_radians() * (2.0 * std::f64::consts::PI * t / 47.0).sin();
        let a2 = 2.0 * std::f64::consts::PI * t / 20.0;
        let f = 50_000.0 + field(i);
        let bt = [
            f * a1.cos() * a2.cos(),
            f * a1.cos() * a2.sin(),
            f * a1.sin(),
        ];
        let bm = model.measure(&bt).map(|c| c + 0.05 * gauss(&mut state));
        text.push_str(&format!(
            "{:?},{:?},{:?},{:?}\n",
            bm[0],
            bm[1],
            bm[2],
            50_000.0 + reference(i)
        ));
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn fit_takes_sigma_from_blocks_of_rows_that_share_their_reference_errors() {
    let (_g, dir) = tmp();
    // A 0.5 Hz reference (1 nT noise) interpolated to the 25 Hz rows.
    let mut state = 5;
    let knots: Vec<f64> = (0..=121).map(|_| gauss(&mut state)).collect();
    rows(
        &dir.join("interpolated.csv"),
        |i| {
            let (k, u) = (i / 50, (i % 50) as f64 / 50.0);
            (1.0 - u) * knots[k] + u * knots[k + 1]
        },
        |_| 0.0,
    );
    let o = fluxcal(&["fit", "interpolated.csv", "--out", "c.json"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("the residuals are correlated from row to row")
            && out.contains("σ from")
            && out.contains("consecutive rows"),
        "{out}"
    );
    // The field drifts by 3 nT over the record while --field says it is constant: σ from the
    // longest blocks that leave ten, and a warning that it may still be too small.
    rows(
        &dir.join("drift.csv"),
        |_| 0.0,
        |i| 3.0 * (i as f64 / 6000.0 * 3.0).sin(),
    );
    let o = fluxcal(
        &["fit", "drift.csv", "--field", "50000", "--out", "d.json"],
        &dir,
    );
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains("warning: the residuals stay correlated beyond")
            && msg.contains("does the reference (or --field) follow the field?"),
        "{msg}"
    );
}

/// A session whose scalar file reads one value at every sample (a stuck magnetometer) calibrates
/// to that one field, and says so: the field's drift goes into the parameters unseen otherwise.
#[test]
fn a_constant_reference_in_a_session_is_said() {
    let (_g, dir) = tmp();
    let o = fluxcal(&["simulate", "lab", "--out-dir", "lab"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let lab = dir.join("lab");
    let scalar = std::fs::read_to_string(lab.join("scalar.csv")).unwrap();
    let mut lines = scalar.lines();
    let header = lines.next().unwrap();
    let stuck: String = std::iter::once(header.to_string())
        .chain(lines.map(|l| format!("{},50000.25", l.split(',').next().unwrap())))
        .map(|l| l + "\n")
        .collect();
    std::fs::write(lab.join("stuck.csv"), stuck).unwrap();
    let spec = std::fs::read_to_string(lab.join("session.ron")).unwrap();
    std::fs::write(
        lab.join("stuck.ron"),
        spec.replace("\"scalar.csv\"", "\"stuck.csv\""),
    )
    .unwrap();
    let o = fluxcal(&["calibrate", "stuck.ron", "--out", "c.json"], &lab);
    let msg = stderr(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains("warning: the reference column F of stuck.csv reads 50000.250 nT at all ")
            && msg.contains("a stuck or disconnected magnetometer?"),
        "{msg}"
    );
    let o = fluxcal(&["calibrate", "session.ron", "--out", "d.json"], &lab);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("stuck"), "{}", stderr(&o));
}
