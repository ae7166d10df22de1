//! The clock check of a session without plateaus (`All` mode, a continuous rotation), where the
//! plateau refit of [`crate::clock_check`] cannot run: a declared clock offset that leaves a large
//! part of the vector record outside the reference's span (300 s wrong on a 600 s session drops
//! half the data) is named, with the offset that centres the two records.

use fluxcal_prep::{PrepareReport, Session, TimingSpec, significant};

/// Vector samples outside the reference above this fraction are named (a reference that starts a
/// little late or ends a little early drops a few per cent).
pub const MAX_OUTSIDE_FRACTION: f64 = 0.1;

/// A warning when the declared offset leaves more than [`MAX_OUTSIDE_FRACTION`] of the vector
/// samples outside the reference and the offset that centres the two records would leave at most
/// half as many outside.
pub fn overlap_warning(
    session: &Session,
    timing: &TimingSpec,
    report: &PrepareReport,
) -> Option<String> {
    let reference = session.reference.as_ref()?;
    let (v, r) = (&session.vector.time_s, &reference.time_s);
    let (v0, v1, r0, r1) = (*v.first()?, *v.last()?, *r.first()?, *r.last()?);
    let read = report.samples_read.max(1) as f64;
    let outside = report.dropped_outside_reference as f64 / read;
    if outside <= MAX_OUTSIDE_FRACTION {
        return None;
    }
    // A reference sample stamped t_ref is at vector time t_ref − offset.
    let centred_s = 0.5 * (r0 + r1) - 0.5 * (v0 + v1);
    let inside = |offset_s: f64| {
        let (lo, hi) = (r0 - offset_s, r1 - offset_s);
        v.iter().filter(|&&t| t >= lo && t <= hi).count() as f64 / v.len() as f64
    };
    let outside_centred = 1.0 - inside(centred_s);
    (outside_centred <= 0.5 * outside).then(|| {
        format!(
            "timing.clock_offset_s = {} s leaves {}% of the vector samples outside the reference, \
             {} s would leave {}%: check the clock offset (the session has no plateaus to check it by)",
            significant(timing.clock_offset_s, 6),
            significant(100.0 * outside, 2),
            significant(centred_s, 3),
            significant(100.0 * outside_centred, 2)
        )
    })
}
