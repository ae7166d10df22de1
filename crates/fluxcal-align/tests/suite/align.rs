//! End-to-end tests of `align` on simulated uniform-field sessions (fixed seeds).

use crate::common::{FIELD_NT, session, with_fields};
use fluxcal_align::{
    AlignError, AlignOptions, Alignment, align, angle_between, apply, axis_angle_to_matrix,
    rotation_vector,
};
use fluxcal_model::Vec3;
use fluxcal_model::linalg::{det3, mat_mul, transpose};
use rand::SeedableRng;
use rand::rngs::StdRng;

#[test]
fn noise_free_rotations_are_recovered_to_1e_12_rad() {
    let mut worst: f64 = 0.0;
    for seed in 0..20 {
        let s = session(seed, 4, 50, 0.0);
        for reference in [0, 2] {
            let a = align(&s.views(), reference, &AlignOptions::default()).unwrap();
            for i in 0..4 {
                let r = &a.rotations[i];
                assert!((det3(r) - 1.0).abs() < 1e-14);
                worst = worst.max(angle_between(r, &s.expected(reference, i)));
            }
            assert_eq!(a.rotations[reference], fluxcal_align::IDENTITY);
        }
    }
    println!("noise-free: worst angular error {worst:.2e} rad");
    assert!(worst < 1e-12, "worst {worst:e}");
}

