//! Rotations (row-major, proper, active: `R v` turns `v`): the [`Rotation`] type and the maps
//! on plain matrices that the aligner, the simulator and the calibration file share.
//!
//! The log map uses `atan2(|sin θ·axis|, cos θ)` rather than `acos` so that angles of 1e-12 rad
//! keep their precision, and takes the axis from the symmetric part near θ = π.

use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::mat3::{Mat3, Vec3, det3, mat_mul, mat_vec, norm, transpose};

/// The 3×3 identity.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `r · v`: a probe's calibrated vector into the common frame.
#[inline]
pub fn apply(r: &Mat3, v: &Vec3) -> Vec3 {
    mat_vec(r, v)
}

/// Rotates a batch: `output[k] = r · input[k]`; both slices must have the same length
/// (returns `false` and writes nothing otherwise). No allocation: this is for the hot path.
pub fn rotate_into(r: &Mat3, input: &[Vec3], output: &mut [Vec3]) -> bool {
    if input.len() != output.len() {
        return false;
    }
    for (o, v) in output.iter_mut().zip(input) {
        *o = mat_vec(r, v);
    }
    true
}

/// Rotates a batch in place: `vectors[k] ← r · vectors[k]`.
pub fn rotate_in_place(r: &Mat3, vectors: &mut [Vec3]) {
    for v in vectors.iter_mut() {
        *v = mat_vec(r, v);
    }
}

