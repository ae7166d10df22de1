//! The check of a declared clock offset (`timing.clock_offset_s`) against the data.
//!
//! A wrong offset pairs each plateau with the reference of another moment and pushes samples
//! outside the reference, yet the fit still "works": the field's drift only inflates its residual.
//! The plateaus are found on the vector stream alone, so they do not depend on the offset; for each
//! offset τ of a wide grid (the declared one ± half the session), the reference probe is refitted
//! (linear step only: cheap, and unbiased by the first fit) on its plateau means against the
//! reference over the plateau shifted by τ. When another offset gives a clearly smaller residual σ,
//! the declared one is refused (or doubted, for a smaller gain).

use fluxcal_prep::{FitSamples, PlateauSpec, ReferenceStream, Session, TimingSpec};
use fluxcal_solve::{FitOptions, Reference, Samples, fit};

/// A residual σ this many times smaller at another offset refuses the declared one, or more when
/// few plateaus make σ itself uncertain (docs/formats.md, *A wrong clock offset*).
pub const REFUSE_FACTOR: f64 = 2.0;
/// A residual σ this many times smaller (but not enough to refuse) warns, or more (likewise).
pub const WARN_FACTOR: f64 = 1.5;
/// Standard deviations of chance that a smaller σ must exceed to refuse, and to warn. The scan
/// compares hundreds of offsets with the declared one, and the smallest of them is compared:
/// at 20 plateaus a σ twice smaller by chance turned up in about 1 session of 100 (the truth
/// declared), so the bar is set well beyond what the look-elsewhere effect reaches.
const REFUSE_Z: f64 = 4.0;
const WARN_Z: f64 = 2.5;
/// Coefficients of the linear step that the plateau fit spends degrees of freedom on.
const LINEAR_COEFFICIENTS: usize = 10;
/// An offset is compared only with at least this fraction of the plateaus inside the reference.
const MIN_PLATEAU_FRACTION: f64 = 0.5;
/// ... and at least this many.
const MIN_PLATEAUS: usize = 15;
/// A candidate offset must cover this fraction of the plateaus of the best-covered one.
const CANDIDATE_COVER: f64 = 0.9;
/// Most grid points of the scan.
const MAX_GRID_POINTS: usize = 2_000;

/// The declared clock offset is contradicted by the data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "{} does not fit the data, {better_s:.1} s fits clearly better: set timing.clock_offset_s = \
     {better_s:.1} in the session description{}\n  (plateau fit residual σ {better_sigma_nt:.3} nT \
     at {better_s:.1} s against {declared_sigma_nt:.3} nT at {} s, {declared_plateaus} of \
     {plateaus} plateaus inside the reference there; --estimate-clock-offset then refines it)",
    self.what(),
    if self.estimated { " and estimate again" } else { "" },
    seconds(self.declared_s)
)]
pub struct ClockOffsetMismatch {
    /// Whether the offset checked was estimated (`--estimate-clock-offset`) rather than declared.
    pub estimated: bool,
    /// The declared offset, s.
    pub declared_s: f64,
    /// The offset that fits better, s.
    pub better_s: f64,
    /// The reference probe's residual σ at the declared offset, nT.
    pub declared_sigma_nt: f64,
    /// The same at the better offset, nT.
    pub better_sigma_nt: f64,
    /// Plateaus with a reference at the declared offset.
    pub declared_plateaus: usize,
    /// Plateaus found.
    pub plateaus: usize,
}

/// The declared clock offset puts most plateaus outside the reference's span, while another offset
/// puts them inside: the plateau fit cannot even be compared there, and the fit after it would
/// blame the attitudes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "timing.clock_offset_s = {} s leaves {declared_plateaus} of {plateaus} plateaus inside the \
     reference, {better_s:.1} s puts {better_plateaus} inside: check the clock offset\n  \
     (set timing.clock_offset_s = {better_s:.1} if that is the offset between the two clocks, or \
     record the reference over the whole session; --estimate-clock-offset then refines it)",
    seconds(self.declared_s)
)]
pub struct ClockOffsetOutside {
    /// The declared offset, s.
    pub declared_s: f64,
    /// Plateaus inside the reference at the declared offset.
    pub declared_plateaus: usize,
    /// The offset nearest the declared one among those that put the most plateaus inside, s.
    pub better_s: f64,
    /// Plateaus inside the reference there.
    pub better_plateaus: usize,
    /// Plateaus found.
    pub plateaus: usize,
}

