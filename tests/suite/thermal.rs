//! The temperature model in session calibrations of simulated chamber sessions
//! (`configs/lab-thermal.ron`): a Monte Carlo over seeds of the spread of α and β against their σ.
//!
//! The long run (`--ignored`, 100 seeds of the full configuration) gives the numbers of
//! docs/thermal.md; the short one runs in CI on a smaller session. The planner's prediction of
//! the σ of α and β (`fluxcal plan`) is compared with the σ the fits report and with the spread.

use fluxcal::model::ModelKind;
use fluxcal::pipeline::{CalibrateOptions, calibrate_session};
use fluxcal::plan::{Experiment, Prediction, predict};
use fluxcal::sim::{AttitudeSchedule, ChamberProgram, LabConfig, simulate_lab};
use fluxcal::solve::MIN_THERMAL_SHARE;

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

/// Entry `e` over the seeds: the estimates' mean and variance, and the mean squared σ.
struct Moments {
    mean: f64,
    var: f64,
    s2: f64,
}

fn moments(d: &Draws, e: usize) -> Moments {
    let n = d.estimates.len() as f64;
    let mean = d.estimates.iter().map(|r| r[e]).sum::<f64>() / n;
    let var = d
        .estimates
        .iter()
        .map(|r| (r[e] - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    let s2 = d.sigmas.iter().map(|r| r[e] * r[e]).sum::<f64>() / n;
    Moments { mean, var, s2 }
}

/// Spread ÷ σ per entry (standard deviation over seeds ÷ RMS σ), and pooled over the α entries
/// and over the β entries (`√(Σ var / Σ σ²)`).
fn ratios(d: &Draws) -> (Vec<f64>, f64, f64) {
    let entries = d.truth.len();
    let mut per = Vec::with_capacity(entries);
    let (mut var_a, mut s2_a, mut var_b, mut s2_b) = (0.0, 0.0, 0.0, 0.0);
    for e in 0..entries {
        let Moments { var, s2, .. } = moments(d, e);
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
    for (e, name) in d.names.iter().enumerate() {
        let mean = moments(d, e).mean;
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

/// The chamber ramped once (−5 → 40 °C) while the turntable sweeps its attitudes once: each
/// attitude is seen at one temperature, yet the temperature is not a function the constant
/// parameters can mimic.
fn single_ramp() -> LabConfig {
    let mut config = lab_thermal();
    if let Some(thermal) = config.thermal.as_mut() {
        thermal.chamber = ChamberProgram::Ramp {
            from_c: -5.0,
            to_c: 40.0,
        };
    }
    config
}

/// The gate's measured margin decides a single ramp (docs/thermal.md, "The gate"): every thermal
/// term keeps a share of its information far above the refusal threshold, so the session is fitted,
/// and its σ is honest.
fn single_ramp_is_fitted_with_honest_sigma(seeds: std::ops::Range<u64>, band: [f64; 2]) {
    let config = single_ramp();
    let sim = simulate_lab(&config.clone().with_seed(seeds.start)).expect("simulates");
    let options = CalibrateOptions {
        bootstrap_replicates: 0,
        ..CalibrateOptions::default()
    };
    let result = calibrate_session(&sim.session, &options).expect("calibrates");
    let fits = result
        .thermal
        .expect("the gate passes: the thermal model is fitted");
    let smallest = fits
        .iter()
        .map(|f| f.gate.min_share())
        .fold(f64::INFINITY, f64::min);
    println!(
        "single ramp: smallest thermal share {smallest:.3} (refused below {MIN_THERMAL_SHARE:e})"
    );
    assert!(smallest > 10.0 * MIN_THERMAL_SHARE, "{smallest}");

    let d = draws(&config, seeds.clone());
    assert!(d.failed.is_empty(), "{:?}", d.failed);
    let (per, alpha, beta) = ratios(&d);
    print(&d, &per);
    println!(
        "single ramp, {} seeds: pooled spread/σ α {alpha:.3}, β {beta:.3}",
        seeds.count()
    );
    for (what, r) in [("α", alpha), ("β", beta)] {
        assert!((band[0]..=band[1]).contains(&r), "{what}: spread/σ {r}");
    }
}

#[test]
fn a_single_ramp_is_fitted_with_honest_sigma_short() {
    // 24 seeds × 12 entries: the pooled ratio is known to about ±5 %.
    single_ramp_is_fitted_with_honest_sigma(0..24, [0.75, 1.25]);
}

/// `cargo test -p fluxcal --test suite thermal::a_single_ramp_is_fitted_with_honest_sigma_monte_carlo
/// -- --ignored --nocapture`: 100 seeds.
#[test]
#[ignore = "100 chamber sessions: about half a minute"]
fn a_single_ramp_is_fitted_with_honest_sigma_monte_carlo() {
    single_ramp_is_fitted_with_honest_sigma(0..100, [0.85, 1.15]);
}

/// The planner's σ of α and β for `config`'s own attitudes, in the order of [`Draws`].
fn predicted(config: &LabConfig) -> (Prediction, Vec<f64>) {
    let experiment = Experiment::from_config(config).expect("a plannable configuration");
    let prediction =
        predict(&experiment, &config.turntable.attitudes.attitudes()).expect("predicts");
    let sigmas = prediction
        .probes
        .iter()
        .flat_map(|p| p.std_error[9..15].to_vec())
        .collect();
    (prediction, sigmas)
}

/// Per entry: the RMS of the fitted σ over the seeds ÷ the predicted σ, and the spread of the
/// estimates ÷ the predicted σ; each pooled over the α and over the β entries.
struct Against {
    fitted: Vec<f64>,
    pooled_fitted: [f64; 2],
    pooled_spread: [f64; 2],
}

fn against(d: &Draws, want: &[f64]) -> Against {
    let mut fitted = Vec::new();
    let (mut f2, mut v, mut p2) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for (e, &p) in want.iter().enumerate() {
        let Moments { var, s2, .. } = moments(d, e);
        fitted.push(s2.sqrt() / p);
        // Entries alternate per probe: three α, then three β.
        let term = usize::from(e % 6 >= 3);
        f2[term] += s2;
        v[term] += var;
        p2[term] += p * p;
    }
    Against {
        fitted,
        pooled_fitted: [0, 1].map(|t| (f2[t] / p2[t]).sqrt()),
        pooled_spread: [0, 1].map(|t| (v[t] / p2[t]).sqrt()),
    }
}

fn print_against(d: &Draws, want: &[f64], a: &Against) {
    for ((name, p), r) in d.names.iter().zip(want).zip(&a.fitted) {
        println!("{name}: predicted σ {p:.4e}, fitted σ ÷ predicted {r:.3}");
    }
    println!(
        "pooled fitted σ ÷ predicted: α {:.3}, β {:.3}; spread ÷ predicted: α {:.3}, β {:.3} \
         ({} seeds)",
        a.pooled_fitted[0],
        a.pooled_fitted[1],
        a.pooled_spread[0],
        a.pooled_spread[1],
        d.estimates.len()
    );
}

/// `cargo test -p fluxcal --test suite thermal::planner_predicts -- --nocapture` prints the
/// ratios of docs/thermal.md's short table.
#[test]
fn planner_predicts_the_fitted_sigma_of_alpha_and_beta() {
    // 16 attitudes at each of the four chamber levels.
    prediction_matches_the_fits(&small(lab_thermal()), 64, 0..12);
}

/// The single ramp (each attitude at one temperature) is predicted as well as the levels.
#[test]
fn planner_predicts_the_fitted_sigma_of_a_single_ramp() {
    prediction_matches_the_fits(&single_ramp(), 30, 0..12);
}

/// The planner's σ of α and β for `config` (a session of `plateaus` plateaus) against the σ the
/// thermal fits of `seeds` report.
fn prediction_matches_the_fits(config: &LabConfig, plateaus: usize, seeds: std::ops::Range<u64>) {
    let (prediction, want) = predicted(config);
    assert_eq!(prediction.kind, ModelKind::Thermal);
    assert_eq!(prediction.plateaus, plateaus);
    let d = draws(config, seeds);
    assert!(d.failed.is_empty(), "{:?}", d.failed);
    let a = against(&d, &want);
    print_against(&d, &want, &a);
    // Each fitted σ scatters with σ̂ (±9 % per seed at 64 rows and 15 parameters, ±13 % at 30;
    // a third of that over 12 seeds).
    for (name, r) in d.names.iter().zip(&a.fitted) {
        assert!((0.7..=1.4).contains(r), "{name}: fitted σ ÷ predicted {r}");
    }
    for r in a.pooled_fitted {
        assert!(
            (0.85..=1.15).contains(&r),
            "pooled fitted σ ÷ predicted {r}"
        );
    }
    // The fitted σ is σ̂ times the fit's geometry: where the predicted geometry is the fit's, a
    // probe's six ratios differ by σ̂'s scatter alone, i.e. not at all.
    for (probe, six) in a.fitted.chunks(6).enumerate() {
        let (lo, hi) = six
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(l, h), r| (l.min(*r), h.max(*r)));
        assert!(hi / lo < 1.01, "probe {probe}: ratios {six:?}");
    }
}

/// `cargo test -p fluxcal --test suite thermal::planner_prediction_monte_carlo -- --ignored
/// --nocapture`: 100 seeds each of `configs/lab-thermal.ron` and of its single ramp, the fitted σ
/// and the spread of α and β against the planner's σ.
#[test]
#[ignore = "200 chamber sessions: about 20 s"]
fn planner_prediction_monte_carlo() {
    for (name, config) in [("levels", lab_thermal()), ("single ramp", single_ramp())] {
        let (_, want) = predicted(&config);
        let d = draws(&config, 0..100);
        assert!(d.failed.is_empty(), "{name}: {:?}", d.failed);
        let a = against(&d, &want);
        println!("{name}:");
        print_against(&d, &want, &a);
        for r in a.pooled_fitted.iter().chain(&a.pooled_spread) {
            assert!((0.85..=1.15).contains(r), "{name}: pooled ratio {r}");
        }
    }
}

/// The alignment σ of thermal sessions against the spread of the rotations about the truth, over
/// `seeds` of `configs/lab-thermal.ron` calibrated with the default options (the delete-one-plateau
/// jackknife refitting the thermal model): (aligner's own, reported).
fn alignment_sigma_over(
    seeds: std::ops::Range<u64>,
) -> (crate::alignment::Components, crate::alignment::Components) {
    let (mut own, mut reported) = (
        crate::alignment::Components::default(),
        crate::alignment::Components::default(),
    );
    for seed in seeds {
        let sim = simulate_lab(&lab_thermal().with_seed(seed)).expect("simulates");
        let cal =
            calibrate_session(&sim.session, &CalibrateOptions::default()).expect("calibrates");
        assert!(cal.thermal.is_some(), "seed {seed}: thermal model fitted");
        let a = cal.alignment.as_ref().expect("aligned");
        let u = cal
            .alignment_uncertainty
            .as_ref()
            .expect("the jackknife ran");
        for (i, d) in crate::alignment::rotation_errors(a, &sim.truth)
            .iter()
            .enumerate()
        {
            if i != a.reference {
                own.add(d, &u.noise_only_covariance[i]);
                reported.add(d, &u.covariance[i]);
            }
        }
    }
    (own, reported)
}

#[test]
fn alignment_sigma_of_a_thermal_session_is_honest_short() {
    let (own, reported) = alignment_sigma_over(0..8);
    println!(
        "thermal alignment, 8 seeds: spread/σ aligner's own {:.3}, reported {:.3} (coverage {:.3})",
        own.spread_over_sigma(),
        reported.spread_over_sigma(),
        reported.coverage()
    );
    assert!(
        (0.6..=1.5).contains(&reported.spread_over_sigma()),
        "{}",
        reported.spread_over_sigma()
    );
    // The aligner's own σ (the plateau means' scatter) leaves the calibrations' errors out.
    assert!(
        own.spread_over_sigma() > 1.5,
        "aligner's own {}",
        own.spread_over_sigma()
    );
}

/// `cargo test -p fluxcal --test suite thermal::alignment_sigma_of_a_thermal_session_is_honest_monte_carlo
/// -- --ignored --nocapture`: 60 seeds.
#[test]
#[ignore = "60 chamber sessions with the jackknife: about 20 s"]
fn alignment_sigma_of_a_thermal_session_is_honest_monte_carlo() {
    let (own, reported) = alignment_sigma_over(0..60);
    println!(
        "thermal alignment, 60 seeds: spread/σ aligner's own {:.3} (coverage {:.3}), reported {:.3} (coverage {:.3})",
        own.spread_over_sigma(),
        own.coverage(),
        reported.spread_over_sigma(),
        reported.coverage()
    );
    assert!(
        (0.85..=1.15).contains(&reported.spread_over_sigma()),
        "{}",
        reported.spread_over_sigma()
    );
}

/// Every sample of a thermal session (`--mode all`): the residual consistency test judges the
/// thermal fits' σ̂ (a nine-parameter σ̂ follows the temperature and would name probes for it), and
/// the alignment σ, which only the plateau mode refits the temperature terms for, is said to be a
/// lower bound.
#[test]
fn every_sample_of_a_thermal_session_is_judged_by_the_thermal_fits() {
    use fluxcal::prep::{PlateauSpec, SampleMode};
    let sim = simulate_lab(&small(lab_thermal()).with_seed(3)).expect("simulates");
    let options = CalibrateOptions {
        plateaus: Some(PlateauSpec {
            mode: SampleMode::All,
            ..PlateauSpec::default()
        }),
        ..CalibrateOptions::default()
    };
    let result = calibrate_session(&sim.session, &options).expect("calibrates");
    assert_eq!(result.prepare.mode, SampleMode::All);
    assert!(result.thermal.is_some(), "the thermal model is fitted");
    println!("{:#?}", result.warnings);
    assert!(
        !result
            .warnings
            .iter()
            .any(|w| w.contains("scatter") && w.contains("more than")),
        "{:?}",
        result.warnings
    );
    assert!(
        result
            .warnings
            .iter()
            .any(|w| w.starts_with("the alignment σ of this thermal session is the aligner's own")),
        "{:?}",
        result.warnings
    );
}
