//! Time alignment: the scalar reference brought to the vector time stamps, and the estimate of the
//! clock offset between the two loggers.
//!
//! Clock convention (the one of [`TimingSpec::clock_offset_s`]): a reference sample stamped `t_ref`
//! was taken at vector time `t_ref − clock_offset_s`. Equivalently, the vector sample at `t` sees
//! the reference at reference-clock time `t + clock_offset_s`.

mod offset;

pub use offset::{ClockOffsetError, ClockOffsetEstimate, estimate_clock_offset, golden_minimum};

use crate::session::ReferenceStream;
use crate::spec::TimingSpec;

/// Why the inputs of the time alignment cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TimeAlignError {
    /// A stream's time and value columns differ in length.
    #[error("{stream}: {times} time stamps but {values} values; every time stamp needs one value")]
    LengthMismatch {
        /// Which stream ("reference", "vector", "modulus").
        stream: &'static str,
        /// Number of time stamps.
        times: usize,
        /// Number of values.
        values: usize,
    },
    /// A time stamp is NaN or infinite.
    #[error("{stream}: time stamp at index {index} is not finite")]
    NonFiniteTime {
        /// Which stream.
        stream: &'static str,
        /// Index of the offending sample.
        index: usize,
    },
    /// A value is NaN or infinite.
    #[error("{stream}: value at index {index} is not finite; remove or repair the sample")]
    NonFiniteValue {
        /// Which stream.
        stream: &'static str,
        /// Index of the offending sample.
        index: usize,
    },
    /// Time stamps must be strictly increasing.
    #[error(
        "{stream}: time stamps are not strictly increasing at index {index}; sort the file or remove duplicates"
    )]
    NotIncreasing {
        /// Which stream.
        stream: &'static str,
        /// Index of the first sample not later than its predecessor.
        index: usize,
    },
    /// A timing parameter is out of range.
    #[error("timing parameter `{parameter}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// The parameter's name, as in the session file.
        parameter: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
}

/// What the alignment did with one vector sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SampleAlignment {
    /// The sample has a reference value.
    Kept {
        /// Reference total field linearly interpolated at the sample's time, nT.
        reference_nt: f64,
        /// Index `k` of the reference interval `[t_k, t_{k+1}]` (reference sample indices) the
        /// sample falls in. Samples of one interval share the noise of the same two reference
        /// epochs: use it as the cluster id of a cluster-robust covariance.
        interval: u32,
    },
    /// Before the first or after the last (shifted) reference sample: no extrapolation.
    OutsideReference,
    /// Inside a reference interval longer than `max_reference_gap_s`.
    AcrossGap,
}

/// The reference brought to the vector time stamps, one entry per vector sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Aligned {
    /// Per vector sample, in order.
    pub samples: Vec<SampleAlignment>,
    /// The clock offset used, s (see the module doc for its sign).
    pub clock_offset_s: f64,
    /// Vector samples outside the reference's time span.
    pub dropped_outside_reference: usize,
    /// Vector samples inside a reference gap longer than `max_reference_gap_s`.
    pub dropped_reference_gap: usize,
}

impl Aligned {
    /// Number of vector samples that have a reference value.
    pub fn kept(&self) -> usize {
        self.samples.len() - self.dropped_outside_reference - self.dropped_reference_gap
    }

    /// The interpolated reference of vector sample `index`, nT, if it has one.
    pub fn reference_nt(&self, index: usize) -> Option<f64> {
        match self.samples.get(index)? {
            SampleAlignment::Kept { reference_nt, .. } => Some(*reference_nt),
            _ => None,
        }
    }

    /// The reference interval (cluster id) of vector sample `index`, if it has a reference value.
    pub fn interval(&self, index: usize) -> Option<u32> {
        match self.samples.get(index)? {
            SampleAlignment::Kept { interval, .. } => Some(*interval),
            _ => None,
        }
    }
}