/// What the check finds wrong with the clock offset.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClockOffsetFault {
    /// Another offset fits the plateaus clearly better.
    #[error(transparent)]
    Mismatch(#[from] ClockOffsetMismatch),
    /// The offset leaves most plateaus outside the reference, another does not.
    #[error(transparent)]
    Outside(#[from] ClockOffsetOutside),
}

impl ClockOffsetMismatch {
    /// The offset checked, in words.
    fn what(&self) -> String {
        if self.estimated {
            format!("the estimated clock offset {} s", seconds(self.declared_s))
        } else {
            format!("timing.clock_offset_s = {} s", seconds(self.declared_s))
        }
    }

    /// The one-line warning for a smaller gain.
    pub fn warning(&self) -> String {
        format!(
            "{}: the clock offset {:.1} s fits the plateaus better (residual σ {:.3} nT against \
             {:.3} nT); check it, or pass --estimate-clock-offset",
            self.what(),
            self.better_s,
            self.better_sigma_nt,
            self.declared_sigma_nt
        )
    }
}

/// Seconds with at most three decimals, trailing zeros dropped (`300`, `0.4`, `5.03`).
fn seconds(x: f64) -> String {
    let text = format!("{x:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// Checks `timing.clock_offset_s` (declared, or `estimated`) on the plateaus of `samples`
/// (prepared with it) for the probe `probe`. `Ok(Some(warning))` for a moderate gain elsewhere, `Err` for a clear one, `Ok(None)`
/// when the declared offset holds or the data cannot tell (no reference, a quiet field).
pub fn check_clock_offset(
    session: &Session,
    samples: &FitSamples,
    timing: &TimingSpec,
    plateaus: &PlateauSpec,
    probe: usize,
    estimated: bool,
) -> Result<Option<String>, ClockOffsetFault> {
    let Some(raw_reference) = session.reference.as_ref() else {
        return Ok(None);
    };
    // Reference spikes would weigh on whichever offset puts them inside a plateau.
    let Ok((cleaned, _)) = fluxcal_prep::without_reference_spikes(raw_reference, &plateaus.spikes)
    else {
        return Ok(None);
    };
    let reference = &cleaned;
    let time_s = &session.vector.time_s;
    let (Some(&first), Some(&last)) = (time_s.first(), time_s.last()) else {
        return Ok(None);
    };
    let n_plateaus = samples.plateau_means.len();
    let needed = MIN_PLATEAUS.max((MIN_PLATEAU_FRACTION * n_plateaus as f64).ceil() as usize);
    let declared_s = timing.clock_offset_s;
    let sigma = |tau: f64| plateau_fit_sigma(samples, reference, probe, tau, needed);
    let n = reference.time_s.len();
    if n < 2 {
        return Ok(None);
    }
    let period_s = (reference.time_s[n - 1] - reference.time_s[0]) / (n - 1) as f64;
    let half = 0.5 * (last - first);
    let step = period_s.max(2.0 * half / MAX_GRID_POINTS as f64);
    let points = (2.0 * half / step).ceil() as usize;
    let offsets = (0..=points).map(|i| declared_s - half + i as f64 * step);
    let Some((declared_sigma_nt, declared_plateaus)) = sigma(declared_s) else {
        // Every offset at which the two records overlap at all, however far from the declared one.
        let (lowest, highest) = (reference.time_s[0] - last, reference.time_s[n - 1] - first);
        let overlapping =
            (0..=((highest - lowest) / step).ceil() as usize).map(|i| lowest + i as f64 * step);
        return outside_check(samples, reference, probe, declared_s, overlapping, needed);
    };
    let grid: Vec<(f64, f64, usize)> = offsets
        .filter_map(|tau| sigma(tau).map(|(s, count)| (tau, s, count)))
        .collect();
    // A candidate must cover nearly as many plateaus as the best-covered offset: with fewer rows
    // σ drops by chance, and a periodic drift matches itself a period later.
    let most = grid.iter().map(|g| g.2).max().unwrap_or(0);
    let cover = needed.max((CANDIDATE_COVER * most as f64).ceil() as usize);
    let candidate = |t: f64| match sigma(t) {
        Some((s, count)) if count >= cover => s,
        _ => f64::INFINITY,
    };
    let best = grid
        .iter()
        .filter(|g| g.2 >= cover)
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some(&(grid_tau, grid_sigma, _)) = best else {
        return Ok(None);
    };
    let refined = fluxcal_prep::golden_minimum(candidate, grid_tau - step, grid_tau + step);
    let (better_s, better_sigma_nt) = if candidate(refined) <= grid_sigma {
        (refined, candidate(refined))
    } else {
        (grid_tau, grid_sigma)
    };
    // Within a reference period the estimate (`--estimate-clock-offset`) is the finer tool.
    if (better_s - declared_s).abs() <= period_s {
        return Ok(None);
    }
    let mismatch = ClockOffsetMismatch {
        estimated,
        declared_s,
        better_s,
        declared_sigma_nt,
        better_sigma_nt,
        declared_plateaus,
        plateaus: n_plateaus,
    };
    let better_plateaus = sigma(better_s).map_or(declared_plateaus, |(_, count)| count);
    let chance = chance_sd(declared_plateaus, better_plateaus);
    if declared_sigma_nt > REFUSE_FACTOR.max(chance_ratio(REFUSE_Z, chance)) * better_sigma_nt {
        Err(mismatch.into())
    } else if declared_sigma_nt > WARN_FACTOR.max(chance_ratio(WARN_Z, chance)) * better_sigma_nt {
        Ok(Some(mismatch.warning()))
    } else {
        Ok(None)
    }
}

/// Too few plateaus inside the reference at `declared_s` to fit: refused when some offset of the
/// scan puts at least `needed` and twice as many inside. Of the offsets that put the most inside,
/// the one whose plateau fit has the smallest residual σ is named.
fn outside_check(
    samples: &FitSamples,
    reference: &ReferenceStream,
    probe: usize,
    declared_s: f64,
    offsets: impl Iterator<Item = f64>,
    needed: usize,
) -> Result<Option<String>, ClockOffsetFault> {
    let inside = |tau: f64| {
        samples
            .plateau_means
            .iter()
            .filter(|m| {
                reference_over(reference, m.plateau.start_s + tau, m.plateau.end_s + tau).is_some()
            })
            .count()
    };
    let declared_plateaus = inside(declared_s);
    let counted: Vec<(f64, usize)> = offsets.map(|tau| (tau, inside(tau))).collect();
    let most = counted.iter().map(|c| c.1).max().unwrap_or(0);
    let fitting = |tau: f64| {
        plateau_fit_sigma(samples, reference, probe, tau, needed).map_or(f64::INFINITY, |f| f.0)
    };
    let best = counted
        .iter()
        .filter(|c| c.1 == most)
        .map(|&(tau, count)| (tau, count, fitting(tau)))
        .min_by(|a, b| a.2.total_cmp(&b.2));
    match best {
        Some((better_s, better_plateaus, _))
            if better_plateaus >= needed && better_plateaus >= 2 * declared_plateaus =>
        {
            Err(ClockOffsetOutside {
                declared_s,
                declared_plateaus,
                better_s,
                better_plateaus,
                plateaus: samples.plateau_means.len(),
            }
            .into())
        }
        _ => Ok(None),
    }
}

/// The standard deviation of ln(σ₁ / σ₂) for two residual σ of plateau fits on `rows_1` and
/// `rows_2` plateaus, taken as independent: ln σ̂ scatters by 1/√(2ν) at ν degrees of freedom.
fn chance_sd(rows_1: usize, rows_2: usize) -> f64 {
    let dof = |rows: usize| rows.saturating_sub(LINEAR_COEFFICIENTS).max(1) as f64;
    (0.5 / dof(rows_1) + 0.5 / dof(rows_2)).sqrt()
}

/// The σ ratio `z` standard deviations of chance above 1.
fn chance_ratio(z: f64, sd: f64) -> f64 {
    (z * sd).exp()
}

/// The residual σ of the linear fit of `probe`'s plateau means against the reference over each
/// plateau shifted by `tau`, and the number of plateaus used; `None` with fewer than `needed`.
fn plateau_fit_sigma(
    samples: &FitSamples,
    reference: &ReferenceStream,
    probe: usize,
    tau: f64,
    needed: usize,
) -> Option<(f64, usize)> {
    let mut vector_nt = Vec::with_capacity(samples.plateau_means.len());
    let mut reference_nt = Vec::with_capacity(samples.plateau_means.len());
    for mean in &samples.plateau_means {
        let Some(v) = mean.vector_nt.get(probe) else {
            continue;
        };
        if let Some(f) = reference_over(
            reference,
            mean.plateau.start_s + tau,
            mean.plateau.end_s + tau,
        ) {
            vector_nt.push(*v);
            reference_nt.push(f);
        }
    }
    if vector_nt.len() < needed {
        return None;
    }
    let s = Samples {
        vector_nt: &vector_nt,
        reference: Reference::PerSample(&reference_nt),
        cluster: None,
        temperature_c: None,
    };
    let options = FitOptions {
        refine: false,
        plausibility: None,
        ..FitOptions::default()
    };
    let f = fit(&s, &options).ok()?;
    f.sigma_nt
        .is_finite()
        .then_some((f.sigma_nt, vector_nt.len()))
}

/// The mean reference over `[from_s, to_s]` (reference clock): of its samples inside, or the value
/// interpolated at the middle when none falls inside; `None` outside the reference's span.
fn reference_over(reference: &ReferenceStream, from_s: f64, to_s: f64) -> Option<f64> {
    let t = &reference.time_s;
    let (&t0, &t1) = (t.first()?, t.last()?);
    if from_s < t0 || to_s > t1 {
        return None;
    }
    let lo = t.partition_point(|&x| x < from_s);
    let hi = t.partition_point(|&x| x <= to_s);
    if hi > lo {
        let values = &reference.field_nt[lo..hi];
        return Some(values.iter().sum::<f64>() / values.len() as f64);
    }
    let mid = 0.5 * (from_s + to_s);
    let k = t.partition_point(|&x| x <= mid).clamp(1, t.len() - 1) - 1;
    let w = ((mid - t[k]) / (t[k + 1] - t[k])).clamp(0.0, 1.0);
    Some(reference.field_nt[k] + w * (reference.field_nt[k + 1] - reference.field_nt[k]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bar_rises_only_where_few_plateaus_make_sigma_uncertain() {
        let refuse = |rows| REFUSE_FACTOR.max(chance_ratio(REFUSE_Z, chance_sd(rows, rows)));
        let warn = |rows| WARN_FACTOR.max(chance_ratio(WARN_Z, chance_sd(rows, rows)));
        // 50 plateaus (40 degrees of freedom): the fixed factors.
        assert_eq!(refuse(50), REFUSE_FACTOR);
        assert_eq!(warn(50), WARN_FACTOR);
        // 20 plateaus: ln σ̂'s difference scatters by 1/√10.
        let sd = 0.1f64.sqrt();
        assert!(
            (refuse(20) - (4.0 * sd).exp()).abs() < 1e-12,
            "{}",
            refuse(20)
        );
        assert!((warn(20) - (2.5 * sd).exp()).abs() < 1e-12, "{}", warn(20));
        assert!(refuse(15) > refuse(20) && warn(15) > warn(20));
    }

    #[test]
    fn reference_over_a_span_is_the_mean_of_its_samples_or_the_interpolation() {
        let r = ReferenceStream {
            time_s: vec![0.0, 2.0, 4.0, 6.0],
            field_nt: vec![10.0, 20.0, 30.0, 40.0],
        };
        assert_eq!(reference_over(&r, 1.0, 4.5), Some(25.0));
        assert_eq!(reference_over(&r, 2.5, 3.5), Some(25.0));
        assert_eq!(reference_over(&r, -1.0, 3.0), None);
        assert_eq!(reference_over(&r, 5.0, 7.0), None);
    }
}
