//! The temperature model in session calibrations of simulated chamber sessions
//! (`configs/lab-thermal.ron`): a Monte Carlo over seeds of the spread of α and β against their σ.
//!
//! The long run (`--ignored`, 100 seeds of the full configuration) gives the numbers of
//! docs/thermal.md; the short one runs in CI on a smaller session.

use fluxcal::pipeline::{CalibrateOptions, calibrate_session};
use fluxcal::sim::{AttitudeSchedule, LabConfig, simulate_lab};

fn lab_thermal() -> LabConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/lab-thermal.ron");
    LabConfig::from_ron_file(std::path::Path::new(path)).expect("configs/lab-thermal.ron reads")
}

/// A shorter chamber session: 16 attitudes per level, 6 s still, 2 s to move.
fn small(mut config: LabConfig) -> LabConfig {
    config.turntable.attitudes = AttitudeSchedule::Spiral { count: 16 };
    config.turntable.dwell_s = 6.0;
    config.turntable.move_s = 2.0;
    config
}

/// Per probe and term (α then β, x y z): the estimates and σ over `seeds`.
struct Draws {
    estimates: Vec<Vec<f64>>,
    sigmas: Vec<Vec<f64>>,
    truth: Vec<f64>,
    names: Vec<String>,
    /// Seeds whose calibration failed, with the reason.
    failed: Vec<(u64, String)>,
}

fn draws(config: &LabConfig, seeds: std::ops::Range<u64>) -> Draws {
    let mut d = Draws {
        estimates: Vec::new(),
        sigmas: Vec::new(),
        truth: Vec::new(),
        names: Vec::new(),
        failed: Vec::new(),
    };
    for seed in seeds {
        let sim = simulate_lab(&config.clone().with_seed(seed)).expect("simulates");
        let options = CalibrateOptions {
            bootstrap_replicates: 0,
            ..CalibrateOptions::default()
        };
        let result = match calibrate_session(&sim.session, &options) {
            Ok(r) => r,
            Err(e) => {
                d.failed.push((seed, e.to_string()));
                continue;
            }
        };
        let fits = result.thermal.expect("the thermal model is the default");
        let truth = sim.truth.thermal.expect("a thermal truth");
        let mut row = Vec::new();
        let mut sig = Vec::new();
        let mut want = Vec::new();
        let mut names = Vec::new();
        for (p, (fit, t)) in fits.iter().zip(&truth.probes).enumerate() {
            for j in 9..15 {
                row.push(fit.model.to_params(fit.kind)[j]);
                sig.push(fit.std_error[j]);
                let truth_params = t.to_params(fit.kind);
                want.push(truth_params[j]);
                names.push(format!(
                    "{} {}",
                    sim.truth.probes[p].name,
                    fit.kind.parameters()[j].name
                ));
            }
        }
        d.estimates.push(row);
        d.sigmas.push(sig);
        d.truth = want;
        d.names = names;
    }
    d
}

/// Spread ÷ σ per entry (standard deviation over seeds ÷ RMS σ), and pooled over the α entries
/// and over the β entries (`√(Σ var / Σ σ²)`).
fn ratios(d: &Draws) -> (Vec<f64>, f64, f64) {
    let n = d.estimates.len() as f64;
    let entries = d.truth.len();
    let mut per = Vec::with_capacity(entries);
    let (mut var_a, mut s2_a, mut var_b, mut s2_b) = (0.0, 0.0, 0.0, 0.0);
    for e in 0..entries {
        let mean = d.estimates.iter().map(|r| r[e]).sum::<f64>() / n;
        let var = d
            .estimates
            .iter()
            .map(|r| (r[e] - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        let s2 = d.sigmas.iter().map(|r| r[e] * r[e]).sum::<f64>() / n;
        per.push((var / s2).sqrt());
        // Entries alternate per probe: three α, then three β.
        if e % 6 < 3 {
            var_a += var;
            s2_a += s2;
        } else {
            var_b += var;
            s2_b += s2;
        }
    }
    (per, (var_a / s2_a).sqrt(), (var_b / s2_b).sqrt())
}

fn print(d: &Draws, per: &[f64]) {
    let n = d.estimates.len() as f64;
    for (e, name) in d.names.iter().enumerate() {
        let mean = d.estimates.iter().map(|r| r[e]).sum::<f64>() / n;
        println!(
            "{name}: truth {:+.4e}, mean {:+.4e}, spread/σ {:.3}",
            d.truth[e], mean, per[e]
        );
    }
}

#[test]
fn alpha_beta_spread_matches_sigma_short() {
    let d = draws(&small(lab_thermal()), 0..12);
    assert!(d.failed.is_empty(), "{:?}", d.failed);
    let (per, alpha, beta) = ratios(&d);
    print(&d, &per);
    println!("pooled spread/σ: α {alpha:.3}, β {beta:.3}");
    // 12 seeds × 12 entries: the pooled ratio is known to about ±6 %.
    for (what, r) in [("α", alpha), ("β", beta)] {
        assert!((0.75..=1.25).contains(&r), "{what}: spread/σ {r}");
    }
}

/// `cargo test -p fluxcal --test suite thermal::alpha_beta_spread_matches_sigma_monte_carlo --
/// --ignored --nocapture`: 100 seeds of `configs/lab-thermal.ron`.
#[test]
#[ignore = "100 chamber sessions: a few minutes"]
fn alpha_beta_spread_matches_sigma_monte_carlo() {
    let d = draws(&lab_thermal(), 0..100);
    assert!(d.failed.is_empty(), "{:?}", d.failed);
    let (per, alpha, beta) = ratios(&d);
    print(&d, &per);
    println!("{} of 100 seeds calibrated", d.estimates.len());
    println!("pooled spread/σ over 100 seeds: α {alpha:.3}, β {beta:.3}");
    for (what, r) in [("α", alpha), ("β", beta)] {
        assert!((0.85..=1.15).contains(&r), "{what}: spread/σ {r}");
    }
    for (name, r) in d.names.iter().zip(&per) {
        // One entry's ratio from 100 seeds is known to about ±7 %.
        assert!((0.7..=1.3).contains(r), "{name}: spread/σ {r}");
    }
}
