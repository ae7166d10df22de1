//! The planner's prediction against what `fluxcal calibrate` does on simulated planned sessions
//! (fixed seeds). The default run checks a few sessions: the predicted geometry against the
//! solver's own `(JᵀJ)⁻¹`, every estimate within 4.5 of its σ and the reported σ near the
//! prediction. The Monte Carlo of docs/planning.md and its table are ignored by default:
//! `cargo test --release -p fluxcal --test suite planning:: -- --ignored --nocapture`
//! (`FLUXCAL_MC_SEEDS`, default 400 sessions per schedule for the honesty run, 100 for the table).

use fluxcal::align::rotation_vector;
use fluxcal::model::PARAMETER_NAMES;
use fluxcal::model::linalg::{mat_mul, transpose};
use fluxcal::pipeline::{CalibrateOptions, SessionCalibration, calibrate_session};
use fluxcal::plan::{
    Experiment, PLATEAU_WINDOW_S, PlanOptions, Prediction, default_attitudes, field_scale, plan,
    planned_config, predict,
};
use fluxcal::prep::{PlateauSpec, SampleMode};
use fluxcal::sim::{Attitude, LabConfig, LabSimulation, simulate_lab};
use fluxcal::solve::{BirgeRule, SigmaSource};
use fluxcal::{FitOptions, Reference, Samples};

