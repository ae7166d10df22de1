//! The per-sample residual `rₙ = |Bt(n)| − B0(n)` and its gradient, with everything that does
//! not depend on the sample (L, the trigonometry) computed once per parameter vector.
//!
//! `ErrorModel::correct_with_jacobian` recomputes `L` and the sines for every call; this kernel
//! computes the same derivatives (checked against it in the tests) in about thirty flops a sample.

use fluxcal_model::ErrorModel;
use fluxcal_model::linalg::{mat_vec, norm};

use crate::data::Data;
use crate::gauss_newton::{BLOCK, Evaluation, evaluate_qr};

/// A residual model with `P` parameters.
pub(crate) trait Kernel<const P: usize>: Sized + Sync {
    /// The kernel at parameters `p`, or `None` when `p` is not a valid sensor model.
    fn new(p: &[f64; P]) -> Option<Self>;
    /// `rₙ` and `∂rₙ/∂p`.
    fn eval(&self, bm: &[f64; 3], b0: f64) -> (f64, [f64; P]);
    /// `rₙ` alone.
    fn residual(&self, bm: &[f64; 3], b0: f64) -> f64;
    /// `r[k]`, `g[·][k]` for the samples `bm[k]`, `b0[k]` of a block (at most `BLOCK`); entries
    /// beyond `bm.len()` are left finite but meaningless (the caller gives them weight 0).
    #[inline(always)]
    fn eval_block(
        &self,
        bm: &[[f64; 3]],
        b0: &[f64],
        r: &mut [f64; BLOCK],
        g: &mut [[f64; BLOCK]; P],
    ) {
        for (k, (bm, &b0)) in bm.iter().zip(b0).enumerate() {
            let (rk, gk) = self.eval(bm, b0);
            r[k] = rk;
            for i in 0..P {
                g[i][k] = gk[i];
            }
        }
    }
    /// The QR variant of the evaluation (`gauss_newton::evaluate_qr` with `P + 1` columns).
    fn evaluate_qr(&self, data: &Data, weights: Option<&[f64]>) -> Evaluation<P>;
}

/// The number of parameters of [`FullKernel`]: the static model's ([`ErrorModel::N_PARAMETERS`]).
pub(crate) const FULL: usize = ErrorModel::N_PARAMETERS;

/// The nine-parameter model, parameters in the order of `ErrorModel::to_params`.
pub(crate) struct FullKernel {
    l: [[f64; 3]; 3],
    b: [f64; 3],
    inv_k: [f64; 3],
    k: [f64; 3],
    /// Coefficients of `K w` in the three `∂A/∂θ` rows (see `correct_with_jacobian`).
    dtheta: [[f64; 3]; 3],
}

impl Kernel<FULL> for FullKernel {
    fn new(p: &[f64; FULL]) -> Option<Self> {
        let model = ErrorModel::from_params(p);
        model.validate().ok()?;
        let l = model.correction_matrix();
        if l.iter().flatten().any(|x| !x.is_finite()) {
            return None;
        }
        let [tx, ty, tz] = model.theta;
        let (sx, cx) = tx.sin_cos();
        let (sy, cy) = ty.sin_cos();
        let (sz, cz) = tz.sin_cos();
        Some(FullKernel {
            l,
            b: model.offset,
            k: model.scale,
            inv_k: [1.0 / p[0], 1.0 / p[1], 1.0 / p[2]],
            dtheta: [
                [-cz * sx, cz * cx, 0.0],
                [0.0, -sy, cy],
                [-sz * cx, -sz * sx, cz],
            ],
        })
    }

    #[inline(always)]
    fn eval(&self, bm: &[f64; 3], b0: f64) -> (f64, [f64; FULL]) {
        let w = mat_vec(&self.l, bm); // Bt + b
        let bt = [w[0] - self.b[0], w[1] - self.b[1], w[2] - self.b[2]];
        let mag = norm(&bt);
        // A zero corrected field has no direction; its gradient is taken as zero.
        let inv = if mag > 0.0 { 1.0 / mag } else { 0.0 };
        let u = [bt[0] * inv, bt[1] * inv, bt[2] * inv];
        let kw = [self.k[0] * w[0], self.k[1] * w[1], self.k[2] * w[2]];
        let d = &self.dtheta;
        let s0 = d[0][0] * kw[0] + d[0][1] * kw[1];
        let s1 = d[1][1] * kw[1] + d[1][2] * kw[2];
        let s2 = d[2][0] * kw[0] + d[2][1] * kw[1] + d[2][2] * kw[2];
        // ∂Bt/∂θ_t = −L[:, row_t] s_t with rows (0, 1, 0); projected on u that is −s_t (Lᵀu)[row_t].
        let ltu0 = self.l[0][0] * u[0];
        let ltu1 = self.l[0][1] * u[0] + self.l[1][1] * u[1];
        let g = [
            -u[0] * w[0] * self.inv_k[0],
            -u[1] * w[1] * self.inv_k[1],
            -u[2] * w[2] * self.inv_k[2],
            -s0 * ltu0,
            -s1 * ltu1,
            -s2 * ltu0,
            -u[0],
            -u[1],
            -u[2],
        ];
        (mag - b0, g)
    }

    #[inline(always)]
    fn residual(&self, bm: &[f64; 3], b0: f64) -> f64 {
        let w = mat_vec(&self.l, bm);
        norm(&[w[0] - self.b[0], w[1] - self.b[1], w[2] - self.b[2]]) - b0
    }

