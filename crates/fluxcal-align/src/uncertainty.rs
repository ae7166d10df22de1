//! Angular uncertainty of a Procrustes rotation from its residual scatter and the attitude spread.
//!
//! Write the estimate as `R̂ = exp([δ]×) R` (δ: small rotation vector in the common frame). With
//! `c_k = R b_k ≈ b_ref,k`, the residual is `r_k = R̂ b_k − b_ref,k ≈ δ × c_k + e_k = −[c_k]× δ + e_k`,
//! `e_k = R n_k − n_ref,k` white with per-component variance `σ_r²` (both probes' noise). The
//! least-squares δ has the Gauss–Newton normal matrix
//! `J = Σ w_k [c_k]×ᵀ [c_k]× = Σ w_k (|c_k|² I − c_k c_kᵀ)`, so `cov(δ) = σ_r² J⁻¹` with
//! `σ_r² = Σ w_k |r_k|² / (3 n − 3)` (three components per epoch, three fitted angles).

use fluxcal_model::{Mat3, Vec3};

/// `J = Σ w (|c|² I − c cᵀ)`, the information matrix of the rotation vector (nT², up to σ_r²).
pub(crate) fn information_matrix(c: &[Vec3], weights: Option<&[f64]>) -> Mat3 {
    let mut j = [[0.0; 3]; 3];
    for (k, ck) in c.iter().enumerate() {
        // In bounds: `align` checked the weights' length against the epochs.
        let w = weights.map_or(1.0, |w| w[k]);
        let n2 = ck[0] * ck[0] + ck[1] * ck[1] + ck[2] * ck[2];
        for (a, row) in j.iter_mut().enumerate() {
            for (b, jab) in row.iter_mut().enumerate() {
                let diag = if a == b { n2 } else { 0.0 };
                *jab += w * (diag - ck[a] * ck[b]);
            }
        }
    }
    j
}

/// Inverse of a symmetric positive-definite 3×3 (adjugate / determinant); `None` when the matrix is
/// singular to working precision (determinant ≤ 1e-12 × product of the diagonal).
pub(crate) fn spd_inverse(m: &Mat3) -> Option<Mat3> {
    let c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    let c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
    let c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    let det = m[0][0] * c00 + m[0][1] * c01 + m[0][2] * c02;
    let diag = m[0][0] * m[1][1] * m[2][2];
    if !(det > 1e-12 * diag && det.is_finite() && diag > 0.0) {
        return None;
    }
    let c11 = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    let c12 = m[0][1] * m[2][0] - m[0][0] * m[2][1];
    let c22 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let c10 = m[0][2] * m[2][1] - m[0][1] * m[2][2];
    let c20 = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    let c21 = m[0][2] * m[1][0] - m[0][0] * m[1][2];
    // inverse = adjugate / det, adjugate = cofactorᵀ.
    Some([
        [c00 / det, c10 / det, c20 / det],
        [c01 / det, c11 / det, c21 / det],
        [c02 / det, c12 / det, c22 / det],
    ])
}

/// `cov(δ) = σ_r² J⁻¹` (rad²) and the scalar `σ = √tr cov` (rad, the RMS of the total angle error).
pub(crate) fn rotation_covariance(sigma_r_nt: f64, information: &Mat3) -> Option<(Mat3, f64)> {
    let inv = spd_inverse(information)?;
    let s2 = sigma_r_nt * sigma_r_nt;
    let cov = inv.map(|row| row.map(|x| s2 * x));
    let trace = cov[0][0] + cov[1][1] + cov[2][2];
    Some((cov, trace.max(0.0).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_model::linalg::mat_mul;

    #[test]
    fn inverse_is_an_inverse() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.2], [0.5, -0.2, 2.0]];
        let p = mat_mul(&m, &spd_inverse(&m).unwrap());
        for (i, row) in p.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                let t = if i == j { 1.0 } else { 0.0 };
                assert!((x - t).abs() < 1e-14);
            }
        }
        assert!(spd_inverse(&[[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_none());
    }

    #[test]
    fn parallel_vectors_leave_the_rotation_about_them_unseen() {
        let j = information_matrix(&[[0.0, 0.0, 5.0], [0.0, 0.0, -3.0]], None);
        assert!(j[2][2].abs() < 1e-300 && j[0][0] > 0.0);
        assert!(rotation_covariance(1.0, &j).is_none());
    }
}
