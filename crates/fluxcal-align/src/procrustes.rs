//! Orthogonal Procrustes / Wahba: the proper rotation that best maps one set of vectors onto another.
//!
//! Minimising `Σ w_k |b_ref,k − R b_k|²` over rotations is maximising `tr(Rᵀ H)` with the
//! cross-covariance `H = Σ w_k b_ref,k b_kᵀ`. With `H = U S Vᵀ` the maximiser over *orthogonal*
//! matrices is `U Vᵀ`, which is a reflection when `det(U Vᵀ) = −1`; the maximiser over rotations is
//! `U diag(1, 1, det(U Vᵀ)) Vᵀ` (Kabsch/Umeyama): flip the direction of the smallest singular value.

use faer::Mat;
use fluxcal_model::linalg::{det3, mat_mul, transpose};
use fluxcal_model::{Mat3, Vec3};

/// A 3×3 SVD `m = U diag(s) Vᵀ`, singular values non-increasing. `None` if faer does not converge.
pub(crate) fn svd3(m: &Mat3) -> Option<(Mat3, Vec3, Mat3)> {
    let a = Mat::<f64>::from_fn(3, 3, |i, j| m[i][j]);
    let svd = a.svd().ok()?;
    let (u, v, s) = (svd.U(), svd.V(), svd.S().column_vector());
    let mut um = [[0.0; 3]; 3];
    let mut vm = [[0.0; 3]; 3];
    let mut sv = [0.0; 3];
    for i in 0..3 {
        sv[i] = s[i];
        for j in 0..3 {
            um[i][j] = u[(i, j)];
            vm[i][j] = v[(i, j)];
        }
    }
    Some((um, sv, vm))
}

/// `H = Σ w_k a_k b_kᵀ` (unit weights when `weights` is `None`). Slices of equal length.
pub(crate) fn cross_covariance(a: &[Vec3], b: &[Vec3], weights: Option<&[f64]>) -> Mat3 {
    let mut h = [[0.0; 3]; 3];
    for (k, (ak, bk)) in a.iter().zip(b).enumerate() {
        // In bounds: `align` checked the weights' length against the epochs.
        let w = weights.map_or(1.0, |w| w[k]);
        for (hrow, &ai) in h.iter_mut().zip(ak) {
            for (hij, &bj) in hrow.iter_mut().zip(bk) {
                *hij += w * ai * bj;
            }
        }
    }
    h
}

/// The proper rotation maximising `tr(Rᵀ H)`; `None` if the SVD fails.
pub(crate) fn wahba(h: &Mat3) -> Option<Mat3> {
    // Scale to O(1): the optimum does not change and the SVD never sees huge numbers.
    let scale = h.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let hs = h.map(|row| row.map(|x| x / scale));
    let (u, _s, v) = svd3(&hs)?;
    let d = det3(&u) * det3(&v);
    let sign = if d < 0.0 { -1.0 } else { 1.0 };
    // U diag(1, 1, sign) Vᵀ: scale U's last column.
    let mut ud = u;
    for row in ud.iter_mut() {
        row[2] *= sign;
    }
    Some(mat_mul(&ud, &transpose(&v)))
}

