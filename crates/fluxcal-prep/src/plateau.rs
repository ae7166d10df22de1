//! Static plateaus: the turntable's dwells, found in the vector stream itself.
//!
//! A sample is *static* when, in the window of `window_s` centred on it, the standard deviation of
//! every component of every probe is at most `max_std_nt`. A plateau is a maximal run of static
//! samples (split at logger gaps longer than a window), trimmed by half a window at both ends so the
//! tail of a move cannot leak in, and kept if it still lasts `min_duration_s`. The thresholds and
//! their reasoning are in `docs/plateaus.md`.
//!
//! Spikes ([`vector_spikes`]) are left out of the windows, not treated as motion: with 2 % of
//! samples spiked, a 1 s window at 25 Hz holds one 40 % of the time, and dwells would fall apart.

use rayon::prelude::*;

use crate::despike::{SpikeError, vector_spikes};
use crate::numbers::median_step;
use crate::session::VectorStream;
use crate::spec::PlateauSpec;

/// A window needs this many samples for its standard deviation to mean anything.
const MIN_WINDOW_SAMPLES: usize = 3;

/// One static plateau: vector samples `start..end` (indices into the vector stream).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plateau {
    /// Index of the first sample.
    pub start: usize,
    /// One past the index of the last sample.
    pub end: usize,
    /// Time of the first sample, s (vector clock).
    pub start_s: f64,
    /// Time of the last sample, s (vector clock).
    pub end_s: f64,
}

impl Plateau {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// Whether the plateau holds no sample (never the case for a detected one).
    pub fn is_empty(&self) -> bool {
        self.end <= self.start
    }

    /// `end_s − start_s`, s.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }

    /// Whether vector time `t_s` lies inside `[start_s, end_s]`.
    pub fn contains_time(&self, t_s: f64) -> bool {
        self.start_s <= t_s && t_s <= self.end_s
    }
}

