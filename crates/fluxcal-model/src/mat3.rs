//! Row-major 3×3 arithmetic: per-sample work stays on the stack (faer is for the N×10 problems).

/// A 3-vector (nT unless said otherwise).
pub type Vec3 = [f64; 3];
/// A 3×3 matrix, row-major: `m[row][column]`.
pub type Mat3 = [[f64; 3]; 3];

/// `m · v`.
#[inline]
pub fn mat_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    [dot(&m[0], v), dot(&m[1], v), dot(&m[2], v)]
}

/// `mᵀ · v`.
#[inline]
pub fn mat_t_vec(m: &Mat3, v: &Vec3) -> Vec3 {
    let mut out = [0.0; 3];
    for (row, &vi) in m.iter().zip(v) {
        for (o, &mij) in out.iter_mut().zip(row) {
            *o += mij * vi;
        }
    }
    out
}

/// `a · b`.
#[inline]
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, o) in row.iter_mut().enumerate() {
            *o = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

/// `mᵀ`.
#[inline]
pub fn transpose(m: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in m.iter().enumerate() {
        for (j, &mij) in row.iter().enumerate() {
            out[j][i] = mij;
        }
    }
    out
}

/// Dot product.
#[inline]
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Euclidean norm.
#[inline]
pub fn norm(v: &Vec3) -> f64 {
    dot(v, v).sqrt()
}

/// Determinant.
#[inline]
pub fn det3(m: &Mat3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Inverse of an upper-triangular matrix (entries below the diagonal are ignored).
/// The caller guarantees a non-zero diagonal.
#[inline]
pub fn upper_inverse(u: &Mat3) -> Mat3 {
    let (u11, u12, u13, u22, u23, u33) = (u[0][0], u[0][1], u[0][2], u[1][1], u[1][2], u[2][2]);
    [
        [
            1.0 / u11,
            -u12 / (u11 * u22),
            (u12 * u23 - u13 * u22) / (u11 * u22 * u33),
        ],
        [0.0, 1.0 / u22, -u23 / (u22 * u33)],
        [0.0, 0.0, 1.0 / u33],
    ]
}

/// Solves `uᵀ x = v` for upper-triangular `u` (forward substitution on the lower-triangular `uᵀ`).
#[inline]
pub fn upper_t_solve(u: &Mat3, v: &Vec3) -> Vec3 {
    let x0 = v[0] / u[0][0];
    let x1 = (v[1] - u[0][1] * x0) / u[1][1];
    let x2 = (v[2] - u[0][2] * x0 - u[1][2] * x1) / u[2][2];
    [x0, x1, x2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upper_inverse_is_an_inverse() {
        let u = [[1.2, 0.3, -0.4], [0.0, 0.9, 0.25], [0.0, 0.0, 1.1]];
        let p = mat_mul(&u, &upper_inverse(&u));
        for (i, row) in p.iter().enumerate() {
            for (j, &pij) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((pij - want).abs() < 1e-15, "{p:?}");
            }
        }
        let x = upper_t_solve(&u, &[1.0, 2.0, 3.0]);
        let back = mat_t_vec(&u, &x);
        assert!((back[0] - 1.0).abs() < 1e-15 && (back[1] - 2.0).abs() < 1e-15);
        assert!((back[2] - 3.0).abs() < 1e-15);
        assert!((det3(&u) - 1.2 * 0.9 * 1.1).abs() < 1e-15);
    }
}
