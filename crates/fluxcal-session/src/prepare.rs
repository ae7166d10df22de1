//! The samples a scalar fit uses, per probe: vector readings paired with the reference.
//!
//! The vector logger is synchronous, so every probe gets the same rows (same times, same reference
//! values); only the vector readings differ. Three modes ([`SampleMode`]):
//!
//! - `Plateaus` (default): one row per static plateau — the mean of the raw reference samples
//!   taken inside it (falling back to the mean interpolated reference when none falls inside) and
//!   each probe's mean vector over the plateau samples centred on those samples' mean time. Rows
//!   are independent, so a solver's plain standard errors are honest; no cluster ids.
//! - `StaticSamples`: every vector sample inside a plateau that has a reference, with the
//!   interpolated reference and a cluster id (a block of [`CLUSTER_INTERVALS`] reference
//!   intervals).
//! - `All`: every vector sample that has a reference, with cluster ids.
//!
//! When `TimingSpec::estimate_clock_offset` is set, the caller fits, computes the calibrated
//! modulus, calls [`estimate_clock_offset`](crate::estimate_clock_offset) and prepares again with
//! the estimate in `clock_offset_s`: this module only applies the offset it is given.

use crate::plateau::{Plateau, PlateauError, detect_plateaus};
use crate::session::{ReferenceStream, Session, VectorStream};
use crate::spec::{PlateauSpec, SampleMode, TimingSpec};
use crate::timing::{AlignError, Aligned, SampleAlignment, align_reference};

/// Consecutive reference intervals per cluster id.
///
/// Neighbouring intervals share a reference epoch, so clusters of single intervals are correlated
/// and a cluster-robust σ comes out √2 too small (measured 1.42–1.44× over 80 simulated sessions).
/// With blocks of B intervals only the boundary epoch is shared and the shortfall is √(B/(B − ½)):
/// 5 % for B = 5 (measured 1.06–1.09×), while a 15 min session at a 0.5 Hz reference still has
/// ~90 clusters.
pub const CLUSTER_INTERVALS: u32 = 5;

/// Why the fit samples cannot be prepared.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PrepareError {
    /// A scalar fit needs a reference stream.
    #[error("the session has no scalar reference; add a `scalar` source to the session file")]
    NoReference,
    /// Time alignment failed.
    #[error(transparent)]
    Align(#[from] AlignError),
    /// Plateau detection failed.
    #[error(transparent)]
    Plateau(#[from] PlateauError),
}

/// The samples of every probe, and how they were chosen.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSamples {
    /// One entry per probe, in session order; all have the same rows.
    pub probes: Vec<ProbeSamples>,
    /// Per row: the sample's vector time, or the mean time of the plateau's samples, s.
    pub time_s: Vec<f64>,
    /// Every detected plateau with each probe's mean raw vector, whatever the mode: the aligner
    /// compares calibrated probe vectors at these common static epochs.
    pub plateau_means: Vec<PlateauMean>,
    /// Counts.
    pub report: PrepareReport,
}

/// One probe's fit samples.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeSamples {
    /// The probe's name.
    pub name: String,
    /// Position on the bar, m.
    pub position_m: [f64; 3],
    /// Raw vector readings (means, in `Plateaus` mode), nT.
    pub vector_nt: Vec<[f64; 3]>,
    /// The reference total field for each row, nT.
    pub reference_nt: Vec<f64>,
    /// Per row, a cluster id for a cluster-robust covariance: the reference interval it was
    /// interpolated in, divided by [`CLUSTER_INTERVALS`] (rows of one cluster share reference
    /// noise, different clusters nearly do not). `None` in `Plateaus` mode: rows are independent.
    pub cluster: Option<Vec<u32>>,
}

/// One static plateau with each probe's mean raw vector and the reference over it.
#[derive(Clone, Debug, PartialEq)]
pub struct PlateauMean {
    /// The plateau.
    pub plateau: Plateau,
    /// Mean time of its samples, s.
    pub time_s: f64,
    /// Each probe's mean raw vector, nT, in session order.
    pub vector_nt: Vec<[f64; 3]>,
    /// The reference over the plateau, nT, and where it came from; `None` if it has none.
    pub reference: Option<PlateauReference>,
}

