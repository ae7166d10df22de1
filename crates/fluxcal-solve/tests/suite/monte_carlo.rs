//! The reported uncertainties against the empirical spread of the estimates (fixed seeds).
#![allow(clippy::needless_range_loop)] // parameter-indexed loops read like the maths

use crate::common::*;
use fluxcal_solve::{FitOptions, Reference, Samples, fit};

const NAMES: [&str; 9] = ["kx", "ky", "kz", "θx", "θy", "θz", "bx", "by", "bz"];

struct Summary {
    /// Mean reported σ over the empirical standard deviation, per parameter.
    sigma_ratio: [f64; 9],
    /// Fraction of trials whose ±1.96σ interval covers the truth, per parameter.
    coverage: [f64; 9],
}

fn run(trials: usize, n: usize, sigma_v: f64, sigma_r: f64, seed: u64) -> Summary {
    let truth = table1().to_params();
    let dirs = random_directions(n, seed);
    let mut rng = rng(seed + 1);
    let mut est = vec![[0.0; 9]; trials];
    let mut sig = vec![[0.0; 9]; trials];
    for t in 0..trials {
        let s = simulate(&table1(), &dirs, &|_| 50_000.0, sigma_v, sigma_r, &mut rng);
        let samples = Samples {
            vector_nt: &s.vector_nt,
            reference: Reference::PerSample(&s.reference_nt),
            cluster: None,
            temperature_c: None,
        };
        let f = fit(&samples, &FitOptions::default()).expect("fit");
        est[t] = f.model.to_params();
        sig[t] = f.std_error.to_array();
    }
    let mut sigma_ratio = [0.0; 9];
    let mut coverage = [0.0; 9];
    for j in 0..9 {
        let mean = est.iter().map(|e| e[j]).sum::<f64>() / trials as f64;
        let var = est.iter().map(|e| (e[j] - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
        let reported = sig.iter().map(|s| s[j]).sum::<f64>() / trials as f64;
        sigma_ratio[j] = reported / var.sqrt();
        let covered = (0..trials)
            .filter(|&t| (est[t][j] - truth[j]).abs() <= 1.96 * sig[t][j])
            .count();
        coverage[j] = covered as f64 / trials as f64;
    }
    Summary {
        sigma_ratio,
        coverage,
    }
}

#[test]
fn reported_sigma_matches_the_spread_and_intervals_cover() {
    let s = run(600, 60, 0.5, 0.3, 11);
    for j in 0..9 {
        println!(
            "{:>3}: σ reported / empirical = {:.3}, 95 % coverage = {:.3}",
            NAMES[j], s.sigma_ratio[j], s.coverage[j]
        );
    }
    for j in 0..9 {
        assert!(
            (0.85..=1.15).contains(&s.sigma_ratio[j]),
            "{}: ratio {}",
            NAMES[j],
            s.sigma_ratio[j]
        );
        assert!(
            (0.92..=0.98).contains(&s.coverage[j]),
            "{}: coverage {}",
            NAMES[j],
            s.coverage[j]
        );
    }
}

#[test]
fn every_parameter_within_four_sigma_at_0p1_nt() {
    let truth = table1().to_params();
    let mut worst: f64 = 0.0;
    for seed in 0..100u64 {
        let dirs = if seed % 2 == 0 {
            eq18_directions()
        } else {
            random_directions(40, seed)
        };
        let s = simulate(
            &table1(),
            &dirs,
            &|_| 50_000.0,
            0.1,
            0.0,
            &mut rng(1000 + seed),
        );
        let samples = Samples {
            vector_nt: &s.vector_nt,
            reference: Reference::Constant(50_000.0),
            cluster: None,
            temperature_c: None,
        };
        let f = fit(&samples, &FitOptions::default()).expect("fit");
        let p = f.model.to_params();
        for j in 0..9 {
            let z = (p[j] - truth[j]).abs() / f.std_error.to_array()[j];
            worst = worst.max(z);
            assert!(z < 4.0, "seed {seed} {}: {z:.2} σ", NAMES[j]);
        }
    }
    println!("worst |error|/σ over 100 seeds × 9 parameters: {worst:.2}");
}

/// Sessions where each reference epoch serves several vector samples at nearly one attitude:
/// the reference noise is common to the group.
#[test]
fn cluster_robust_sigma_is_honest_when_samples_share_reference_noise() {
    let (groups, per_group, trials) = (100usize, 4usize, 200usize);
    let truth = table1();
    let bases = random_directions(groups, 5);
    let mut rng = rng(6);
    let mut dirs = Vec::new();
    let mut cluster = Vec::new();
    for (g, base) in bases.iter().enumerate() {
        for k in 0..per_group {
            let wobble = 0.02 * (k as f64 - 1.5);
            dirs.push(normalize([
                base[0] + wobble,
                base[1] - 0.5 * wobble,
                base[2] + 0.3 * wobble,
            ]));
            cluster.push(g as u32);
        }
    }
    let mut est = Vec::new();
    let (mut naive, mut robust) = (Vec::new(), Vec::new());
    for _ in 0..trials {
        let s = simulate(&truth, &dirs, &|_| 50_000.0, 0.05, 0.0, &mut rng);
        // One reference reading per group, with its own noise, shared by the group's samples.
        let shared: Vec<f64> = (0..groups)
            .map(|_| 50_000.0 + 1.0 * gaussian(&mut rng))
            .collect();
        let reference: Vec<f64> = cluster.iter().map(|&g| shared[g as usize]).collect();
        let mut samples = Samples {
            vector_nt: &s.vector_nt,
            reference: Reference::PerSample(&reference),
            cluster: None,
            temperature_c: None,
        };
        let plain = fit(&samples, &FitOptions::default()).expect("fit");
        samples.cluster = Some(&cluster);
        let clustered = fit(&samples, &FitOptions::default()).expect("fit");
        assert_eq!(
            plain.model, clustered.model,
            "clusters change only the covariance"
        );
        est.push(plain.model.to_params());
        naive.push(plain.std_error.to_array());
        robust.push(clustered.std_error.to_array());
    }
    for j in 0..9 {
        let mean = est.iter().map(|e| e[j]).sum::<f64>() / trials as f64;
        let sd =
            (est.iter().map(|e| (e[j] - mean).powi(2)).sum::<f64>() / (trials - 1) as f64).sqrt();
        let rn = naive.iter().map(|s| s[j]).sum::<f64>() / trials as f64 / sd;
        let rc = robust.iter().map(|s| s[j]).sum::<f64>() / trials as f64 / sd;
        println!(
            "{:>3}: naive σ / empirical = {rn:.3}, cluster σ / empirical = {rc:.3}",
            NAMES[j]
        );
        assert!(rn < 0.6, "{}: naive ratio {rn}", NAMES[j]);
        assert!(
            (0.85..=1.15).contains(&rc),
            "{}: cluster ratio {rc}",
            NAMES[j]
        );
    }
}

fn gaussian(rng: &mut rand::rngs::StdRng) -> f64 {
    use rand_distr::Distribution;
    rand_distr::StandardNormal.sample(rng)
}
