//! The noise of each `Plateaus`-mode row, measured inside the plateaus (docs/plateaus.md, "The σ
//! of a plateau fit").
//!
//! A row pairs the mean of `m_k` raw reference values with each probe's mean of `n_k` vector
//! samples. Inside a plateau both streams scatter about the field's slow drift; that scatter,
//! about a straight line per plateau and pooled over the plateaus, has hundreds or thousands of
//! degrees of freedom where the fit's residuals have `N − 9`. The variance of a row's mean values
//! follows: `σ_ref² / m_k` for the reference, `σ_v,c² / n_k` for each vector component. What it
//! cannot see — model error, gradients, temperature, 1/f noise that makes a mean noisier than
//! `σ²/n` — still shows in the residuals, and the solver keeps the larger of the two
//! (`fluxcal_solve::with_row_noise`).

use crate::prepare::FitSamples;
use crate::spec::SampleMode;

/// Degrees of freedom the pooled reference scatter needs (each probe's vector scatter too): its σ
/// is then known to about ±13 % (`1 / √(2ν)`). With fewer, the residual σ̂ stays.
pub const MIN_NOISE_DOF: usize = 30;

/// A scatter below this fraction of the field is rounding, not noise.
const NO_SCATTER_RELATIVE: f64 = 1e-10;

/// The within-plateau noise of a `Plateaus`-mode session and each fitted row's share of it.
#[derive(Clone, Debug, PartialEq)]
pub struct WithinPlateauNoise {
    /// Variance of one raw reference value about the drift, nT², pooled over the plateaus.
    pub reference_variance_nt2: f64,
    /// Its degrees of freedom (Σ (m_k − 2)).
    pub reference_dof: usize,
    /// Per probe and component, the variance of one vector sample about the drift, nT², pooled.
    pub vector_variance_nt2: Vec<[f64; 3]>,
    /// Their degrees of freedom, per component (Σ (n_k − 2)).
    pub vector_dof: usize,
    /// Per fitted row: the variance of the row's reference value, `σ_ref² / m_k`, nT².
    pub row_reference_variance_nt2: Vec<f64>,
    /// Per probe, per fitted row: the variance of each component of the row's mean vector,
    /// `σ_v,c² / n_k`, nT².
    pub row_vector_variance_nt2: Vec<Vec<[f64; 3]>>,
}

/// Why the within-plateau noise was not measured (the residual σ̂ is used instead).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum NoNoiseEstimate {
    /// The rows are not plateau means.
    #[error("the rows are {}, not plateau means", .0.rows_in_words())]
    NotPlateaus(SampleMode),
    /// Some rows' reference is interpolated (no raw reference value fell inside the plateau).
    #[error("{rows} of the plateau rows have no raw reference value inside the plateau")]
    InterpolatedReference {
        /// Rows with an interpolated reference.
        rows: usize,
    },
    /// Too few raw reference values inside the plateaus to measure their scatter.
    #[error(
        "too few raw reference values inside the plateaus to measure their scatter \
         ({dof} degrees of freedom, at least {needed} needed)"
    )]
    TooFewReferenceValues {
        /// Σ (m_k − 2).
        dof: usize,
        /// [`MIN_NOISE_DOF`].
        needed: usize,
    },
    /// Too few vector samples inside the plateaus.
    #[error(
        "too few vector samples inside the plateaus to measure their scatter \
         ({dof} degrees of freedom, at least {needed} needed)"
    )]
    TooFewVectorSamples {
        /// Σ (n_k − 2).
        dof: usize,
        /// [`MIN_NOISE_DOF`].
        needed: usize,
    },
    /// The samples do not scatter at all inside the plateaus (noise-free or coarsely quantised).
    #[error(
        "the {0} readings do not scatter inside the plateaus (noise-free or coarsely quantised)"
    )]
    NoScatter(&'static str),
}

