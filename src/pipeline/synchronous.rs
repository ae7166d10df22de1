//! The every-sample (`All` mode) side of a session calibration: the probes aligned on their
//! synchronous calibrated samples, and a block bootstrap over time of fit and alignment together.
//!
//! With no plateau there is no mean to compare, but the logger samples every probe at the same
//! instants, so in a uniform field every probe sees the same vector at each sample: the aligner
//! runs on the calibrated samples themselves. Neighbouring samples share the reference's noise
//! (each reference interval's samples are interpolated between the same two epochs), so the
//! bootstrap draws whole blocks of rows — the cluster ids of `prepare_fit_samples`, each
//! `CLUSTER_INTERVALS` reference intervals long — refits every probe on the drawn rows and
//! realigns them. Method and Monte Carlo: docs/alignment.md and docs/plateaus.md.

use fluxcal_align::{AlignOptions, align, blocks_from_labels, resample_blocks, rotation_spread};
use fluxcal_model::{ErrorModel, Mat3, ParameterMatrix};
use fluxcal_prep::FitSamples;
use fluxcal_solve::{CheckedFitOptions, Fit, Reference, Samples, fit_checked};
use rayon::prelude::*;

/// Cluster ids (blocks of reference intervals) per bootstrap block.
pub(crate) const CLUSTERS_PER_BLOCK: usize = 1;

/// What the block bootstrap over time measured.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleBootstrap {
    /// Replicates asked for.
    pub replicates: usize,
    /// Replicates whose fit or alignment failed (left out of the spread).
    pub replicates_failed: usize,
    /// Blocks of rows drawn from (contiguous in time).
    pub blocks: usize,
    /// Per probe, the bootstrap covariance of the fit's parameters about the full-data fit, in
    /// the order of its kind (`kx, ky, kz, θx, θy, θz, bx, by, bz`; units 1, rad, nT).
    pub parameter_covariance: Vec<ParameterMatrix>,
    /// Per probe, the bootstrap covariance of the rotation vector, rad², common frame; empty when
    /// the probes were not aligned.
    pub rotation_covariance: Vec<Mat3>,
    /// Per probe, `√tr rotation_covariance`, rad; empty when the probes were not aligned.
    pub rotation_sigma_rad: Vec<f64>,
}

/// Widens each fit's cluster-robust covariance for the two things the solver's sandwich does not
/// see in an every-sample fit, by the variance factor `(G − 1)/(G − p) · B/(B − ½)`:
///
/// - few clusters: the solver scales by `G/(G − 1)`, but the residuals of G clusters have lost p
///   fitted parameters' worth of spread (`G/(G − p)`, as `N/(N − p)` for independent rows);
/// - a block of B = `CLUSTER_INTERVALS` reference intervals shares its boundary epoch with the
///   next, whose noise the sandwich counts as independent (`B/(B − ½)` when the reference noise
///   dominates, docs/plateaus.md).
///
/// Measured on tumbled sessions (tests/continuous.rs): without it the σ were 10–30 % small.
pub(crate) fn widen_cluster_covariance(fits: &mut [Fit], samples: &FitSamples) {
    let Some(labels) = samples.probes.first().and_then(|p| p.cluster.as_deref()) else {
        return;
    };
    let clusters = blocks_from_labels(labels, 1).len() as f64;
    let b = f64::from(fluxcal_prep::CLUSTER_INTERVALS);
    for f in fits {
        let p = f.model_kind.estimated_count() as f64;
        if clusters <= p + 1.0 {
            continue;
        }
        let factor = (clusters - 1.0) / (clusters - p) * b / (b - 0.5);
        for row in f.covariance.rows_mut() {
            for x in row.iter_mut() {
                *x *= factor;
            }
        }
        let widened = f.std_error.to_array().map(|s| s * factor.sqrt());
        f.std_error = fluxcal_model::ParameterSigma::from_array(&widened);
    }
}

/// Every probe's calibrated vector at every fitted row, nT: the epochs of a synchronous alignment.
pub(crate) fn calibrated_samples(samples: &FitSamples, fits: &[Fit]) -> Vec<Vec<[f64; 3]>> {
    samples
        .probes
        .iter()
        .zip(fits)
        .map(|(p, f)| p.vector_nt.iter().map(f.model.corrector()).collect())
        .collect()
}

