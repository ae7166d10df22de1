//! Input validation, once, at the edge: the numerical code takes a [`Data`] and never re-checks.

use std::borrow::Cow;

use crate::error::SolveError;
use crate::par::map_chunks;
use crate::types::{Reference, Samples};

/// Larger components are not a magnetometer reading (1e12 nT = 1000 T) and their squares would
/// lose the arithmetic's headroom.
pub(crate) const MAX_ABS_NT: f64 = fluxcal_model::MAX_READING_NT;

/// Validated samples: finite, in range, references positive, lengths consistent.
pub(crate) struct Data<'a> {
    pub bm: &'a [[f64; 3]],
    /// `B0(n)`, one per sample (borrowed for a per-sample reference).
    pub b0: Cow<'a, [f64]>,
    pub cluster: Option<&'a [u32]>,
    /// The probe's temperature per sample, °C, when given (length checked).
    #[allow(dead_code)] // read by the temperature-dependent model
    pub temperature_c: Option<&'a [f64]>,
}

impl Data<'_> {
    pub fn len(&self) -> usize {
        self.bm.len()
    }
}

pub(crate) fn validate<'a>(samples: &Samples<'a>) -> Result<Data<'a>, SolveError> {
    let n = samples.vector_nt.len();
    // One cheap test per sample (NaN fails `<=`); the error is worked out only on failure.
    let vectors = samples.vector_nt;
    let bad = map_chunks(vectors.len(), |range| {
        vectors[range.clone()]
            .iter()
            .position(|v| {
                !(v[0].abs() <= MAX_ABS_NT && v[1].abs() <= MAX_ABS_NT && v[2].abs() <= MAX_ABS_NT)
            })
            .map(|k| range.start + k)
    })
    .into_iter()
    .flatten()
    .next();
    if let Some(index) = bad {
        for (c, &x) in samples.vector_nt[index].iter().enumerate() {
            let what = format!("vector {}", ["x", "y", "z"][c]);
            if !x.is_finite() {
                return Err(SolveError::NonFiniteSample { index, what });
            }
            if x.abs() > MAX_ABS_NT {
                return Err(SolveError::SampleOutOfRange {
                    index,
                    what,
                    value_nt: x,
                    limit_nt: MAX_ABS_NT,
                });
            }
        }
    }
    let check_ref = |index: usize, x: f64| -> Result<(), SolveError> {
        if !x.is_finite() {
            return Err(SolveError::NonFiniteSample {
                index,
                what: "reference".into(),
            });
        }
        if x <= 0.0 {
            return Err(SolveError::NonPositiveReference { index, value_nt: x });
        }
        if x > MAX_ABS_NT {
            return Err(SolveError::SampleOutOfRange {
                index,
                what: "reference".into(),
                value_nt: x,
                limit_nt: MAX_ABS_NT,
            });
        }
        Ok(())
    };
    let b0 = match samples.reference {
        Reference::PerSample(r) => {
            if r.len() != n {
                return Err(SolveError::LengthMismatch {
                    what: "reference".into(),
                    expected: n,
                    found: r.len(),
                });
            }
            for (i, &x) in r.iter().enumerate() {
                check_ref(i, x)?;
            }
            Cow::Borrowed(r)
        }
        Reference::Constant(x) => {
            check_ref(0, x)?;
            Cow::Owned(vec![x; n])
        }
    };
    if let Some(c) = samples.cluster
        && c.len() != n
    {
        return Err(SolveError::LengthMismatch {
            what: "cluster".into(),
            expected: n,
            found: c.len(),
        });
    }
    if let Some(t) = samples.temperature_c
        && t.len() != n
    {
        return Err(SolveError::LengthMismatch {
            what: "temperature".into(),
            expected: n,
            found: t.len(),
        });
    }
    if let Some((axis, value_nt)) = dead_channel(samples.vector_nt) {
        return Err(SolveError::DeadChannel { axis, value_nt });
    }
    Ok(Data {
        bm: samples.vector_nt,
        b0,
        cluster: samples.cluster,
        temperature_c: samples.temperature_c,
    })
}

/// The first axis whose reading is the same at every one of at least ten samples (fewer are
/// refused as too few anyway): no real
/// sensor turned through attitudes reads a bit-identical component, a dead channel does.
fn dead_channel(vectors: &[[f64; 3]]) -> Option<(usize, f64)> {
    let first = vectors.first()?;
    if vectors.len() < crate::gate::MIN_SAMPLES {
        return None;
    }
    (0..3).find_map(|axis| {
        let value = first[axis];
        vectors
            .iter()
            .all(|v| v[axis].to_bits() == value.to_bits())
            .then_some((axis, value))
            // A ring about this axis (noise-free, coplanar) also holds it constant, but keeps the
            // other two on a circle; a dead channel's partners move over the sphere.
            .filter(|_| {
                let radius = |v: &[f64; 3]| {
                    (0..3)
                        .filter(|&c| c != axis)
                        .map(|c| v[c] * v[c])
                        .sum::<f64>()
                        .sqrt()
                };
                let (lo, hi) = vectors
                    .iter()
                    .map(radius)
                    .fold((f64::INFINITY, 0.0_f64), |(lo, hi), r| {
                        (lo.min(r), hi.max(r))
                    });
                hi - lo > 0.2 * hi
            })
    })
}

/// The median `|Bm|` (NaN for no samples).
pub(crate) fn median_magnitude(data: &Data) -> f64 {
    let mut mags: Vec<f64> = data.bm.iter().map(fluxcal_model::linalg::norm).collect();
    median(&mut mags)
}

pub(crate) use fluxcal_model::median;

/// Most values a spaced median looks at: the gate and the plausibility limits need the field's
/// scale, not its exact median, and a full copy and selection would cost ~0.5 ms per 10⁵ samples.
pub(crate) const MEDIAN_SAMPLES: usize = 8191;

/// The median of at most [`MEDIAN_SAMPLES`] evenly spaced values (all of them when fewer).
pub(crate) fn spaced_median(values: &[f64]) -> f64 {
    let step = values.len().div_ceil(MEDIAN_SAMPLES).max(1);
    let mut picked: Vec<f64> = values.iter().step_by(step).copied().collect();
    median(&mut picked)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_inputs_are_named() {
        let v = [[1.0, 2.0, f64::NAN]];
        let s = Samples {
            vector_nt: &v,
            reference: Reference::Constant(1.0),
            cluster: None,
            temperature_c: None,
        };
        assert!(matches!(
            validate(&s),
            Err(SolveError::NonFiniteSample { index: 0, .. })
        ));
        let v = [[1.0, 2.0, 3.0]];
        let s = Samples {
            vector_nt: &v,
            reference: Reference::PerSample(&[]),
            cluster: None,
            temperature_c: None,
        };
        assert!(matches!(
            validate(&s),
            Err(SolveError::LengthMismatch { .. })
        ));
        let s = Samples {
            vector_nt: &v,
            reference: Reference::Constant(-1.0),
            cluster: None,
            temperature_c: None,
        };
        assert!(matches!(
            validate(&s),
            Err(SolveError::NonPositiveReference { .. })
        ));
        let v = [[1e300, 2.0, 3.0]];
        let s = Samples {
            vector_nt: &v,
            reference: Reference::Constant(1.0),
            cluster: None,
            temperature_c: None,
        };
        assert!(matches!(
            validate(&s),
            Err(SolveError::SampleOutOfRange { .. })
        ));
    }
}