fn seeds(default: u64) -> u64 {
    std::env::var("FLUXCAL_MC_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// One simulated session of `config` with `seed`, calibrated as `fluxcal calibrate` does.
fn run(
    config: &LabConfig,
    seed: u64,
    bootstrap_replicates: usize,
) -> (LabSimulation, SessionCalibration) {
    run_in_mode(config, seed, bootstrap_replicates, None)
}

/// [`run`] with `--mode` given (`None`: the session's, `auto`).
fn run_in_mode(
    config: &LabConfig,
    seed: u64,
    bootstrap_replicates: usize,
    mode: Option<SampleMode>,
) -> (LabSimulation, SessionCalibration) {
    run_with(
        config,
        seed,
        bootstrap_replicates,
        mode,
        BirgeRule::default(),
    )
}

/// [`run_in_mode`] with `--sigma-scaling` given.
fn run_with(
    config: &LabConfig,
    seed: u64,
    bootstrap_replicates: usize,
    mode: Option<SampleMode>,
    birge_rule: BirgeRule,
) -> (LabSimulation, SessionCalibration) {
    let sim = simulate_lab(&config.clone().with_seed(seed)).expect("a valid configuration");
    let options = CalibrateOptions {
        birge_rule,
        bootstrap_replicates,
        plateaus: mode.map(|mode| PlateauSpec {
            mode,
            ..sim.session.spec.plateaus.clone()
        }),
        ..CalibrateOptions::default()
    };
    let cal = calibrate_session(&sim.session, &options).expect("the planned session calibrates");
    (sim, cal)
}

/// Probe `i`'s rows of `cal` fitted by plain least squares: the residual σ̂ alone.
fn plain_fit(cal: &SessionCalibration, i: usize) -> fluxcal::Fit {
    let rows = &cal.samples.probes[i];
    fluxcal::fit(
        &Samples {
            vector_nt: &rows.vector_nt,
            reference: Reference::PerSample(&rows.reference_nt),
            cluster: None,
            temperature_c: None,
        },
        &FitOptions::default(),
    )
    .expect("the rows fit")
}

/// `δ = rotation_vector(R̂ R_trueᵀ)` per probe, `R_true = Q_refᵀ Q_i`.
fn rotation_errors(sim: &LabSimulation, cal: &SessionCalibration) -> Vec<[f64; 3]> {
    let a = cal.alignment.as_ref().expect("several probes are aligned");
    let q_ref_t = transpose(&sim.truth.probes[a.reference].mounting_rotation);
    sim.truth
        .probes
        .iter()
        .zip(&a.rotations)
        .map(|(p, got)| {
            let want = mat_mul(&q_ref_t, &p.mounting_rotation);
            rotation_vector(&mat_mul(got, &transpose(&want)))
        })
        .collect()
}

#[test]
fn the_plateau_window_is_the_pipelines_default() {
    let default = fluxcal::prep::PlateauSpec::default();
    assert!((default.window_s - PLATEAU_WINDOW_S).abs() < 1e-12);
    assert!((default.min_duration_s - fluxcal::plan::PLATEAU_MIN_DURATION_S).abs() < 1e-12);
}

#[test]
fn planned_sessions_calibrate_as_predicted() {
    let config = LabConfig::default_gradiometer();
    let planned = plan(&config, 20, &PlanOptions::default()).expect("a plan");
    let prediction = &planned.prediction;
    assert_eq!(prediction.attitudes.len(), 20);
    assert!(
        prediction.worst().sigma_nt < planned.baseline.worst().sigma_nt,
        "planned worst {} nT, default {} nT",
        prediction.worst().sigma_nt,
        planned.baseline.worst().sigma_nt
    );
    let planned_config = planned_config(&config, &prediction.attitudes);
    let mut ratios = Vec::new();
    let mut z2 = Vec::new();
    for seed in [11, 12, 13] {
        let (sim, cal) = run(&planned_config, seed, 0);
        assert_eq!(
            cal.prepare.plateaus_found, 20,
            "seed {seed}: every dwell is a plateau"
        );
        for (i, (fit, truth)) in cal.fits.iter().zip(&sim.truth.probes).enumerate() {
            let p = &prediction.probes[i];
            let (est, want) = (fit.model.to_params(), truth.model.to_params());
            // The geometry: the plain least-squares fit's √(JᵀJ)⁻¹ⱼⱼ = σⱼ / σ̂ against the
            // prediction's σⱼ / σ_row.
            let plain = plain_fit(&cal, i);
            assert_eq!(plain.model, fit.model);
            // The reported σ: from the within-plateau noise, never below the residual σ̂'s.
            let SigmaSource::RowNoise { birge_factor, .. } = fit.sigma_source else {
                panic!("seed {seed} {}: {:?}", p.name, fit.sigma_source)
            };
            for j in 0..9 {
                let solver = plain.std_error.to_array()[j] / plain.sigma_nt;
                let predicted = p.std_error[j] / prediction.row_sigma_nt[i];
                assert!(
                    (solver / predicted - 1.0).abs() < 0.02,
                    "seed {seed} {} {}: solver {solver:e}, predicted {predicted:e}",
                    p.name,
                    PARAMETER_NAMES[j]
                );
                let sigma = fit.std_error.to_array()[j];
                // Scaled up only where the residuals fail the χ² test, and then never below σ̂.
                assert!(
                    birge_factor == 1.0 || sigma >= plain.std_error.to_array()[j] * (1.0 - 1e-9),
                    "seed {seed} {} {}: {sigma:e} below the residual σ",
                    p.name,
                    PARAMETER_NAMES[j]
                );
                // Without the Birge factor, the σ is the measured noise's: within 0.8–1.25 of
                // the prediction for every fit (the residual σ̂ alone is so for 69 % of fits).
                let measured = sigma / birge_factor.sqrt() / p.std_error[j];
                assert!(
                    (0.8..=1.25).contains(&measured),
                    "seed {seed} {} {}: measured-noise σ / predicted {measured}",
                    p.name,
                    PARAMETER_NAMES[j]
                );
                let z = (est[j] - want[j]) / sigma;
                assert!(
                    z.abs() <= 4.5,
                    "seed {seed} {} {}: z = {z}",
                    p.name,
                    PARAMETER_NAMES[j]
                );
                z2.push(((est[j] - want[j]) / p.std_error[j]).powi(2));
                ratios.push(sigma / p.std_error[j]);
            }
        }
    }
    let mean_ratio = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let mean_z2 = z2.iter().sum::<f64>() / z2.len() as f64;
    let in_band = ratios.iter().filter(|r| (0.8..=1.25).contains(*r)).count();
    println!(
        "reported σ / predicted: mean {mean_ratio:.3}, {in_band} of {} within 0.8–1.25; \
         mean ((est − truth) / predicted σ)² = {mean_z2:.3}",
        ratios.len()
    );
    // Never below 0.8 of the prediction (the residual σ̂ alone is for 15 % of fits), nor above
    // 1.25: none of these residuals fails the χ² test.
    assert!(
        ratios.iter().all(|r| (0.8..=1.25).contains(r)),
        "{ratios:?}"
    );
    assert!((0.3..=2.0).contains(&mean_z2), "{mean_z2}");
}

/// What the fits of sessions with model error the within-plateau noise cannot see report: every
/// plateau's reference shifted by its own random offset, `multiple` × the row noise.
struct ModelError {
    /// Per fit, its Birge factor (1 where the residuals pass the χ² test).
    birge: Vec<f64>,
    /// Per fit and parameter, ((estimate − truth) / σ)², with the reported σ, with the
    /// measured-noise σ alone, and with it scaled by max(1, χ²/ν) whatever the test says.
    z2: Vec<f64>,
    z2_measured: Vec<f64>,
    z2_always_scaled: Vec<f64>,
}

impl ModelError {
    fn caught(&self) -> usize {
        self.birge.iter().filter(|&&b| b > 1.0).count()
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn with_model_error(multiple: f64, seeds: impl Iterator<Item = u64>) -> ModelError {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let config = LabConfig::default_gradiometer();
    let planned = plan(&config, 20, &PlanOptions::default()).expect("a plan");
    let prediction = &planned.prediction;
    let planned_config = planned_config(&config, &prediction.attitudes);
    let row_sigma =
        prediction.row_sigma_nt.iter().sum::<f64>() / prediction.row_sigma_nt.len() as f64;
    let offsets = Normal::new(0.0, multiple * row_sigma).expect("a positive σ");
    let mut rng = rand::rngs::StdRng::seed_from_u64(14);
    let mut out = ModelError {
        birge: Vec::new(),
        z2: Vec::new(),
        z2_measured: Vec::new(),
        z2_always_scaled: Vec::new(),
    };
    for seed in seeds {
        let (mut sim, clean) = run(&planned_config, seed, 0);
        let clock = sim.session.spec.timing.clock_offset_s;
        let reference = sim.session.reference.as_mut().expect("a reference");
        for m in &clean.samples.plateau_means {
            let shift = offsets.sample(&mut rng);
            for (t, f) in reference.time_s.iter().zip(reference.field_nt.iter_mut()) {
                if (m.plateau.start_s..=m.plateau.end_s).contains(&(t - clock)) {
                    *f += shift;
                }
            }
        }
        let cal = calibrate_session(
            &sim.session,
            &CalibrateOptions {
                bootstrap_replicates: 0,
                ..CalibrateOptions::default()
            },
        )
        .expect("the shifted session calibrates");
        for (fit, truth) in cal.fits.iter().zip(&sim.truth.probes) {
            let SigmaSource::RowNoise {
                birge_factor,
                chi2_per_dof,
                ..
            } = fit.sigma_source
            else {
                panic!("seed {seed}: {:?}", fit.sigma_source)
            };
            out.birge.push(birge_factor);
            let (est, want) = (fit.model.to_params(), truth.model.to_params());
            for j in 0..9 {
                let sigma = fit.std_error.to_array()[j];
                out.z2.push(((est[j] - want[j]) / sigma).powi(2));
                let measured = ((est[j] - want[j]) * birge_factor.sqrt() / sigma).powi(2);
                out.z2_measured.push(measured);
                out.z2_always_scaled.push(measured / chi2_per_dof.max(1.0));
            }
        }
    }
    out
}

/// Model error of 2× the row noise (seeds 11–13): the χ² test catches the fits, whose Birge
/// factor grows to about 1 + 2², and the reported σ stays honest against the truth; the
/// measured-noise σ alone would be √5 too small.
#[test]
fn model_error_raises_the_birge_factor_and_the_sigma_stays_honest() {
    let m = with_model_error(2.0, 11..14);
    println!(
        "with per-plateau offsets of 2× the row noise: {} of {} fits fail the χ² test; mean \
         Birge factor {:.2}; mean z² {:.2} (reported σ), {:.2} (measured-noise σ alone)",
        m.caught(),
        m.birge.len(),
        mean(&m.birge),
        mean(&m.z2),
        mean(&m.z2_measured)
    );
    assert!(m.caught() * 4 >= m.birge.len() * 3, "{:?}", m.birge);
    assert!(mean(&m.birge) > 2.5, "{:?}", m.birge);
    assert!((0.3..=2.0).contains(&mean(&m.z2)), "{}", mean(&m.z2));
    assert!(mean(&m.z2_measured) > 2.0, "{}", mean(&m.z2_measured));
}

/// docs/planning.md, "Model error": how much model error the χ² test catches, and how honest
/// the σ stays where it does not, for per-plateau offsets of 0.5, 1, 1.5 and 2× the row noise
/// (seeds 2000 + s; `FLUXCAL_MC_SEEDS`, default 100 sessions per size).
#[test]
#[ignore = "Monte Carlo of docs/planning.md: run with --ignored --nocapture"]
fn model_error_monte_carlo() {
    let sessions = seeds(100);
    println!(
        "| offsets ÷ row noise | expected χ²/ν | fits failing the χ² test | mean Birge factor | \
         mean z², reported σ | mean z², measured-noise σ alone | mean z², scaled by max(1, χ²/ν) \
         always |"
    );
    println!("|---|---|---|---|---|---|---|");
    for multiple in [0.5, 1.0, 1.5, 2.0] {
        let m = with_model_error(multiple, 2000..2000 + sessions);
        println!(
            "| {multiple} | {:.2} | {} of {} ({:.0} %) | {:.2} | {:.2} | {:.2} | {:.2} |",
            1.0 + multiple * multiple,
            m.caught(),
            m.birge.len(),
            100.0 * m.caught() as f64 / m.birge.len() as f64,
            mean(&m.birge),
            mean(&m.z2),
            mean(&m.z2_measured),
            mean(&m.z2_always_scaled)
        );
        // The σ is never worse than the measured noise's alone, and the test catches more as
        // the error grows.
        assert!(mean(&m.z2) <= mean(&m.z2_measured) + 1e-9);
    }
}

/// `fluxcal calibrate`'s rotation σ (propagated from the calibrations) against the planner's, at
/// 20 and 50 attitudes (seed 5). One session's σ̂ scatters ±21 % at 20 plateaus, hence the wide band;
/// the Monte Carlo is `the_prediction_is_honest_over_many_sessions`.
#[test]
fn the_rotation_prediction_matches_the_pipeline() {
    let config = LabConfig::default_gradiometer();
    let experiment = Experiment::from_config(&config).expect("a valid configuration");
    for n in [20, 50] {
        let attitudes = default_attitudes(&config, n).0;
        let prediction = predict(&experiment, &attitudes).expect("a prediction");
        let (_, cal) = run(&planned_config(&config, &attitudes), 5, 100);
        let a = cal.alignment.as_ref().expect("aligned");
        let u = cal.alignment_uncertainty.as_ref().expect("propagated");
        assert_eq!(
            u.method,
            fluxcal::pipeline::AlignmentSigmaMethod::Propagated
        );
        for i in 1..4 {
            let predicted = prediction.probes[i]
                .rotation_sigma_rad
                .expect("a gradiometer");
            let ratio = a.sigma_rad[i] / predicted;
            let noise_only = u.noise_only_sigma_rad[i];
            println!(
                "{n} attitudes, probe {i}: reported σ {:.3e} rad, predicted {predicted:.3e} rad \
                 ({ratio:.2}); the aligner's noise-only σ {noise_only:.3e} rad",
                a.sigma_rad[i]
            );
            assert!((0.6..=1.6).contains(&ratio), "{n} probe {i}: {ratio}");
            assert!(noise_only < 0.7 * a.sigma_rad[i], "{n} probe {i}");
        }
        assert!(prediction.probes[0].rotation_sigma_rad == Some(0.0));
    }
}

/// Per parameter and probe: the spread of the estimates over the seeds and the mean reported σ,
/// both over the predicted σ; per rotation: RMS |δ| and the mean reported σ over the predicted
/// (NaN without a prediction).
struct Honesty {
    spread: Vec<[f64; 9]>,
    reported: Vec<[f64; 9]>,
    rotation_spread: Vec<f64>,
    rotation_reported: Vec<f64>,
    /// Per session, probe and parameter: reported σ / predicted.
    session_ratios: Vec<f64>,
    /// Per session and probe: the fit's Birge factor (1 for a σ from the residual scatter).
    birge: Vec<f64>,
    /// Worst empirical spread, nT at the field, and its parameter (probe, index).
    worst_spread_nt: f64,
    worst_parameter: (usize, usize),
    /// The mean reported σ of that parameter over its spread.
    worst_reported_over_spread: f64,
    /// Worst empirical rotation spread, rad (RMS |δ|), and that probe's mean reported σ over it.
    worst_rotation_rad: f64,
    worst_rotation_reported_over_spread: f64,
}

fn monte_carlo(
    config: &LabConfig,
    prediction: Option<&Prediction>,
    sessions: u64,
    replicates: usize,
    mode: Option<SampleMode>,
) -> Honesty {
    let probes = config.probes.len();
    let mut sum = vec![[0.0; 9]; probes];
    let mut sum2 = vec![[0.0; 9]; probes];
    let mut reported = vec![[0.0; 9]; probes];
    let mut rot2 = vec![0.0; probes];
    let mut rot_reported = vec![0.0; probes];
    let mut session_ratios = Vec::new();
    let mut birge = Vec::new();
    let truth = config
        .probes
        .iter()
        .map(|p| p.model.to_params())
        .collect::<Vec<_>>();
    for seed in 0..sessions {
        let (sim, cal) = run_in_mode(config, 1000 + seed, replicates, mode);
        for (i, fit) in cal.fits.iter().enumerate() {
            let est = fit.model.to_params();
            for j in 0..9 {
                let d = est[j] - truth[i][j];
                sum[i][j] += d;
                sum2[i][j] += d * d;
                reported[i][j] += fit.std_error.to_array()[j];
            }
            if let Some(p) = prediction {
                for j in 0..9 {
                    session_ratios.push(fit.std_error.to_array()[j] / p.probes[i].std_error[j]);
                }
            }
            birge.push(match fit.sigma_source {
                SigmaSource::RowNoise { birge_factor, .. } => birge_factor,
                SigmaSource::RowScatter => 1.0,
            });
        }
        if probes > 1 {
            let errors = rotation_errors(&sim, &cal);
            let a = cal.alignment.as_ref().expect("aligned");
            for i in 0..probes {
                rot2[i] += errors[i].iter().map(|x| x * x).sum::<f64>();
                rot_reported[i] += a.sigma_rad[i];
            }
        }
    }
    let n = sessions as f64;
    let scale = field_scale(config.ambient.field_nt);
    let predicted = |i: usize, j: usize| prediction.map_or(f64::NAN, |p| p.probes[i].std_error[j]);
    let sd: Vec<[f64; 9]> = (0..probes)
        .map(|i| {
            std::array::from_fn(|j| {
                let mean = sum[i][j] / n;
                ((sum2[i][j] / n - mean * mean) * n / (n - 1.0))
                    .max(0.0)
                    .sqrt()
            })
        })
        .collect();
    let mut worst = (0.0f64, (0, 0));
    for (i, row) in sd.iter().enumerate() {
        for (j, (v, f)) in row.iter().zip(&scale).enumerate() {
            if v * f > worst.0 {
                worst = (v * f, (i, j));
            }
        }
    }
    let (wi, wj) = worst.1;
    let spread = (0..probes)
        .map(|i| std::array::from_fn(|j| sd[i][j] / predicted(i, j)))
        .collect();
    let reported_ratio = (0..probes)
        .map(|i| std::array::from_fn(|j| reported[i][j] / n / predicted(i, j)))
        .collect();
    let predicted_rot =
        |i: usize| prediction.map_or(f64::NAN, |p| p.probes[i].rotation_sigma_rad.unwrap_or(0.0));
    let rotation_spread = (0..probes)
        .map(|i| (rot2[i] / n).sqrt() / predicted_rot(i))
        .collect();
    let rotation_reported = (0..probes)
        .map(|i| rot_reported[i] / n / predicted_rot(i))
        .collect();
    let worst_rotation = (0..probes)
        .map(|i| ((rot2[i] / n).sqrt(), i))
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    Honesty {
        spread,
        reported: reported_ratio,
        rotation_spread,
        rotation_reported,
        session_ratios,
        birge,
        worst_spread_nt: worst.0,
        worst_parameter: worst.1,
        worst_reported_over_spread: reported[wi][wj] / n / sd[wi][wj],
        worst_rotation_rad: worst_rotation.0,
        worst_rotation_reported_over_spread: rot_reported[worst_rotation.1] / n / worst_rotation.0,
    }
}

/// Item 3 of the issue: over many seeds of the planned 20-attitude session, spread / predicted in
/// 0.85–1.15 for every parameter and the reported σ within 0.8–1.25 of the prediction.
#[test]
#[ignore = "Monte Carlo of docs/planning.md: run in release with --ignored"]
fn the_prediction_is_honest_over_many_sessions() {
    let config = LabConfig::default_gradiometer();
    let planned = plan(&config, 20, &PlanOptions::default()).expect("a plan");
    let planned_config = planned_config(&config, &planned.prediction.attitudes);
    let sessions = seeds(400);
    let h = monte_carlo(
        &planned_config,
        Some(&planned.prediction),
        sessions,
        200,
        None,
    );
    println!(
        "{sessions} planned sessions of 20 attitudes (spread and mean reported σ over the predicted σ):"
    );
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    let (mut rlo, mut rhi) = (f64::INFINITY, 0.0f64);
    for (i, p) in planned.prediction.probes.iter().enumerate() {
        println!("  {:<4} spread   {:.3?}", p.name, h.spread[i]);
        println!("  {:<4} reported {:.3?}", p.name, h.reported[i]);
        println!(
            "  {:<4} rotation: RMS |δ| / predicted {:.3}, mean reported σ / predicted {:.3}",
            p.name, h.rotation_spread[i], h.rotation_reported[i]
        );
        for j in 0..9 {
            lo = lo.min(h.spread[i][j]);
            hi = hi.max(h.spread[i][j]);
            rlo = rlo.min(h.reported[i][j]);
            rhi = rhi.max(h.reported[i][j]);
        }
    }
    let within = h
        .session_ratios
        .iter()
        .filter(|r| (0.8..=1.25).contains(*r))
        .count();
    let mean_birge = h.birge.iter().sum::<f64>() / h.birge.len() as f64;
    println!(
        "spread / predicted {lo:.3}–{hi:.3}; mean reported / predicted {rlo:.3}–{rhi:.3}; \
         single (fit, parameter) σ with reported / predicted in 0.8–1.25: {within} of {} \
         ({:.1} %); mean Birge factor {mean_birge:.3}",
        h.session_ratios.len(),
        100.0 * within as f64 / h.session_ratios.len() as f64
    );
    // A fit's σ is the measured noise's, its level known from ν_e degrees of freedom (the
    // reference's, which dominates the rows), scaled by F = χ²_ν/ν ÷ χ²_νe/νe only where the
    // F test fails at 1 %, ν = N − 9: the share within 0.8–1.25 of the prediction that this
    // gives, by simulation (the residual σ̂ alone gives 69 %, max(1, F) always 90 %).
    let (_, first) = run(&planned_config, 1000, 0);
    let noise_dof = first
        .within_plateau_noise
        .as_ref()
        .expect("the noise is measured")
        .reference_dof as f64;
    let dof = (planned.prediction.attitudes.len() - 9) as f64;
    let critical = statrs::distribution::ContinuousCDF::inverse_cdf(
        &statrs::distribution::FisherSnedecor::new(dof, noise_dof).expect("positive dof"),
        1.0 - fluxcal::solve::CONSISTENCY_LEVEL,
    );
    let chi2 = rand_distr::ChiSquared::new(dof).expect("positive degrees of freedom");
    let chi2_noise = rand_distr::ChiSquared::new(noise_dof).expect("positive degrees of freedom");
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(9);
    let draws = 200_000;
    let expected = (0..draws)
        .filter(|_| {
            let residual = rand_distr::Distribution::sample(&chi2, &mut rng) / dof;
            let noise = rand_distr::Distribution::sample(&chi2_noise, &mut rng) / noise_dof;
            let f = residual / noise;
            let scale = if f > critical { f } else { 1.0 };
            (0.8..=1.25).contains(&(noise * scale).sqrt())
        })
        .count() as f64
        / draws as f64;
    let measured = within as f64 / h.session_ratios.len() as f64;
    println!(
        "expected under the noise model ({dof} and {noise_dof} degrees of freedom, F test's \
         critical χ²/ν {critical:.2}): {:.1} %",
        100.0 * expected
    );
    assert!(
        (measured - expected).abs() < 0.02 && measured >= 0.95,
        "{measured} vs {expected}"
    );
    assert!(lo >= 0.85 && hi <= 1.15, "spread / predicted {lo}–{hi}");
    assert!(
        rlo >= 0.8 && rhi <= 1.25,
        "reported / predicted {rlo}–{rhi}"
    );
    for i in 1..planned.prediction.probes.len() {
        assert!(
            (0.85..=1.15).contains(&h.rotation_spread[i]),
            "rotation {i}: {}",
            h.rotation_spread[i]
        );
        // The pipeline propagates the calibrations' covariances as the planner does.
        assert!(
            (0.8..=1.25).contains(&h.rotation_reported[i]),
            "rotation {i}: {}",
            h.rotation_reported[i]
        );
    }
}

/// The table of docs/planning.md. Below `AUTO_MIN_PLATEAUS` (20) `fluxcal calibrate` fits every
/// sample unless given `--mode plateaus`; the plan's prediction is for plateau rows, so the
/// planned rows are calibrated with `--mode plateaus` there, and the default (`auto`) is shown too.
#[test]
#[ignore = "the table of docs/planning.md: run with --ignored --nocapture"]
fn planning_table() {
    let config = LabConfig::default_gradiometer();
    let experiment = Experiment::from_config(&config).expect("a valid configuration");
    let sessions = seeds(100);
    println!(
        "| N | session | schedule | calibrate | predicted worst σ | Monte Carlo worst σ (mean reported ÷ spread) | predicted worst rotation σ | Monte Carlo worst rotation (mean reported ÷ RMS) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let row = |n: usize,
               name: &str,
               mode: Option<SampleMode>,
               p: Option<&Prediction>,
               attitudes: &[Attitude]| {
        let duration = n as f64 * 12.0 + (n as f64 - 1.0) * 4.0;
        // Every-sample fits (auto below 20 plateaus) would refit thousands of rows per bootstrap
        // replicate: their rotation σ is not measured here (docs/alignment.md has its own run).
        let every_sample = mode.is_none() && n < fluxcal::prep::AUTO_MIN_PLATEAUS;
        let replicates = if every_sample { 0 } else { 200 };
        let h = monte_carlo(
            &planned_config(&config, attitudes),
            p,
            sessions,
            replicates,
            mode,
        );
        let (wi, wj) = h.worst_parameter;
        let calibrate = match mode {
            Some(SampleMode::Plateaus) => "--mode plateaus",
            _ if n < fluxcal::prep::AUTO_MIN_PLATEAUS => "default (auto → all)",
            _ => "default (auto → plateaus)",
        };
        let unpredicted = if n < fluxcal::plan::MIN_ATTITUDES {
            "— (plan refused)"
        } else {
            "— (not predicted)"
        };
        let predicted = p.map_or(unpredicted.to_string(), |p| {
            format!(
                "{:.4} nT ({} of {})",
                p.worst().sigma_nt,
                PARAMETER_NAMES[p.worst().parameter],
                p.probes[p.worst().probe].name
            )
        });
        let rotation = p.map_or("—".to_string(), |p| {
            format!("{:.3} µrad", 1e6 * p.worst_rotation_rad())
        });
        let reported_rotation = if every_sample {
            "not run".to_string()
        } else {
            format!("{:.2}", h.worst_rotation_reported_over_spread)
        };
        println!(
            "| {n} | {duration} s | {name} | {calibrate} | {predicted} | {:.4} nT ({} of {}; {:.2}) | {rotation} | {:.3} µrad ({reported_rotation}) |",
            h.worst_spread_nt,
            PARAMETER_NAMES[wj],
            config.probes[wi].name,
            h.worst_reported_over_spread,
            1e6 * h.worst_rotation_rad,
        );
    };
    for n in [8usize, 12, 20, 50] {
        let planned = match plan(&config, n, &PlanOptions::default()) {
            Ok(p) => p,
            Err(e) => {
                println!("plan refused N = {n}: {e}");
                let spiral = default_attitudes(&config, n).0;
                row(n, &format!("Spiral(count: {n})"), None, None, &spiral);
                continue;
            }
        };
        let mode = (n < fluxcal::prep::AUTO_MIN_PLATEAUS).then_some(SampleMode::Plateaus);
        for (name, p) in [
            ("planned", &planned.prediction),
            (planned.baseline_name.as_str(), &planned.baseline),
        ] {
            row(n, name, mode, Some(p), &p.attitudes);
        }
        if mode.is_some() {
            row(n, "planned", None, None, &planned.prediction.attitudes);
        }
    }
    let grid = predict(&experiment, &config.turntable.attitudes.attitudes()).expect("a prediction");
    let target = grid.worst().sigma_nt;
    let reached = (10..=50).find(|&n| {
        plan(&config, n, &PlanOptions::default())
            .is_ok_and(|p| p.prediction.worst().sigma_nt <= target)
    });
    println!(
        "the 50-attitude grid's worst σ {target:.4} nT is reached by {} planned attitudes",
        reached.map_or("no number up to 50 of".to_string(), |n| n.to_string())
    );
    let attitudes: Vec<Attitude> = plan(&config, 20, &PlanOptions::default())
        .expect("a plan")
        .attitudes;
    println!(
        "the 20 planned attitudes (azimuth°, tilt°): {:?}",
        attitudes
            .iter()
            .map(|a| (a.azimuth_deg, a.tilt_deg))
            .collect::<Vec<_>>()
    );
}

#[test]
fn a_continuation_lowers_the_worst_sigma_of_the_calibration_made() {
    let config = LabConfig::default_gradiometer();
    let options = PlanOptions {
        candidate_step_deg: 20.0,
    };
    let first = plan(&config, 12, &options).expect("a plan");
    let recorded = planned_config(&config, &first.attitudes);
    let (_, cal) = run(&recorded, 21, 0);
    let next = fluxcal::plan::plan_continuation(&recorded, &cal.file, 6, &options)
        .expect("a continuation");
    assert_eq!(next.first_new, 12);
    assert_eq!(next.attitudes.len(), 18);
    assert_eq!(next.attitudes[..12], first.attitudes[..]);
    for new in &next.attitudes[12..] {
        assert!(
            !first.attitudes.contains(new),
            "{new:?} was recorded already"
        );
    }
    let now = next
        .recorded
        .as_ref()
        .expect("12 recorded attitudes are enough")
        .worst()
        .sigma_nt;
    let planned = next.prediction.worst().sigma_nt;
    let spiral = next.baseline.worst().sigma_nt;
    println!(
        "worst σ: recorded {now:.4} nT, continued as planned {planned:.4} nT, by a spiral {spiral:.4} nT"
    );
    assert!(
        planned < 0.9 * now && planned <= spiral,
        "{now} {planned} {spiral}"
    );
    // The file's estimates, not the configuration's errors, are the approximate errors.
    let mut far = cal.file.clone();
    far.sensors.retain(|s| s.name != "p3");
    let err = fluxcal::plan::plan_continuation(&recorded, &far, 6, &options).unwrap_err();
    assert!(err.to_string().contains("\"p3\""), "{err}");
}

/// docs/planning.md, "A single fit's σ": on the planned 20-attitude sessions (seeds 1000 + s), the
/// σ `fluxcal calibrate` reports (from the within-plateau noise, with the Birge factor) against the
/// residual σ̂ alone (the plain least-squares fit of the same rows) and the measured-noise σ alone
/// (the reported one without its Birge factor): the spread of the estimates over the RMS σ and
/// the ±1.96 σ coverage per parameter, the share of single (fit, parameter) σ within 0.8–1.25 of
/// the prediction, and the Birge factors.
#[test]
#[ignore = "Monte Carlo of docs/planning.md: run with --ignored --nocapture"]
fn within_plateau_noise_sigma_monte_carlo() {
    let config = LabConfig::default_gradiometer();
    let planned = plan(&config, 20, &PlanOptions::default()).expect("a plan");
    let planned_config = planned_config(&config, &planned.prediction.attitudes);
    let prediction = &planned.prediction;
    let sessions = seeds(200);
    let truth: Vec<[f64; 9]> = config.probes.iter().map(|p| p.model.to_params()).collect();
    let probes = truth.len();
    const NAMES: [&str; 4] = [
        "reported (plateau noise, Birge if χ² fails)",
        "residual σ̂ alone",
        "measured noise alone",
        "--sigma-scaling always",
    ];
    // Per σ: Σ σ², covered, in band; per probe and parameter: Σ err².
    let mut err2 = vec![[0.0; 9]; probes];
    let mut var = vec![[[0.0; 9]; 4]; probes];
    let mut covered = [0usize; 4];
    let mut band = [0usize; 4];
    let mut always_birge = Vec::new();
    let mut birge = Vec::new();
    let mut chi2 = Vec::new();
    let mut count = 0usize;
    for s in 0..sessions {
        let (_, cal) = run(&planned_config, 1000 + s, 0);
        let (_, always) = run_with(&planned_config, 1000 + s, 0, None, BirgeRule::Always);
        for i in 0..probes {
            let fit = &cal.fits[i];
            assert_eq!(
                always.fits[i].model, fit.model,
                "the rule changes only the σ"
            );
            if let SigmaSource::RowNoise { birge_factor, .. } = always.fits[i].sigma_source {
                always_birge.push(birge_factor);
            }
            let SigmaSource::RowNoise {
                birge_factor,
                chi2_per_dof,
                ..
            } = fit.sigma_source
            else {
                panic!("seed {}: {:?}", 1000 + s, fit.sigma_source)
            };
            birge.push(birge_factor);
            chi2.push(chi2_per_dof);
            let plain = plain_fit(&cal, i);
            let est = fit.model.to_params();
            let reported = fit.std_error.to_array();
            let measured = reported.map(|x| x / birge_factor.sqrt());
            let scaled_always = always.fits[i].std_error.to_array();
            for (k, sigma) in [
                reported,
                plain.std_error.to_array(),
                measured,
                scaled_always,
            ]
            .iter()
            .enumerate()
            {
                for j in 0..9 {
                    let d = est[j] - truth[i][j];
                    if k == 0 {
                        err2[i][j] += d * d;
                    }
                    var[i][k][j] += sigma[j] * sigma[j];
                    covered[k] += usize::from(d.abs() <= 1.96 * sigma[j]);
                    band[k] += usize::from(
                        (0.8..=1.25).contains(&(sigma[j] / prediction.probes[i].std_error[j])),
                    );
                }
            }
            count += 9;
        }
    }
    println!(
        "{sessions} planned sessions of 20 attitudes (seeds 1000–{}), {} fits, {count} parameters:",
        999 + sessions,
        birge.len()
    );
    let mut spread = [(0.0, 0.0); 4];
    for (k, name) in NAMES.iter().enumerate() {
        let ratios: Vec<f64> = (0..probes)
            .flat_map(|i| (0..9).map(move |j| (i, j)))
            .map(|(i, j)| (err2[i][j] / var[i][k][j]).sqrt())
            .collect();
        spread[k] = ratios
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
        println!(
            "  {name:<40} spread / RMS σ {:.3}–{:.3}; ±1.96 σ coverage {:.1} %; σ within \
             0.8–1.25 of the prediction {:.1} %",
            spread[k].0,
            spread[k].1,
            100.0 * covered[k] as f64 / count as f64,
            100.0 * band[k] as f64 / count as f64
        );
    }
    let always_mean = always_birge.iter().sum::<f64>() / always_birge.len() as f64;
    println!(
        "  with --sigma-scaling always: Birge factor above 1 in {} fits, mean {always_mean:.3}",
        always_birge.iter().filter(|&&b| b > 1.0).count()
    );
    let mean_birge = birge.iter().sum::<f64>() / birge.len() as f64;
    let raised = birge.iter().filter(|&&b| b > 1.0).count();
    println!(
        "  Birge factor: mean {mean_birge:.3}, above 1 in {raised} of {} fits, largest {:.2}; \
         mean χ²/ν {:.3} (1 when the measured noise is the rows' whole noise)",
        birge.len(),
        birge.iter().fold(0.0f64, |a, &b| a.max(b)),
        chi2.iter().sum::<f64>() / chi2.len() as f64
    );
    // The σ is the measured noise's but where the χ² test fails: about exact on these
    // sessions, never more than 10 % too small or large for any parameter.
    let (lo, hi) = spread[0];
    assert!(lo >= 0.9 && hi <= 1.1, "{}: {lo}–{hi}", NAMES[0]);
    assert!(covered[0] as f64 / count as f64 >= 0.935);
    // The measured noise's level is known from ~60 degrees of freedom (±9 %) and 1 % of fits
    // fail the test: about 97 % of single σ in the band.
    let share = band[0] as f64 / count as f64;
    assert!(share >= 0.95, "{share}");
}
