//! Real roots of the low-degree polynomials of the linear step's constraint.
//!
//! A polynomial is monotone between consecutive real roots of its derivative, so the real roots
//! are found by recursing on the derivative and bisecting each monotone bracket that changes
//! sign; a critical point where the polynomial (nearly) vanishes is a double root. No eigenvalue
//! solver, no iteration that can diverge.

/// `Σ a[k] xᵏ` by Horner's rule.
pub(crate) fn eval(a: &[f64], x: f64) -> f64 {
    a.iter().rev().fold(0.0, |acc, &c| acc * x + c)
}

/// The coefficients of the derivative.
pub(crate) fn derivative(a: &[f64]) -> Vec<f64> {
    a.iter()
        .enumerate()
        .skip(1)
        .map(|(k, &c)| k as f64 * c)
        .collect()
}

/// The real roots of `Σ a[k] xᵏ`, ascending. Leading coefficients below `1e-13` of the largest are
/// dropped (their roots would lie beyond 1e13 times the others' scale).
pub(crate) fn real_roots(a: &[f64]) -> Vec<f64> {
    if a.iter().any(|c| !c.is_finite()) {
        return Vec::new();
    }
    let scale = a.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if !(scale > 0.0) {
        return Vec::new();
    }
    let mut degree = a.len().saturating_sub(1);
    while degree > 0 && a[degree].abs() <= 1e-13 * scale {
        degree -= 1;
    }
    let a = &a[..=degree];
    match degree {
        0 => return Vec::new(),
        1 => return vec![-a[0] / a[1]],
        _ => {}
    }
    let lead = a[degree];
    let bound = 1.0
        + a[..degree]
            .iter()
            .fold(0.0f64, |m, c| m.max((c / lead).abs()));
    let mut points = vec![-bound];
    points.extend(
        real_roots(&derivative(a))
            .into_iter()
            .filter(|c| c.abs() < bound),
    );
    points.push(bound);
    let mut roots: Vec<f64> = Vec::new();
    let push = |roots: &mut Vec<f64>, x: f64| {
        let close = roots
            .last()
            .is_some_and(|&r| (x - r).abs() <= 1e-12 * (1.0 + x.abs()));
        if !close {
            roots.push(x);
        }
    };
    // Magnitude of the terms at x: the rounding level of the polynomial's value there.
    let size = |x: f64| a.iter().rev().fold(0.0, |acc, &c| acc * x.abs() + c.abs());
    for (i, w) in points.windows(2).enumerate() {
        let (lo, hi) = (w[0], w[1]);
        let (flo, fhi) = (eval(a, lo), eval(a, hi));
        if i > 0 && flo.abs() <= 1e-12 * size(lo) {
            // A critical point on the axis: a double root.
            push(&mut roots, lo);
            continue;
        }
        if flo == 0.0 {
            push(&mut roots, lo);
        } else if flo.signum() != fhi.signum() && fhi != 0.0 {
            push(&mut roots, bisect(a, lo, hi, flo));
        }
    }
    if let Some(&last) = points.last()
        && eval(a, last) == 0.0
    {
        push(&mut roots, last);
    }
    roots
}

/// A root of `a` in `[lo, hi]`, where `a` changes sign and is monotone.
fn bisect(a: &[f64], mut lo: f64, mut hi: f64, flo: f64) -> f64 {
    let positive_at_lo = flo > 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let f = eval(a, mid);
        if f == 0.0 {
            return mid;
        }
        if (f > 0.0) == positive_at_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The coefficients of the polynomial of degree `N − 1` through `(x[i], y[i])`, by Gaussian
/// elimination with partial pivoting on the Vandermonde system (well conditioned for the five
/// points in [−1, 1] it is used with). `None` when two nodes coincide.
pub(crate) fn interpolate<const N: usize>(x: &[f64; N], y: &[f64; N]) -> Option<[f64; N]> {
    let mut m = [[0.0; N]; N];
    let mut rhs = *y;
    for (row, &xi) in m.iter_mut().zip(x) {
        let mut p = 1.0;
        for v in row.iter_mut() {
            *v = p;
            p *= xi;
        }
    }
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col] == 0.0 {
            return None;
        }
        m.swap(col, pivot);
        rhs.swap(col, pivot);
        for row in col + 1..N {
            let f = m[row][col] / m[col][col];
            for k in col..N {
                m[row][k] -= f * m[col][k];
            }
            rhs[row] -= f * rhs[col];
        }
    }
    let mut c = [0.0; N];
    for i in (0..N).rev() {
        let s: f64 = (i + 1..N).map(|k| m[i][k] * c[k]).sum();
        c[i] = (rhs[i] - s) / m[i][i];
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_roots(roots: &[f64]) -> Vec<f64> {
        let mut c = vec![1.0];
        for &r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (k, &ck) in c.iter().enumerate() {
                next[k + 1] += ck;
                next[k] -= r * ck;
            }
            c = next;
        }
        c
    }

    #[test]
    fn quartic_with_four_real_roots() {
        let want = [-3.0, -0.5, 0.25, 2.0];
        let got = real_roots(&from_roots(&want));
        assert_eq!(got.len(), 4, "{got:?}");
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{got:?}");
        }
    }

    #[test]
    fn quartic_with_a_double_and_complex_roots() {
        // (x − 1)² (x² + 1)
        let a = [1.0, -2.0, 2.0, -2.0, 1.0];
        let got = real_roots(&a);
        assert_eq!(got.len(), 1, "{got:?}");
        assert!((got[0] - 1.0).abs() < 1e-6);
        assert!(real_roots(&[1.0, 0.0, 1.0]).is_empty());
        assert!(real_roots(&[0.0; 5]).is_empty());
        assert!(real_roots(&[f64::NAN, 1.0]).is_empty());
    }

    #[test]
    fn interpolation_recovers_a_quartic() {
        let a = [0.3, -1.0, 2.0, 0.5, -0.7];
        let x = [-1.0, -0.5, 0.0, 0.5, 1.0];
        let y = x.map(|x| eval(&a, x));
        let c = interpolate(&x, &y).unwrap();
        for (c, a) in c.iter().zip(a) {
            assert!((c - a).abs() < 1e-14);
        }
    }
}
