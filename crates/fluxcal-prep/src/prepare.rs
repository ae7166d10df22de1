//! The samples a scalar fit uses, per probe: vector readings paired with the reference.
//!
//! The vector logger is synchronous, so every probe gets the same rows (same times, same reference
//! values); only the vector readings differ. Three modes ([`SampleMode`]):
//!
//! - `Plateaus` (default): one row per static plateau — the mean of the raw reference samples
//!   taken inside it (falling back to the mean interpolated reference when none falls inside) and
//!   each probe's mean vector over the plateau samples centred on those samples' mean time. Rows
//!   are independent, so a solver's plain standard errors are honest; no cluster ids. Each plateau
//!   also records the scatter of both streams inside it, from which
//!   [`within_plateau_noise`](crate::within_plateau_noise) measures each row's noise.
//! - `StaticSamples`: every vector sample inside a plateau that has a reference, with the
//!   interpolated reference and a cluster id (a block of [`CLUSTER_INTERVALS`] reference
//!   intervals).
//! - `All`: every vector sample that has a reference, with cluster ids.
//!
//! `Auto` (the default) is `Plateaus` when at least [`AUTO_MIN_PLATEAUS`] plateaus have a
//! reference and `All` otherwise; [`PrepareReport::mode_choice`] says which and why.
//!
//! In every mode, spikes ([`PlateauSpec::spikes`](crate::PlateauSpec)) are left out first: reference
//! samples that are spikes are removed before interpolation, and a vector sample with a spike in
//! any probe is left out of plateau detection, plateau means and sample rows, for every probe.
//!
//! When `TimingSpec::estimate_clock_offset` is set, the caller fits, computes the calibrated
//! modulus, calls [`estimate_clock_offset`](crate::estimate_clock_offset) and prepares again with
//! the estimate in `clock_offset_s`: this module only applies the offset it is given.

use rayon::prelude::*;

use crate::despike::{SpikeError, vector_spikes, without_reference_spikes};
use crate::numbers::short_number as short;
use crate::plateau::{Plateau, PlateauError, detect_plateaus_excluding};
use crate::session::{ReferenceStream, Session, VectorStream};
use crate::spec::{PlateauSpec, SampleMode, TimingSpec};
use crate::timing::{Aligned, ClockOffsetError, SampleAlignment, TimeAlignError, align_reference};

/// Consecutive reference intervals per cluster id.
///
/// Neighbouring intervals share a reference epoch, so clusters of single intervals are correlated
/// and a cluster-robust σ comes out √2 too small (measured 1.42–1.44× over 80 simulated sessions).
/// With blocks of B intervals only the boundary epoch is shared and the shortfall is √(B/(B − ½)):
/// 5 % for B = 5 (measured 1.06–1.09×), while a 15 min session at a 0.5 Hz reference still has
/// ~90 clusters.
pub const CLUSTER_INTERVALS: u32 = 5;

/// Static plateaus with a reference that [`SampleMode::Auto`] needs to fit one row per plateau;
/// with fewer it fits every sample (`All`). Twenty plateau rows leave a nine-parameter fit 11
/// residual degrees of freedom (docs/plateaus.md); a session with fewer dwells than that was not
/// recorded as stop-and-go, and every sample (with its cluster-robust σ) is the better estimate.
pub const AUTO_MIN_PLATEAUS: usize = 20;

/// What [`SampleMode::Auto`] chose, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModeChoice {
    /// `Plateaus` or `All`.
    pub chosen: SampleMode,
    /// Static plateaus found that have a reference value.
    pub plateaus_with_reference: usize,
    /// [`AUTO_MIN_PLATEAUS`].
    pub minimum: usize,
}

