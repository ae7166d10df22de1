//! Isolated spikes: readings far from the median of their neighbours (a Hampel filter).
//!
//! Fluxgate loggers and optically pumped references both produce rare one-sample glitches of
//! hundreds of nT. One such reading inside a dwell breaks the moving-variance test (the plateau
//! falls apart) and moves the plateau mean by spike / n. The median of a window is not moved by a
//! minority of spikes, and the centred median of a monotone run (a ramp, a step, a slow drift) is
//! its central value, so only readings standing out from both sides are rejected. The rule and
//! its thresholds are in `docs/plateaus.md`; the parameters are [`SpikeSpec`].

use rayon::prelude::*;

use crate::session::{ReferenceStream, VectorStream};
use crate::spec::SpikeSpec;

/// Consistency constant of the MAD: σ = 1.4826 · MAD for Gaussian noise.
const MAD_TO_SIGMA: f64 = 1.4826;

/// A window needs this many finite readings before its median means anything.
const MIN_WINDOW_READINGS: usize = 3;

/// Why spike rejection cannot run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SpikeError {
    /// A spike parameter is out of range.
    #[error("plateaus.spikes.{parameter} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The parameter's name, as in the session file.
        parameter: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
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
}

/// Per vector sample, whether any component of any probe is a spike. All `false` when
/// `spec.enabled` is off. Non-finite readings are never spikes (the plateau detector handles them).
///
/// The window is `spec.window_s` of vector time centred on the sample, clipped at the stream's ends.
/// Cost per component: O(1) per sample where the windows span at most `spec.min_spike_nt`;
/// elsewhere (moves, spikes) O(log w) for the test plus a w-element move to keep a sorted window
/// (w readings per window).
pub fn vector_spikes(vector: &VectorStream, spec: &SpikeSpec) -> Result<Vec<bool>, SpikeError> {
    check_spec(spec)?;
    let n = vector.time_s.len();
    if let Some(p) = vector.probes.iter().find(|p| p.field_nt.len() != n) {
        return Err(SpikeError::LengthMismatch {
            probe: p.name.clone(),
            times: n,
            values: p.field_nt.len(),
        });
    }
    if !spec.enabled {
        return Ok(vec![false; n]);
    }
    let windows = time_windows(&vector.time_s, 0.5 * spec.window_s);
    // One series (probe × component) per task; a series only ever sets flags, so each thread
    // ORs its series into one mask of its own and the masks are ORed at the end, in any order.
    let series: Vec<(usize, usize)> = (0..vector.probes.len())
        .flat_map(|p| (0..3).map(move |c| (p, c)))
        .collect();
    let flags = series
        .par_iter()
        .fold(
            || vec![false; n],
            |mut flags, &(p, c)| {
                let probe = &vector.probes[p];
                Hampel::new(spec).flag(|i| probe.field_nt[i][c], &windows, &mut flags);
                flags
            },
        )
        .reduce(
            || vec![false; n],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x |= y);
                a
            },
        );
    Ok(flags)
}

/// Per sample of one series (`values[i]` at `time_s[i]`, s), whether it is a spike, with the vector
/// window `spec.window_s`. For series that stay smooth while the turntable moves, such as a
/// calibrated modulus, where a spike stands out even during a rotation.
pub fn series_spikes(
    time_s: &[f64],
    values: &[f64],
    spec: &SpikeSpec,
) -> Result<Vec<bool>, SpikeError> {
    check_spec(spec)?;
    if values.len() != time_s.len() {
        return Err(SpikeError::LengthMismatch {
            probe: "series".into(),
            times: time_s.len(),
            values: values.len(),
        });
    }
    let mut flags = vec![false; values.len()];
    if spec.enabled {
        let windows = time_windows(time_s, 0.5 * spec.window_s);
        Hampel::new(spec).flag(|i| values[i], &windows, &mut flags);
    }
    Ok(flags)
}

