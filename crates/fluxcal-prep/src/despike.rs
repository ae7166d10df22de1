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
/// Cost: O(N·w) per component in the worst case, O(N·log w) when readings are quiet (w readings
/// per window).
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
    // One series (probe × component) per task; OR-ing the flags in any order gives the same mask.
    let series: Vec<(usize, usize)> = (0..vector.probes.len())
        .flat_map(|p| (0..3).map(move |c| (p, c)))
        .collect();
    let flags = series
        .par_iter()
        .map(|&(p, c)| {
            let mut flags = vec![false; n];
            let probe = &vector.probes[p];
            Hampel::new(spec).flag(|i| probe.field_nt[i][c], &windows, &mut flags);
            flags
        })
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

/// The Hampel test over one series, with a sorted sliding window of its finite readings.
struct Hampel {
    threshold_sigma: f64,
    min_spike_nt: f64,
    sorted: Vec<f64>,
    deviations: Vec<f64>,
}

impl Hampel {
    fn new(spec: &SpikeSpec) -> Self {
        Hampel {
            threshold_sigma: spec.threshold_sigma,
            min_spike_nt: spec.min_spike_nt,
            sorted: Vec::new(),
            deviations: Vec::new(),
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
        self.sorted.clear();
        let (mut lo, mut hi) = (0, 0);
        for (i, &(a, b)) in windows.iter().enumerate() {
            while hi < b {
                self.insert(value(hi));
                hi += 1;
            }
            while lo < a {
                self.remove(value(lo));
                lo += 1;
            }
            let x = value(i);
            if x.is_finite() && self.is_spike(x) {
                flags[i] = true;
            }
        }
    }

    fn is_spike(&mut self, x: f64) -> bool {
        let n = self.sorted.len();
        if n < MIN_WINDOW_READINGS {
            return false;
        }
        let median = self.sorted[n / 2];
        let deviation = (x - median).abs();
        // Cheap exit first: most readings are within the floor, and then the MAD is not needed.
        if deviation <= self.min_spike_nt {
            return false;
        }
        self.deviations.clear();
        self.deviations
            .extend(self.sorted.iter().map(|v| (v - median).abs()));
        let mid = self.deviations.len() / 2;
        let mad = *self
            .deviations
            .select_nth_unstable_by(mid, f64::total_cmp)
            .1;
        deviation > self.threshold_sigma * MAD_TO_SIGMA * mad
    }

    fn insert(&mut self, x: f64) {
        if x.is_finite() {
            let at = self.sorted.partition_point(|v| v.total_cmp(&x).is_lt());
            self.sorted.insert(at, x);
        }
    }

    fn remove(&mut self, x: f64) {
        if x.is_finite() {
            let at = self.sorted.partition_point(|v| v.total_cmp(&x).is_lt());
            if self.sorted.get(at) == Some(&x) {
                self.sorted.remove(at);
            }
        }
    }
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
}
