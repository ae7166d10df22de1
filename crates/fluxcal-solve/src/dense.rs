//! Dense linear algebra: faer for the tall least squares and the small decompositions, always with
//! `Par::Seq` inside faer; plain arrays for the `p × p` (p ≤ 9) Cholesky work of the Gauss-Newton
//! steps.
//!
//! The tall least squares use a blocked tall-skinny QR ([`tall_r`]): the `n × C` matrix is never
//! formed. Blocks of [`QR_BLOCK`] rows are written below the running triangle and the
//! `(C + rows) × C` stack is factored by faer's Householder QR, so every factorisation works in
//! cache; the chunks of `crate::par` run in parallel and their triangles are merged in chunk
//! order, so the result does not depend on the thread count.

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::qr::no_pivoting::factor::{
    qr_in_place, qr_in_place_scratch, recommended_block_size,
};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::{Mat, MatMut, MatRef, Par};

use crate::par::map_chunks;

/// Rows per block of [`tall_r`]: a `(C + 1024) × 11` block (90 kB) stays in the L2 cache.
pub(crate) const QR_BLOCK: usize = 1024;
/// faer's Householder block size for the blocks of [`tall_r`]: for 11 columns the unblocked
/// factorisation (1) measured twice as fast as faer's recommendation (11).
const HOUSEHOLDER_BLOCK: usize = 1;

/// The running state of a blocked QR: the `C × C` triangle `R` so far, and a column-major work
/// buffer holding `[R; block]` with room for `max_rows` block rows.
struct BlockQr<const C: usize> {
    ld: usize,
    buf: Vec<f64>,
    coeff: Mat<f64>,
    scratch: MemBuffer,
    r: [[f64; C]; C],
}

impl<const C: usize> BlockQr<C> {
    fn new(max_rows: usize) -> Self {
        let ld = C + max_rows;
        let block = HOUSEHOLDER_BLOCK;
        BlockQr {
            ld,
            buf: vec![0.0; ld * C],
            coeff: Mat::zeros(block, C),
            scratch: MemBuffer::new(qr_in_place_scratch::<f64>(
                ld,
                C,
                block,
                Par::Seq,
                Default::default(),
            )),
            r: [[0.0; C]; C],
        }
    }

    /// Appends `rows` rows, written by `fill` into the `C` column slices (each `rows` long), and
    /// updates `R` to the triangle of `[R; rows]`.
    fn push(&mut self, rows: usize, fill: impl FnOnce(&mut [&mut [f64]; C])) {
        let m = C + rows;
        let ld = self.ld;
        {
            let mut cols = self.buf.chunks_exact_mut(ld);
            let mut slices: [&mut [f64]; C] = std::array::from_fn(|j| {
                let col = cols.next().unwrap_or_default();
                let (top, rest) = col.split_at_mut(C);
                for (i, t) in top.iter_mut().enumerate() {
                    *t = self.r[i][j];
                }
                &mut rest[..rows]
            });
            fill(&mut slices);
        }
        let a = MatMut::from_column_major_slice_with_stride_mut(&mut self.buf, m, C, ld);
        qr_in_place(
            a,
            self.coeff.as_mut(),
            Par::Seq,
            MemStack::new(&mut self.scratch),
            Default::default(),
        );
        for i in 0..C {
            for j in 0..C {
                self.r[i][j] = if j >= i { self.buf[j * ld + i] } else { 0.0 };
            }
        }
    }
}

/// The `C × C` triangle `R` of a Householder QR of the `n × C` matrix whose rows `start..start +
/// len` are written by `fill(start, columns)` (`columns[j]` is column `j` of those rows), by a
/// blocked tall-skinny QR: blocks of [`QR_BLOCK`] rows within each chunk of `crate::par`, the
/// chunks' triangles merged in chunk order. `RᵀR` is the Gram matrix of the rows; `Q` is dropped.
/// The signs of `R`'s rows are faer's.
pub(crate) fn tall_r<const C: usize>(
    n: usize,
    fill: impl Fn(usize, &mut [&mut [f64]; C]) + Sync,
) -> [[f64; C]; C] {
    let partial = map_chunks(n, |range| {
        let mut qr = BlockQr::<C>::new(QR_BLOCK.min(range.len()));
        let mut start = range.start;
        while start < range.end {
            let rows = QR_BLOCK.min(range.end - start);
            qr.push(rows, |cols| fill(start, cols));
            start += rows;
        }
        qr.r
    });
    let mut iter = partial.into_iter();
    let Some(mut r) = iter.next() else {
        return [[0.0; C]; C];
    };
    let mut merge = BlockQr::<C>::new(C);
    for next in iter {
        merge.r = r;
        merge.push(C, |cols| {
            for (j, col) in cols.iter_mut().enumerate() {
                for (i, x) in col.iter_mut().enumerate() {
                    *x = next[i][j];
                }
            }
        });
        r = merge.r;
    }
    r
}

