//! The nine-parameter model `Bm = A(θ) K (Bt + b)` and its inverse.

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::mat3::{Mat3, Vec3, mat_t_vec, mat_vec, upper_inverse};
use crate::quadric::Quadric;

use crate::parameters::STATIC_PARAMETERS;

/// The number of parameters of [`ErrorModel`] ([`STATIC_PARAMETERS`]).
const N_PARAMETERS: usize = STATIC_PARAMETERS.len();

/// The paper's error model of one three-axis fluxgate (Eq. 4–5).
///
/// `Bm = A(θ) K (Bt + b)`: the true field `Bt` (nT, in the sensor's orthogonal frame XYZ with Z along
/// the sensor's z axis and Y in the plane of y′ and z′) plus the offset `b` is scaled per axis by `K`
/// and projected on the three non-orthogonal sensing directions, the rows of `A`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorModel {
    /// Scale factors `(kx, ky, kz)`, dimensionless; 1 is ideal.
    pub scale: Vec3,
    /// Non-orthogonality angles `(θx, θy, θz)` in rad, as in Eq. (2); 0 is ideal.
    /// (Files written before the calibration file's naming was adopted say `theta_rad`.)
    #[serde(alias = "theta_rad")]
    pub theta: Vec3,
    /// Offsets `(bx, by, bz)` in nT, added to the true field before scaling (Eq. 3–5).
    /// (Older files say `offset_nt`.)
    #[serde(alias = "offset_nt")]
    pub offset: Vec3,
}

impl Default for ErrorModel {
    fn default() -> Self {
        Self::IDEAL
    }
}

impl ErrorModel {
    /// The number of parameters, [`STATIC_PARAMETERS`]: `k`, `θ`, `b`.
    pub const N_PARAMETERS: usize = N_PARAMETERS;

    /// The ideal sensor: `K = I`, `θ = 0`, `b = 0`.
    pub const IDEAL: ErrorModel = ErrorModel {
        scale: [1.0; 3],
        theta: [0.0; 3],
        offset: [0.0; 3],
    };

