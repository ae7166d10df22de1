//! Applying a calibration to readings: `B_common = R (L Bm − b)`.

use fluxcal_model::linalg::mat_vec;
use fluxcal_model::{Mat3, Vec3};

use crate::schema::SensorCalibration;

/// A probe's correction, precomputed for the hot loop: one 3×3 matrix and one offset.
///
/// `correct(bm) = R (L bm − b) = (R L) bm − R b`, with `R` the alignment (identity when absent).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corrector {
    matrix: Mat3,
    offset: Vec3,
}

impl Corrector {
    /// The corrector of one calibration entry (assumed validated, as [`crate::CalibrationFile::load`] does).
    pub fn new(cal: &SensorCalibration) -> Self {
        let l = cal.error_model().correction_matrix();
        let r = cal
            .alignment
            .unwrap_or([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        Corrector {
            matrix: fluxcal_model::linalg::mat_mul(&r, &l),
            offset: mat_vec(&r, &cal.offset),
        }
    }

    /// The corrected field in the common frame, nT.
    #[inline]
    pub fn correct(&self, bm: &Vec3) -> Vec3 {
        let w = mat_vec(&self.matrix, bm);
        [
            w[0] - self.offset[0],
            w[1] - self.offset[1],
            w[2] - self.offset[2],
        ]
    }

    /// Corrects a batch into `out` (same length; extra entries of the longer slice are left alone).
    pub fn correct_into(&self, readings_nt: &[Vec3], out: &mut [Vec3]) {
        for (o, bm) in out.iter_mut().zip(readings_nt) {
            *o = self.correct(bm);
        }
    }
}