/// The `min(m, n) × n` upper-trapezoidal factor `R` of a Householder QR of `a` (`Q` is dropped).
pub(crate) fn qr_r(mut a: Mat<f64>) -> Mat<f64> {
    let (m, n) = a.shape();
    let size = m.min(n);
    if size == 0 {
        return Mat::zeros(0, n);
    }
    let block = recommended_block_size::<f64>(m, n);
    let mut coeff = Mat::<f64>::zeros(block, size);
    let mut buffer = MemBuffer::new(qr_in_place_scratch::<f64>(
        m,
        n,
        block,
        Par::Seq,
        Default::default(),
    ));
    qr_in_place(
        a.as_mut(),
        coeff.as_mut(),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    );
    Mat::from_fn(size, n, |i, j| if j >= i { a[(i, j)] } else { 0.0 })
}

/// A thin SVD `A = U diag(s) Vᵀ`, singular values descending.
pub(crate) struct ThinSvd {
    pub s: Vec<f64>,
    pub u: Mat<f64>,
    pub v: Mat<f64>,
}

pub(crate) fn thin_svd(a: MatRef<'_, f64>) -> Option<ThinSvd> {
    let (m, n) = a.shape();
    let size = m.min(n);
    let mut s = Diag::<f64>::zeros(size);
    let mut u = Mat::<f64>::zeros(m, size);
    let mut v = Mat::<f64>::zeros(n, size);
    let mut buffer = MemBuffer::new(svd_scratch::<f64>(
        m,
        n,
        ComputeSvdVectors::Thin,
        ComputeSvdVectors::Thin,
        Par::Seq,
        Default::default(),
    ));
    svd(
        a,
        s.as_mut(),
        Some(u.as_mut()),
        Some(v.as_mut()),
        Par::Seq,
        MemStack::new(&mut buffer),
        Default::default(),
    )
    .ok()?;
    let s: Vec<f64> = (0..size).map(|i| s[i]).collect();
    if s.iter().any(|x| !x.is_finite()) {
        return None;
    }
    Some(ThinSvd { s, u, v })
}

/// Eigenvalues (ascending) of a symmetric 3×3 matrix, by cyclic Jacobi rotations (exact to
/// rounding for the tiny eigenvalues the gate looks at).
pub(crate) fn symmetric_eigenvalues3(m: &[[f64; 3]; 3]) -> [f64; 3] {
    let mut a = *m;
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-34 * diag || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J with the rotation in the (p, q) plane.
            for row in a.iter_mut() {
                let (rp, rq) = (row[p], row[q]);
                row[p] = c * rp - s * rq;
                row[q] = s * rp + c * rq;
            }
            for k in 0..3 {
                let (ap, aq) = (a[p][k], a[q][k]);
                a[p][k] = c * ap - s * aq;
                a[q][k] = s * ap + c * aq;
            }
        }
    }
    let mut e = [a[0][0], a[1][1], a[2][2]];
    e.sort_by(f64::total_cmp);
    e
}

/// Upper Cholesky factor `Rᵀ R = a` of a symmetric positive definite `p × p` matrix (upper
/// triangle read), or `None`.
pub(crate) fn cholesky<const P: usize>(a: &[[f64; P]; P]) -> Option<[[f64; P]; P]> {
    let mut r = [[0.0; P]; P];
    for i in 0..P {
        for j in i..P {
            let mut s = a[i][j];
            for k in 0..i {
                s -= r[k][i] * r[k][j];
            }
            if i == j {
                if !(s > 0.0) || !s.is_finite() {
                    return None;
                }
                r[i][i] = s.sqrt();
            } else {
                r[i][j] = s / r[i][i];
            }
        }
    }
    Some(r)
}

/// Solves `Rᵀ R x = b` given the upper Cholesky factor.
pub(crate) fn cholesky_solve<const P: usize>(r: &[[f64; P]; P], b: &[f64; P]) -> [f64; P] {
    let mut y = *b;
    for i in 0..P {
        for k in 0..i {
            y[i] -= r[k][i] * y[k];
        }
        y[i] /= r[i][i];
    }
    for i in (0..P).rev() {
        for k in i + 1..P {
            y[i] -= r[i][k] * y[k];
        }
        y[i] /= r[i][i];
    }
    y
}

