//! Huber re-weighting against spikes.
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_solve::{FitOptions, Reference, Robust, Samples, fit};

const NAMES: [&str; 9] = ["kx", "ky", "kz", "θx", "θy", "θz", "bx", "by", "bz"];

#[test]
fn huber_resists_two_percent_spikes() {
    let truth = table1().to_params();
    let dirs = random_directions(500, 21);
    let mut r = rng(22);
    let mut s = simulate(&table1(), &dirs, &|_| 50_000.0, 0.5, 0.2, &mut r);
    // 2 % of the samples (one in 50) get a spike of 300–800 nT, either sign, along the field.
    for (n, k) in (7..s.vector_nt.len()).step_by(50).enumerate() {
        let size = uniform(&mut r, 300.0, 800.0) * if n % 2 == 0 { -1.0 } else { 1.0 };
        for (c, x) in s.vector_nt[k].iter_mut().enumerate() {
            *x += size * dirs[k][c];
        }
    }
    let samples = Samples {
        vector_nt: &s.vector_nt,
        reference: Reference::PerSample(&s.reference_nt),
        cluster: None,
        temperature_c: None,
    };
    let plain = fit(&samples, &FitOptions::default()).unwrap();
    let options = FitOptions {
        robust: Some(Robust::Huber { k: 1.345 }),
        ..FitOptions::default()
    };
    let robust = fit(&samples, &options).unwrap();
    let report = robust.robust.unwrap();
    println!(
        "robust: {report:?}, σ {:.3} nT, {:?}",
        robust.sigma_nt, robust.convergence
    );
    let (mut worst_plain, mut worst_robust) = (0.0f64, 0.0f64);
    for j in 0..9 {
        let zr = (robust.model.to_params()[j] - truth[j]).abs() / robust.std_error.to_array()[j];
        let zp = (plain.model.to_params()[j] - truth[j]).abs() / robust.std_error.to_array()[j];
        println!(
            "{:>3}: Huber {zr:.2} σ, least squares {zp:.2} σ (in Huber σ)",
            NAMES[j]
        );
        assert!(zr < 4.0, "{}: Huber {zr:.2} σ", NAMES[j]);
        worst_plain = worst_plain.max(zp);
        worst_robust = worst_robust.max(zr);
    }
    assert!(
        worst_plain > 4.0 && worst_plain > 3.0 * worst_robust,
        "least squares {worst_plain}, Huber {worst_robust}"
    );
    // Spikes plus the Gaussian tail beyond k robust scales.
    assert!(
        report.downweighted_fraction >= 0.02 && report.downweighted_fraction < 0.25,
        "{report:?}"
    );
    assert!((report.scale_nt - 0.54).abs() < 0.1, "{report:?}");
}