/// Why plateau detection cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlateauError {
    /// A plateau parameter is out of range.
    #[error("plateau parameter `{parameter}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The parameter's name, as in the session file.
        parameter: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The window holds too few samples at this sampling rate (a stream whose times are
    /// milliseconds, read as seconds, is named as such).
    #[error("{}", window_too_short(*window_s, *sample_period_s))]
    WindowTooShort {
        /// The window, s.
        window_s: f64,
        /// The median sample period, s.
        sample_period_s: f64,
    },
    /// The stream has no probe to detect motion from.
    #[error("the vector stream has no probe")]
    NoProbes,
    /// A probe's readings and the time column differ in length.
    #[error("probe `{probe}` has {values} readings for {times} time stamps")]
    LengthMismatch {
        /// The probe's name.
        probe: String,
        /// Number of time stamps.
        times: usize,
        /// Number of readings.
        values: usize,
    },
    /// Spike rejection could not run.
    #[error(transparent)]
    Spike(#[from] SpikeError),
    /// Time stamps must be finite and strictly increasing.
    #[error("vector time stamp at index {index} is not finite or not later than the previous one")]
    BadTime {
        /// Index of the offending sample.
        index: usize,
    },
}

/// Finds the static plateaus of the vector stream, leaving out the spikes that `spec.spikes`
/// finds. An empty or two-sample stream has none.
///
/// Cost: O(N·P) for N samples and P probes (running sums over the sliding window).
pub fn detect_plateaus(
    vector: &VectorStream,
    spec: &PlateauSpec,
) -> Result<Vec<Plateau>, PlateauError> {
    check_spec(spec)?;
    check_stream(vector)?;
    let spikes = vector_spikes(vector, &spec.spikes)?;
    detect_plateaus_excluding(vector, spec, &spikes)
}

/// [`detect_plateaus`] with the samples to leave out given (`excluded[i]`; missing entries count
/// as `false`); `spec.spikes` is not used.
pub fn detect_plateaus_excluding(
    vector: &VectorStream,
    spec: &PlateauSpec,
    excluded: &[bool],
) -> Result<Vec<Plateau>, PlateauError> {
    let mask = static_mask_excluding(vector, spec, excluded)?;
    let time = &vector.time_s;
    let half_s = 0.5 * spec.window_s;
    let mut plateaus = Vec::new();
    let mut i = 0;
    while i < mask.len() {
        if !mask[i] {
            i += 1;
            continue;
        }
        // Maximal run a..=b of static samples with no logger gap longer than a window.
        let a = i;
        while i + 1 < mask.len() && mask[i + 1] && time[i + 1] - time[i] <= spec.window_s {
            i += 1;
        }
        let b = i;
        i += 1;
        let run = &time[a..=b];
        let start = a + run.partition_point(|&t| t < time[a] + half_s);
        let end = a + run.partition_point(|&t| t <= time[b] - half_s);
        if start < end && time[end - 1] - time[start] >= spec.min_duration_s {
            plateaus.push(Plateau {
                start,
                end,
                start_s: time[start],
                end_s: time[end - 1],
            });
        }
    }
    Ok(plateaus)
}

/// Per sample, whether the window centred on it is static (all component std ≤ `max_std_nt`),
/// spikes left out.
///
/// Windows are clipped at the ends of the stream; a window with fewer than three samples, or with a
/// non-finite reading, is not static.
pub fn static_mask(vector: &VectorStream, spec: &PlateauSpec) -> Result<Vec<bool>, PlateauError> {
    check_spec(spec)?;
    check_stream(vector)?;
    let spikes = vector_spikes(vector, &spec.spikes)?;
    static_mask_excluding(vector, spec, &spikes)
}

/// [`static_mask`] with the samples to leave out given; a sample left out is static when its
/// window is.
pub fn static_mask_excluding(
    vector: &VectorStream,
    spec: &PlateauSpec,
    excluded: &[bool],
) -> Result<Vec<bool>, PlateauError> {
    check_spec(spec)?;
    check_stream(vector)?;
    let time = &vector.time_s;
    let n = time.len();
    if n < MIN_WINDOW_SAMPLES {
        return Ok(vec![false; n]);
    }
    let sample_period_s = median_step(time);
    if spec.window_s < (MIN_WINDOW_SAMPLES - 1) as f64 * sample_period_s {
        return Err(PlateauError::WindowTooShort {
            window_s: spec.window_s,
            sample_period_s,
        });
    }
    // Rebuild the sums exactly about once per window, so rounding errors cannot accumulate.
    let rebuild_every = ((spec.window_s / sample_period_s).ceil() as usize).max(16);
    let max_variance = spec.max_std_nt * spec.max_std_nt;
    let half_s = 0.5 * spec.window_s;

    // The windows, their sample counts and their non-finite samples are common to all probes;
    // each probe's sums are its own, so the probes run in parallel and their verdicts are ANDed.
    let usable: Vec<bool> = (0..n)
        .map(|i| !excluded.get(i).copied().unwrap_or(false))
        .collect();
    let finite: Vec<bool> = (0..n)
        .map(|i| {
            vector
                .probes
                .iter()
                .all(|p| p.field_nt[i].iter().all(|v| v.is_finite()))
        })
        .collect();
    let windows = centred_windows(time, half_s);
    let common = Common {
        usable: &usable,
        finite: &finite,
        windows: &windows,
        rebuild_every,
    };
    let mut mask = common.counts_allow();
    let quiet = vector
        .probes
        .par_iter()
        .map(|probe| common.probe_quiet(&probe.field_nt, max_variance))
        .reduce(
            || vec![true; n],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x &= y);
                a
            },
        );
    mask.iter_mut().zip(quiet).for_each(|(m, q)| *m &= q);
    Ok(mask)
}

