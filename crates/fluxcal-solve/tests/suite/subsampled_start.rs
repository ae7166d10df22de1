//! Above `SUBSAMPLED_START_ABOVE` samples, Gauss-Newton starts from the linear step on a
//! subsample. Against a start from the linear step on every sample (`refine` from `linear_fit`,
//! which is what `fit` did before), with fixed seeds: the same estimate and σ to a small fraction
//! of σ, σ still honest, and the gate's decisions those of `assess` (every sample).
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_solve::{
    Degeneracy, FitOptions, Reference, SUBSAMPLED_START_ABOVE, Samples, SolveError, assess, fit,
    linear_fit, refine,
};

const N: usize = 2 * SUBSAMPLED_START_ABOVE;

fn samples<'a>(vector_nt: &'a [[f64; 3]], reference_nt: &'a [f64]) -> Samples<'a> {
    Samples {
        vector_nt,
        reference: Reference::PerSample(reference_nt),
        cluster: None,
        temperature_c: None,
    }
}

#[test]
fn the_subsampled_start_gives_the_full_start_s_estimate_and_sigma() {
    let options = FitOptions::default();
    for seed in 0..6u64 {
        let dirs = random_directions(N, 100 + seed);
        let s = simulate(&table1(), &dirs, &|_| 50_000.0, 0.5, 0.1, &mut rng(seed));
        let samples = samples(&s.vector_nt, &s.reference_nt);
        let subsampled = fit(&samples, &options).expect("fit");
        let start = linear_fit(&samples).expect("linear").model;
        let full = refine(&samples, &start, &options).expect("refine");
        // The starts differ (the subsample's is noisier): the estimate must not.
        assert_ne!(
            subsampled.linear, full.linear,
            "seed {seed}: not subsampled"
        );
        let (p, q) = (subsampled.model.to_params(), full.model.to_params());
        let (sp, sq) = (subsampled.std_error.to_array(), full.std_error.to_array());
        for j in 0..9 {
            assert!(
                (p[j] - q[j]).abs() <= 1e-3 * sq[j],
                "seed {seed}, parameter {j}: {} vs {} (σ {})",
                p[j],
                q[j],
                sq[j]
            );
            assert!(
                (sp[j] - sq[j]).abs() <= 1e-6 * sq[j],
                "seed {seed}, σ of parameter {j}: {} vs {}",
                sp[j],
                sq[j]
            );
        }
        assert!((subsampled.sigma_nt - full.sigma_nt).abs() <= 1e-9 * full.sigma_nt);
        assert_eq!(subsampled.identifiability.verdict, None);
    }
}

#[test]
fn sigma_stays_honest_with_the_subsampled_start() {
    // Fixed directions, fresh noise per trial: the reported σ against the spread of the
    // estimates, and the 95 % intervals against the truth.
    let truth = table1().to_params();
    // Just above the subsampling size: this test runs unoptimised in `cargo test`.
    let dirs = random_directions(SUBSAMPLED_START_ABOVE + 4_000, 7);
    let mut rng = rng(8);
    let trials = 50;
    let mut est = vec![[0.0; 9]; trials];
    let mut sig = vec![[0.0; 9]; trials];
    for t in 0..trials {
        let s = simulate(&table1(), &dirs, &|_| 50_000.0, 0.5, 0.3, &mut rng);
        let f = fit(
            &samples(&s.vector_nt, &s.reference_nt),
            &FitOptions::default(),
        )
        .expect("fit");
        est[t] = f.model.to_params();
        sig[t] = f.std_error.to_array();
    }
    for j in 0..9 {
        let mean = est.iter().map(|e| e[j]).sum::<f64>() / trials as f64;
        let var = est.iter().map(|e| (e[j] - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
        let reported = sig.iter().map(|s| s[j]).sum::<f64>() / trials as f64;
        let ratio = reported / var.sqrt();
        let covered = (0..trials)
            .filter(|&t| (est[t][j] - truth[j]).abs() <= 1.96 * sig[t][j])
            .count() as f64
            / trials as f64;
        println!("parameter {j}: σ reported / empirical {ratio:.3}, 95 % coverage {covered:.3}");
        // 50 trials: the ratio's own spread is ≈ 10 %, the coverage's ≈ 3 %.
        assert!(
            (0.75..=1.25).contains(&ratio),
            "parameter {j}: ratio {ratio}"
        );
        assert!(covered >= 0.86, "parameter {j}: coverage {covered}");
    }
}

#[test]
fn the_gate_decides_on_every_sample() {
    // A good session, one cone (rotation about one axis) and one arc of directions, each of
    // more samples than the subsampled start needs: `fit` accepts or refuses as `assess` does.
    let good = random_directions(N, 3);
    let cone = cone_directions(N, [0.3, 0.1, 1.0], 1.1);
    let arc: Vec<[f64; 3]> = (0..N)
        .map(|k| {
            let a = 0.2 * k as f64 / N as f64;
            normalize([a.cos(), a.sin(), 0.3])
        })
        .collect();
    for (name, dirs) in [("good", good), ("cone", cone), ("arc", arc)] {
        let s = simulate(&table1(), &dirs, &|_| 50_000.0, 0.1, 0.0, &mut rng(4));
        let samples = Samples {
            vector_nt: &s.vector_nt,
            reference: Reference::Constant(50_000.0),
            cluster: None,
            temperature_c: None,
        };
        let verdict = assess(&samples).expect("assessed").verdict;
        let decided = match fit(&samples, &FitOptions::default()) {
            Ok(f) => {
                assert_eq!(f.identifiability.verdict, None, "{name}");
                None
            }
            Err(SolveError::Unidentifiable { reason, .. }) => Some(reason),
            Err(e) => panic!("{name}: {e}"),
        };
        println!("{name}: assess {verdict:?}, fit {decided:?}");
        assert_eq!(decided, verdict, "{name}");
        let expected = match name {
            "good" => None,
            "cone" => Some(Degeneracy::SingleCone),
            _ => Some(Degeneracy::OneDirection),
        };
        assert_eq!(verdict, expected, "{name}");
    }
}
