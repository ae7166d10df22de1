//! The ten quadric coefficients c1..c10 of Eq. (14)–(15).

use serde::{Deserialize, Serialize};

use crate::mat3::{Mat3, Vec3};

/// The quadric `q(Bm) = c1 Bmx² + c2 Bmy² + c3 Bmz² + c4 BmxBmy + c5 BmxBmz + c6 BmyBmz
/// + c7 Bmx + c8 Bmy + c9 Bmz + c10` of Eq. (14); for a sensor's model `q(Bm) = |Bt|²` (nT²).
///
/// `c` is stored 0-based: `c[0]` is the paper's c1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quadric {
    /// The coefficients c1..c10 (`c[0]` = c1), in nT-based units that make each term nT².
    pub c: [f64; 10],
}

impl Quadric {
    /// The ten regressors `φ(Bm) = [Bmx², Bmy², Bmz², BmxBmy, BmxBmz, BmyBmz, Bmx, Bmy, Bmz, 1]`.
    #[inline]
    pub fn regressors(bm: &Vec3) -> [f64; 10] {
        let [x, y, z] = *bm;
        [x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, 1.0]
    }

    /// `q(bm) = Σ cᵢ φᵢ(bm)`.
    pub fn eval(&self, bm: &Vec3) -> f64 {
        Self::regressors(bm)
            .iter()
            .zip(&self.c)
            .map(|(f, c)| f * c)
            .sum()
    }

    /// The symmetric matrix `M` of the quadratic part: `q = Bmᵀ M Bm + pᵀ Bm + c10`.
    pub fn quadratic_part(&self) -> Mat3 {
        let c = &self.c;
        [
            [c[0], 0.5 * c[3], 0.5 * c[4]],
            [0.5 * c[3], c[1], 0.5 * c[5]],
            [0.5 * c[4], 0.5 * c[5], c[2]],
        ]
    }

    /// The linear part `p = (c7, c8, c9)`.
    pub fn linear_part(&self) -> Vec3 {
        [self.c[6], self.c[7], self.c[8]]
    }

    /// The quadric with quadratic part `m` (symmetric), linear part `p` and constant `c10`.
    pub fn from_parts(m: &Mat3, p: &Vec3, c10: f64) -> Self {
        Quadric {
            c: [
                m[0][0],
                m[1][1],
                m[2][2],
                2.0 * m[0][1],
                2.0 * m[0][2],
                2.0 * m[1][2],
                p[0],
                p[1],
                p[2],
                c10,
            ],
        }
    }

    /// The upper-triangular `L` with positive diagonal and `LᵀL = M`, or `None` when `M` is not
    /// positive definite.
    pub fn cholesky_upper(&self) -> Option<Mat3> {
        let m = self.quadratic_part();
        // M = LᵀL with L upper triangular: fill L row by row.
        let l11 = m[0][0].sqrt();
        if l11.is_nan() || l11 <= 0.0 {
            return None;
        }
        let l12 = m[0][1] / l11;
        let l13 = m[0][2] / l11;
        let d22 = m[1][1] - l12 * l12;
        if d22.is_nan() || d22 <= 0.0 {
            return None;
        }
        let l22 = d22.sqrt();
        let l23 = (m[1][2] - l12 * l13) / l22;
        let d33 = m[2][2] - l13 * l13 - l23 * l23;
        if d33.is_nan() || d33 <= 0.0 {
            return None;
        }
        Some([[l11, l12, l13], [0.0, l22, l23], [0.0, 0.0, d33.sqrt()]])
    }

    /// How far `c10` is from the value a sensor model implies, `¼ pᵀ M⁻¹ p` (= |b|²), in nT².
    /// Zero for the quadric of any [`crate::ErrorModel`]; `None` when `M` is not positive definite.
    pub fn constraint_residual(&self) -> Option<f64> {
        let l = self.cholesky_upper()?;
        let p = self.linear_part();
        let b = crate::mat3::upper_t_solve(&l, &[-0.5 * p[0], -0.5 * p[1], -0.5 * p[2]]);
        Some(self.c[9] - crate::mat3::dot(&b, &b))
    }
}