/// Index range `lo..hi` of the samples within `half_s` of each sample (times increasing).
fn centred_windows(time: &[f64], half_s: f64) -> Vec<(usize, usize)> {
    let n = time.len();
    let (mut lo, mut hi) = (0, 0);
    time.iter()
        .map(|&t| {
            while hi < n && time[hi] <= t + half_s {
                hi += 1;
            }
            while time[lo] < t - half_s {
                lo += 1;
            }
            (lo, hi)
        })
        .collect()
}

/// What every probe's window shares: which samples count, which are finite in every probe,
/// the windows, and how often the sums are rebuilt.
struct Common<'a> {
    usable: &'a [bool],
    finite: &'a [bool],
    windows: &'a [(usize, usize)],
    rebuild_every: usize,
}

impl Common<'_> {
    /// Per sample, whether its window holds enough usable samples and no non-finite one.
    fn counts_allow(&self) -> Vec<bool> {
        let prefix = |flag: &dyn Fn(usize) -> bool| {
            let mut counts = Vec::with_capacity(self.usable.len() + 1);
            counts.push(0usize);
            for i in 0..self.usable.len() {
                counts.push(counts[i] + flag(i) as usize);
            }
            counts
        };
        let usable = prefix(&|i| self.usable[i]);
        let non_finite = prefix(&|i| self.usable[i] && !self.finite[i]);
        self.windows
            .iter()
            .map(|&(lo, hi)| {
                usable[hi] - usable[lo] >= MIN_WINDOW_SAMPLES && non_finite[hi] == non_finite[lo]
            })
            .collect()
    }

    /// Per sample, whether every component of this probe has a variance of at most
    /// `max_variance` over the window (where `counts_allow` holds; anything elsewhere).
    fn probe_quiet(&self, field_nt: &[[f64; 3]], max_variance: f64) -> Vec<bool> {
        let mut window = RunningWindow::new(field_nt, self.usable, self.finite);
        let (mut lo, mut hi) = (0, 0);
        let mut quiet = Vec::with_capacity(self.windows.len());
        for (i, &(a, b)) in self.windows.iter().enumerate() {
            while hi < b {
                window.add(hi);
                hi += 1;
            }
            while lo < a {
                window.remove(lo);
                lo += 1;
            }
            if i % self.rebuild_every == 0 {
                window.rebuild(lo, hi);
            }
            quiet.push(window.is_quiet(max_variance));
        }
        quiet
    }
}

/// One probe's running sums of the deviations from a per-component centre over the window.
///
/// Subtracting the centre (a recent reading) keeps the sums of squares near the noise level
/// instead of 50 000² nT², so `Σd² − (Σd)²/n` does not cancel catastrophically.
struct RunningWindow<'a> {
    field_nt: &'a [[f64; 3]],
    usable: &'a [bool],
    finite: &'a [bool],
    /// Usable samples in the window.
    count: usize,
    /// Per component: centre, Σd, Σd².
    centre: [f64; 3],
    sum: [f64; 3],
    sum_sq: [f64; 3],
}

impl<'a> RunningWindow<'a> {
    fn new(field_nt: &'a [[f64; 3]], usable: &'a [bool], finite: &'a [bool]) -> Self {
        let mut window = RunningWindow {
            field_nt,
            usable,
            finite,
            count: 0,
            centre: [0.0; 3],
            sum: [0.0; 3],
            sum_sq: [0.0; 3],
        };
        window.recentre(0);
        window
    }

    fn add(&mut self, index: usize) {
        self.accumulate(index, 1.0);
    }

    fn remove(&mut self, index: usize) {
        self.accumulate(index, -1.0);
    }

    fn accumulate(&mut self, index: usize, sign: f64) {
        if !self.usable[index] {
            return;
        }
        if sign > 0.0 {
            self.count += 1;
        } else {
            self.count -= 1;
        }
        // A sample non-finite in any probe is counted (its windows are not static) but not summed.
        if !self.finite[index] {
            return;
        }
        for (s, &v) in self.field_nt[index].iter().enumerate() {
            let d = v - self.centre[s];
            self.sum[s] += sign * d;
            self.sum_sq[s] += sign * d * d;
        }
    }