/// Brings the reference to the vector time stamps by linear interpolation on the reference's own
/// time base, shifted by `timing.clock_offset_s`.
///
/// Vector samples before the first or after the last shifted reference epoch are dropped (no
/// extrapolation), and so are those inside a reference interval longer than
/// `timing.max_reference_gap_s`. A sample exactly on a reference epoch gets that epoch's value.
/// `vector_time_s` need not be sorted, only finite. A reference with fewer than two samples leaves
/// every vector sample outside its span.
///
/// Cost: O(N log M) for N vector and M reference samples.
pub fn align_reference(
    vector_time_s: &[f64],
    reference: &ReferenceStream,
    timing: &TimingSpec,
) -> Result<Aligned, TimeAlignError> {
    check_timing(timing)?;
    check_reference(reference)?;
    check_finite_times("vector", vector_time_s)?;

    let mut aligned = Aligned {
        samples: Vec::with_capacity(vector_time_s.len()),
        clock_offset_s: timing.clock_offset_s,
        dropped_outside_reference: 0,
        dropped_reference_gap: 0,
    };
    for &t in vector_time_s {
        // The vector sample at t sees the reference at reference-clock time t + offset.
        let outcome = interpolate(
            reference,
            t + timing.clock_offset_s,
            timing.max_reference_gap_s,
        );
        match outcome {
            SampleAlignment::OutsideReference => aligned.dropped_outside_reference += 1,
            SampleAlignment::AcrossGap => aligned.dropped_reference_gap += 1,
            SampleAlignment::Kept { .. } => {}
        }
        aligned.samples.push(outcome);
    }
    Ok(aligned)
}

/// The reference sample times expressed on the vector clock, s: `t_ref − clock_offset_s`.
pub fn reference_times_on_vector_clock(
    reference: &ReferenceStream,
    clock_offset_s: f64,
) -> impl Iterator<Item = f64> + '_ {
    reference.time_s.iter().map(move |&t| t - clock_offset_s)
}

/// Linear interpolation of the reference at reference-clock time `t_ref_clock_s`.
fn interpolate(reference: &ReferenceStream, t_ref_clock_s: f64, max_gap_s: f64) -> SampleAlignment {
    let times = &reference.time_s;
    let n = times.len();
    if n < 2 || t_ref_clock_s < times[0] || t_ref_clock_s > times[n - 1] {
        return SampleAlignment::OutsideReference;
    }
    // k = the last epoch not later than t, kept inside 0..n-1 so that [t_k, t_{k+1}] exists.
    let k = (times.partition_point(|&tr| tr <= t_ref_clock_s) - 1).min(n - 2);
    let (t0, t1) = (times[k], times[k + 1]);
    if t1 - t0 > max_gap_s {
        return SampleAlignment::AcrossGap;
    }
    let (f0, f1) = (reference.field_nt[k], reference.field_nt[k + 1]);
    let fraction = (t_ref_clock_s - t0) / (t1 - t0);
    SampleAlignment::Kept {
        reference_nt: f0 + fraction * (f1 - f0),
        // check_reference bounds the length, so k fits.
        interval: k as u32,
    }
}

fn check_timing(timing: &TimingSpec) -> Result<(), TimeAlignError> {
    if !timing.clock_offset_s.is_finite() {
        return Err(TimeAlignError::InvalidParameter {
            parameter: "clock_offset_s",
            value: timing.clock_offset_s,
            reason: "must be a finite number of seconds",
        });
    }
    // +inf (no gap limit) is allowed.
    if timing.max_reference_gap_s.is_nan() || timing.max_reference_gap_s <= 0.0 {
        return Err(TimeAlignError::InvalidParameter {
            parameter: "max_reference_gap_s",
            value: timing.max_reference_gap_s,
            reason: "must be positive (s); use a large value to accept every gap",
        });
    }
    Ok(())
}

/// Checks the reference: equal lengths, finite values, strictly increasing finite times.
pub(crate) fn check_reference(reference: &ReferenceStream) -> Result<(), TimeAlignError> {
    if reference.time_s.len() != reference.field_nt.len() {
        return Err(TimeAlignError::LengthMismatch {
            stream: "reference",
            times: reference.time_s.len(),
            values: reference.field_nt.len(),
        });
    }
    // Interval indices are u32 cluster ids.
    if reference.time_s.len() > u32::MAX as usize {
        return Err(TimeAlignError::InvalidParameter {
            parameter: "reference length",
            value: reference.time_s.len() as f64,
            reason: "more than 2^32 reference samples; split the session",
        });
    }
    check_increasing_times("reference", &reference.time_s)?;
    if let Some(index) = reference.field_nt.iter().position(|f| !f.is_finite()) {
        return Err(TimeAlignError::NonFiniteValue {
            stream: "reference",
            index,
        });
    }
    Ok(())
}

pub(crate) fn check_finite_times(
    stream: &'static str,
    time_s: &[f64],
) -> Result<(), TimeAlignError> {
    match time_s.iter().position(|t| !t.is_finite()) {
        Some(index) => Err(TimeAlignError::NonFiniteTime { stream, index }),
        None => Ok(()),
    }
}