/// The block bootstrap of fit (and, given `centre`, alignment) over the rows of `samples`.
/// `None` when the rows carry no cluster ids (not a sample mode) or no replicate succeeded.
pub(crate) fn block_bootstrap(
    samples: &FitSamples,
    fits: &[Fit],
    centre: Option<(&[Mat3], usize)>,
    fit_options: &CheckedFitOptions,
    replicates: usize,
    seed: u64,
) -> Option<SampleBootstrap> {
    let labels = samples.probes.first()?.cluster.as_deref()?;
    let blocks = blocks_from_labels(labels, CLUSTERS_PER_BLOCK);
    let draws: Vec<Option<Replicate>> = (0..replicates)
        .into_par_iter()
        .map(|b| {
            let rows = resample_blocks(&blocks, seed, b as u64);
            replicate(samples, &rows, centre.map(|(_, r)| r), fit_options)
        })
        .collect();
    let done: Vec<&Replicate> = draws.iter().flatten().collect();
    if done.is_empty() {
        return None;
    }
    let parameter_covariance = (0..fits.len())
        .map(|probe| {
            let centre = fits[probe].model.to_params();
            let mut cov = ParameterMatrix::zeros(centre.len());
            for r in &done {
                let d: Vec<f64> = (0..centre.len())
                    .map(|j| r.parameters[probe][j] - centre[j])
                    .collect();
                for (i, row) in cov.rows_mut().enumerate() {
                    for (j, x) in row.iter_mut().enumerate() {
                        *x += d[i] * d[j] / done.len() as f64;
                    }
                }
            }
            cov
        })
        .collect();
    let (rotation_covariance, rotation_sigma_rad) = match centre {
        Some((rotations, reference)) => {
            let replicate_rotations: Vec<Option<Vec<Mat3>>> =
                done.iter().map(|r| r.rotations.clone()).collect();
            let spread = rotation_spread(rotations, &replicate_rotations, reference)?;
            (spread.covariance, spread.sigma_rad)
        }
        None => (Vec::new(), Vec::new()),
    };
    Some(SampleBootstrap {
        replicates,
        replicates_failed: replicates - done.len(),
        blocks: blocks.len(),
        parameter_covariance,
        rotation_covariance,
        rotation_sigma_rad,
    })
}

/// One replicate's estimates.
struct Replicate {
    parameters: Vec<[f64; ErrorModel::N_PARAMETERS]>,
    rotations: Option<Vec<Mat3>>,
}

/// Fits every probe on the rows `rows` (repeats allowed) and, when `reference` is given, aligns
/// the calibrated rows. `None` when a fit or the alignment fails.
fn replicate(
    samples: &FitSamples,
    rows: &[usize],
    reference: Option<usize>,
    fit_options: &CheckedFitOptions,
) -> Option<Replicate> {
    let mut parameters = Vec::with_capacity(samples.probes.len());
    let mut calibrated = Vec::with_capacity(samples.probes.len());
    for p in &samples.probes {
        let vector_nt: Vec<[f64; 3]> = rows.iter().map(|&k| p.vector_nt[k]).collect();
        let reference_nt: Vec<f64> = rows.iter().map(|&k| p.reference_nt[k]).collect();
        let s = Samples {
            vector_nt: &vector_nt,
            reference: Reference::PerSample(&reference_nt),
            cluster: None,
            temperature_c: None,
        };
        let model = fit_checked(&s, fit_options).ok()?.model;
        parameters.push(model.to_params());
        if reference.is_some() {
            calibrated.push(vector_nt.iter().map(model.corrector()).collect::<Vec<_>>());
        }
    }
    let rotations = match reference {
        Some(r) => {
            let slices: Vec<&[[f64; 3]]> = calibrated.iter().map(Vec::as_slice).collect();
            Some(align(&slices, r, &AlignOptions::default()).ok()?.rotations)
        }
        None => None,
    };
    Some(Replicate {
        parameters,
        rotations,
    })
}
