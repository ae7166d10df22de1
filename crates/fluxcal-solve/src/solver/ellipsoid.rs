//! `ellipsoid`: the MEMS literature's algebraic ellipsoid fit (MATLAB `magcal`, fit type "sym").

use faer::Mat;
use fluxcal_model::linalg::{det3, dot, mat_vec};
use fluxcal_model::{ErrorModel, Quadric};

use super::{Estimate, Problem, Refusal, Solver};
use crate::dense::{tall_r, thin_svd};
use crate::linear::adjugate;

/// The eigenvector ellipsoid fit of the MEMS literature, as MATLAB's `magcal` does it for a
/// symmetric soft-iron matrix: the rows `[x², 2xy, 2xz, y², 2yz, z², x, y, z, 1]` of the readings,
/// the coefficient vector β of unit norm that minimises `|Dβ|` (the eigenvector of `DᵀD` with the
/// smallest eigenvalue, here the last right singular vector of `R` from a QR of `D`, which is the
/// same vector, computed more accurately), the centre `v = −½ M⁻¹ p` and radius
/// `r² = vᵀMv − β10` of the ellipsoid `(Bm − v)ᵀ M (Bm − v) = r²`.
///
/// The mapping to the model: `magcal` returns `W = √(M/r²)·B` (symmetric) and the field `B` it
/// estimated; scalar calibration cannot see a rotation of the frame, so only `WᵀW = M·B0²/r²` is
/// kept and factored as the model's `(A K)⁻ᵀ(A K)⁻¹` (Cholesky), with `B0` the reference's mean.
/// The readings are divided by their rms magnitude before the fit (numerical conditioning; the
/// ellipsoid is the same).
///
/// Right when the field magnitude is constant (the reference is used only for the scale) and
/// the noise is small against the field: minimising the algebraic distance `|Dβ|` is biased for
/// noisy data, more so for an ellipsoid that is not a sphere. No σ.
#[derive(Clone, Copy, Debug)]
pub struct Ellipsoid;

impl Solver for Ellipsoid {
    fn name(&self) -> &str {
        "ellipsoid"
    }

    fn summary(&self) -> &str {
        "MEMS literature's eigenvector ellipsoid fit (MATLAB magcal, symmetric), scaled to the reference"
    }

    fn solve(&self, problem: &Problem) -> Result<Estimate, Refusal> {
        let (data, weights) = super::ten_coefficient_data(problem)?;
        let n = data.len();
        let s = (data
            .bm
            .iter()
            .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            .sum::<f64>()
            / n as f64)
            .sqrt();
        if !(s > 0.0) {
            return Err(Refusal::new("every reading is zero"));
        }
        let r = tall_r::<10>(n, |start, cols| {
            for k in 0..cols[0].len() {
                let i = start + k;
                let sw = weights.map_or(1.0, |w| w[i].sqrt());
                let [x, y, z] = data.bm[i].map(|v| v / s);
                let row = [
                    x * x,
                    2.0 * x * y,
                    2.0 * x * z,
                    y * y,
                    2.0 * y * z,
                    z * z,
                    x,
                    y,
                    z,
                    1.0,
                ];
                for (col, term) in cols.iter_mut().zip(row) {
                    col[k] = sw * term;
                }
            }
        });
        let design = Mat::<f64>::from_fn(10, 10, |i, j| r[i][j]);
        let svd = thin_svd(design.as_ref())
            .ok_or_else(|| Refusal::new("the SVD of the ellipsoid design did not converge"))?;
        let beta: [f64; 10] = std::array::from_fn(|j| svd.v[(j, 9)]);
        // β in the quadric's basis (cross terms without the factor 2), for readings in units of s.
        let mut c = [
            beta[0],
            beta[3],
            beta[5],
            2.0 * beta[1],
            2.0 * beta[2],
            2.0 * beta[4],
            beta[6],
            beta[7],
            beta[8],
            beta[9],
        ];
        if det3(&Quadric { c }.quadratic_part()) < 0.0 {
            c = c.map(|x| -x);
        }
        let unit = Quadric { c };
        let (m, p) = (unit.quadratic_part(), unit.linear_part());
        let det = det3(&m);
        if !(det > 0.0) {
            return Err(Refusal::new(
                "the fitted quadric is degenerate (no centre): the attitudes do not cover enough of the sphere",
            ));
        }
        // v = −½ M⁻¹ p = −½ adj(M) p / det(M).
        let centre = mat_vec(&adjugate(&m), &p).map(|x| -0.5 * x / det);
        let radius2 = dot(&centre, &mat_vec(&m, &centre)) - c[9];
        if !(radius2 > 0.0) {
            return Err(Refusal::new(
                "the fitted quadric is not an ellipsoid (no real radius): the attitudes do not cover enough of the sphere",
            ));
        }
        let b0 = data.b0.iter().sum::<f64>() / n as f64;
        // Back to nT: φ(Bm/s) has quadratic terms /s² and linear terms /s.
        let k = b0 * b0 / radius2;
        let mut scaled = c;
        for (j, cj) in scaled.iter_mut().enumerate() {
            *cj *= k * match j {
                0..=5 => 1.0 / (s * s),
                6..=8 => 1.0 / s,
                _ => 1.0,
            };
        }
        let model = ErrorModel::from_quadric(&Quadric { c: scaled }).map_err(|_| {
            Refusal::new(
                "the fitted quadric is not an ellipsoid (its quadratic part is not positive definite): the attitudes do not cover enough of the sphere",
            )
        })?;
        Ok(Estimate::closed_form(model))
    }
}
