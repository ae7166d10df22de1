//! `fluxcal calibrate --alignment joint` on the demo session (configs/lab-gradiometer.ron, its
//! default seed: what `fluxcal demo` simulates): every parameter and rotation within 4.5 σ of the
//! simulator's truth, and the default (`two-step`) unchanged by the flag's existence.

use crate::common::{fluxcal, stderr, tmp};
use fluxcal::align::angle_between;
use fluxcal::calfile::CalibrationFile;
use fluxcal::sim::{LAB_GRADIOMETER_RON, LabConfig, VectorFormat, simulate_lab, write_lab_session};

#[test]
fn the_joint_fit_calibrates_the_demo_session_within_its_sigma() {
    let (_g, dir) = tmp();
    let config = LabConfig::from_ron_str(LAB_GRADIOMETER_RON).unwrap();
    let sim = simulate_lab(&config).unwrap();
    write_lab_session(&dir, &sim, VectorFormat::Csv).unwrap();

    let joint = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--alignment",
            "joint",
            "--out",
            "joint.json",
        ],
        &dir,
    );
    assert!(joint.status.success(), "{}", stderr(&joint));
    assert!(
        !stderr(&joint).contains("did not converge"),
        "{}",
        stderr(&joint)
    );
    let two_step = fluxcal(
        &[
            "calibrate",
            "session.ron",
            "--alignment",
            "two-step",
            "--out",
            "two.json",
        ],
        &dir,
    );
    assert!(two_step.status.success(), "{}", stderr(&two_step));
    let default = fluxcal(&["calibrate", "session.ron", "--out", "default.json"], &dir);
    assert!(default.status.success(), "{}", stderr(&default));
    assert_eq!(
        std::fs::read(dir.join("two.json")).unwrap(),
        std::fs::read(dir.join("default.json")).unwrap(),
        "two-step is the default"
    );

    let cal = CalibrationFile::load(&dir.join("joint.json")).unwrap();
    let two = CalibrationFile::load(&dir.join("two.json")).unwrap();
    let reference = cal.reference_sensor.clone().expect("a gradiometer");
    let reference_index = cal
        .sensors
        .iter()
        .position(|s| s.name == reference)
        .unwrap();
    let wanted = sim.truth.true_rotations(reference_index);
    let mut moved = false;
    for (((entry, truth), true_rotation), two) in cal
        .sensors
        .iter()
        .zip(&sim.truth.probes)
        .zip(&wanted)
        .zip(&two.sensors)
    {
        let s = &entry.std_error;
        let got = [entry.scale, entry.theta, entry.offset].concat();
        let sigma = [s.scale, s.theta, s.offset].concat();
        let want = truth.model.to_params();
        for j in 0..9 {
            assert!(
                sigma[j] > 0.0,
                "{} parameter {j}: σ {}",
                entry.name,
                sigma[j]
            );
            let z = (got[j] - want[j]) / sigma[j];
            assert!(z.abs() < 4.5, "{} parameter {j}: z = {z}", entry.name);
        }
        moved |= got != [two.scale, two.theta, two.offset].concat();
        let rotation = entry.alignment.expect("every probe is aligned");
        let error = angle_between(&rotation, true_rotation);
        if entry.name != reference {
            let sigma = entry.alignment_sigma_rad.expect("with its σ");
            assert!(
                sigma > 0.0 && error < 4.5 * sigma,
                "{}: {error:e} rad, σ {sigma:e}",
                entry.name
            );
        }
    }
    assert!(moved, "the joint fit changed the two-step estimates");
}
