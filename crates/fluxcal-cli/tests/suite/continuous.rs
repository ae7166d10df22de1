//! A gradiometer rotated continuously (no dwell, no plateau) is calibrated and aligned by a plain
//! `fluxcal calibrate SESSION.ron --out CAL.json`: the session is simulated here (4 probes,
//! 25 Hz fluxgates, 1 Hz reference, configs/lab-continuous.ron shortened to 100 s), written as a
//! user would have it, and the calibration file is compared with the simulator's truth.

use crate::common::{fluxcal, stderr, stdout, tmp};
use fluxcal::align::angle_between;
use fluxcal::calfile::CalibrationFile;
use fluxcal::sim::{LabConfig, VectorFormat, simulate_lab, write_lab_session};

#[test]
fn a_continuous_session_calibrates_and_aligns_by_default() {
    let (_g, dir) = tmp();
    let config = LabConfig::continuous_gradiometer()
        .with_samples_per_probe(2500)
        .with_seed(11);
    let sim = simulate_lab(&config).unwrap();
    write_lab_session(&dir, &sim, VectorFormat::Csv).unwrap();

    let o = fluxcal(&["calibrate", "session.ron", "--out", "cal.json"], &dir);
    let out = stdout(&o);
    assert!(o.status.success(), "{}\n{out}", stderr(&o));
    assert!(
        out.contains("mode all chosen: 0 static plateaus with a reference, fewer than the 20"),
        "the summary says which mode and why:\n{out}"
    );

    let cal = CalibrationFile::load(&dir.join("cal.json")).unwrap();
    assert_eq!(cal.sensors.len(), 4);
    assert_eq!(cal.reference_sensor.as_deref(), Some("p1"));
    let wanted = sim.truth.true_rotations(0);
    for ((entry, truth), true_rotation) in cal.sensors.iter().zip(&sim.truth.probes).zip(&wanted) {
        let s = &entry.std_error;
        let got = [entry.scale, entry.theta, entry.offset].concat();
        let sigma = [s.scale, s.theta, s.offset].concat();
        let want = truth.model.to_params();
        for j in 0..9 {
            let z = (got[j] - want[j]) / sigma[j];
            assert!(z.abs() < 4.5, "{} parameter {j}: z = {z}", entry.name);
        }
        let rotation = entry.alignment.expect("every probe is aligned");
        let error = angle_between(&rotation, true_rotation);
        let sigma = entry.alignment_sigma_rad.expect("with its σ");
        assert!(error < 2e-5, "{}: {error:e} rad", entry.name);
        if entry.name != "p1" {
            assert!(
                sigma > 0.0 && error < 4.5 * sigma,
                "{}: {error:e} rad, σ {sigma:e}",
                entry.name
            );
        }
    }
}