#[test]
fn convention_b_common_is_r_times_b_probe() {
    // Reference probe mounted straight; probe 1 turned 90° about the bar's z axis
    // (B_bar = Q₁ B_probe). Then R₁ = Q₁ and B_common = R₁ · B_probe.
    let q1 = axis_angle_to_matrix(&[0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
    let fields = [
        [FIELD_NT, 0.0, 0.0],
        [0.0, FIELD_NT, 0.0],
        [0.0, 0.0, FIELD_NT],
        [3e4, 3e4, 2e4],
    ];
    let mut rng = StdRng::seed_from_u64(1);
    let s = with_fields(&mut rng, vec![fluxcal_align::IDENTITY, q1], &fields, 0.0);
    // Probe 1 sees the bar's x field on its −y axis.
    assert!((s.probes[1][0][1] + FIELD_NT).abs() < 1e-9);
    let a = align(&s.views(), 0, &AlignOptions::default()).unwrap();
    assert!(angle_between(&a.rotations[1], &q1) < 1e-14);
    for k in 0..fields.len() {
        let c = apply(&a.rotations[1], &s.probes[1][k]);
        for (x, y) in c.iter().zip(&s.probes[0][k]) {
            assert!((x - y).abs() < 1e-9);
        }
    }
}

/// Monte Carlo of the reported uncertainty against the empirical error spread.
fn monte_carlo(sigma_nt: f64, trials: u64, first_seed: u64) -> (f64, f64, f64, f64) {
    let (mut sum_err2, mut sum_sigma, mut sum_maha, mut worst, mut n) =
        (0.0, 0.0, 0.0, 0.0f64, 0usize);
    for trial in 0..trials {
        let s = session(first_seed + trial, 4, 50, sigma_nt);
        let a = align(&s.views(), 0, &AlignOptions::default()).unwrap();
        for i in 1..4 {
            // δ with R̂ = exp([δ]×) R: the error in the common frame.
            let d = rotation_vector(&mat_mul(&a.rotations[i], &transpose(&s.expected(0, i))));
            let e2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            sum_err2 += e2;
            sum_sigma += a.sigma_rad[i];
            worst = worst.max(e2.sqrt());
            sum_maha += mahalanobis(&a, i, &d);
            n += 1;
        }
    }
    let rms_err = (sum_err2 / n as f64).sqrt();
    let mean_sigma = sum_sigma / n as f64;
    (rms_err, mean_sigma, sum_maha / n as f64, worst)
}

fn mahalanobis(a: &Alignment, i: usize, d: &Vec3) -> f64 {
    let c = a.rotation_covariance[i];
    // Solve c x = d by Cramer's rule (c is a small SPD matrix).
    let det = det3(&c);
    let mut q = 0.0;
    for col in 0..3 {
        let mut m = c;
        for row in 0..3 {
            m[row][col] = d[row];
        }
        q += d[col] * det3(&m) / det;
    }
    q
}

#[test]
fn reported_sigma_matches_the_monte_carlo_spread() {
    for (run, sigma_nt) in [0.1, 0.3, 0.5].into_iter().enumerate() {
        let (rms_err, mean_sigma, maha, worst) =
            monte_carlo(sigma_nt, 250, 10_000 * (run as u64 + 1));
        let ratio = mean_sigma / rms_err;
        println!(
            "σ = {sigma_nt} nT, 50 attitudes × 4 probes, 250 trials: empirical RMS error {rms_err:.3e} rad, \
             mean reported σ {mean_sigma:.3e} rad, ratio {ratio:.3}, mean Mahalanobis² {maha:.3} (expect 3), \
             worst error {worst:.3e} rad"
        );
        assert!((0.8..=1.2).contains(&ratio), "σ ratio {ratio}");
        assert!((2.4..=3.6).contains(&maha), "Mahalanobis {maha}");
        if sigma_nt <= 0.3 {
            assert!(worst < 2e-5, "worst error {worst:e} rad");
        }
    }
}

#[test]
fn differences_drop_from_hundreds_of_nt_to_the_noise() {
    let sigma = 0.3;
    let s = session(7, 4, 50, sigma);
    let a = align(&s.views(), 0, &AlignOptions::default()).unwrap();
    for i in 1..4 {
        println!(
            "probe {i}: before {:.1} nT rms / {:.1} max, after {:.3} nT rms / {:.3} max, σ_r {:.3} nT, σ {:.2e} rad",
            a.before[i].rms_nt,
            a.before[i].max_nt,
            a.after[i].rms_nt,
            a.after[i].max_nt,
            a.residual_rms_nt[i],
            a.sigma_rad[i]
        );
        assert!(a.before[i].rms_nt > 100.0);
        // |R b_i − b_ref| carries both probes' noise in three components: ≈ √6 σ.
        let expect = (6.0f64).sqrt() * sigma;
        assert!(
            (a.after[i].rms_nt / expect - 1.0).abs() < 0.25,
            "{} vs {expect}",
            a.after[i].rms_nt
        );
        assert!((a.residual_rms_nt[i] / (2.0f64.sqrt() * sigma) - 1.0).abs() < 0.25);
    }
    assert_eq!(a.before[0].rms_nt, 0.0);
    assert_eq!(a.after[0].max_nt, 0.0);
}

#[test]
fn a_mirrored_probe_gets_a_proper_rotation_and_a_large_residual() {
    // Probe 1 has its z axis wired with the wrong sign: its frame is a reflection of the bar's.
    let mut s = session(11, 2, 40, 0.1);
    for v in &mut s.probes[1] {
        v[2] = -v[2];
    }
    let a = align(&s.views(), 0, &AlignOptions::default()).unwrap();
    assert!(
        (det3(&a.rotations[1]) - 1.0).abs() < 1e-12,
        "the determinant fix keeps R proper"
    );
    assert!(
        a.residual_rms_nt[1] > 1e3,
        "a rotation cannot undo a reflection"
    );
    let opts = AlignOptions {
        max_residual_nt: Some(5.0),
        ..AlignOptions::default()
    };
    assert!(matches!(
        align(&s.views(), 0, &opts),
        Err(AlignError::ResidualTooLarge { probe: 1, .. })
    ));
}

#[test]
fn coplanar_attitudes_with_noise_are_fixed_by_the_determinant() {
    // All field directions in one plane (the bar turned about one axis only): H has rank 2 and
    // U Vᵀ is a reflection about half of the time; the rotation is still determined.
    let mut rng = StdRng::seed_from_u64(5);
    let mounts = vec![
        crate::common::random_rotation(&mut rng, 0.3, 1.2),
        crate::common::random_rotation(&mut rng, 0.3, 1.2),
    ];
    let fields: Vec<Vec3> = (0..60)
        .map(|k| {
            let phi = k as f64 * std::f64::consts::TAU / 60.0;
            [FIELD_NT * phi.cos(), FIELD_NT * phi.sin(), 0.0]
        })
        .collect();
    let mut reflections = 0;
    for seed in 0..20 {
        let mut rng = StdRng::seed_from_u64(100 + seed);
        let s = with_fields(&mut rng, mounts.clone(), &fields, 0.2);
        // det H < 0 ⇔ det(U Vᵀ) < 0: the unconstrained optimum would be a reflection.
        if det3(&cross_covariance(&s.probes[0], &s.probes[1])) < 0.0 {
            reflections += 1;
        }
        let a = align(&s.views(), 0, &AlignOptions::default()).unwrap();
        assert!((det3(&a.rotations[1]) - 1.0).abs() < 1e-12);
        let err = angle_between(&a.rotations[1], &s.expected(0, 1));
        assert!(
            err < 5.0 * a.sigma_rad[1],
            "error {err:e} vs σ {:e}",
            a.sigma_rad[1]
        );
    }
    println!("coplanar: the determinant fix acted in {reflections} of 20 sessions");
    assert!(reflections > 0, "the test must exercise the fix");
}

fn cross_covariance(a: &[Vec3], b: &[Vec3]) -> fluxcal_model::Mat3 {
    let mut h = [[0.0; 3]; 3];
    for (x, y) in a.iter().zip(b) {
        for i in 0..3 {
            for j in 0..3 {
                h[i][j] += x[i] * y[j];
            }
        }
    }
    h
}

#[test]
fn zero_weights_drop_corrupted_epochs() {
    let mut s = session(21, 3, 50, 0.2);
    s.probes[2][3] = [1e5, -1e5, 0.0];
    s.probes[1][17] = [0.0, 0.0, 0.0];
    let mut w = vec![1.0; 50];
    w[3] = 0.0;
    w[17] = 0.0;
    let opts = AlignOptions {
        weights: Some(w),
        ..AlignOptions::default()
    };
    let a = align(&s.views(), 1, &opts).unwrap();
    for i in 0..3 {
        let err = angle_between(&a.rotations[i], &s.expected(1, i));
        assert!(
            err <= 4.0 * a.sigma_rad[i] + 1e-15,
            "probe {i}: {err:e} vs {:e}",
            a.sigma_rad[i]
        );
        assert!(a.residual_rms_nt[i] < 0.5);
    }
    // The corrupted epoch still shows in the unweighted statistics.
    assert!(a.after[2].max_nt > 1e4);
}

#[test]
fn degenerate_and_malformed_inputs_are_refused() {
    let o = AlignOptions::default();
    let good = session(3, 2, 10, 0.0);
    let v = good.views();

    assert_eq!(align(&[], 0, &o), Err(AlignError::NoProbes));
    assert!(matches!(
        align(&v, 2, &o),
        Err(AlignError::ReferenceOutOfRange { .. })
    ));
    let short = &good.probes[1][..9];
    assert!(matches!(
        align(&[v[0], short], 0, &o),
        Err(AlignError::LengthMismatch { probe: 1, .. })
    ));
    assert!(matches!(
        align(&[&v[0][..2], &v[1][..2]], 0, &o),
        Err(AlignError::TooFewEpochs { epochs: 2, .. })
    ));
    let mut nan = good.probes[1].clone();
    nan[4][1] = f64::NAN;
    assert!(matches!(
        align(&[v[0], &nan], 0, &o),
        Err(AlignError::NonFinite {
            probe: 1,
            epoch: 4,
            component: 1,
            ..
        })
    ));

    // All parallel (and antiparallel): no rotation about that direction is visible.
    let parallel: Vec<Vec3> = (0..20)
        .map(|k| [3e4, -1e4, 2e4].map(|x| x * (1.0 - 0.1 * k as f64)))
        .collect();
    let rotated: Vec<Vec3> = parallel.iter().map(|b| apply(&good.mounts[1], b)).collect();
    assert!(matches!(
        align(&[&parallel, &rotated], 0, &o),
        Err(AlignError::Degenerate { .. })
    ));
    // ... also with noise on top.
    let mut rng = StdRng::seed_from_u64(9);
    let noisy = with_fields(&mut rng, good.mounts.clone(), &parallel, 0.5);
    assert!(matches!(
        align(&noisy.views(), 0, &o),
        Err(AlignError::Degenerate { .. })
    ));
    // All zero.
    let zeros = vec![[0.0; 3]; 10];
    assert!(matches!(
        align(&[&zeros, &zeros], 0, &o),
        Err(AlignError::Degenerate { .. })
    ));
    // A dead probe: the reference is fine, probe 1 reads a constant.
    let dead = vec![[1.0, 2.0, 3.0]; 10];
    assert!(matches!(
        align(&[v[0], &dead], 0, &o),
        Err(AlignError::Degenerate { probe: 1, .. })
    ));

    // Two independent directions are enough.
    let two: Vec<Vec3> = (0..6)
        .map(|k| {
            if k % 2 == 0 {
                [FIELD_NT, 0.0, 0.0]
            } else {
                [0.0, FIELD_NT, 0.0]
            }
        })
        .collect();
    let mut rng = StdRng::seed_from_u64(2);
    let s2 = with_fields(&mut rng, good.mounts.clone(), &two, 0.0);
    let a = align(&s2.views(), 0, &o).unwrap();
    assert!(angle_between(&a.rotations[1], &s2.expected(0, 1)) < 1e-12);

    // Bad weights and options.
    let bad = |weights: Vec<f64>| AlignOptions {
        weights: Some(weights),
        ..AlignOptions::default()
    };
    assert!(matches!(
        align(&v, 0, &bad(vec![1.0; 9])),
        Err(AlignError::WeightsLength { .. })
    ));
    let mut w = vec![1.0; 10];
    w[2] = -1.0;
    assert!(matches!(
        align(&v, 0, &bad(w)),
        Err(AlignError::InvalidWeight { epoch: 2, .. })
    ));
    let mut w = vec![0.0; 10];
    w[0] = 1.0;
    w[1] = 1.0;
    assert!(matches!(
        align(&v, 0, &bad(w)),
        Err(AlignError::TooFewEpochs { epochs: 2, .. })
    ));
    assert!(matches!(
        align(&v, 0, &bad(vec![f64::MAX; 10])),
        Err(AlignError::InvalidOption { .. })
    ));
    let o2 = AlignOptions {
        min_direction_spread_rad: f64::NAN,
        ..AlignOptions::default()
    };
    assert!(matches!(
        align(&v, 0, &o2),
        Err(AlignError::InvalidOption { .. })
    ));
    let o3 = AlignOptions {
        max_residual_nt: Some(-1.0),
        ..AlignOptions::default()
    };
    assert!(matches!(
        align(&v, 0, &o3),
        Err(AlignError::InvalidOption { .. })
    ));
}

#[test]
fn extreme_values_do_not_panic() {
    let o = AlignOptions::default();
    for scale in [1e-300, 1e-200, 1e150, 1e200, 1e300, f64::MAX] {
        let s = session(4, 3, 8, 0.0);
        let scaled: Vec<Vec<Vec3>> = s
            .probes
            .iter()
            .map(|p| p.iter().map(|v| v.map(|x| x / FIELD_NT * scale)).collect())
            .collect();
        let views: Vec<&[Vec3]> = scaled.iter().map(|p| p.as_slice()).collect();
        // Either a sensible answer or a typed error; never a panic or a NaN rotation.
        if let Ok(a) = align(&views, 0, &o) {
            for r in &a.rotations {
                assert!(r.iter().flatten().all(|x| x.is_finite()));
            }
        }
    }
    // Single probe: the reference alone, aligned to itself.
    let s = session(4, 1, 8, 0.0);
    let a = align(&s.views(), 0, &o).unwrap();
    assert_eq!(a.len(), 1);
}

#[test]
fn results_are_serde_types() {
    fn is_serde<T: serde::Serialize + serde::de::DeserializeOwned + Clone + std::fmt::Debug>() {}
    is_serde::<Alignment>();
    is_serde::<AlignOptions>();
    is_serde::<fluxcal_align::DifferenceStats>();
    is_serde::<fluxcal_align::Gradient>();
    is_serde::<fluxcal_align::GradientStats>();
    is_serde::<fluxcal_align::GradientComparison>();
    is_serde::<fluxcal_align::Baselines>();
}
