//! What a survey-processing crate does with fluxcal, without the CLI: paired samples from its own
//! arrays → fit → inspect σ → save the calibration → apply it to new samples.
//!
//! Run: `cargo run --example library_use`

use fluxcal::model::PARAMETER_NAMES;
use fluxcal::{
    CalibrationFile, ErrorModel, FitOptions, Reference, Samples, calibration_entry, fit,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 1. Paired samples from the application's own buffers: here a sensor with known errors read at
    //    48 attitudes in a slowly drifting 49 000 nT field, with 0.2 nT of noise on every axis.
    let truth = ErrorModel {
        scale: [1.0042, 0.9981, 1.0023],
        theta: [0.012, -0.003, 0.005],
        offset: [85.0, -42.0, 17.5],
    };
    let (readings, reference) = simulated_readings(&truth);

    // 2. Fit. The reference is used sample by sample.
    let samples = Samples {
        vector_nt: &readings,
        reference: Reference::PerSample(&reference),
        cluster: None,
    };
    let result = fit(&samples, &FitOptions::default())?;

    // 3. Inspect the estimates with their standard errors.
    let (value, sigma, want) = (
        result.model.to_params(),
        result.std_error.to_array(),
        truth.to_params(),
    );
    for i in 0..9 {
        println!(
            "{:>3} = {:>12.6} ± {:.2e}   (truth {:>12.6}, off by {:.1} σ)",
            PARAMETER_NAMES[i],
            value[i],
            sigma[i],
            want[i],
            (value[i] - want[i]) / sigma[i]
        );
    }
    println!(
        "total-field error: {:.2} nT rms before, {:.3} nT rms after",
        result.before.rms_nt, result.after.rms_nt
    );

    // 4. Save the calibration (atomically; JSON by extension).
    let dir = std::env::temp_dir().join(format!("fluxcal-example-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("probe.json");
    let file = CalibrationFile {
        sensors: vec![calibration_entry("probe", &result)],
        reference_sensor: None,
    };
    file.save(&path, true)?;

    // 5. Later, elsewhere: load it and correct new readings.
    let loaded = CalibrationFile::load(&path)?;
    let correction = loaded.require("probe", &path)?.correction()?;
    let new_reading = truth.measure(&[20_000.0, -15_000.0, 42_000.0]);
    let corrected = correction.apply(&new_reading);
    println!("new reading {new_reading:.2?} nT → corrected {corrected:.2?} nT");
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

/// Readings at 48 well-spread attitudes (a deterministic pseudo-random noise keeps the example
/// free of extra dependencies).
fn simulated_readings(truth: &ErrorModel) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut noise = move || {
        // xorshift64*, then a sum of uniforms ≈ normal with σ ≈ 0.2 nT
        let mut s = 0.0;
        for _ in 0..12 {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            s += (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        }
        0.2 * (s - 6.0)
    };
    let (mut readings, mut reference) = (Vec::new(), Vec::new());
    for i in 0..6 {
        for j in 0..8 {
            let n = (i * 8 + j) as f64;
            let field = 49_000.0 + 0.5 * n; // a slow drift of 24 nT over the session
            let (a1, a2) = (
                (-75.0 + 30.0 * i as f64).to_radians(),
                (45.0 * j as f64 + 10.0 * i as f64).to_radians(),
            );
            let bt = [
                field * a1.cos() * a2.cos(),
                field * a1.cos() * a2.sin(),
                field * a1.sin(),
            ];
            let bm = truth.measure(&bt);
            readings.push([bm[0] + noise(), bm[1] + noise(), bm[2] + noise()]);
            reference.push(field + noise());
        }
    }
    (readings, reference)
}