impl ModeChoice {
    /// The choice in a sentence, for a summary: which mode and why.
    pub fn reason(&self) -> String {
        let (n, min) = (self.plateaus_with_reference, self.minimum);
        match self.chosen {
            SampleMode::Plateaus => format!(
                "mode plateaus chosen: {n} static plateaus with a reference (at least {min}), one row each"
            ),
            _ => format!(
                "mode all chosen: {n} static plateaus with a reference, fewer than the {min} a \
                 plateau fit needs (a continuously rotated session?), so every sample is fitted, \
                 with σ from blocks of reference epochs"
            ),
        }
    }
}

/// The mode to use for `requested`, and the choice when `Auto` made one.
fn resolve_mode(requested: SampleMode, means: &[PlateauMean]) -> (SampleMode, Option<ModeChoice>) {
    if requested != SampleMode::Auto {
        return (requested, None);
    }
    let plateaus_with_reference = means.iter().filter(|m| m.reference.is_some()).count();
    let chosen = if plateaus_with_reference >= AUTO_MIN_PLATEAUS {
        SampleMode::Plateaus
    } else {
        SampleMode::All
    };
    let choice = ModeChoice {
        chosen,
        plateaus_with_reference,
        minimum: AUTO_MIN_PLATEAUS,
    };
    (chosen, Some(choice))
}

/// The crate's error: why a session could not be prepared. Every step's own cause
/// ([`TimeAlignError`], [`PlateauError`], [`SpikeError`], [`ClockOffsetError`]) nests in it, so a
/// program matches one enum, down to the numbers each cause carries.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PrepareError {
    /// A scalar fit needs a reference stream.
    #[error("the session has no scalar reference; add a `scalar` source to the session file")]
    NoReference,
    /// Time alignment failed.
    #[error(transparent)]
    Align(#[from] TimeAlignError),
    /// Plateau detection failed.
    #[error(transparent)]
    Plateau(#[from] PlateauError),
    /// Spike rejection failed.
    #[error(transparent)]
    Spike(#[from] SpikeError),
    /// The clock offset could not be estimated.
    #[error(transparent)]
    ClockOffset(#[from] ClockOffsetError),
    /// No vector sample falls inside the reference's time span (the times: [`Self::details`]).
    #[error(
        "the reference {scalar_file} does not overlap the vector stream {vector_file} in time: \
         check both time columns and timing.clock_offset_s"
    )]
    NoOverlap {
        /// The vector file, as named in the session description.
        vector_file: String,
        /// The scalar file, as named in the session description.
        scalar_file: String,
        /// First and last vector time, s.
        vector_start_s: f64,
        /// Last vector time, s.
        vector_end_s: f64,
        /// First reference time on the vector clock, s.
        reference_start_s: f64,
        /// Last reference time on the vector clock, s.
        reference_end_s: f64,
    },
}

impl PrepareError {
    /// The numbers behind the verdict, for a verbose report (`None` when the first line says all).
    pub fn details(&self) -> Option<String> {
        match self {
            PrepareError::NoOverlap {
                vector_start_s,
                vector_end_s,
                reference_start_s,
                reference_end_s,
                ..
            } => Some(format!(
                "reference t = {} … {} s on the vector clock (after clock_offset_s), vector t = {} … {} s",
                short(*reference_start_s),
                short(*reference_end_s),
                short(*vector_start_s),
                short(*vector_end_s)
            )),
            _ => None,
        }
    }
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
    /// The probe's own temperature for each row (the mean over the same samples as the vector,
    /// in `Plateaus` mode), °C; `None` when the session gives no temperature for the probe.
    pub temperature_c: Option<Vec<f64>>,
}

/// One static plateau with each probe's mean raw vector and the reference over it.
#[derive(Clone, Debug, PartialEq)]
pub struct PlateauMean {
    /// The plateau.
    pub plateau: Plateau,
    /// Mean time of its samples, s.
    pub time_s: f64,
    /// Each probe's mean raw vector over the whole plateau, nT, in session order.
    pub vector_nt: Vec<[f64; 3]>,
    /// Each probe's mean raw vector over the plateau samples centred on the reference's mean time
    /// (`reference.time_s`), nT: what the fit pairs with `reference.field_nt`. The field drifts
    /// (~0.1–0.5 nT/s in a lab) and the raw epochs' mean time can sit up to half a reference period
    /// from the plateau's middle. Equal to `vector_nt` when there is no reference.
    pub matched_vector_nt: Vec<[f64; 3]>,
    /// Vector samples averaged into each `matched_vector_nt` (spike-free, inside the matched
    /// window; the same for every probe).
    pub matched_count: usize,
    /// Per probe and component: the sum of squared residuals of the matched samples about a
    /// straight line in time (the drift), nT²; `matched_count − 2` degrees of freedom, 0 with
    /// fewer than three samples. The within-plateau vector noise ([`crate::within_plateau_noise`]).
    pub matched_detrended_ss_nt2: Vec<[f64; 3]>,
    /// Each probe's mean temperature over the same samples as `matched_vector_nt`, °C, in
    /// session order; `None` when the session gives no temperatures.
    pub matched_temperature_c: Option<Vec<f64>>,
    /// Each probe's mean temperature over the same samples as `vector_nt` (the whole plateau),
    /// °C: what corrects `vector_nt`. A probe still warming after a chamber step drifts inside the
    /// plateau, so the two windows' means differ.
    pub temperature_c: Option<Vec<f64>>,
    /// The reference over the plateau, nT, and where it came from; `None` if it has none.
    pub reference: Option<PlateauReference>,
}

/// The reference value of a plateau.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// The sum of squared residuals of the raw values about a straight line in time (the
    /// drift), nT²; `count − 2` degrees of freedom. 0 when interpolated (`raw == false`) or with
    /// fewer than three values. The within-plateau reference noise
    /// ([`crate::within_plateau_noise`]).
    pub detrended_ss_nt2: f64,
}