/// Per reference sample, whether it is a spike; the window is `spec.reference_window_samples`
/// samples centred on it (clipped at the ends). All `false` when `spec.enabled` is off.
pub fn reference_spikes(
    reference: &ReferenceStream,
    spec: &SpikeSpec,
) -> Result<Vec<bool>, SpikeError> {
    check_spec(spec)?;
    let n = reference.field_nt.len();
    let mut flags = vec![false; n];
    if !spec.enabled {
        return Ok(flags);
    }
    let half = spec.reference_window_samples / 2;
    let windows: Vec<(usize, usize)> = (0..n)
        .map(|i| (i.saturating_sub(half), (i + half + 1).min(n)))
        .collect();
    Hampel::new(spec).flag(|i| reference.field_nt[i], &windows, &mut flags);
    Ok(flags)
}

/// The reference without its spikes, and how many were removed.
pub fn without_reference_spikes(
    reference: &ReferenceStream,
    spec: &SpikeSpec,
) -> Result<(ReferenceStream, usize), SpikeError> {
    let flags = reference_spikes(reference, spec)?;
    let kept = |i: &usize| !flags[*i];
    let indices: Vec<usize> = (0..flags.len()).filter(kept).collect();
    let cleaned = ReferenceStream {
        time_s: indices
            .iter()
            .filter_map(|&i| reference.time_s.get(i).copied())
            .collect(),
        field_nt: indices.iter().map(|&i| reference.field_nt[i]).collect(),
    };
    Ok((cleaned, flags.len() - indices.len()))
}

/// Index range `lo..hi` of the samples within `half_s` of each sample's time. Two pointers, so
/// any time column (even an unsorted one) gives in-bounds ranges that contain the sample itself.
fn time_windows(time_s: &[f64], half_s: f64) -> Vec<(usize, usize)> {
    let n = time_s.len();
    let (mut lo, mut hi) = (0, 0);
    let mut windows = Vec::with_capacity(n);
    for (i, &t) in time_s.iter().enumerate() {
        hi = hi.max(i + 1);
        while hi < n && time_s[hi] <= t + half_s {
            hi += 1;
        }
        while lo < i && time_s[lo] < t - half_s {
            lo += 1;
        }
        windows.push((lo, hi));
    }
    windows
}

/// Samples per block of the quiet test: each block's smallest and largest finite reading.
const BLOCK: usize = 16;

/// The Hampel test over one series.
///
/// Exact, at O(1) per sample where the data are quiet: the smallest and largest finite reading of
/// every block of [`BLOCK`] samples are found in one pass, and when the blocks covering the
/// windows of a whole block of samples span at most `min_spike_nt`, no reading of that block can
/// lie further than that from its window's median, so none is a spike. Only the other blocks
/// (moves, spikes) keep a sorted copy of the window — carried from one sample to the next, one
/// reading in and one out, rebuilt after a jump — and read the median and the MAD from it in
/// O(log w). The flags are those of sorting every window.
struct Hampel {
    threshold_sigma: f64,
    min_spike_nt: f64,
    /// The finite readings of `window` in `total_cmp` order, while `valid`.
    sorted: Vec<f64>,
    window: (usize, usize),
    valid: bool,
}

impl Hampel {
    fn new(spec: &SpikeSpec) -> Self {
        Hampel {
            threshold_sigma: spec.threshold_sigma,
            min_spike_nt: spec.min_spike_nt,
            sorted: Vec::new(),
            window: (0, 0),
            valid: false,
        }
    }

    /// Sets `flags[i]` for every reading of `value` that is a spike in its window `windows[i]`;
    /// windows must move forward (both ends non-decreasing), as built above.
    fn flag(
        &mut self,
        value: impl Fn(usize) -> f64,
        windows: &[(usize, usize)],
        flags: &mut [bool],
    ) {
        self.valid = false;
        let (low, high) = block_extremes(&value, windows.len());
        for (block, samples) in windows.chunks(BLOCK).enumerate() {
            let first = block * BLOCK;
            let (Some(&(a, _)), Some(&(_, b))) = (samples.first(), samples.last()) else {
                continue;
            };
            if b <= a {
                continue;
            }
            let covering = a / BLOCK..=(b - 1) / BLOCK;
            let smallest = low[covering.clone()]
                .iter()
                .fold(f64::INFINITY, |m, &v| m.min(v));
            let largest = high[covering]
                .iter()
                .fold(f64::NEG_INFINITY, |m, &v| m.max(v));
            // |x − median| ≤ max − min over a superset of every window here ≤ the floor.
            if largest - smallest <= self.min_spike_nt {
                continue;
            }
            for (k, &window) in samples.iter().enumerate() {
                let x = value(first + k);
                if !x.is_finite() {
                    continue;
                }
                self.slide_to(window, &value);
                if self.is_spike(x) {
                    flags[first + k] = true;
                }
            }
        }
    }