    /// Recentres on the window's first usable sample finite in every probe and recomputes the
    /// sums over `lo..hi`.
    fn rebuild(&mut self, lo: usize, hi: usize) {
        if let Some(first) = (lo..hi).find(|&i| self.usable[i] && self.finite[i]) {
            self.recentre(first);
        }
        self.sum = [0.0; 3];
        self.sum_sq = [0.0; 3];
        self.count = 0;
        for i in lo..hi {
            self.add(i);
        }
    }

    fn recentre(&mut self, index: usize) {
        if let Some(values) = self.field_nt.get(index) {
            for (c, &v) in self.centre.iter_mut().zip(values) {
                if v.is_finite() {
                    *c = v;
                }
            }
        }
    }

    fn is_quiet(&self, max_variance: f64) -> bool {
        if self.count < MIN_WINDOW_SAMPLES {
            // The window is refused by its counts; this probe's verdict does not matter.
            return true;
        }
        let n = self.count as f64;
        self.sum
            .iter()
            .zip(&self.sum_sq)
            .all(|(&s, &ss)| (ss - s * s / n) / (n - 1.0) <= max_variance)
    }
}

fn check_spec(spec: &PlateauSpec) -> Result<(), PlateauError> {
    let positive = |parameter, value: f64, allow_zero: bool| {
        let ok = value.is_finite() && (value > 0.0 || (allow_zero && value >= 0.0));
        if ok {
            Ok(())
        } else {
            Err(PlateauError::InvalidParameter {
                parameter,
                value,
                reason: if allow_zero {
                    "must be finite and not negative"
                } else {
                    "must be finite and positive"
                },
            })
        }
    };
    positive("window_s", spec.window_s, false)?;
    positive("max_std_nt", spec.max_std_nt, false)?;
    positive("min_duration_s", spec.min_duration_s, true)
}

fn check_stream(vector: &VectorStream) -> Result<(), PlateauError> {
    if vector.probes.is_empty() {
        return Err(PlateauError::NoProbes);
    }
    let times = vector.time_s.len();
    if let Some(p) = vector.probes.iter().find(|p| p.field_nt.len() != times) {
        return Err(PlateauError::LengthMismatch {
            probe: p.name.clone(),
            times,
            values: p.field_nt.len(),
        });
    }
    if let Some(index) = vector.time_s.iter().position(|t| !t.is_finite()) {
        return Err(PlateauError::BadTime { index });
    }
    match vector.time_s.windows(2).position(|w| w[1] <= w[0]) {
        Some(i) => Err(PlateauError::BadTime { index: i + 1 }),
        None => Ok(()),
    }
}