pub(crate) fn check_increasing_times(
    stream: &'static str,
    time_s: &[f64],
) -> Result<(), TimeAlignError> {
    check_finite_times(stream, time_s)?;
    match time_s.windows(2).position(|w| w[1] <= w[0]) {
        Some(i) => Err(TimeAlignError::NotIncreasing {
            stream,
            index: i + 1,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linear_reference() -> ReferenceStream {
        // F(t) = 50000 + 3 t on 0, 2, 4, ..., 20 s.
        let time_s: Vec<f64> = (0..=10).map(|i| 2.0 * i as f64).collect();
        let field_nt = time_s.iter().map(|t| 50_000.0 + 3.0 * t).collect();
        ReferenceStream { time_s, field_nt }
    }

    #[test]
    fn interpolation_is_exact_on_a_linear_reference() {
        let reference = linear_reference();
        let times: Vec<f64> = (0..=200).map(|i| 0.1 * i as f64).collect();
        let aligned = align_reference(&times, &reference, &TimingSpec::default()).unwrap();
        assert_eq!(aligned.kept(), times.len());
        for (i, &t) in times.iter().enumerate() {
            let f = aligned.reference_nt(i).unwrap();
            assert!((f - (50_000.0 + 3.0 * t)).abs() < 1e-9, "t = {t}: {f}");
        }
        // The last epoch belongs to the last interval.
        assert_eq!(aligned.interval(times.len() - 1), Some(9));
        assert_eq!(aligned.interval(0), Some(0));
        assert_eq!(aligned.interval(25), Some(1)); // t = 2.5 s
    }

    #[test]
    fn offset_sign_follows_the_spec() {
        // Reference stamped t_ref was taken at vector time t_ref - offset: with offset = 2 s the
        // vector sample at t = 0 sees the reference stamped 2 s, i.e. F = 50006.
        let reference = linear_reference();
        let timing = TimingSpec {
            clock_offset_s: 2.0,
            ..TimingSpec::default()
        };
        let aligned = align_reference(&[0.0, 18.0, 18.5], &reference, &timing).unwrap();
        assert!((aligned.reference_nt(0).unwrap() - 50_006.0).abs() < 1e-9);
        assert!((aligned.reference_nt(1).unwrap() - 50_060.0).abs() < 1e-9);
        assert_eq!(aligned.samples[2], SampleAlignment::OutsideReference);
    }

    #[test]
    fn drops_are_counted_by_reason() {
        let reference = ReferenceStream {
            time_s: vec![0.0, 2.0, 4.0, 20.0, 22.0],
            field_nt: vec![1.0; 5],
        };
        let timing = TimingSpec {
            max_reference_gap_s: 10.0,
            ..TimingSpec::default()
        };
        let times = [-1.0, 0.0, 3.0, 4.0, 5.0, 19.9, 20.0, 22.0, 22.1];
        let aligned = align_reference(&times, &reference, &timing).unwrap();
        assert_eq!(aligned.dropped_outside_reference, 2);
        // 4.0 sits on an epoch whose right interval is the gap: it is dropped with the gap.
        assert_eq!(aligned.dropped_reference_gap, 3);
        assert_eq!(aligned.kept(), 4);
    }

    #[test]
    fn degenerate_inputs_give_errors_or_empty_results() {
        let timing = TimingSpec::default();
        let empty = ReferenceStream::default();
        let aligned = align_reference(&[0.0, 1.0], &empty, &timing).unwrap();
        assert_eq!(aligned.dropped_outside_reference, 2);
        let single = ReferenceStream {
            time_s: vec![0.0],
            field_nt: vec![1.0],
        };
        assert_eq!(align_reference(&[0.0], &single, &timing).unwrap().kept(), 0);
        assert!(
            align_reference(&[], &linear_reference(), &timing)
                .unwrap()
                .samples
                .is_empty()
        );

        let unsorted = ReferenceStream {
            time_s: vec![0.0, 2.0, 1.0],
            field_nt: vec![1.0; 3],
        };
        assert_eq!(
            align_reference(&[0.0], &unsorted, &timing),
            Err(TimeAlignError::NotIncreasing {
                stream: "reference",
                index: 2
            })
        );
        let short = ReferenceStream {
            time_s: vec![0.0, 2.0],
            field_nt: vec![1.0],
        };
        assert!(matches!(
            align_reference(&[0.0], &short, &timing),
            Err(TimeAlignError::LengthMismatch { .. })
        ));
        assert!(matches!(
            align_reference(&[f64::NAN], &linear_reference(), &timing),
            Err(TimeAlignError::NonFiniteTime {
                stream: "vector",
                index: 0
            })
        ));
        let bad_gap = TimingSpec {
            max_reference_gap_s: f64::NAN,
            ..timing
        };
        assert!(matches!(
            align_reference(&[0.0], &linear_reference(), &bad_gap),
            Err(TimeAlignError::InvalidParameter {
                parameter: "max_reference_gap_s",
                ..
            })
        ));
    }
}
