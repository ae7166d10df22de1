//! Rotation matrices (row-major, proper): apply, angle, axis-angle and rotation-vector maps.
//!
//! The log map uses `atan2(|sin θ·axis|, cos θ)` rather than `acos` so that angles of 1e-12 rad
//! keep their precision, and takes the axis from the symmetric part near θ = π.

use fluxcal_model::linalg::{det3, mat_mul, mat_vec, transpose};
use fluxcal_model::{Mat3, Vec3};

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

/// The rotation by `angle_rad` about `axis` (right-hand rule; the axis need not be unit length).
/// A zero or non-finite axis gives the identity.
pub fn axis_angle_to_matrix(axis: &Vec3, angle_rad: f64) -> Mat3 {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if !(n > 0.0 && n.is_finite()) {
        return IDENTITY;
    }
    let rv = [
        axis[0] / n * angle_rad,
        axis[1] / n * angle_rad,
        axis[2] / n * angle_rad,
    ];
    rotation_from_small_angles(&rv)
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
    fn zero_axis_is_identity() {
        assert_eq!(axis_angle_to_matrix(&[0.0; 3], 1.0), IDENTITY);
        assert_eq!(axis_angle_to_matrix(&[f64::NAN, 0.0, 0.0], 1.0), IDENTITY);
    }
}