/// How far the directions of `vectors` spread away from a single line, rad.
///
/// With weights `w_k`, let `λ₂` be the middle eigenvalue of `S = Σ w b bᵀ / Σ w |b|²` (the
/// directions weighted by field energy, as they weigh in the rotation's information matrix, so a
/// near-zero field with a random direction counts for nothing). The spread is `asin(√(2 λ₂))`: the
/// half-angle of the cone with the same second moment (exactly the half-angle for vectors of equal
/// length on a cone narrower than 54.7°). It is 0 when all vectors are parallel (or antiparallel)
/// and ≈ 0.955 rad for directions spread evenly over the sphere; 0 when no vector is left.
pub fn direction_spread_rad(vectors: &[Vec3], weights: Option<&[f64]>) -> f64 {
    let mut s = [[0.0; 3]; 3];
    let mut total = 0.0;
    for (k, v) in vectors.iter().enumerate() {
        let w = weights.and_then(|w| w.get(k).copied()).unwrap_or(1.0);
        let n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        if !(w > 0.0 && n2 > 0.0 && n2.is_finite() && w.is_finite()) {
            continue;
        }
        for (srow, &vi) in s.iter_mut().zip(v) {
            for (sij, &vj) in srow.iter_mut().zip(v) {
                *sij += w * vi * vj;
            }
        }
        total += w * n2;
    }
    if !(total > 0.0 && total.is_finite()) {
        return 0.0;
    }
    let s = s.map(|row| row.map(|x| x / total));
    // S is symmetric positive semi-definite: its singular values are its eigenvalues.
    match svd3(&s) {
        Some((_, sv, _)) => (2.0 * sv[1].max(0.0)).sqrt().min(1.0).asin(),
        None => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::{angle_between, axis_angle_to_matrix, orthogonality_error};
    use fluxcal_model::linalg::mat_vec;

    #[test]
    fn svd_reconstructs() {
        let m = [[3.0, -1.0, 0.5], [0.2, 2.0, -0.7], [1.1, 0.4, -1.5]];
        let (u, s, v) = svd3(&m).unwrap();
        assert!(s[0] >= s[1] && s[1] >= s[2] && s[2] >= 0.0);
        let us = u.map(|row| [row[0] * s[0], row[1] * s[1], row[2] * s[2]]);
        let back = mat_mul(&us, &transpose(&v));
        for i in 0..3 {
            for j in 0..3 {
                assert!((back[i][j] - m[i][j]).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn determinant_fix_turns_a_reflection_into_the_best_rotation() {
        // H = diag(3, 2, −1): U Vᵀ = diag(1, 1, −1) is a reflection; the best rotation is the identity
        // (tr = 3 + 2 − 1 = 4 beats any other rotation's trace against this H).
        let h = [[3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, -1.0]];
        let (u, _, v) = svd3(&h).unwrap();
        assert!(
            det3(&u) * det3(&v) < 0.0,
            "the unconstrained optimum is a reflection"
        );
        let r = wahba(&h).unwrap();
        assert!(orthogonality_error(&r) < 1e-14);
        assert!(angle_between(&r, &crate::rotation::IDENTITY) < 1e-14);
    }

    #[test]
    fn coplanar_vectors_still_give_the_rotation() {
        // All vectors in the xy plane: H has rank 2 and the sign of the third singular vector is
        // arbitrary; the determinant fix makes the answer unique and right.
        let truth = axis_angle_to_matrix(&[0.2, -0.4, 1.0], 0.02);
        let b: Vec<Vec3> = (0..12)
            .map(|k| {
                let phi = k as f64 * 0.5;
                [phi.cos() * 5e4, phi.sin() * 5e4, 0.0]
            })
            .collect();
        let bref: Vec<Vec3> = b.iter().map(|v| mat_vec(&truth, v)).collect();
        let r = wahba(&cross_covariance(&bref, &b, None)).unwrap();
        assert!(angle_between(&r, &truth) < 1e-13);
    }

    #[test]
    fn spread_of_a_cone_is_its_half_angle() {
        let alpha: f64 = 0.1;
        let v: Vec<Vec3> = (0..36)
            .map(|k| {
                let phi = k as f64 * std::f64::consts::TAU / 36.0;
                [
                    alpha.sin() * phi.cos(),
                    alpha.sin() * phi.sin(),
                    alpha.cos(),
                ]
            })
            .collect();
        assert!((direction_spread_rad(&v, None) - alpha).abs() < 1e-12);
        let parallel = vec![[1.0, 2.0, 3.0], [-2.0, -4.0, -6.0], [0.5, 1.0, 1.5]];
        assert!(direction_spread_rad(&parallel, None) < 1e-7);
        assert!(direction_spread_rad(&[[0.0; 3]; 4], None).abs() < 1e-300);
    }

    #[test]
    fn zero_or_non_finite_h_is_refused() {
        assert!(wahba(&[[0.0; 3]; 3]).is_none());
        assert!(wahba(&[[f64::INFINITY, 0.0, 0.0], [0.0; 3], [0.0; 3]]).is_none());
    }
}
