//! A survey-processing crate's whole flow, without the CLI: columns → fit → σ → save the
//! calibration → load it → apply it to a survey session, with gradients. `main` is the flow; the
//! two functions below it only make up the data.
//!
//! Run: `cargo run --example library_use`

use std::path::Path;

use fluxcal::{CalibrationFile, ErrorModel, FitOptions, apply_session, calibration_entry};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::temp_dir().join(format!("fluxcal-example-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let truth = truth();
    let mut file = CalibrationFile {
        sensors: vec![],
        reference_sensor: None,
        session_date: None,
    };
    for (i, model) in truth.iter().enumerate() {
        // 1. Columns from the application's own buffers, 2. fit, 3. estimates ± σ.
        let [x, y, z, f] = columns(model);
        let result = fluxcal::fit_columns(&x, &y, &z, &f, &FitOptions::default())?;
        let (value, sigma) = (result.model.offset, result.std_error.offset);
        println!(
            "p{}: offsets {value:.2?} ± {sigma:.2?} nT (truth {:?})",
            i + 1,
            model.offset
        );
        let mut entry = calibration_entry(format!("p{}", i + 1), &result);
        entry.position = Some([0.5 * i as f64, 0.0, 0.0]); // m, along the bar
        file.sensors.push(entry);
    }
    // 4. Save the calibration (atomically; JSON by extension).
    let cal_path = dir.join("calibration.json");
    file.save(&cal_path, true)?;

    // 5. Later, elsewhere: load it and apply it to a survey session in chunks, with gradients.
    let session = write_survey(&dir, &truth)?;
    let loaded = CalibrationFile::load(&cal_path)?;
    for chunk in apply_session(&loaded, &cal_path, &session, 50)? {
        let chunk = chunk?;
        let (g, b) = (
            chunk.data.gradient_nt_per_m(0)[0],
            chunk.data.total_nt(0)[0],
        );
        println!(
            "t = {} s: |B1| = {b:.2} nT, gradient {g:.3?} nT/m",
            chunk.time_s[0]
        );
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

/// Two probes with known errors.
fn truth() -> [ErrorModel; 2] {
    let p1 = ErrorModel {
        scale: [1.0042, 0.9981, 1.0023],
        theta: [0.012, -0.003, 0.005],
        offset: [85.0, -42.0, 17.5],
    };
    [
        p1,
        ErrorModel {
            offset: [-60.0, 15.0, 80.0],
            ..p1
        },
    ]
}

/// x, y, z and F columns, nT: 48 attitudes in a 49 000 nT field, ±0.2 nT of deterministic noise.
fn columns(model: &ErrorModel) -> [Vec<f64>; 4] {
    let mut out = [(); 4].map(|()| Vec::new());
    for k in 0..48 {
        let a1 = (-75.0 + 30.0 * (k / 8) as f64).to_radians();
        let a2 = ((45 * (k % 8) + 10 * (k / 8)) as f64).to_radians();
        let bt = [a1.cos() * a2.cos(), a1.cos() * a2.sin(), a1.sin()].map(|u| 49e3 * u);
        let bm = model.measure(&bt);
        for (m, v) in [bm[0], bm[1], bm[2], 49e3].into_iter().enumerate() {
            out[m].push(v + 0.2 * (((k * 7919 + m * 104_729) % 13) as f64 / 6.0 - 1.0));
        }
    }
    out
}

/// A survey session of both probes (0.5 m apart) along a line where the field grows by
/// 2 nT/m along the bar; returns its description's path.
fn write_survey(dir: &Path, truth: &[ErrorModel; 2]) -> std::io::Result<std::path::PathBuf> {
    let mut csv = String::from("t,p1_x,p1_y,p1_z,p2_x,p2_y,p2_z\n");
    for n in 0..100 {
        let [a, b] =
            [0, 1].map(|i| truth[i].measure(&[20e3 + i as f64 + 0.1 * n as f64, -15e3, 42e3]));
        let row: Vec<String> = a.iter().chain(&b).map(|v| v.to_string()).collect();
        csv += &format!("{n}.0,{}\n", row.join(","));
    }
    std::fs::write(dir.join("survey.csv"), csv)?;
    let sensor = |i: u8, x: f64| {
        format!(
            "(name: \"p{i}\", x: \"p{i}_x\", y: \"p{i}_y\", z: \"p{i}_z\", position: ({x:?}, 0.0, 0.0))"
        )
    };
    let ron = format!(
        "(vector: (path: \"survey.csv\", time: \"t\"), sensors: [{}, {}])",
        sensor(1, 0.0),
        sensor(2, 0.5)
    );
    std::fs::write(dir.join("survey.ron"), ron)?;
    Ok(dir.join("survey.ron"))
}