    /// Makes `sorted` hold the finite readings of `lo..hi`: one reading in and one out from the
    /// previous window, or sorted afresh when the windows are far apart.
    fn slide_to(&mut self, (lo, hi): (usize, usize), value: &impl Fn(usize) -> f64) {
        let (old_lo, old_hi) = self.window;
        if !self.valid || lo >= old_hi || lo - old_lo > hi - lo {
            self.sorted.clear();
            self.sorted
                .extend((lo..hi).map(value).filter(|v| v.is_finite()));
            self.sorted.sort_unstable_by(f64::total_cmp);
        } else {
            for v in (old_hi.max(lo)..hi).map(value).filter(|v| v.is_finite()) {
                let at = self.sorted.partition_point(|s| s.total_cmp(&v).is_lt());
                self.sorted.insert(at, v);
            }
            for v in (old_lo..lo).map(value).filter(|v| v.is_finite()) {
                let at = self.sorted.partition_point(|s| s.total_cmp(&v).is_lt());
                if self.sorted.get(at) == Some(&v) {
                    self.sorted.remove(at);
                }
            }
        }
        self.window = (lo, hi);
        self.valid = true;
    }

    fn is_spike(&self, x: f64) -> bool {
        let n = self.sorted.len();
        if n < MIN_WINDOW_READINGS {
            return false;
        }
        let mid = n / 2;
        let median = self.sorted[mid];
        let deviation = (x - median).abs();
        if deviation <= self.min_spike_nt {
            return false;
        }
        let mad = sorted_mad(&self.sorted, mid);
        deviation > self.threshold_sigma * MAD_TO_SIGMA * mad
    }
}

/// Per block of [`BLOCK`] samples, the smallest and the largest finite reading (∞ and −∞ when
/// the block has none).
fn block_extremes(value: &impl Fn(usize) -> f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let blocks = n.div_ceil(BLOCK);
    let mut low = Vec::with_capacity(blocks);
    let mut high = Vec::with_capacity(blocks);
    for block in 0..blocks {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in block * BLOCK..((block + 1) * BLOCK).min(n) {
            // Branch-free: a non-finite reading changes neither extreme.
            let v = value(i);
            let finite = v.is_finite();
            lo = if finite && v < lo { v } else { lo };
            hi = if finite && v > hi { v } else { hi };
        }
        low.push(lo);
        high.push(hi);
    }
    (low, high)
}

/// The median absolute deviation of `sorted` (ascending, finite) from its element `mid = n / 2`:
/// the element of rank `mid` among the |s − median|, as a selection over all of them would give.
///
/// The deviations below the median, read downwards, and those from the median up are each
/// ascending, so this is the rank-`mid` element of two sorted lists: a binary search, O(log n).
fn sorted_mad(sorted: &[f64], mid: usize) -> f64 {
    let median = sorted[mid];
    let below = |i: usize| (sorted[mid - 1 - i] - median).abs(); // i < mid
    let above = |j: usize| (sorted[mid + j] - median).abs(); // j < n − mid
    let (len_a, len_b) = (mid, sorted.len() - mid);
    let take = mid + 1; // elements up to and including rank `mid`
    // Choose `i` from below and `take − i` from above so that both prefixes fit together.
    let (mut lo, mut hi) = (take.saturating_sub(len_b), take.min(len_a));
    while lo < hi {
        let i = (lo + hi) / 2;
        let j = take - i;
        // Too few from below when the next one below is smaller than the last one above.
        if below(i) < above(j - 1) {
            lo = i + 1;
        } else {
            hi = i;
        }
    }
    let i = lo;
    let j = take - i;
    let last_a = if i > 0 {
        below(i - 1)
    } else {
        f64::NEG_INFINITY
    };
    let last_b = if j > 0 {
        above(j - 1)
    } else {
        f64::NEG_INFINITY
    };
    last_a.max(last_b)
}