/// The reference value of a plateau, with the probe vectors averaged over the same times.
#[derive(Clone, Debug, PartialEq)]
pub struct PlateauReference {
    /// Mean total field, nT.
    pub field_nt: f64,
    /// How many values were averaged.
    pub count: usize,
    /// `true`: raw reference samples inside the plateau; `false`: the interpolated reference at
    /// the plateau's vector samples (no raw sample fell inside).
    pub raw: bool,
    /// Mean (vector-clock) time of the values averaged, s.
    pub time_s: f64,
    /// Each probe's mean raw vector over the plateau samples centred on `time_s`, nT. The field
    /// drifts (~0.1–0.5 nT/s in a lab) and the raw epochs' mean time can sit up to half a
    /// reference period from the plateau's middle, so the fit pairs time-matched means.
    pub matched_vector_nt: Vec<[f64; 3]>,
}

/// What happened to the samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrepareReport {
    /// Vector samples in the session.
    pub samples_read: usize,
    /// Vector samples outside the reference's time span (counted in every mode).
    pub dropped_outside_reference: usize,
    /// Vector samples inside a reference gap (counted in every mode).
    pub dropped_reference_gap: usize,
    /// Vector samples with a reference but outside every plateau (0 in `All` mode).
    pub dropped_moving: usize,
    /// Static plateaus detected.
    pub plateaus_found: usize,
    /// Plateaus with no reference value at all (left out in `Plateaus` mode).
    pub plateaus_without_reference: usize,
    /// Rows per probe handed to the fit.
    pub samples_fitted: usize,
    /// The mode used.
    pub mode: SampleMode,
    /// The clock offset applied, s.
    pub clock_offset_s: f64,
}

/// Prepares the fit samples of every probe of `session`: aligns the reference with `timing`,
/// detects plateaus with `plateaus`, and builds the rows of `plateaus.mode`.
pub fn prepare_fit_samples(
    session: &Session,
    timing: &TimingSpec,
    plateaus: &PlateauSpec,
) -> Result<FitSamples, PrepareError> {
    let reference = session
        .reference
        .as_ref()
        .ok_or(PrepareError::NoReference)?;
    let vector = &session.vector;
    let detected = detect_plateaus(vector, plateaus)?;
    let aligned = align_reference(&vector.time_s, reference, timing)?;
    let plateau_means: Vec<PlateauMean> = detected
        .iter()
        .map(|p| plateau_mean(vector, reference, &aligned, p))
        .collect();

    let in_plateau = membership(vector.time_s.len(), &detected);
    let kept = |i: &usize| matches!(aligned.samples[*i], SampleAlignment::Kept { .. });
    let dropped_moving = match plateaus.mode {
        SampleMode::All => 0,
        _ => (0..vector.time_s.len())
            .filter(kept)
            .filter(|&i| !in_plateau[i])
            .count(),
    };

    let rows = match plateaus.mode {
        SampleMode::Plateaus => Rows::from_plateaus(&plateau_means, vector.probes.len()),
        SampleMode::StaticSamples => Rows::from_samples(
            vector,
            &aligned,
            (0..vector.time_s.len()).filter(|&i| in_plateau[i]),
        ),
        SampleMode::All => Rows::from_samples(vector, &aligned, 0..vector.time_s.len()),
    };

    let report = PrepareReport {
        samples_read: vector.time_s.len(),
        dropped_outside_reference: aligned.dropped_outside_reference,
        dropped_reference_gap: aligned.dropped_reference_gap,
        dropped_moving,
        plateaus_found: detected.len(),
        plateaus_without_reference: plateau_means
            .iter()
            .filter(|m| m.reference.is_none())
            .count(),
        samples_fitted: rows.time_s.len(),
        mode: plateaus.mode,
        clock_offset_s: timing.clock_offset_s,
    };
    let probes = vector
        .probes
        .iter()
        .zip(rows.vector_nt)
        .map(|(probe, vector_nt)| ProbeSamples {
            name: probe.name.clone(),
            position_m: probe.position_m,
            vector_nt,
            reference_nt: rows.reference_nt.clone(),
            cluster: rows.cluster.clone(),
        })
        .collect();
    Ok(FitSamples {
        probes,
        time_s: rows.time_s,
        plateau_means,
        report,
    })
}

/// Rows common to all probes, and each probe's vectors.
struct Rows {
    time_s: Vec<f64>,
    reference_nt: Vec<f64>,
    cluster: Option<Vec<u32>>,
    /// Per probe, per row.
    vector_nt: Vec<Vec<[f64; 3]>>,
}

impl Rows {
    fn from_plateaus(means: &[PlateauMean], probe_count: usize) -> Rows {
        let with_reference: Vec<&PlateauReference> =
            means.iter().filter_map(|m| m.reference.as_ref()).collect();
        Rows {
            time_s: with_reference.iter().map(|r| r.time_s).collect(),
            reference_nt: with_reference.iter().map(|r| r.field_nt).collect(),
            cluster: None,
            vector_nt: (0..probe_count)
                .map(|p| with_reference.iter().map(|r| r.matched_vector_nt[p]).collect())
                .collect(),
        }
    }