/// The inverse of a symmetric positive definite matrix, computed after symmetric scaling to unit
/// diagonal (so the Cholesky works on a correlation-like matrix), or `None` when it is singular.
pub(crate) fn spd_inverse<const P: usize>(a: &[[f64; P]; P]) -> Option<[[f64; P]; P]> {
    let mut d = [0.0; P];
    for i in 0..P {
        if !(a[i][i] > 0.0) || !a[i][i].is_finite() {
            return None;
        }
        d[i] = 1.0 / a[i][i].sqrt();
    }
    let mut c = [[0.0; P]; P];
    for i in 0..P {
        for j in 0..P {
            c[i][j] = a[i][j] * d[i] * d[j];
        }
    }
    let r = cholesky(&c)?;
    let mut inv = [[0.0; P]; P];
    for j in 0..P {
        let mut e = [0.0; P];
        e[j] = 1.0;
        let col = cholesky_solve(&r, &e);
        for i in 0..P {
            inv[i][j] = col[i] * d[i] * d[j];
        }
    }
    Some(inv)
}

/// Fills the lower triangle of a matrix whose upper triangle was accumulated.
pub(crate) fn symmetrize<const P: usize>(a: &mut [[f64; P]; P]) {
    for i in 0..P {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
}

/// Extreme eigenvalue ratio `sqrt(λmax/λmin)` of a symmetric positive semi-definite matrix after
/// scaling to unit diagonal: the condition number of the column-scaled matrix whose Gram matrix
/// is `a`. Infinite when singular.
pub(crate) fn scaled_condition<const P: usize>(a: &[[f64; P]; P]) -> f64 {
    let mut d = [0.0; P];
    for i in 0..P {
        if !(a[i][i] > 0.0) || !a[i][i].is_finite() {
            return f64::INFINITY;
        }
        d[i] = 1.0 / a[i][i].sqrt();
    }
    // The singular values of the scaled Gram matrix's Cholesky factor are the square roots of its
    // eigenvalues; an SVD of that factor is more accurate than eigenvalues of the Gram matrix.
    let mut cc = [[0.0; P]; P];
    for (i, row) in cc.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][j] * d[i] * d[j];
        }
    }
    let Some(r) = cholesky(&cc) else {
        return f64::INFINITY;
    };
    let rm = Mat::<f64>::from_fn(P, P, |i, j| r[i][j]);
    match thin_svd(rm.as_ref()) {
        Some(svd) => {
            let (max, min) = (svd.s[0], svd.s[P - 1]);
            if min > 0.0 { max / min } else { f64::INFINITY }
        }
        None => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_eigenvalues_of_a_known_matrix() {
        let m = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
        let e = symmetric_eigenvalues3(&m);
        for (got, want) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 1e-14, "{e:?}");
        }
    }

    #[test]
    fn spd_inverse_is_an_inverse() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let inv = spd_inverse(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| a[i][k] * inv[k][j]).sum();
                assert!((p - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        assert!(spd_inverse(&[[1.0, 1.0], [1.0, 1.0]]).is_none());
    }

    #[test]
    fn tall_r_reproduces_the_gram_matrix_across_blocks_and_chunks() {
        let n = 2 * crate::par::CHUNK + QR_BLOCK + 37;
        let value =
            |i: usize, j: usize| ((i * 7 + j * 3) % 11) as f64 + 0.1 * j as f64 + 1e-4 * i as f64;
        let r = tall_r::<4>(n, |start, cols| {
            for (j, col) in cols.iter_mut().enumerate() {
                for (k, x) in col.iter_mut().enumerate() {
                    *x = value(start + k, j);
                }
            }
        });
        for i in 0..4 {
            for j in 0..4 {
                let ata: f64 = (0..n).map(|k| value(k, i) * value(k, j)).sum();
                let rtr: f64 = (0..4).map(|k| r[k][i] * r[k][j]).sum();
                assert!(
                    (ata - rtr).abs() < 1e-10 * ata.abs().max(1.0),
                    "{i} {j}: {ata} {rtr}"
                );
            }
            for j in 0..i {
                assert!(r[i][j].abs() < 1e-300);
            }
        }
        // Fewer rows than columns.
        let r = tall_r::<4>(2, |start, cols| {
            for (j, col) in cols.iter_mut().enumerate() {
                for (k, x) in col.iter_mut().enumerate() {
                    *x = value(start + k, j);
                }
            }
        });
        let ata: f64 = (0..2).map(|k| value(k, 3) * value(k, 3)).sum();
        let rtr: f64 = (0..4).map(|k| r[k][3] * r[k][3]).sum();
        assert!((ata - rtr).abs() < 1e-12 * ata);
    }

    #[test]
    fn qr_r_reproduces_the_gram_matrix() {
        let a = Mat::<f64>::from_fn(50, 4, |i, j| ((i * 7 + j * 3) % 11) as f64 + 0.1 * j as f64);
        let r = qr_r(a.clone());
        for i in 0..4 {
            for j in 0..4 {
                let ata: f64 = (0..50).map(|k| a[(k, i)] * a[(k, j)]).sum();
                let rtr: f64 = (0..4).map(|k| r[(k, i)] * r[(k, j)]).sum();
                assert!((ata - rtr).abs() < 1e-10 * ata.abs().max(1.0));
            }
        }
    }
}