    /// Checks that the parameters describe a real sensor: finite, positive scale factors and
    /// angles inside (−π/2, π/2) rad.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (p, v) in STATIC_PARAMETERS.iter().zip(self.to_params()) {
            if !v.is_finite() {
                return Err(ModelError::NotFinite { parameter: p.name });
            }
        }
        for (axis, &k) in self.scale.iter().enumerate() {
            if k <= 0.0 {
                return Err(ModelError::NonPositiveScale { axis, value: k });
            }
        }
        for (axis, &t) in self.theta.iter().enumerate() {
            if t.abs() >= std::f64::consts::FRAC_PI_2 {
                return Err(ModelError::AngleOutOfRange {
                    axis,
                    sine: t.sin(),
                });
            }
        }
        Ok(())
    }

    /// The nine parameters as `[kx, ky, kz, θx, θy, θz, bx, by, bz]` (units: 1, rad, nT).
    pub fn to_params(&self) -> [f64; N_PARAMETERS] {
        let (k, t, b) = (self.scale, self.theta, self.offset);
        [k[0], k[1], k[2], t[0], t[1], t[2], b[0], b[1], b[2]]
    }

    /// The inverse of [`ErrorModel::to_params`].
    pub fn from_params(p: &[f64; N_PARAMETERS]) -> Self {
        ErrorModel {
            scale: [p[0], p[1], p[2]],
            theta: [p[3], p[4], p[5]],
            offset: [p[6], p[7], p[8]],
        }
    }

    /// The non-orthogonality matrix `A(θ)` of Eq. (2); its rows are the unit sensing directions.
    pub fn non_orthogonality_matrix(&self) -> Mat3 {
        let [tx, ty, tz] = self.theta;
        let (sx, cx) = tx.sin_cos();
        let (sy, cy) = ty.sin_cos();
        let (sz, cz) = tz.sin_cos();
        [[cz * cx, cz * sx, sz], [0.0, cy, sy], [0.0, 0.0, 1.0]]
    }

    /// The sensitivity matrix `U = A K` (upper triangular, positive diagonal): `Bm = U (Bt + b)`.
    pub fn sensitivity_matrix(&self) -> Mat3 {
        let mut u = self.non_orthogonality_matrix();
        for row in u.iter_mut() {
            for (uij, k) in row.iter_mut().zip(self.scale) {
                *uij *= k;
            }
        }
        u
    }

    /// The correction matrix `L = K⁻¹ A⁻¹` of Eq. (9) (upper triangular): `Bt = L Bm − b`.
    /// Its entries are the paper's `l1 = L[0][0], l2 = L[0][1], l3 = L[0][2], l4 = L[1][1],
    /// l5 = L[1][2], l6 = L[2][2]`.
    pub fn correction_matrix(&self) -> Mat3 {
        upper_inverse(&self.sensitivity_matrix())
    }

    /// The paper's `l1..l6` (Eq. 10–11).
    pub fn paper_l(&self) -> [f64; 6] {
        let l = self.correction_matrix();
        [l[0][0], l[0][1], l[0][2], l[1][1], l[1][2], l[2][2]]
    }

    /// Forward model (Eq. 5): what the sensor reads, in nT, for the true field `bt` (nT).
    pub fn measure(&self, bt: &Vec3) -> Vec3 {
        let shifted = [
            bt[0] + self.offset[0],
            bt[1] + self.offset[1],
            bt[2] + self.offset[2],
        ];
        mat_vec(&self.sensitivity_matrix(), &shifted)
    }

    /// Inverse model (Eq. 6): the true field, in nT, behind a reading `bm` (nT).
    pub fn correct(&self, bm: &Vec3) -> Vec3 {
        correct_with(&self.correction_matrix(), &self.offset, bm)
    }

    /// [`ErrorModel::correct`] for many readings: the correction matrix (three sines and cosines)
    /// computed once, each result bit-identical to `correct`'s.
    pub fn corrector(&self) -> impl Fn(&Vec3) -> Vec3 + '_ {
        let l = self.correction_matrix();
        move |bm| correct_with(&l, &self.offset, bm)
    }

    /// The measured-frame centre of the ellipsoid traced by the readings: `U b`, the reading at `Bt = 0`.
    pub fn measured_centre(&self) -> Vec3 {
        mat_vec(&self.sensitivity_matrix(), &self.offset)
    }

    /// The quadric of Eq. (14)–(15): `|Bt|² = Σ cᵢ φᵢ(Bm)`.
    pub fn quadric(&self) -> Quadric {
        let l = self.correction_matrix();
        let m = crate::mat3::mat_mul(&crate::mat3::transpose(&l), &l);
        let ltb = mat_t_vec(&l, &self.offset);
        let p = [-2.0 * ltb[0], -2.0 * ltb[1], -2.0 * ltb[2]];
        Quadric::from_parts(&m, &p, crate::mat3::dot(&self.offset, &self.offset))
    }

    /// The model whose correction matrix is the upper-triangular `l` (positive diagonal) and whose
    /// offset is `offset` (nT).
    pub fn from_correction(l: &Mat3, offset: Vec3) -> Result<Self, ModelError> {
        for (axis, &d) in [l[0][0], l[1][1], l[2][2]].iter().enumerate() {
            if !d.is_finite() || d <= 0.0 {
                return Err(ModelError::NonPositiveScale {
                    axis,
                    value: 1.0 / d,
                });
            }
        }
        Self::from_sensitivity(&upper_inverse(l), offset)
    }

    /// The model whose sensitivity matrix `A K` is the upper-triangular `u` (positive diagonal).
    ///
    /// Each row of `u` divided by its norm is a unit sensing direction, so this fails only when a
    /// diagonal entry is not positive or an entry is not finite.
    pub fn from_sensitivity(u: &Mat3, offset: Vec3) -> Result<Self, ModelError> {
        let entries = [u[0][0], u[0][1], u[0][2], u[1][1], u[1][2], u[2][2]];
        if entries.iter().chain(&offset).any(|v| !v.is_finite()) {
            return Err(ModelError::NotFinite {
                parameter: "sensitivity matrix",
            });
        }
        for (axis, &d) in [u[0][0], u[1][1], u[2][2]].iter().enumerate() {
            if d <= 0.0 {
                return Err(ModelError::NonPositiveScale { axis, value: d });
            }
        }
        // Column j of A K is k_j times column j of A: read kz, then ky, then kx off the columns.
        let kz = u[2][2];
        let sin_ty = u[1][2] / kz;
        let sin_tz = u[0][2] / kz;
        for (axis, s) in [(1, sin_ty), (2, sin_tz)] {
            if s.abs() >= 1.0 {
                return Err(ModelError::AngleOutOfRange { axis, sine: s });
            }
        }
        let (ty, tz) = (sin_ty.asin(), sin_tz.asin());
        let ky = u[1][1] / ty.cos();
        let sin_tx = u[0][1] / (tz.cos() * ky);
        if sin_tx.abs() >= 1.0 {
            return Err(ModelError::AngleOutOfRange {
                axis: 0,
                sine: sin_tx,
            });
        }
        let tx = sin_tx.asin();
        let kx = u[0][0] / (tz.cos() * tx.cos());
        Ok(ErrorModel {
            scale: [kx, ky, kz],
            theta: [tx, ty, tz],
            offset,
        })
    }

    /// The model behind a quadric (Eq. 15 read backwards): `L` is the upper Cholesky factor of
    /// `M`, and `b = −½ L⁻ᵀ p`. The constant `c10` is not used (for a model, `c10 = |b|²`; see
    /// [`Quadric::constraint_residual`]).
    pub fn from_quadric(q: &Quadric) -> Result<Self, ModelError> {
        if q.c.iter().any(|c| !c.is_finite()) {
            return Err(ModelError::NotFinite {
                parameter: "quadric",
            });
        }
        let l = q.cholesky_upper().ok_or(ModelError::NotEllipsoid)?;
        let p = q.linear_part();
        let b = crate::mat3::upper_t_solve(&l, &[-0.5 * p[0], -0.5 * p[1], -0.5 * p[2]]);
        Self::from_correction(&l, b)
    }

    /// The corrected field `Bt = L Bm − b` and its derivatives with respect to the nine parameters
    /// (order of [`ErrorModel::to_params`]): `jac[i][j] = ∂Bt_i / ∂p_j`.
    pub fn correct_with_jacobian(&self, bm: &Vec3) -> (Vec3, [[f64; N_PARAMETERS]; 3]) {
        let l = self.correction_matrix();
        let w = mat_vec(&l, bm); // = Bt + b
        let bt = [
            w[0] - self.offset[0],
            w[1] - self.offset[1],
            w[2] - self.offset[2],
        ];
        let mut jac = [[0.0; N_PARAMETERS]; 3];
        // ∂L/∂k_j = −(1/k_j) E_jj L, so only component j of Bt moves.
        for j in 0..3 {
            jac[j][j] = -w[j] / self.scale[j];
        }
        // ∂L/∂θ = −L (∂A/∂θ) K L, so ∂Bt/∂θ = −L (∂A/∂θ) (K w); ∂A/∂θ has a single non-zero row.
        let kw = [
            self.scale[0] * w[0],
            self.scale[1] * w[1],
            self.scale[2] * w[2],
        ];
        let [tx, ty, tz] = self.theta;
        let (sx, cx) = tx.sin_cos();
        let (sy, cy) = ty.sin_cos();
        let (sz, cz) = tz.sin_cos();
        let d_theta = [
            (0, -cz * sx * kw[0] + cz * cx * kw[1]),
            (1, -sy * kw[1] + cy * kw[2]),
            (0, -sz * cx * kw[0] - sz * sx * kw[1] + cz * kw[2]),
        ];
        for (t, &(row, s)) in d_theta.iter().enumerate() {
            for i in 0..3 {
                jac[i][3 + t] = -l[i][row] * s;
            }
        }
        for i in 0..3 {
            jac[i][6 + i] = -1.0;
        }
        (bt, jac)
    }
}

