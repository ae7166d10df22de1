//! Paired samples from columns, as a survey program holds them: one slice per component and one
//! for the reference total field.

use fluxcal_solve::{Fit, FitOptions, Reference, Samples, SolveError, fit};

/// The (x, y, z) triples of three component columns, nT. Columns of different lengths are
/// refused (the y or z column named against the x column).
pub fn vector_from_columns(
    x_nt: &[f64],
    y_nt: &[f64],
    z_nt: &[f64],
) -> Result<Vec<[f64; 3]>, SolveError> {
    for (what, column) in [("y column", y_nt), ("z column", z_nt)] {
        if column.len() != x_nt.len() {
            return Err(SolveError::LengthMismatch {
                what: what.into(),
                expected: x_nt.len(),
                found: column.len(),
            });
        }
    }
    Ok(x_nt
        .iter()
        .zip(y_nt)
        .zip(z_nt)
        .map(|((&x, &y), &z)| [x, y, z])
        .collect())
}

/// Fits one probe from columns: its x, y and z readings and the reference total field `f_nt`
/// at the same instants, nT, one entry per sample ([`fit`] on [`vector_from_columns`]).
///
/// ```
/// use fluxcal::{ErrorModel, FitOptions, fit_columns};
/// let truth = ErrorModel { scale: [1.01, 0.99, 1.0], theta: [0.01, 0.0, -0.01], offset: [50.0, -20.0, 10.0] };
/// let (mut x, mut y, mut z, mut f) = (vec![], vec![], vec![], vec![]);
/// for i in 0..4 {
///     for j in 0..8 {
///         let (a1, a2) = ((-60.0 + 40.0 * i as f64).to_radians(), (45.0 * j as f64).to_radians());
///         let bm = truth.measure(&[5e4 * a1.cos() * a2.cos(), 5e4 * a1.cos() * a2.sin(), 5e4 * a1.sin()]);
///         x.push(bm[0]); y.push(bm[1]); z.push(bm[2]); f.push(5e4);
///     }
/// }
/// let result = fit_columns(&x, &y, &z, &f, &FitOptions::default()).expect("well-spread attitudes");
/// assert!((result.model.offset[0] - 50.0).abs() < 1e-6);
/// ```
pub fn fit_columns(
    x_nt: &[f64],
    y_nt: &[f64],
    z_nt: &[f64],
    f_nt: &[f64],
    options: &FitOptions,
) -> Result<Fit, SolveError> {
    let vector_nt = vector_from_columns(x_nt, y_nt, z_nt)?;
    let samples = Samples {
        vector_nt: &vector_nt,
        reference: Reference::PerSample(f_nt),
        cluster: None,
        temperature_c: None,
    };
    fit(&samples, options)
}

/// The value of a reference column whose every entry is the same (bit for bit), if it is one:
/// such a column is one known field and is fitted as [`Reference::Constant`] (docs/mems.md).
pub fn constant_column(reference: &[f64]) -> Option<f64> {
    let first = *reference.first()?;
    reference
        .iter()
        .all(|&r| r.to_bits() == first.to_bits())
        .then_some(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_of_different_lengths_are_refused() {
        let short = vector_from_columns(&[1.0, 2.0], &[1.0], &[1.0, 2.0]);
        assert!(matches!(
            short,
            Err(SolveError::LengthMismatch {
                expected: 2,
                found: 1,
                ..
            })
        ));
        let f = fit_columns(
            &[1.0; 3],
            &[1.0; 3],
            &[1.0; 3],
            &[1.0; 2],
            &FitOptions::default(),
        );
        assert!(matches!(
            f,
            Err(SolveError::LengthMismatch { found: 2, .. })
        ));
        assert_eq!(
            vector_from_columns(&[1.0, 4.0], &[2.0, 5.0], &[3.0, 6.0]).unwrap(),
            vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
        );
    }
}