/// The message of [`PlateauError::WindowTooShort`]: times whose step is a fluxgate's sample
/// period in milliseconds (≥ 1 "s", and the window would hold enough samples at a thousandth of
/// it) are named as milliseconds; otherwise the window is too short.
fn window_too_short(window_s: f64, sample_period_s: f64) -> String {
    let period = crate::significant(sample_period_s, 4);
    let needed = (MIN_WINDOW_SAMPLES - 1) as f64;
    if sample_period_s >= 1.0 && window_s >= needed * sample_period_s / 1000.0 {
        format!(
            "the vector times step by {period} (median), {period} s as seconds: milliseconds? \
             write the time columns in seconds (÷ 1000)"
        )
    } else {
        format!(
            "plateau window_s = {} s holds fewer than {MIN_WINDOW_SAMPLES} samples at the \
             stream's median sample period of {period} s; lengthen it",
            crate::short_number(window_s)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::ProbeStream;

    /// 10 Hz stream: static at `level` except a linear ramp of `rate_nt_per_s` in (ramp_from, ramp_to).
    fn stream(n: usize, ramp: Option<(f64, f64)>, rate_nt_per_s: f64) -> VectorStream {
        let time_s: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
        let field_nt = time_s
            .iter()
            .map(|&t| {
                let moved = match ramp {
                    Some((a, b)) => (t.clamp(a, b) - a) * rate_nt_per_s,
                    None => 0.0,
                };
                [48_000.0 + moved, -12_000.0, 20_000.0]
            })
            .collect();
        VectorStream {
            time_s,
            probes: vec![ProbeStream {
                name: "a".into(),
                position_m: [0.0; 3],
                field_nt,
                temperature_c: None,
            }],
        }
    }

    fn spec() -> PlateauSpec {
        PlateauSpec {
            window_s: 1.0,
            max_std_nt: 3.0,
            min_duration_s: 2.0,
            ..PlateauSpec::default()
        }
    }

    #[test]
    fn a_ramp_splits_the_stream_and_is_trimmed_away() {
        // Static 0–10 s, ramp 10–13 s, static 13–20 s.
        let vector = stream(201, Some((10.0, 13.0)), 1000.0);
        let plateaus = detect_plateaus(&vector, &spec()).unwrap();
        assert_eq!(plateaus.len(), 2, "{plateaus:?}");
        assert!(
            plateaus[0].end_s <= 10.0 - 0.5 && plateaus[1].start_s >= 13.0 + 0.5,
            "{plateaus:?}"
        );
    }

    #[test]
    fn no_cancellation_at_large_fields() {
        // A 1e6 nT level with 0.5 nT alternation: the std (~0.5 nT) must not drown in rounding.
        let mut vector = stream(3000, None, 0.0);
        for (i, f) in vector.probes[0].field_nt.iter_mut().enumerate() {
            f[0] = 1.0e6 + if i % 2 == 0 { 0.5 } else { -0.5 };
        }
        let tight = PlateauSpec {
            max_std_nt: 0.53,
            ..spec()
        };
        assert!(
            static_mask(&vector, &tight).unwrap()[10..2990]
                .iter()
                .all(|&s| s)
        );
        let tighter = PlateauSpec {
            max_std_nt: 0.49,
            ..spec()
        };
        assert!(static_mask(&vector, &tighter).unwrap().iter().all(|&s| !s));
    }

    #[test]
    fn a_non_finite_reading_breaks_only_its_windows() {
        let mut vector = stream(300, None, 0.0);
        vector.probes[0].field_nt[150][1] = f64::NAN;
        let mask = static_mask(&vector, &spec()).unwrap();
        assert!(!mask[150] && mask[100] && mask[200]);
        assert_eq!(detect_plateaus(&vector, &spec()).unwrap().len(), 2);
    }

    #[test]
    fn invalid_inputs_are_errors() {
        let vector = stream(100, None, 0.0);
        let bad = PlateauSpec {
            window_s: f64::NAN,
            ..spec()
        };
        assert!(matches!(
            detect_plateaus(&vector, &bad),
            Err(PlateauError::InvalidParameter { .. })
        ));
        let short = PlateauSpec {
            window_s: 0.15,
            ..spec()
        };
        assert!(matches!(
            detect_plateaus(&vector, &short),
            Err(PlateauError::WindowTooShort { .. })
        ));
        let mut unsorted = vector.clone();
        unsorted.time_s[50] = 0.0;
        assert_eq!(
            detect_plateaus(&unsorted, &spec()),
            Err(PlateauError::BadTime { index: 50 })
        );
        let mut mismatched = vector.clone();
        mismatched.probes[0].field_nt.pop();
        assert!(matches!(
            detect_plateaus(&mismatched, &spec()),
            Err(PlateauError::LengthMismatch { .. })
        ));
        let no_probe = VectorStream {
            time_s: vec![0.0, 1.0],
            probes: vec![],
        };
        assert_eq!(
            detect_plateaus(&no_probe, &spec()),
            Err(PlateauError::NoProbes)
        );
    }
}