impl PlateauReference {
    /// Degrees of freedom of [`Self::detrended_ss_nt2`]: `count − 2` for raw values, else 0.
    pub fn detrended_dof(&self) -> usize {
        if self.raw && self.count >= 3 {
            self.count - 2
        } else {
            0
        }
    }
}

impl PlateauMean {
    /// Degrees of freedom of each component of [`Self::matched_detrended_ss_nt2`].
    pub fn matched_detrended_dof(&self) -> usize {
        self.matched_count.saturating_sub(2)
    }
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
    /// Vector samples left out as spikes (in any probe), of those the mode would otherwise use
    /// (`Plateaus`: inside a plateau).
    pub dropped_spikes: usize,
    /// Reference samples removed as spikes.
    pub reference_spikes: usize,
    /// Static plateaus detected.
    pub plateaus_found: usize,
    /// Plateaus with no reference value at all (left out in `Plateaus` mode).
    pub plateaus_without_reference: usize,
    /// Rows per probe handed to the fit.
    pub samples_fitted: usize,
    /// The mode used (never `Auto`: what it chose).
    pub mode: SampleMode,
    /// What `Auto` chose and why; `None` when the mode was asked for.
    pub mode_choice: Option<ModeChoice>,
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
    let (reference, reference_spikes) = without_reference_spikes(reference, &plateaus.spikes)?;
    let reference = &reference;
    let spikes = vector_spikes(vector, &plateaus.spikes)?;
    let mut detected = detect_plateaus_excluding(vector, plateaus, &spikes)?;
    // A plateau trimmed down to spikes alone has nothing to average.
    detected.retain(|p| spikes[p.start..p.end].iter().any(|&s| !s));
    let aligned = align_reference(&vector.time_s, reference, timing)?;
    let first_last = |t: &[f64]| {
        (
            t.first().copied().unwrap_or(f64::NAN),
            t.last().copied().unwrap_or(f64::NAN),
        )
    };
    let (vector_start_s, vector_end_s) = first_last(&vector.time_s);
    let (r0, r1) = first_last(&reference.time_s);
    let (reference_start_s, reference_end_s) =
        (r0 - timing.clock_offset_s, r1 - timing.clock_offset_s);
    // Only a true lack of overlap is this error; samples lost to reference gaps are counted instead.
    if aligned.kept() == 0 && (vector_end_s < reference_start_s || reference_end_s < vector_start_s)
    {
        return Err(PrepareError::NoOverlap {
            vector_file: session.spec.vector.path.clone(),
            scalar_file: session
                .spec
                .scalar
                .as_ref()
                .map(|s| s.path.clone())
                .unwrap_or_default(),
            vector_start_s,
            vector_end_s,
            reference_start_s,
            reference_end_s,
        });
    }
    // Plateaus are independent; collecting keeps their order.
    let plateau_means: Vec<PlateauMean> = detected
        .par_iter()
        .map(|p| plateau_mean(vector, reference, &aligned, &spikes, p))
        .collect();

