//! Small dense matrices as fixed-size arrays (p × p, p a model's parameters): products, a Cholesky inverse, the
//! skew matrix. faer is not needed at these sizes.

/// `a b`.
pub(crate) fn mul<const R: usize, const K: usize, const C: usize>(
    a: &[[f64; K]; R],
    b: &[[f64; C]; K],
) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for (row, a_row) in out.iter_mut().zip(a) {
        for (k, &aik) in a_row.iter().enumerate() {
            for (o, &bkj) in row.iter_mut().zip(&b[k]) {
                *o += aik * bkj;
            }
        }
    }
    out
}

/// `aᵀ`.
pub(crate) fn transpose<const R: usize, const C: usize>(a: &[[f64; C]; R]) -> [[f64; R]; C] {
    let mut out = [[0.0; R]; C];
    for (i, row) in a.iter().enumerate() {
        for (j, &x) in row.iter().enumerate() {
            out[j][i] = x;
        }
    }
    out
}

/// `m += w x yᵀ`.
pub(crate) fn add_outer<const R: usize, const C: usize>(
    m: &mut [[f64; C]; R],
    w: f64,
    x: &[f64; R],
    y: &[f64; C],
) {
    for (row, &xi) in m.iter_mut().zip(x) {
        for (o, &yj) in row.iter_mut().zip(y) {
            *o += w * xi * yj;
        }
    }
}

/// `m x`.
pub(crate) fn mat_vec<const R: usize, const C: usize>(m: &[[f64; C]; R], x: &[f64; C]) -> [f64; R] {
    std::array::from_fn(|i| m[i].iter().zip(x).map(|(a, b)| a * b).sum())
}

/// The inverse of a symmetric positive definite matrix by Cholesky, or `None` when a pivot is
/// not clearly positive (relative to the diagonal: the matrix is singular for the purpose).
pub(crate) fn spd_inverse<const P: usize>(a: &[[f64; P]; P]) -> Option<[[f64; P]; P]> {
    // Scale to a unit diagonal first, so the pivot test is relative.
    let d: [f64; P] = std::array::from_fn(|i| a[i][i]);
    if d.iter().any(|&x| !(x.is_finite() && x > 0.0)) {
        return None;
    }
    let s: [f64; P] = d.map(|x| 1.0 / x.sqrt());
    let mut l = [[0.0; P]; P];
    for i in 0..P {
        for j in 0..=i {
            let mut sum = a[i][j] * s[i] * s[j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(sum > 1e-13) {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    // L⁻¹ (lower), then (L Lᵀ)⁻¹ = L⁻ᵀ L⁻¹.
    let mut li = [[0.0; P]; P];
    for i in 0..P {
        li[i][i] = 1.0 / l[i][i];
        for j in 0..i {
            let sum: f64 = (j..i).map(|k| l[i][k] * li[k][j]).sum();
            li[i][j] = -sum / l[i][i];
        }
    }
    let mut inv = [[0.0; P]; P];
    for i in 0..P {
        for j in 0..=i {
            let v: f64 = (i..P).map(|k| li[k][i] * li[k][j]).sum::<f64>() * s[i] * s[j];
            inv[i][j] = v;
            inv[j][i] = v;
        }
    }
    Some(inv)
}

/// `[c]×ᵀ`, the transpose of the cross-product matrix: `[c]×ᵀ e = e × c`.
pub(crate) fn skew_t(c: &[f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, c[2], -c[1]], [-c[2], 0.0, c[0]], [c[1], -c[0], 0.0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_inverse_inverts() {
        let mut a = [[0.0; 9]; 9];
        for i in 0..9 {
            let x: [f64; 9] = std::array::from_fn(|j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
            add_outer(&mut a, 1.0 + i as f64, &x, &x);
            a[i][i] += 0.5;
        }
        let inv = spd_inverse(&a).unwrap();
        let id = mul(&a, &inv);
        for i in 0..9 {
            for j in 0..9 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((id[i][j] - want).abs() < 1e-10, "{i},{j}: {}", id[i][j]);
            }
        }
        let mut singular = [[0.0; 3]; 3];
        add_outer(&mut singular, 1.0, &[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]);
        assert!(spd_inverse(&singular).is_none());
    }

    #[test]
    fn skew_transpose_is_the_reversed_cross_product() {
        let (c, e) = ([1.0, -2.0, 0.5], [0.3, 4.0, -1.0]);
        let got = mat_vec(&skew_t(&c), &e);
        let want = [
            e[1] * c[2] - e[2] * c[1],
            e[2] * c[0] - e[0] * c[2],
            e[0] * c[1] - e[1] * c[0],
        ];
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-12);
        }
        assert!((transpose(&skew_t(&c))[0][1] + c[2]).abs() < 1e-15);
    }
}
