//! `fluxcal fit --solver NAME` and `--list-solvers`.

use crate::common::*;

#[test]
fn list_solvers_names_every_method_without_a_file() {
    let (_keep, dir) = tmp();
    let o = fluxcal(&["fit", "--list-solvers"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for name in [
        "gauss-newton",
        "gauss-newton-qr",
        "levenberg-marquardt",
        "huber",
        "quadric",
        "ellipsoid",
        "paper",
    ] {
        assert!(
            out.lines().any(|l| l.starts_with(&format!("{name} "))),
            "{name} missing from:\n{out}"
        );
    }
    assert!(listing(&dir).is_empty(), "--list-solvers wrote a file");
}

#[test]
fn another_solver_writes_a_calibration_and_bad_choices_are_refused() {
    let (_keep, dir) = tmp();
    paired_csv(&dir.join("paper.csv"), &grid(), 5000.0);
    let o = fluxcal(
        &[
            "fit",
            "paper.csv",
            "--solver",
            "ellipsoid",
            "--out",
            "cal.json",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let cal = fluxcal::CalibrationFile::load(&dir.join("cal.json")).unwrap();
    let scale = cal.sensors[0].scale;
    assert!((scale[0] - 1.00566).abs() < 1e-9, "{scale:?}");
    refused(
        &["fit", "paper.csv", "--solver", "simplex", "--out", "a.json"],
        &dir,
        &["--solver simplex", "no such solver", "gauss-newton"],
    );
    refused(
        &[
            "fit",
            "paper.csv",
            "--solver",
            "huber",
            "--robust",
            "huber",
            "--out",
            "b.json",
        ],
        &dir,
        &["drop --robust"],
    );
    // The published method's estimate is implausible, and refused as that method's failure,
    // naming the ways out (flags that exist), with nothing written.
    refused(
        &["fit", "paper.csv", "--solver", "paper", "--out", "c.json"],
        &dir,
        &[
            "the paper method's estimate does not fit the data (σ̂ ",
            "omit --solver, or keep it with --no-plausibility-check",
        ],
    );
    assert!(!dir.join("c.json").exists());
    // The flag it names writes the estimate.
    let o = fluxcal(
        &[
            "fit",
            "paper.csv",
            "--solver",
            "paper",
            "--no-plausibility-check",
            "--out",
            "c.json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
}