    fn from_samples(
        vector: &VectorStream,
        aligned: &Aligned,
        candidates: impl Iterator<Item = usize>,
    ) -> Rows {
        let mut rows = Rows {
            time_s: Vec::new(),
            reference_nt: Vec::new(),
            cluster: Some(Vec::new()),
            vector_nt: vec![Vec::new(); vector.probes.len()],
        };
        for i in candidates {
            let SampleAlignment::Kept {
                reference_nt,
                interval,
            } = aligned.samples[i]
            else {
                continue;
            };
            rows.time_s.push(vector.time_s[i]);
            rows.reference_nt.push(reference_nt);
            if let Some(cluster) = rows.cluster.as_mut() {
                cluster.push(interval / CLUSTER_INTERVALS);
            }
            for (out, probe) in rows.vector_nt.iter_mut().zip(&vector.probes) {
                out.push(probe.field_nt[i]);
            }
        }
        rows
    }
}

/// Each probe's mean vector over the plateau and the reference over it.
fn plateau_mean(
    vector: &VectorStream,
    reference: &ReferenceStream,
    aligned: &Aligned,
    plateau: &Plateau,
) -> PlateauMean {
    let range = plateau.start..plateau.end;
    let vector_nt = vector
        .probes
        .iter()
        .map(|p| mean_vector(&p.field_nt[range.clone()]))
        .collect();
    let time_s = mean(&vector.time_s[range.clone()]);

    // Raw reference samples whose vector-clock time t_ref − offset lies inside the plateau.
    let offset = aligned.clock_offset_s;
    let first = reference.time_s.partition_point(|&t| t - offset < plateau.start_s);
    let last = reference.time_s.partition_point(|&t| t - offset <= plateau.end_s);
    let reference = if first < last {
        let epoch_time_s = mean(&reference.time_s[first..last]) - offset;
        // The widest window of plateau samples centred on the epochs' mean time.
        let half_s = (epoch_time_s - plateau.start_s).min(plateau.end_s - epoch_time_s);
        let mut matched: Vec<usize> =
            range.clone().filter(|&i| (vector.time_s[i] - epoch_time_s).abs() <= half_s).collect();
        if matched.is_empty() {
            matched.push(nearest(&vector.time_s, range.clone(), epoch_time_s));
        }
        Some(PlateauReference {
            field_nt: mean(&reference.field_nt[first..last]),
            count: last - first,
            raw: true,
            time_s: epoch_time_s,
            matched_vector_nt: probe_means(vector, &matched),
        })
    } else {
        let kept: Vec<usize> = range.filter(|&i| aligned.reference_nt(i).is_some()).collect();
        (!kept.is_empty()).then(|| {
            let interpolated: Vec<f64> = kept.iter().filter_map(|&i| aligned.reference_nt(i)).collect();
            let times: Vec<f64> = kept.iter().map(|&i| vector.time_s[i]).collect();
            PlateauReference {
                field_nt: mean(&interpolated),
                count: kept.len(),
                raw: false,
                time_s: mean(&times),
                matched_vector_nt: probe_means(vector, &kept),
            }
        })
    };
    PlateauMean {
        plateau: *plateau,
        time_s,
        vector_nt,
        reference,
    }
}

fn probe_means(vector: &VectorStream, indices: &[usize]) -> Vec<[f64; 3]> {
    let mean_of = |p: &crate::session::ProbeStream| {
        mean_vector(&indices.iter().map(|&i| p.field_nt[i]).collect::<Vec<_>>())
    };
    vector.probes.iter().map(mean_of).collect()
}

fn nearest(time_s: &[f64], range: std::ops::Range<usize>, t: f64) -> usize {
    let distance = |i: usize| (time_s[i] - t).abs();
    range.min_by(|&a, &b| distance(a).total_cmp(&distance(b))).unwrap_or(0)
}

fn membership(n: usize, plateaus: &[Plateau]) -> Vec<bool> {
    let mut inside = vec![false; n];
    for p in plateaus {
        inside[p.start..p.end].iter_mut().for_each(|x| *x = true);
    }
    inside
}

/// Mean about the first value, so large common levels do not cost precision.
fn mean(values: &[f64]) -> f64 {
    let centre = values[0];
    centre + values.iter().map(|v| v - centre).sum::<f64>() / values.len() as f64
}

fn mean_vector(values: &[[f64; 3]]) -> [f64; 3] {
    std::array::from_fn(|c| {
        let centre = values[0][c];
        centre + values.iter().map(|v| v[c] - centre).sum::<f64>() / values.len() as f64
    })
}