/// The rotation by `angle_rad` about `axis` (right-hand rule; the axis need not be unit length;
/// Rodrigues' formula `c I + s [n]× + (1 − c) n nᵀ`). A zero or non-finite axis gives the identity.
pub fn axis_angle_to_matrix(axis: &Vec3, angle_rad: f64) -> Mat3 {
    let n = norm(axis);
    if !(n > 0.0 && n.is_finite()) {
        return IDENTITY;
    }
    let [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
    let (s, c) = angle_rad.sin_cos();
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

/// Rotation by `angle_rad` about the z axis.
pub fn rot_z(angle_rad: f64) -> Mat3 {
    let (s, c) = angle_rad.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Rotation by `angle_rad` about the y axis (turns x towards −z for a positive angle).
pub fn rot_y(angle_rad: f64) -> Mat3 {
    let (s, c) = angle_rad.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// The rotation `exp([ω]×)` of the rotation vector `ω` (rad; direction = axis, length = angle).
///
/// Exact for any angle (Rodrigues' formula), named for its use: small mounting angles about x, y, z,
/// which to first order compose as `I + [ω]×`.
pub fn rotation_from_small_angles(omega_rad: &Vec3) -> Mat3 {
    let [x, y, z] = *omega_rad;
    let theta2 = x * x + y * y + z * z;
    let theta = theta2.sqrt();
    // sin θ / θ and (1 − cos θ) / θ², by series near zero where the quotients lose digits.
    let (a, b) = if theta < 1e-4 {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    [
        [
            1.0 - b * (y * y + z * z),
            -a * z + b * x * y,
            a * y + b * x * z,
        ],
        [
            a * z + b * x * y,
            1.0 - b * (x * x + z * z),
            -a * x + b * y * z,
        ],
        [
            -a * y + b * x * z,
            a * x + b * y * z,
            1.0 - b * (x * x + y * y),
        ],
    ]
}

/// The rotation vector `ω` (rad) with `exp([ω]×) = r`, angle in [0, π]. `r` must be a rotation.
pub fn rotation_vector(r: &Mat3) -> Vec3 {
    // 2 sin θ · axis from the antisymmetric part, 2 cos θ + 1 from the trace.
    let s = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let sin2 = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt(); // 2 sin θ
    let cos2 = r[0][0] + r[1][1] + r[2][2] - 1.0; // 2 cos θ
    let theta = sin2.atan2(cos2);
    if theta < 1e-8 {
        // θ / (2 sin θ) → 1/2.
        return [0.5 * s[0], 0.5 * s[1], 0.5 * s[2]];
    }
    if theta < std::f64::consts::PI - 1e-6 {
        let k = theta / sin2;
        return [k * s[0], k * s[1], k * s[2]];
    }
    // Near π the antisymmetric part vanishes: (R + I)/2 ≈ a aᵀ; take its largest column.
    let d = [r[0][0], r[1][1], r[2][2]];
    let i = if d[0] >= d[1] && d[0] >= d[2] {
        0
    } else if d[1] >= d[2] {
        1
    } else {
        2
    };
    let mut a = [
        0.5 * (r[0][i] + r[i][0]),
        0.5 * (r[1][i] + r[i][1]),
        0.5 * (r[2][i] + r[i][2]),
    ];
    a[i] += 1.0;
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let mut axis = [a[0] / n, a[1] / n, a[2] / n];
    // Keep the sign consistent with the (small) antisymmetric part, if any.
    if axis[0] * s[0] + axis[1] * s[1] + axis[2] * s[2] < 0.0 {
        axis = [-axis[0], -axis[1], -axis[2]];
    }
    [axis[0] * theta, axis[1] * theta, axis[2] * theta]
}

/// Axis (unit) and angle (rad, in [0, π]) of a rotation; the axis is x for the identity.
pub fn matrix_to_axis_angle(r: &Mat3) -> (Vec3, f64) {
    let w = rotation_vector(r);
    let theta = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    if theta > 0.0 {
        ([w[0] / theta, w[1] / theta, w[2] / theta], theta)
    } else {
        ([1.0, 0.0, 0.0], 0.0)
    }
}

/// The rotation angle of `r`, rad, in [0, π].
pub fn rotation_angle(r: &Mat3) -> f64 {
    matrix_to_axis_angle(r).1
}

/// The angle between two rotations, `angle(a · bᵀ)`, rad.
pub fn angle_between(a: &Mat3, b: &Mat3) -> f64 {
    rotation_angle(&mat_mul(a, &transpose(b)))
}

/// Largest deviation of `r` from a proper rotation: `max |rᵀr − I|` entries, and `|det r − 1|`.
pub fn orthogonality_error(r: &Mat3) -> f64 {
    let g = mat_mul(&transpose(r), r);
    let mut worst = (det3(r) - 1.0).abs();
    for (i, row) in g.iter().enumerate() {
        for (j, &gij) in row.iter().enumerate() {
            let target = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((gij - target).abs());
        }
    }
    worst
}

/// How far from orthonormal (entries of `rᵀr − I`) a matrix may be and still be read as a
/// rotation: 1e-6, the precision a calibration file keeps.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// A proper rotation (orthonormal, determinant +1), row-major, active: `B_to = R · B_from`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Rotation(Mat3);

impl Default for Rotation {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Rotation {
    /// No rotation.
    pub const IDENTITY: Rotation = Rotation(IDENTITY);

    /// The rotation with matrix `m`, which must be finite and orthonormal with determinant +1 to
    /// [`ROTATION_TOLERANCE`].
    pub fn from_matrix(m: Mat3) -> Result<Self, ModelError> {
        if m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ModelError::NotFinite {
                parameter: "rotation",
            });
        }
        let g = mat_mul(&transpose(&m), &m);
        for (i, row) in g.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                if (v - want).abs() > ROTATION_TOLERANCE {
                    return Err(ModelError::NotOrthonormal);
                }
            }
        }
        if det3(&m) <= 0.0 {
            return Err(ModelError::Reflection);
        }
        Ok(Rotation(m))
    }

    /// `exp([ω]×)` of the rotation vector `ω` (rad), see [`rotation_from_small_angles`].
    pub fn from_rotation_vector(omega_rad: &Vec3) -> Self {
        Rotation(rotation_from_small_angles(omega_rad))
    }

    /// The rotation by `angle_rad` about `axis`, see [`axis_angle_to_matrix`].
    pub fn from_axis_angle(axis: &Vec3, angle_rad: f64) -> Self {
        Rotation(axis_angle_to_matrix(axis, angle_rad))
    }

    /// The rotation by `angle_rad` about z.
    pub fn about_z(angle_rad: f64) -> Self {
        Rotation(rot_z(angle_rad))
    }

    /// The rotation by `angle_rad` about y (turns x towards −z for a positive angle).
    pub fn about_y(angle_rad: f64) -> Self {
        Rotation(rot_y(angle_rad))
    }

    /// The matrix, row-major.
    pub fn matrix(&self) -> &Mat3 {
        &self.0
    }

    /// `self · other`: first `other`, then `self`.
    pub fn then_after(&self, other: &Rotation) -> Rotation {
        Rotation(mat_mul(&self.0, &other.0))
    }

    /// The inverse rotation (the transpose).
    pub fn inverse(&self) -> Rotation {
        Rotation(transpose(&self.0))
    }

    /// `R · v`.
    #[inline]
    pub fn apply(&self, v: &Vec3) -> Vec3 {
        mat_vec(&self.0, v)
    }

    /// The rotation vector (rad), see [`rotation_vector`].
    pub fn rotation_vector(&self) -> Vec3 {
        rotation_vector(&self.0)
    }

    /// The rotation angle, rad, in [0, π].
    pub fn angle(&self) -> f64 {
        rotation_angle(&self.0)
    }

    /// `output[k] = R · input[k]`; refuses slices of different lengths (writing nothing).
    pub fn apply_into(&self, input: &[Vec3], output: &mut [Vec3]) -> Result<(), ModelError> {
        if rotate_into(&self.0, input, output) {
            Ok(())
        } else {
            Err(ModelError::LengthMismatch {
                input: input.len(),
                output: output.len(),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_and_log_are_inverse_over_all_angles() {
        for &theta in &[
            0.0,
            1e-13,
            1e-9,
            1e-5,
            0.01,
            0.5,
            2.0,
            3.0,
            std::f64::consts::PI - 3e-6,
            std::f64::consts::PI,
        ] {
            let axis = [0.3, -0.5, 0.81];
            let r = axis_angle_to_matrix(&axis, theta);
            assert!(orthogonality_error(&r) < 1e-15);
            let (a, t) = matrix_to_axis_angle(&r);
            assert!(
                (t - theta).abs() < 1e-12 * theta.max(1.0),
                "θ {theta}: got {t}"
            );
            if theta > 1e-6 {
                let n = (0.3f64 * 0.3 + 0.25 + 0.81 * 0.81).sqrt();
                let expect = [0.3 / n, -0.5 / n, 0.81 / n];
                let err: f64 = (0..3).map(|k| (a[k] - expect[k]).abs()).sum();
                // At π the axis sign is a convention: ±a is the same rotation.
                let err_neg: f64 = (0..3).map(|k| (a[k] + expect[k]).abs()).sum();
                assert!(err.min(err_neg) < 1e-9, "θ {theta}: axis {a:?}");
            }
        }
    }

    #[test]
    fn tiny_angles_keep_their_precision() {
        let w = [1e-12, -2e-12, 3e-12];
        let r = rotation_from_small_angles(&w);
        let back = rotation_vector(&r);
        for k in 0..3 {
            assert!((back[k] - w[k]).abs() < 1e-20);
        }
    }

    #[test]
    fn right_hand_rule() {
        // 90° about z takes x to y.
        let r = axis_angle_to_matrix(&[0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let v = apply(&r, &[1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-15 && (v[1] - 1.0).abs() < 1e-15 && v[2].abs() < 1e-15);
    }

    #[test]
    fn batch_rotation_checks_lengths() {
        let r = axis_angle_to_matrix(&[1.0, 1.0, 0.0], 0.3);
        let input = [[1.0, 2.0, 3.0]; 4];
        let mut out = [[0.0; 3]; 3];
        assert!(!rotate_into(&r, &input, &mut out));
        let mut out = [[0.0; 3]; 4];
        assert!(rotate_into(&r, &input, &mut out));
        let mut inplace = input;
        rotate_in_place(&r, &mut inplace);
        assert_eq!(out, inplace);
    }

    #[test]
    fn matrices_that_are_not_rotations_are_refused() {
        let r = Rotation::from_axis_angle(&[0.3, -0.2, 0.9], 0.4);
        assert_eq!(Rotation::from_matrix(*r.matrix()), Ok(r));
        let mut skew = *r.matrix();
        skew[0][1] += 1e-3;
        assert_eq!(Rotation::from_matrix(skew), Err(ModelError::NotOrthonormal));
        let mirror = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(Rotation::from_matrix(mirror), Err(ModelError::Reflection));
        let nan = [[f64::NAN; 3]; 3];
        assert!(matches!(
            Rotation::from_matrix(nan),
            Err(ModelError::NotFinite { .. })
        ));
        let mut out = [[0.0; 3]; 2];
        assert_eq!(
            r.apply_into(&[[1.0; 3]; 3], &mut out),
            Err(ModelError::LengthMismatch {
                input: 3,
                output: 2
            })
        );
        assert_eq!(out, [[0.0; 3]; 2]);
    }

    #[test]
    fn axis_angle_agrees_with_the_elementary_rotations() {
        let close =
            |a: &Mat3, b: &Mat3| (0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() < 1e-15));
        assert!(close(
            &axis_angle_to_matrix(&[0.0, 0.0, 2.0], 0.7),
            &rot_z(0.7)
        ));
        assert!(close(
            &axis_angle_to_matrix(&[0.0, 1.0, 0.0], -1.3),
            &rot_y(-1.3)
        ));
        // The rotation vector's exponential and the axis-angle form are the same rotation.
        let w = [0.01, -0.02, 0.005];
        let a = rotation_from_small_angles(&w);
        let b = axis_angle_to_matrix(&w, norm(&w));
        assert!(close(&a, &b), "{a:?} vs {b:?}");
    }

    #[test]
    fn zero_axis_is_identity() {
        assert_eq!(axis_angle_to_matrix(&[0.0; 3], 1.0), IDENTITY);
        assert_eq!(axis_angle_to_matrix(&[f64::NAN, 0.0, 0.0], 1.0), IDENTITY);
    }
}
