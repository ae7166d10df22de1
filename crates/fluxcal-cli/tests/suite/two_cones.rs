//! Attitudes on two cones (two tilts of the turntable axis) do not determine the nine parameters:
//! `fit` and `calibrate` refuse them with that cause and "add attitudes at a third tilt", never
//! "did not converge", write nothing, and offer only flags the command has.

use std::path::Path;

use crate::common::{fluxcal, refused, stderr, tmp};

/// Readings of a Table-1-like sensor for full azimuth sweeps of `steps` at each tilt (the lab's
/// `B_bar = Ry(tilt)ᵀ Rz(az)ᵀ F`, field 50 000 nT dipping 60°), as `x,y,z,F`.
fn sweeps_csv(path: &Path, tilts_deg: &[f64], steps: usize) {
    let model = fluxcal::model::ErrorModel {
        scale: [1.00566, 0.999516, 1.002954],
        theta: [0.026, -0.0014, 0.0035],
        offset: [130.242, 45.845, 20.39],
    };
    let f_nt = 50_000.0;
    let (si, ci) = 60f64.to_radians().sin_cos();
    let mut text = String::from("x,y,z,F\n");
    for &tilt in tilts_deg {
        let (st, ct) = f64::to_radians(tilt).sin_cos();
        for k in 0..steps {
            let (sa, ca) = (2.0 * std::f64::consts::PI * k as f64 / steps as f64).sin_cos();
            let v = [ca * ci, -sa * ci, -si];
            let d = [ct * v[0] - st * v[2], v[1], st * v[0] + ct * v[2]];
            let bm = model.measure(&d.map(|x| f_nt * x));
            text.push_str(&format!("{:?},{:?},{:?},{f_nt:?}\n", bm[0], bm[1], bm[2]));
        }
    }
    std::fs::write(path, text).unwrap();
}

fn assert_two_cones_advice(msg: &str) {
    let first = msg.lines().next().unwrap_or_default();
    assert!(
        first.contains("two cones") && first.contains("third tilt"),
        "{msg}"
    );
    assert!(
        !msg.contains("converge") && !msg.contains("--max-iterations"),
        "{msg}"
    );
    assert!(
        msg.lines().any(|l| l.starts_with("hint: --model offsets")),
        "{msg}"
    );
}

#[test]
fn fit_refuses_two_cones_naming_them_and_the_third_tilt() {
    let (_g, dir) = tmp();
    for (name, tilts) in [("flip.csv", [0.0, 180.0]), ("right.csv", [0.0, 90.0])] {
        sweeps_csv(&dir.join(name), &tilts, 24);
        let msg = refused(
            &["fit", name, "--out", "cal.json"],
            &dir,
            &["two cones", "third tilt"],
        );
        assert_two_cones_advice(&msg);
        assert!(!dir.join("cal.json").exists());
        // Without the plausibility check it is still refused (no nonsense written).
        let msg = refused(
            &["fit", name, "--out", "cal.json", "--no-plausibility-check"],
            &dir,
            &["two cones", "third tilt"],
        );
        assert_two_cones_advice(&msg);
        // The offsets-only model is determined on two cones.
        let o = fluxcal(
            &[
                "fit",
                name,
                "--out",
                "offsets.json",
                "--model",
                "offsets",
                "--force",
            ],
            &dir,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // A third tilt fits.
    sweeps_csv(&dir.join("three.csv"), &[0.0, 90.0, 180.0], 24);
    let o = fluxcal(&["fit", "three.csv", "--out", "three.json"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn calibrate_refuses_a_lab_session_at_two_tilts() {
    let (_g, dir) = tmp();
    let config = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/lab-gradiometer.ron"
    ))
    .unwrap();
    let grid = "tilt_deg: [-144.0, -72.0, 0.0, 72.0, 144.0],";
    assert!(config.contains(grid));
    for (name, tilts) in [("flip", "[0.0, 180.0]"), ("right", "[0.0, 90.0]")] {
        let text = config.replace(grid, &format!("tilt_deg: {tilts},"));
        std::fs::write(dir.join(format!("{name}.ron")), text).unwrap();
        let o = fluxcal(
            &[
                "simulate",
                "lab",
                "--config",
                &format!("{name}.ron"),
                "--out-dir",
                name,
            ],
            &dir,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let session = format!("{name}/session.ron");
        let msg = refused(
            &["calibrate", &session, "--out", "cal.json"],
            &dir,
            &["two cones", "third tilt"],
        );
        println!("{name}: {msg}");
        assert_two_cones_advice(&msg);
    }
}