/// `L bm − b` for a precomputed correction matrix (the hot loop of the solvers).
#[inline]
pub(crate) fn correct_with(l: &Mat3, offset: &Vec3, bm: &Vec3) -> Vec3 {
    let w = mat_vec(l, bm);
    [w[0] - offset[0], w[1] - offset[1], w[2] - offset[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's Table 1 preset.
    pub(crate) fn table1() -> ErrorModel {
        ErrorModel {
            scale: [1.00566, 0.999516, 1.002954],
            theta: [0.026, -0.0014, 0.0035],
            offset: [130.242, 45.845, 20.39],
        }
    }

    #[test]
    fn rows_of_a_are_unit_sensing_directions() {
        let a = table1().non_orthogonality_matrix();
        for row in a {
            assert!((crate::mat3::norm(&row) - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn paper_l_matches_eq_9() {
        let m = table1();
        let a = m.non_orthogonality_matrix();
        let (a11, a12, a13, a22, a23) = (a[0][0], a[0][1], a[0][2], a[1][1], a[1][2]);
        let [kx, ky, kz] = m.scale;
        let want = [
            1.0 / (kx * a11),
            -a12 / (kx * a11 * a22),
            (a12 * a23 - a13 * a22) / (kx * a11 * a22),
            1.0 / (ky * a22),
            -a23 / (ky * a22),
            1.0 / kz,
        ];
        for (got, want) in m.paper_l().iter().zip(want) {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = table1();
        let bm = [31_000.0, -12_000.0, 40_500.0];
        let (_, jac) = m.correct_with_jacobian(&bm);
        let p = m.to_params();
        for j in 0..N_PARAMETERS {
            let h = if j < 6 { 1e-7 } else { 1e-3 };
            let (mut up, mut dn) = (p, p);
            up[j] += h;
            dn[j] -= h;
            let fu = ErrorModel::from_params(&up).correct(&bm);
            let fd = ErrorModel::from_params(&dn).correct(&bm);
            for i in 0..3 {
                let fdiff = (fu[i] - fd[i]) / (2.0 * h);
                let tol = 1e-6 * fdiff.abs().max(1.0);
                assert!(
                    (fdiff - jac[i][j]).abs() < tol,
                    "∂Bt{i}/∂p{j}: {} vs {fdiff}",
                    jac[i][j]
                );
            }
        }
    }

    #[test]
    fn invalid_models_are_named() {
        let mut m = table1();
        m.scale[1] = -1.0;
        assert!(matches!(
            m.validate(),
            Err(ModelError::NonPositiveScale { axis: 1, .. })
        ));
        m.scale[1] = f64::NAN;
        assert!(matches!(
            m.validate(),
            Err(ModelError::NotFinite { parameter: "ky" })
        ));
    }
}