    /// The same arithmetic as `eval`, written column-wise over the block so that the compiler
    /// vectorises it (sqrt and division included).
    #[inline(always)]
    fn eval_block(
        &self,
        bm: &[[f64; 3]],
        b0: &[f64],
        r: &mut [f64; BLOCK],
        g: &mut [[f64; BLOCK]; FULL],
    ) {
        let mut x = [[0.0; BLOCK]; 3];
        let mut t = [0.0; BLOCK];
        for (k, (bm, &b0)) in bm.iter().zip(b0).enumerate().take(BLOCK) {
            x[0][k] = bm[0];
            x[1][k] = bm[1];
            x[2][k] = bm[2];
            t[k] = b0;
        }
        let l = &self.l;
        let d = &self.dtheta;
        for k in 0..BLOCK {
            let v = [x[0][k], x[1][k], x[2][k]];
            let w = [
                l[0][0] * v[0] + l[0][1] * v[1] + l[0][2] * v[2],
                l[1][0] * v[0] + l[1][1] * v[1] + l[1][2] * v[2],
                l[2][0] * v[0] + l[2][1] * v[1] + l[2][2] * v[2],
            ];
            let bt = [w[0] - self.b[0], w[1] - self.b[1], w[2] - self.b[2]];
            let mag = (bt[0] * bt[0] + bt[1] * bt[1] + bt[2] * bt[2]).sqrt();
            let inv = if mag > 0.0 { 1.0 / mag } else { 0.0 };
            let u = [bt[0] * inv, bt[1] * inv, bt[2] * inv];
            let kw = [self.k[0] * w[0], self.k[1] * w[1], self.k[2] * w[2]];
            let s0 = d[0][0] * kw[0] + d[0][1] * kw[1];
            let s1 = d[1][1] * kw[1] + d[1][2] * kw[2];
            let s2 = d[2][0] * kw[0] + d[2][1] * kw[1] + d[2][2] * kw[2];
            let ltu0 = l[0][0] * u[0];
            let ltu1 = l[0][1] * u[0] + l[1][1] * u[1];
            r[k] = mag - t[k];
            g[0][k] = -u[0] * w[0] * self.inv_k[0];
            g[1][k] = -u[1] * w[1] * self.inv_k[1];
            g[2][k] = -u[2] * w[2] * self.inv_k[2];
            g[3][k] = -s0 * ltu0;
            g[4][k] = -s1 * ltu1;
            g[5][k] = -s2 * ltu0;
            g[6][k] = -u[0];
            g[7][k] = -u[1];
            g[8][k] = -u[2];
        }
    }

    fn evaluate_qr(&self, data: &Data, weights: Option<&[f64]>) -> Evaluation<FULL> {
        evaluate_qr::<Self, FULL, { FULL + 1 }>(self, data, weights)
    }
}

/// The offsets-only model: `Bt = Bm − b`, parameters `(bx, by, bz)`.
pub(crate) struct OffsetsKernel {
    b: [f64; 3],
}

impl Kernel<3> for OffsetsKernel {
    fn new(p: &[f64; 3]) -> Option<Self> {
        p.iter()
            .all(|x| x.is_finite())
            .then_some(OffsetsKernel { b: *p })
    }

    #[inline(always)]
    fn eval(&self, bm: &[f64; 3], b0: f64) -> (f64, [f64; 3]) {
        let bt = [bm[0] - self.b[0], bm[1] - self.b[1], bm[2] - self.b[2]];
        let mag = norm(&bt);
        let inv = if mag > 0.0 { 1.0 / mag } else { 0.0 };
        (mag - b0, [-bt[0] * inv, -bt[1] * inv, -bt[2] * inv])
    }

    #[inline(always)]
    fn residual(&self, bm: &[f64; 3], b0: f64) -> f64 {
        norm(&[bm[0] - self.b[0], bm[1] - self.b[1], bm[2] - self.b[2]]) - b0
    }

    fn evaluate_qr(&self, data: &Data, weights: Option<&[f64]>) -> Evaluation<3> {
        evaluate_qr::<Self, 3, 4>(self, data, weights)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_kernel_matches_the_model_crates_jacobian() {
        let m = ErrorModel {
            scale: [1.00566, 0.999516, 1.002954],
            theta: [0.026, -0.0014, 0.0035],
            offset: [130.242, 45.845, 20.39],
        };
        let k = FullKernel::new(&m.to_params()).unwrap();
        for bm in [[31_000.0, -12_000.0, 40_500.0], [-3000.0, 2500.0, -1200.0]] {
            let (bt, jac) = m.correct_with_jacobian(&bm);
            let mag = norm(&bt);
            let (r, g) = k.eval(&bm, 1000.0);
            assert!((r - (mag - 1000.0)).abs() < 1e-9);
            let (mut rb, mut gb) = ([0.0; BLOCK], [[0.0; BLOCK]; FULL]);
            k.eval_block(&[bm], &[1000.0], &mut rb, &mut gb);
            assert!((rb[0] - r).abs() < 1e-9);
            for j in 0..FULL {
                assert!((gb[j][0] - g[j]).abs() < 1e-12 * g[j].abs().max(1.0));
            }
            assert!((k.residual(&bm, 1000.0) - r).abs() < 1e-9);
            for j in 0..FULL {
                let want: f64 = (0..3).map(|i| bt[i] / mag * jac[i][j]).sum();
                assert!(
                    (g[j] - want).abs() < 1e-9 * want.abs().max(1.0),
                    "{j}: {} vs {want}",
                    g[j]
                );
            }
        }
    }

    #[test]
    fn invalid_parameters_give_no_kernel() {
        let mut p = ErrorModel::IDEAL.to_params();
        p[1] = -1.0;
        assert!(FullKernel::new(&p).is_none());
        assert!(OffsetsKernel::new(&[f64::NAN, 0.0, 0.0]).is_none());
    }
}
