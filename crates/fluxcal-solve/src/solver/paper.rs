//! `paper`: the seed paper's linear method exactly as published, to show what it gets wrong.

use faer::Mat;
use fluxcal_model::{ErrorModel, Quadric};

use super::{Estimate, Problem, Refusal, Solver};
use crate::dense::{tall_r, thin_svd};

/// The seed paper's §3 (Eqs. 14–17): the ten quadric regressors of the raw readings (nT) regressed
/// on `B0(n)` — not `B0(n)²`, which `C·Bm = |Bt|²` (Eq. 14) needs — by least squares, the
/// parameters read off `c1..c9` by Eq. (15) (`c10` unused). The normal equations (Eq. 17) are
/// singular for a constant reference, so they are solved as numpy's `lstsq` solves them: the
/// minimum-norm solution, singular values below `ε·max(N, 10)·σ₁` dropped. No gate, no σ.
///
/// Right only if the reference were `|Bt|²`. With a constant field every sample fits the constant
/// term alone (`c = B0 e10`), so the quadratic part, and with it `K` and `b`, is set by rounding or
/// noise: the estimate is wildly biased, or no ellipsoid at all (refused).
#[derive(Clone, Copy, Debug)]
pub struct PaperLinear;

impl Solver for PaperLinear {
    fn name(&self) -> &str {
        "paper"
    }

    fn summary(&self) -> &str {
        "the seed paper's Eq. 16 as published: quadric on B0 (not B0²), minimum-norm least squares"
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        let (data, weights) = super::ten_coefficient_data(problem)?;
        let n = data.len();
        // R of [√w D | √w B0], raw nT.
        let r = tall_r::<11>(n, |start, cols| {
            for k in 0..cols[0].len() {
                let i = start + k;
                let sw = weights.map_or(1.0, |w| w[i].sqrt());
                for (col, term) in cols.iter_mut().zip(Quadric::regressors(&data.bm[i])) {
                    col[k] = sw * term;
                }
                cols[10][k] = sw * data.b0[i];
            }
        });
        let design = Mat::<f64>::from_fn(10, 10, |i, j| r[i][j]);
        let svd = thin_svd(design.as_ref())
            .ok_or_else(|| Refusal::new("the SVD of the design did not converge"))?;
        let cutoff = f64::EPSILON * n.max(10) as f64 * svd.s[0];
        let mut c = [0.0; 10];
        for (k, &s) in svd.s.iter().enumerate() {
            if s > cutoff {
                let g: f64 = (0..10).map(|i| svd.u[(i, k)] * r[i][10]).sum::<f64>() / s;
                for (j, cj) in c.iter_mut().enumerate() {
                    *cj += g * svd.v[(j, k)];
                }
            }
        }
        let quadric = Quadric { c };
        let model = ErrorModel::from_quadric(&quadric).map_err(|_| {
            Refusal::new(
                "the published regression on B0 gives a quadric that is not an ellipsoid (its quadratic part is not positive definite): the constant term alone fits a constant reference",
            )
        })?;
        Ok(Estimate::closed_form(model))
    }
}