fn check_spec(spec: &SpikeSpec) -> Result<(), SpikeError> {
    let invalid = |parameter, value, reason| {
        Err(SpikeError::InvalidParameter {
            parameter,
            value,
            reason,
        })
    };
    if !(spec.window_s.is_finite() && spec.window_s > 0.0) {
        return invalid("window_s", spec.window_s, "must be finite and positive");
    }
    if !(spec.threshold_sigma.is_finite() && spec.threshold_sigma > 0.0) {
        return invalid(
            "threshold_sigma",
            spec.threshold_sigma,
            "must be finite and positive",
        );
    }
    if !(spec.min_spike_nt.is_finite() && spec.min_spike_nt >= 0.0) {
        return invalid(
            "min_spike_nt",
            spec.min_spike_nt,
            "must be finite and not negative",
        );
    }
    if spec.reference_window_samples < MIN_WINDOW_READINGS {
        return invalid(
            "reference_window_samples",
            spec.reference_window_samples as f64,
            "must be at least 3",
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::ProbeStream;

    fn stream(values: &[f64]) -> VectorStream {
        VectorStream {
            time_s: (0..values.len()).map(|i| 0.04 * i as f64).collect(),
            probes: vec![ProbeStream {
                name: "a".into(),
                position_m: [0.0; 3],
                field_nt: values.iter().map(|&v| [v, -12_000.0, 20_000.0]).collect(),
                temperature_c: None,
            }],
        }
    }

    /// Deterministic ±0.5 nT noise about `level`.
    fn noisy(n: usize, level: f64) -> Vec<f64> {
        (0..n)
            .map(|i| level + 0.5 * (((i * 7919) % 13) as f64 / 6.0 - 1.0))
            .collect()
    }

    #[test]
    fn an_isolated_spike_is_flagged_and_nothing_else() {
        let mut values = noisy(500, 48_000.0);
        values[200] += 400.0;
        values[201] -= 300.0;
        let flags = vector_spikes(&stream(&values), &SpikeSpec::default()).unwrap();
        let flagged: Vec<usize> = (0..500).filter(|&i| flags[i]).collect();
        assert_eq!(flagged, vec![200, 201]);
    }

    #[test]
    fn ramps_steps_and_slow_drift_are_not_spikes() {
        // 1000 nT/s ramp, then a 300 nT step, then a drift: monotone, so the centred median
        // follows exactly.
        let values: Vec<f64> = (0..1000)
            .map(|i| {
                let t = 0.04 * i as f64;
                match i {
                    0..300 => 40_000.0 + 1000.0 * t,
                    300..600 => 45_000.0,
                    _ => 45_300.0 + 0.5 * t,
                }
            })
            .collect();
        let flags = vector_spikes(&stream(&values), &SpikeSpec::default()).unwrap();
        assert!(flags.iter().all(|&f| !f));
    }

    #[test]
    fn quantised_quiet_data_are_left_whole() {
        // Two levels 3 nT apart (a coarse ADC): the MAD is 0, but the floor keeps every reading.
        let values: Vec<f64> = (0..400)
            .map(|i| 48_000.0 + 3.0 * (i % 3 == 0) as u8 as f64)
            .collect();
        let flags = vector_spikes(&stream(&values), &SpikeSpec::default()).unwrap();
        assert!(flags.iter().all(|&f| !f));
    }

    #[test]
    fn disabled_rejects_nothing_and_bad_parameters_are_named() {
        let mut values = noisy(100, 48_000.0);
        values[50] += 900.0;
        let off = SpikeSpec {
            enabled: false,
            ..SpikeSpec::default()
        };
        assert!(
            vector_spikes(&stream(&values), &off)
                .unwrap()
                .iter()
                .all(|&f| !f)
        );
        let bad = SpikeSpec {
            window_s: 0.0,
            ..SpikeSpec::default()
        };
        let err = vector_spikes(&stream(&values), &bad).unwrap_err();
        assert!(
            err.to_string().contains("plateaus.spikes.window_s"),
            "{err}"
        );
        let mut ragged = stream(&values);
        ragged.probes[0].field_nt.pop();
        assert!(matches!(
            vector_spikes(&ragged, &SpikeSpec::default()),
            Err(SpikeError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn reference_spikes_are_removed_with_their_times() {
        let field_nt: Vec<f64> = (0..60)
            .map(|i| 50_000.0 + 0.3 * i as f64 + if i == 30 { -600.0 } else { 0.0 })
            .collect();
        let reference = ReferenceStream {
            time_s: (0..60).map(|i| 2.0 * i as f64).collect(),
            field_nt,
        };
        let (cleaned, removed) =
            without_reference_spikes(&reference, &SpikeSpec::default()).unwrap();
        assert_eq!(removed, 1);
        assert_eq!(cleaned.time_s.len(), 59);
        assert!(!cleaned.time_s.contains(&60.0));
    }

    /// The test as it was first written: every window's readings sorted, the MAD by selection.
    fn reference_flags(values: &[f64], windows: &[(usize, usize)], spec: &SpikeSpec) -> Vec<bool> {
        windows
            .iter()
            .zip(values)
            .map(|(&(a, b), &x)| {
                let mut sorted: Vec<f64> = values[a..b]
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .collect();
                sorted.sort_unstable_by(f64::total_cmp);
                let n = sorted.len();
                if !x.is_finite() || n < MIN_WINDOW_READINGS {
                    return false;
                }
                let median = sorted[n / 2];
                let deviation = (x - median).abs();
                if deviation <= spec.min_spike_nt {
                    return false;
                }
                let mut deviations: Vec<f64> = sorted.iter().map(|v| (v - median).abs()).collect();
                let mid = deviations.len() / 2;
                let mad = *deviations.select_nth_unstable_by(mid, f64::total_cmp).1;
                deviation > spec.threshold_sigma * MAD_TO_SIGMA * mad
            })
            .collect()
    }

    /// A deterministic generator (SplitMix64) for the comparisons below.
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn the_mad_from_the_sorted_window_is_the_selected_one() {
        let mut state = 7;
        for n in 1..300 {
            // Coarse values give ties, fine ones none; a few repeated exactly.
            let coarse = n % 3 == 0;
            let mut sorted: Vec<f64> = (0..n)
                .map(|_| {
                    let u = uniform(&mut state) * 20.0 - 10.0;
                    if coarse { u.round() } else { u }
                })
                .collect();
            sorted.sort_unstable_by(f64::total_cmp);
            let mid = n / 2;
            let median = sorted[mid];
            let mut deviations: Vec<f64> = sorted.iter().map(|v| (v - median).abs()).collect();
            let selected = *deviations.select_nth_unstable_by(mid, f64::total_cmp).1;
            assert_eq!(
                sorted_mad(&sorted, mid).to_bits(),
                selected.to_bits(),
                "n = {n}"
            );
        }
    }

    #[test]
    fn flags_are_those_of_sorting_every_window() {
        // Quiet stretches, ramps, steps, quantised levels, spikes of every size around the
        // thresholds and non-finite readings, at several window lengths.
        let mut state = 11;
        let n = 6000;
        let values: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * 0.04;
                let base = match (i / 700) % 4 {
                    0 => 48_000.0 + 0.3 * (uniform(&mut state) - 0.5),
                    1 => 48_000.0 + 400.0 * (t % 28.0),
                    2 => 47_990.0 + 3.0 * ((i % 3) == 0) as u8 as f64,
                    _ => 48_100.0 + 4.0 * (uniform(&mut state) - 0.5),
                };
                let r = uniform(&mut state);
                if r < 0.01 {
                    f64::NAN
                } else if r < 0.05 {
                    base + 60.0 * (uniform(&mut state) - 0.5)
                } else {
                    base
                }
            })
            .collect();
        let time_s: Vec<f64> = (0..n).map(|i| i as f64 * 0.04).collect();
        for (window_s, floor) in [(0.1, 5.0), (1.0, 5.0), (1.0, 0.0), (4.0, 2.0)] {
            let spec = SpikeSpec {
                window_s,
                min_spike_nt: floor,
                ..SpikeSpec::default()
            };
            let windows = time_windows(&time_s, 0.5 * window_s);
            let mut flags = vec![false; n];
            Hampel::new(&spec).flag(|i| values[i], &windows, &mut flags);
            let expected = reference_flags(&values, &windows, &spec);
            assert!(expected.iter().filter(|&&f| f).count() > 10);
            assert_eq!(flags, expected, "window {window_s} s, floor {floor} nT");
        }
    }
}
