//! Rotation matrices (row-major `[[f64; 3]; 3]`, active: `R v` turns `v`).

use fluxcal_model::{Mat3, Vec3};

/// Rotation by `angle_rad` about the z axis.
pub(crate) fn rot_z(angle_rad: f64) -> Mat3 {
    let (s, c) = angle_rad.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Rotation by `angle_rad` about the y axis (turns x towards −z for a positive angle).
pub(crate) fn rot_y(angle_rad: f64) -> Mat3 {
    let (s, c) = angle_rad.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Rotation by `angle_rad` about `axis` (any non-zero length; Rodrigues' formula).
pub(crate) fn axis_angle(axis: &Vec3, angle_rad: f64) -> Mat3 {
    let n = fluxcal_model::linalg::norm(axis);
    let [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
    let (s, c) = angle_rad.sin_cos();
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use fluxcal_model::linalg::{mat_mul, transpose};

    fn assert_close(a: &Mat3, b: &Mat3) {
        for i in 0..3 {
            for j in 0..3 {
                assert!((a[i][j] - b[i][j]).abs() < 1e-15, "{a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn axis_angle_agrees_with_the_elementary_rotations() {
        assert_close(&axis_angle(&[0.0, 0.0, 2.0], 0.7), &rot_z(0.7));
        assert_close(&axis_angle(&[0.0, 1.0, 0.0], -1.3), &rot_y(-1.3));
        let r = axis_angle(&[1.0, -2.0, 0.5], 0.02);
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_close(&mat_mul(&r, &transpose(&r)), &identity);
    }
}