/// The within-plateau noise of `samples` (module docs), or why it cannot be measured.
pub fn within_plateau_noise(samples: &FitSamples) -> Result<WithinPlateauNoise, NoNoiseEstimate> {
    if samples.report.mode != SampleMode::Plateaus {
        return Err(NoNoiseEstimate::NotPlateaus(samples.report.mode));
    }
    let rows: Vec<_> = samples
        .plateau_means
        .iter()
        .filter_map(|m| Some((m, m.reference?)))
        .collect();
    let interpolated = rows.iter().filter(|(_, r)| !r.raw).count();
    if interpolated > 0 {
        return Err(NoNoiseEstimate::InterpolatedReference { rows: interpolated });
    }
    let probes = samples.probes.len();
    let (mut ss_ref, mut reference_dof) = (0.0, 0usize);
    let (mut ss_vec, mut vector_dof) = (vec![[0.0; 3]; probes], 0usize);
    for (m, r) in &rows {
        ss_ref += r.detrended_ss_nt2;
        reference_dof += r.detrended_dof();
        for (sum, ss) in ss_vec.iter_mut().zip(&m.matched_detrended_ss_nt2) {
            for c in 0..3 {
                sum[c] += ss[c];
            }
        }
        vector_dof += m.matched_detrended_dof();
    }
    let needed = MIN_NOISE_DOF;
    if reference_dof < needed {
        return Err(NoNoiseEstimate::TooFewReferenceValues {
            dof: reference_dof,
            needed,
        });
    }
    if vector_dof < needed {
        return Err(NoNoiseEstimate::TooFewVectorSamples {
            dof: vector_dof,
            needed,
        });
    }
    let reference_variance_nt2 = ss_ref / reference_dof as f64;
    let vector_variance_nt2: Vec<[f64; 3]> = ss_vec
        .iter()
        .map(|ss| ss.map(|s| s / vector_dof as f64))
        .collect();
    // A variance at the rounding level of the readings (1e-10 of the field) is no measurement
    // of noise, and would give rows of near-infinite weight.
    let level = rows
        .iter()
        .map(|(_, r)| r.field_nt.abs())
        .fold(0.0, f64::max);
    let scatters = |v: f64| v.is_finite() && v > (NO_SCATTER_RELATIVE * level).powi(2);
    if !scatters(reference_variance_nt2) {
        return Err(NoNoiseEstimate::NoScatter("reference"));
    }
    if !vector_variance_nt2.iter().flatten().all(|&v| scatters(v)) {
        return Err(NoNoiseEstimate::NoScatter("vector"));
    }
    let row_reference_variance_nt2 = rows
        .iter()
        .map(|(_, r)| reference_variance_nt2 / r.count as f64)
        .collect();
    let row_vector_variance_nt2 = vector_variance_nt2
        .iter()
        .map(|v| {
            rows.iter()
                .map(|(m, _)| v.map(|x| x / m.matched_count.max(1) as f64))
                .collect()
        })
        .collect();
    Ok(WithinPlateauNoise {
        reference_variance_nt2,
        reference_dof,
        vector_variance_nt2,
        vector_dof,
        row_reference_variance_nt2,
        row_vector_variance_nt2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prepare_fit_samples;
    use crate::session::{ProbeStream, ReferenceStream, Session, VectorStream};
    use crate::spec::{PlateauSpec, SessionSpec, TimingSpec};

    /// SplitMix64 with Box–Muller: reproducible Gaussian noise without a dependency.
    struct SplitNoise(u64);

    impl SplitNoise {
        fn new(seed: u64) -> Self {
            SplitNoise(seed)
        }

        fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }

        fn gaussian(&mut self) -> f64 {
            let u = self.uniform().max(1e-300);
            let v = self.uniform();
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// One probe, 10 Hz, dwells of 10 s with 2 s moves; the reference at 1 Hz. Both carry
    /// independent Gaussian noise of known σ on a drifting field.
    fn session(sigma_ref_nt: f64, sigma_vec_nt: f64, reference_period_s: f64) -> Session {
        let mut noise = SplitNoise::new(7);
        let dwells = 12;
        let mut time_s = Vec::new();
        let mut field_nt = Vec::new();
        let direction = |k: usize| {
            let a = 0.5 * k as f64;
            [a.cos() * 0.8, a.sin() * 0.8, 0.6]
        };
        for i in 0..(dwells * 120) {
            let t = 0.1 * i as f64;
            let k = i / 120;
            let within = i % 120;
            let d = if within < 100 {
                direction(k)
            } else {
                // A move: the direction swings over 2 s towards the next dwell's.
                let f = (within - 100) as f64 / 20.0;
                let (a, b) = (direction(k), direction(k + 1));
                std::array::from_fn(|c| a[c] + f * (b[c] - a[c]))
            };
            let drift = 50_000.0 + 0.2 * t;
            time_s.push(t);
            field_nt.push(std::array::from_fn(|c| {
                drift * d[c] + sigma_vec_nt * noise.gaussian()
            }));
        }
        let mut reference = ReferenceStream::default();
        let mut t = 0.0;
        while t < 0.1 * time_s.len() as f64 {
            reference.time_s.push(t);
            reference
                .field_nt
                .push(50_000.0 + 0.2 * t + sigma_ref_nt * noise.gaussian());
            t += reference_period_s;
        }
        Session {
            spec: SessionSpec::in_memory(),
            base_dir: Default::default(),
            vector: VectorStream {
                time_s,
                probes: vec![ProbeStream {
                    name: "a".into(),
                    position_m: [0.0; 3],
                    field_nt,
                    temperature_c: None,
                }],
            },
            reference: Some(reference),
        }
    }

    fn prepare(session: &Session) -> FitSamples {
        let plateaus = PlateauSpec {
            mode: SampleMode::Plateaus,
            max_std_nt: 5.0,
            ..PlateauSpec::default()
        };
        prepare_fit_samples(session, &TimingSpec::default(), &plateaus).unwrap()
    }

    #[test]
    fn the_pooled_scatter_is_the_noise_put_in() {
        let samples = prepare(&session(0.05, 0.2, 1.0));
        let noise = within_plateau_noise(&samples).unwrap();
        assert!(samples.report.samples_fitted >= 10, "{:?}", samples.report);
        // σ² from ν degrees of freedom scatters by √(2/ν): 5 standard errors.
        let close = |got: f64, want: f64, dof: usize| {
            (got / want - 1.0).abs() < 5.0 * (2.0 / dof as f64).sqrt()
        };
        assert!(noise.reference_dof >= MIN_NOISE_DOF);
        assert!(
            close(
                noise.reference_variance_nt2,
                0.05f64.powi(2),
                noise.reference_dof
            ),
            "{noise:?}"
        );
        for c in 0..3 {
            assert!(
                close(noise.vector_variance_nt2[0][c], 0.04, noise.vector_dof),
                "{noise:?}"
            );
        }
        // Each row's share: the pooled variance over the values it averages.
        let rows: Vec<_> = samples
            .plateau_means
            .iter()
            .filter_map(|m| Some((m, m.reference?)))
            .collect();
        assert_eq!(noise.row_reference_variance_nt2.len(), rows.len());
        for (k, (m, r)) in rows.iter().enumerate() {
            let want = noise.reference_variance_nt2 / r.count as f64;
            assert!((noise.row_reference_variance_nt2[k] - want).abs() <= 1e-15 * want);
            let want = noise.vector_variance_nt2[0][1] / m.matched_count as f64;
            assert!((noise.row_vector_variance_nt2[0][k][1] - want).abs() <= 1e-15 * want);
        }
    }

    #[test]
    fn too_few_reference_values_or_no_scatter_are_said() {
        // One raw reference value per 10 s dwell: no degree of freedom for its scatter.
        let samples = prepare(&session(0.05, 0.2, 10.0));
        let err = within_plateau_noise(&samples).unwrap_err();
        assert!(
            matches!(
                err,
                NoNoiseEstimate::TooFewReferenceValues { .. }
                    | NoNoiseEstimate::InterpolatedReference { .. }
            ),
            "{err}"
        );
        let samples = prepare(&session(0.0, 0.2, 1.0));
        assert_eq!(
            within_plateau_noise(&samples),
            Err(NoNoiseEstimate::NoScatter("reference"))
        );
        let mut all = prepare(&session(0.05, 0.2, 1.0));
        all.report.mode = SampleMode::All;
        assert_eq!(
            within_plateau_noise(&all),
            Err(NoNoiseEstimate::NotPlateaus(SampleMode::All))
        );
    }
}