    let (mode, mode_choice) = resolve_mode(plateaus.mode, &plateau_means);
    let in_plateau = membership(vector.time_s.len(), &detected);
    let kept = |i: &usize| matches!(aligned.samples[*i], SampleAlignment::Kept { .. });
    let (dropped_moving, dropped_spikes) = {
        let used = |i: &usize| mode == SampleMode::All || in_plateau[*i];
        let candidates = (0..vector.time_s.len()).filter(kept);
        let moving = candidates.clone().filter(|i| !used(i)).count();
        let spiked = candidates.filter(used).filter(|&i| spikes[i]).count();
        (moving, spiked)
    };

    let clean = |i: &usize| !spikes[*i];
    let rows = match mode {
        SampleMode::Plateaus | SampleMode::Auto => {
            Rows::from_plateaus(&plateau_means, vector.probes.len())
        }
        SampleMode::StaticSamples => Rows::from_samples(
            vector,
            &aligned,
            (0..vector.time_s.len())
                .filter(|&i| in_plateau[i])
                .filter(clean),
        ),
        SampleMode::All => {
            Rows::from_samples(vector, &aligned, (0..vector.time_s.len()).filter(clean))
        }
    };

    let report = PrepareReport {
        samples_read: vector.time_s.len(),
        dropped_outside_reference: aligned.dropped_outside_reference,
        dropped_reference_gap: aligned.dropped_reference_gap,
        dropped_moving,
        dropped_spikes,
        reference_spikes,
        plateaus_found: detected.len(),
        plateaus_without_reference: plateau_means
            .iter()
            .filter(|m| m.reference.is_none())
            .count(),
        samples_fitted: rows.time_s.len(),
        mode,
        mode_choice,
        clock_offset_s: timing.clock_offset_s,
    };
    let probes = vector
        .probes
        .iter()
        .zip(rows.vector_nt)
        .enumerate()
        .map(|(probe_index, (probe, vector_nt))| ProbeSamples {
            name: probe.name.clone(),
            position_m: probe.position_m,
            vector_nt,
            reference_nt: rows.reference_nt.clone(),
            cluster: rows.cluster.clone(),
            temperature_c: rows.temperature_c.as_ref().map(|t| t[probe_index].clone()),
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
    /// Per probe, per row, °C; `None` without temperatures.
    temperature_c: Option<Vec<Vec<f64>>>,
}

impl Rows {
    fn from_plateaus(means: &[PlateauMean], probe_count: usize) -> Rows {
        let with_reference: Vec<(&PlateauMean, PlateauReference)> = means
            .iter()
            .filter_map(|m| Some((m, m.reference?)))
            .collect();
        Rows {
            time_s: with_reference.iter().map(|(_, r)| r.time_s).collect(),
            reference_nt: with_reference.iter().map(|(_, r)| r.field_nt).collect(),
            cluster: None,
            vector_nt: (0..probe_count)
                .map(|p| {
                    with_reference
                        .iter()
                        .map(|(m, _)| m.matched_vector_nt[p])
                        .collect()
                })
                .collect(),
            // Every plateau has its temperatures, or none has (the session names no columns).
            temperature_c: means
                .iter()
                .any(|m| m.matched_temperature_c.is_some())
                .then(|| {
                    (0..probe_count)
                        .map(|p| {
                            with_reference
                                .iter()
                                .map(|(m, _)| m.matched_temperature_c.as_ref().map(|t| t[p]))
                                .collect::<Option<Vec<f64>>>()
                        })
                        .collect::<Option<Vec<_>>>()
                })
                .flatten(),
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
            temperature_c: has_temperatures(vector).then(|| vec![Vec::new(); vector.probes.len()]),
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
            if let Some(t) = rows.temperature_c.as_mut() {
                for (out, probe) in t.iter_mut().zip(&vector.probes) {
                    out.push(probe.temperature_c.as_ref().map_or(f64::NAN, |c| c[i]));
                }
            }
        }
        rows
    }
}

/// Each probe's mean vector over the plateau's spike-free samples (at least one, checked by the
/// caller) and the reference over it.
fn plateau_mean(
    vector: &VectorStream,
    reference: &ReferenceStream,
    aligned: &Aligned,
    spikes: &[bool],
    plateau: &Plateau,
) -> PlateauMean {
    let range: Vec<usize> = (plateau.start..plateau.end)
        .filter(|&i| !spikes[i])
        .collect();
    let vector_nt = probe_means(vector, &range);
    let time_s = mean(&range.iter().map(|&i| vector.time_s[i]).collect::<Vec<_>>());

    // Raw reference samples whose vector-clock time t_ref − offset lies inside the plateau.
    let offset = aligned.clock_offset_s;
    let first = reference
        .time_s
        .partition_point(|&t| t - offset < plateau.start_s);
    let last = reference
        .time_s
        .partition_point(|&t| t - offset <= plateau.end_s);
    let (reference, matched) = if first < last {
        let epoch_time_s = mean(&reference.time_s[first..last]) - offset;
        // The widest window of plateau samples centred on the epochs' mean time.
        let half_s = (epoch_time_s - plateau.start_s).min(plateau.end_s - epoch_time_s);
        let mut matched: Vec<usize> = range
            .iter()
            .copied()
            .filter(|&i| (vector.time_s[i] - epoch_time_s).abs() <= half_s)
            .collect();
        if matched.is_empty() {
            matched.push(nearest(&vector.time_s, &range, epoch_time_s));
        }
        let times: Vec<f64> = reference.time_s[first..last]
            .iter()
            .map(|t| t - offset)
            .collect();
        let values = &reference.field_nt[first..last];
        let reference = PlateauReference {
            field_nt: mean(values),
            count: last - first,
            raw: true,
            time_s: epoch_time_s,
            detrended_ss_nt2: detrended_ss(&times, values),
        };
        (Some(reference), matched)
    } else {
        let kept: Vec<usize> = range
            .iter()
            .copied()
            .filter(|&i| aligned.reference_nt(i).is_some())
            .collect();
        if kept.is_empty() {
            (None, range.clone())
        } else {
            let interpolated: Vec<f64> = kept
                .iter()
                .filter_map(|&i| aligned.reference_nt(i))
                .collect();
            let times: Vec<f64> = kept.iter().map(|&i| vector.time_s[i]).collect();
            let reference = PlateauReference {
                field_nt: mean(&interpolated),
                count: kept.len(),
                raw: false,
                time_s: mean(&times),
                detrended_ss_nt2: 0.0,
            };
            (Some(reference), kept)
        }
    };
    let matched_vector_nt = if reference.is_some() {
        probe_means(vector, &matched)
    } else {
        vector_nt.clone()
    };
    let times: Vec<f64> = matched.iter().map(|&i| vector.time_s[i]).collect();
    let matched_detrended_ss_nt2 = vector
        .probes
        .iter()
        .map(|p| {
            std::array::from_fn(|c| {
                let y: Vec<f64> = matched.iter().map(|&i| p.field_nt[i][c]).collect();
                detrended_ss(&times, &y)
            })
        })
        .collect();
    PlateauMean {
        plateau: *plateau,
        time_s,
        vector_nt,
        matched_vector_nt,
        matched_count: matched.len(),
        matched_detrended_ss_nt2,
        matched_temperature_c: probe_temperatures(vector, &matched),
        temperature_c: probe_temperatures(vector, &range),
        reference,
    }
}

/// Each probe's mean temperature over the samples `indices`, °C; `None` when the stream has no
/// temperature for every probe and sample.
fn probe_temperatures(vector: &VectorStream, indices: &[usize]) -> Option<Vec<f64>> {
    has_temperatures(vector).then(|| {
        vector
            .probes
            .iter()
            .map(|p| {
                let t = p.temperature_c.as_deref().unwrap_or_default();
                mean(&indices.iter().map(|&i| t[i]).collect::<Vec<_>>())
            })
            .collect()
    })
}

/// Whether every probe of the stream has a temperature per sample.
fn has_temperatures(vector: &VectorStream) -> bool {
    !vector.probes.is_empty()
        && vector
            .probes
            .iter()
            .all(|p| p.temperature_c.as_ref().map(Vec::len) == Some(vector.time_s.len()))
}

/// The sum of squared residuals of `y` about its least-squares straight line in `t` (0 for
/// fewer than three points: a line goes through two).
fn detrended_ss(t: &[f64], y: &[f64]) -> f64 {
    if t.len() < 3 {
        return 0.0;
    }
    let (tm, ym) = (mean(t), mean(y));
    let stt: f64 = t.iter().map(|x| (x - tm).powi(2)).sum();
    let sty: f64 = t.iter().zip(y).map(|(x, v)| (x - tm) * (v - ym)).sum();
    let slope = if stt > 0.0 { sty / stt } else { 0.0 };
    t.iter()
        .zip(y)
        .map(|(x, v)| (v - ym - slope * (x - tm)).powi(2))
        .sum()
}

fn probe_means(vector: &VectorStream, indices: &[usize]) -> Vec<[f64; 3]> {
    let mean_of = |p: &crate::session::ProbeStream| {
        mean_vector(&indices.iter().map(|&i| p.field_nt[i]).collect::<Vec<_>>())
    };
    vector.probes.iter().map(mean_of).collect()
}

fn nearest(time_s: &[f64], candidates: &[usize], t: f64) -> usize {
    let distance = |i: usize| (time_s[i] - t).abs();
    candidates
        .iter()
        .copied()
        .min_by(|&a, &b| distance(a).total_cmp(&distance(b)))
        .unwrap_or(0)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::ProbeStream;
    use crate::spec::SessionSpec;

    /// 10 Hz, one probe: static 0–10 s, ramp 10–13 s, static 13–30 s. Reference F = 50000 + t
    /// every `reference_period_s` from `reference_start_s` (vector clock, offset 0.5 s).
    fn session(reference_period_s: f64, reference_start_s: f64) -> Session {
        let time_s: Vec<f64> = (0..=300).map(|i| 0.1 * i as f64).collect();
        let field_nt = time_s
            .iter()
            .map(|&t| {
                [
                    40_000.0 + 500.0 * (t.clamp(10.0, 13.0) - 10.0),
                    1_000.0,
                    30_000.0,
                ]
            })
            .collect();
        let probes = vec![ProbeStream {
            name: "a".into(),
            position_m: [0.0; 3],
            field_nt,
            temperature_c: None,
        }];
        let mut reference = ReferenceStream::default();
        let mut t = reference_start_s;
        while t <= 30.0 {
            reference.time_s.push(t + 0.5);
            reference.field_nt.push(50_000.0 + t);
            t += reference_period_s;
        }
        Session {
            spec: SessionSpec::in_memory(),
            base_dir: Default::default(),
            vector: VectorStream { time_s, probes },
            reference: Some(reference),
        }
    }

    fn run(session: &Session, mode: SampleMode) -> FitSamples {
        let timing = TimingSpec {
            clock_offset_s: 0.5,
            ..TimingSpec::default()
        };
        let plateaus = PlateauSpec {
            mode,
            ..PlateauSpec::default()
        };
        prepare_fit_samples(session, &timing, &plateaus).unwrap()
    }

    #[test]
    fn plateau_rows_use_raw_reference_samples_and_time_matched_vectors() {
        let samples = run(&session(2.0, 0.0), SampleMode::Plateaus);
        assert_eq!(samples.report.plateaus_found, 2);
        assert_eq!(samples.report.samples_fitted, 2);
        let first = samples.plateau_means[0].reference.as_ref().unwrap();
        assert!(first.raw);
        // Raw epochs 2, 4, 6, 8 (plateau 0.5–9.5 s after trimming): F = 50005 at mean time 5 s.
        assert_eq!(first.count, 4);
        assert!((first.field_nt - 50_005.0).abs() < 1e-9 && (first.time_s - 5.0).abs() < 1e-9);
        assert!((samples.probes[0].reference_nt[0] - 50_005.0).abs() < 1e-9);
        assert!((samples.probes[0].vector_nt[0][0] - 40_000.0).abs() < 1e-9);
        assert!((samples.probes[0].vector_nt[1][0] - 41_500.0).abs() < 1e-9);
        assert!(samples.probes[0].cluster.is_none());
    }

    #[test]
    fn a_plateau_without_raw_samples_falls_back_to_the_interpolated_reference() {
        // Reference every 15 s from 11 s on: 11, 26 — no raw sample in the first plateau, and the
        // first plateau lies before the reference's span.
        let samples = run(&session(15.0, 11.0), SampleMode::Plateaus);
        assert_eq!(samples.report.plateaus_found, 2);
        assert_eq!(samples.report.plateaus_without_reference, 1);
        let second = samples.plateau_means[1].reference.as_ref().unwrap();
        assert!(second.raw && second.count == 1);
        // Reference every 9.6 s from 0.2 s on: 0.2, 9.8, … — none inside the first plateau
        // [0.5, 9.5] s, but the plateau lies inside one (short enough) reference interval.
        let samples = run(&session(9.6, 0.2), SampleMode::Plateaus);
        let first = samples.plateau_means[0].reference.as_ref().unwrap();
        assert!(!first.raw, "{first:?}");
        assert!((first.field_nt - (50_000.0 + first.time_s)).abs() < 1e-9);
    }

    #[test]
    fn sample_modes_carry_cluster_ids() {
        let session = session(2.0, 0.0);
        let static_rows = run(&session, SampleMode::StaticSamples);
        let all_rows = run(&session, SampleMode::All);
        let probe = &static_rows.probes[0];
        let cluster = probe.cluster.as_ref().unwrap();
        assert_eq!(cluster.len(), probe.vector_nt.len());
        // Times 0.5–9.5 s lie in reference intervals 0–4 → cluster 0; later ones in 1 and up.
        assert_eq!(cluster[0], 0);
        assert!(cluster.windows(2).all(|w| w[0] <= w[1]));
        let r = &all_rows.report;
        assert_eq!(
            r.samples_fitted + r.dropped_outside_reference + r.dropped_reference_gap,
            r.samples_read
        );
        assert!(static_rows.report.dropped_moving > 0 && r.dropped_moving == 0);
        for (row, &t) in all_rows.time_s.iter().enumerate() {
            let f = all_rows.probes[0].reference_nt[row];
            assert!((f - (50_000.0 + t)).abs() < 1e-9);
        }
    }
}
