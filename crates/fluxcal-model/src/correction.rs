//! The inverse model as one affine map, precomputed for batches: `Bt = C bm − o`.

use crate::error::ModelError;
use crate::mat3::{Mat3, Vec3, mat_mul, mat_vec};
use crate::model::ErrorModel;
use crate::rotation::Rotation;

/// A probe's correction: one 3×3 matrix `C` and one offset `o` (nT), `correct(bm) = C bm − o`.
///
/// For an error model `C = L`, `o = b` (Eq. 6); followed by a rotation `R` into a common frame
/// `C = R L`, `o = R b`, so that `R (L bm − b) = C bm − o`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correction {
    matrix: Mat3,
    offset: Vec3,
}

impl Correction {
    /// The inverse of `model`: `Bt = L bm − b`.
    pub fn of_model(model: &ErrorModel) -> Self {
        Correction {
            matrix: model.correction_matrix(),
            offset: model.offset,
        }
    }

    /// This correction followed by `rotation`: `R (C bm − o) = (R C) bm − R o`.
    pub fn then_rotate(&self, rotation: &Rotation) -> Self {
        let r = rotation.matrix();
        Correction {
            matrix: mat_mul(r, &self.matrix),
            offset: mat_vec(r, &self.offset),
        }
    }

    /// The matrix `C`, row-major.
    pub fn matrix(&self) -> &Mat3 {
        &self.matrix
    }

    /// The offset `o`, nT.
    pub fn offset(&self) -> &Vec3 {
        &self.offset
    }

    /// The corrected field of one reading `bm` (nT), nT.
    #[inline]
    pub fn apply(&self, bm: &Vec3) -> Vec3 {
        let w = mat_vec(&self.matrix, bm);
        [
            w[0] - self.offset[0],
            w[1] - self.offset[1],
            w[2] - self.offset[2],
        ]
    }

    /// Corrects a batch: `output[k] = apply(input[k])`. Slices of different lengths are refused
    /// and nothing is written. No allocation: this is the hot path of `fluxcal apply`.
    pub fn apply_into(&self, input: &[Vec3], output: &mut [Vec3]) -> Result<(), ModelError> {
        if input.len() != output.len() {
            return Err(ModelError::LengthMismatch {
                input: input.len(),
                output: output.len(),
            });
        }
        for (o, bm) in output.iter_mut().zip(input) {
            *o = self.apply(bm);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_is_the_inverse_model_and_lengths_are_checked() {
        let m = ErrorModel {
            scale: [1.00566, 0.999516, 1.002954],
            theta: [0.026, -0.0014, 0.0035],
            offset: [130.242, 45.845, 20.39],
        };
        let bt = [[31_000.0, -12_000.0, 40_500.0], [-5.0, 48_000.0, 100.0]];
        let bm = bt.map(|b| m.measure(&b));
        let c = Correction::of_model(&m);
        let mut out = [[0.0; 3]; 2];
        c.apply_into(&bm, &mut out).unwrap();
        for (got, want) in out.iter().zip(&bt) {
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-9, "{got:?} vs {want:?}");
            }
        }
        let mut short = [[7.0; 3]; 1];
        assert_eq!(
            c.apply_into(&bm, &mut short),
            Err(ModelError::LengthMismatch {
                input: 2,
                output: 1
            })
        );
        assert_eq!(short, [[7.0; 3]; 1], "nothing is written on a mismatch");
        // A quarter turn about z after the correction.
        let r = Rotation::about_z(std::f64::consts::FRAC_PI_2);
        let turned = c.then_rotate(&r).apply(&bm[0]);
        let want = r.apply(&c.apply(&bm[0]));
        for k in 0..3 {
            assert!((turned[k] - want[k]).abs() < 1e-9);
        }
    }
}
