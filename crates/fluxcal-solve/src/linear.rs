//! The linear step: regress the ten quadric regressors on `B0²`, then fix the weak direction by
//! the physical constraint `c10 = |b|²` (docs/solver.md, "Linear step").
//!
//! 1. `x = Bm / s` with `s` the median `|Bm|`, target `y = (B0/s)²`; the columns of the design
//!    `D = [φ(x)]` are scaled to unit norm.
//! 2. Householder QR of `[D | y]` (N × 11, blocked: `dense::tall_r`, never formed) gives the
//!    10 × 10 `R` and `z = Qᵀy` (columns scaled on `R`); a small SVD
//!    `R = U Σ Vᵀ` gives `g = Uᵀ z`.
//! 3. Noise-free, `gᵢ = σᵢ vᵢᵀ c` for every i, so `c` lies on the line
//!    `c(t) = Σ_{i≤9} vᵢ gᵢ/σᵢ + t v₁₀`, whatever σ₁₀ is (zero for a constant reference).
//! 4. `t` solves `det M(t) · (c10(t) − ¼ p(t)ᵀ M(t)⁻¹ p(t)) = 0`, a quartic: interpolated at five
//!    points, real roots bracketed, polished by Newton on the directly evaluated function; the
//!    roots with `M(t)` positive definite are kept and the one with the least misfit
//!    `(σ₁₀ t − g₁₀)²` wins.

use faer::Mat;
use fluxcal_model::linalg::det3;
use fluxcal_model::{ErrorModel, Quadric};

use crate::data::{Data, median, median_magnitude};
use crate::dense::{tall_r, thin_svd};
use crate::error::{Degeneracy, SolveError};
use crate::gate::MIN_DESIGN_RATIO;
use crate::poly;
use crate::types::LinearFit;

/// `φ(v)`: the ten terms of a quadric in `v`, `[x², y², z², xy, xz, yz, x, y, z, 1]`, the columns
/// of the linear step's design (and of the gate's two-cone measure).
pub(crate) fn quadric_terms([x, y, z]: [f64; 3]) -> [f64; 10] {
    [x * x, y * y, z * z, x * y, x * z, y * z, x, y, z, 1.0]
}

/// How closely a root must satisfy `c10 = |b|²` in the scaled coordinates (where `q(x) ≈ 1` on
/// the data): polished roots reach rounding level, spurious ones miss by orders of magnitude.
const CONSTRAINT_TOLERANCE: f64 = 1e-9;

/// No magnetometer's axes differ in gain by this factor. A root beside the triple root where
/// `M(t)` is singular can pass the constraint's tolerance; its model maps every reading onto
/// nearly one vector (scale factors of hundreds and 10⁵, an offset as large as the field), which
/// a reference that barely varies cannot tell from the sensor (its misfit along the weak
/// direction is noise) and Gauss-Newton does not leave.
const MAX_GAIN_RATIO: f64 = 100.0;

/// Whether the quadric's model has axis gains within [`MAX_GAIN_RATIO`] of each other.
fn plausible_gains(quadric: &Quadric) -> bool {
    ErrorModel::from_quadric(quadric).is_ok_and(|m| {
        let lo = m.scale.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = m.scale.iter().copied().fold(0.0, f64::max);
        lo > 0.0 && hi <= MAX_GAIN_RATIO * lo
    })
}

/// The linear step on validated data.
pub(crate) fn linear_step(data: &Data) -> Result<LinearFit, SolveError> {
    Design::new(data, median_magnitude(data))?.solve(data)
}

/// The factored, scaled quadric design: what the gate measures and the solution is built from.
pub(crate) struct Design {
    scale: f64,
    col_norm: [f64; 10],
    /// The triangle of the unscaled `[D | y]`.
    r: [[f64; 11]; 11],
    /// Singular values of the scaled design, descending.
    pub sv: [f64; 10],
    /// `Uᵀ Qᵀ y`.
    g: [f64; 10],
    /// Right singular vectors, `v[i]` the i-th.
    v: [[f64; 10]; 10],
}

impl Design {
    /// Factors the design. `median_magnitude` is the median `|Bm|` (the scale `s`, see
    /// [`design_scale`]).
    pub(crate) fn new(data: &Data, median_magnitude: f64) -> Result<Design, SolveError> {
        let n = data.len();
        if n < 10 {
            return Err(SolveError::TooFewSamples { n, needed: 10 });
        }
        let scale = design_scale(data, median_magnitude);
        let inv_s = 1.0 / scale;

        // R of [D | y] with D = φ(Bm/s), y = (B0/s)², by the blocked QR (the N × 11 matrix is
        // never formed). Every column is O(1) already.
        let r = tall_r::<11>(n, |start, cols| {
            let rows = cols[0].len();
            let bm = &data.bm[start..start + rows];
            let b0 = &data.b0[start..start + rows];
            for (k, (bm, &b0)) in bm.iter().zip(b0).enumerate() {
                let terms = quadric_terms(bm.map(|v| v * inv_s));
                for (col, value) in cols.iter_mut().zip(terms) {
                    col[k] = value;
                }
                let t = b0 * inv_s;
                cols[10][k] = t * t;
            }
        });
        // Unit-norm columns: ‖D e_j‖ = ‖R e_j‖, and R diag(1/‖D_j‖) is the triangle of the
        // column-scaled design.
        let mut col_norm = [1.0; 10];
        for (j, cn) in col_norm.iter_mut().enumerate() {
            let norm = (0..=j).map(|i| r[i][j] * r[i][j]).sum::<f64>().sqrt();
            if norm > 0.0 && norm.is_finite() {
                *cn = norm;
            }
        }
        let z: [f64; 10] = std::array::from_fn(|i| r[i][10]);
        let rs = Mat::<f64>::from_fn(10, 10, |i, j| r[i][j] / col_norm[j]);
        let svd = thin_svd(rs.as_ref()).ok_or_else(|| SolveError::Numerical {
            what: "the SVD of the quadric design did not converge".into(),
        })?;
        Ok(Design {
            scale,
            col_norm,
            r,
            sv: std::array::from_fn(|i| svd.s[i]),
            g: std::array::from_fn(|i| (0..10).map(|k| svd.u[(k, i)] * z[k]).sum()),
            v: std::array::from_fn(|i| std::array::from_fn(|k| svd.v[(k, i)])),
        })
    }

    /// `σ9/σ1`: how far the design is from losing a second direction (0 when σ1 = 0).
    pub(crate) fn ratio(&self) -> f64 {
        if self.sv[0] > 0.0 {
            self.sv[8] / self.sv[0]
        } else {
            0.0
        }
    }

    /// The constrained solution.
    pub(crate) fn solve(&self, data: &Data) -> Result<LinearFit, SolveError> {
        let Design {
            scale,
            col_norm,
            r,
            sv,
            g,
            v,
        } = self;
        let (scale, sv, g) = (*scale, *sv, *g);
        let n = data.len();
        let ratio = self.ratio();
        if !(ratio >= MIN_DESIGN_RATIO) {
            return Err(SolveError::Unidentifiable {
                reason: Degeneracy::IllConditioned,
                model: crate::ModelKind::Full,
                n_samples: n,
                direction_eigenvalues: [f64::NAN; 3],
                spread_eigenvalues: [f64::NAN; 3],
                raw_direction_eigenvalues: [f64::NAN; 3],
                condition_number: f64::NAN,
                offsets_condition_number: f64::NAN,
                design_ratio: ratio,
                direction_design_ratio: f64::NAN,
            });
        }

        // The truncated solution over the nine strong directions, in scaled-column coordinates.
        let mut base = [0.0; 10];
        for i in 0..9 {
            let vi = v[i];
            let coef = g[i] / sv[i];
            for (b, vk) in base.iter_mut().zip(vi) {
                *b += coef * vk;
            }
        }
        let weak = v[9];
        // Back to the coefficients of the quadric in x = Bm/s.
        let line = Line {
            base: std::array::from_fn(|k| base[k] / col_norm[k]),
            dir: std::array::from_fn(|k| weak[k] / col_norm[k]),
        };
        let misfit = |t: f64| (sv[9] * t - g[9]).powi(2);

        let tau = {
            let norm = base.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > 0.0 && norm.is_finite() {
                norm
            } else {
                1.0
            }
        };
        let mut best: Option<(f64, f64)> = None; // (misfit, t)
        for t in constraint_roots(&line, tau) {
            // Keep roots of the constraint itself: M positive definite and c10 = |b|² to rounding.
            // This drops the roots `h` gains from its factor det M (a triple root where M(t) = 0).
            let q = line.at(t);
            let Some(residual) = q.constraint_residual() else {
                continue;
            };
            if !(residual.abs() <= CONSTRAINT_TOLERANCE * (1.0 + q.c[9].abs())) {
                continue;
            }
            if !plausible_gains(&unscale(&q, scale)) {
                continue;
            }
            let m = misfit(t);
            if best.is_none_or(|(bm, _)| m < bm) {
                best = Some((m, t));
            }
        }
        let (t, weak_direction_used) = match best {
            Some((_, t)) => (t, true),
            // No admissible root: fall back on the plain least-squares value, if there is one.
            None if sv[9] > 0.0 => (g[9] / sv[9], false),
            None => return Err(SolveError::NotEllipsoid),
        };
        let qx = line.at(t);
        let quadric = unscale(&qx, scale);
        let model = ErrorModel::from_quadric(&quadric).map_err(|_| SolveError::NotEllipsoid)?;
        // |D c − y| = |R [c; −1]| (Q is orthogonal): no pass over the data.
        let residual_rms_nt2 = {
            let coef: [f64; 11] = std::array::from_fn(|k| if k < 10 { qx.c[k] } else { -1.0 });
            let ss: f64 = (0..11)
                .map(|i| (i..11).map(|j| r[i][j] * coef[j]).sum::<f64>().powi(2))
                .sum();
            scale * scale * (ss / n as f64).sqrt()
        };
        Ok(LinearFit {
            quadric,
            model,
            singular_values: sv,
            weak_direction_used,
            scale_nt: scale,
            residual_rms_nt2,
        })
    }
}

/// The scale `s` the readings are divided by: the median `|Bm|`, or the median reference when
/// the readings are all zero.
fn design_scale(data: &Data, median_magnitude: f64) -> f64 {
    let s = median_magnitude;
    if s > 0.0 && s.is_finite() {
        return s;
    }
    let mut b0: Vec<f64> = data.b0.to_vec();
    median(&mut b0)
}

/// The quadric in nT from the quadric in `x = Bm/s`: `q(Bm) = s² q_x(Bm/s)`.
fn unscale(qx: &Quadric, s: f64) -> Quadric {
    let mut c = qx.c;
    for ci in &mut c[6..9] {
        *ci *= s;
    }
    c[9] *= s * s;
    Quadric { c }
}

/// The line of quadrics `base + t·dir` (coefficients in `x = Bm/s`).
struct Line {
    base: [f64; 10],
    dir: [f64; 10],
}

impl Line {
    fn at(&self, t: f64) -> Quadric {
        Quadric {
            c: std::array::from_fn(|k| self.base[k] + t * self.dir[k]),
        }
    }

    /// `h(t) = det M · c10 − ¼ pᵀ adj(M) p`, which is `det M · (c10 − |b|²)`: a quartic in t.
    fn constraint(&self, t: f64) -> f64 {
        let q = self.at(t);
        let m = q.quadratic_part();
        let p = q.linear_part();
        let adj = adjugate(&m);
        let padjp: f64 = (0..3)
            .map(|i| (0..3).map(|j| p[i] * adj[i][j] * p[j]).sum::<f64>())
            .sum();
        det3(&m) * q.c[9] - 0.25 * padjp
    }
}

/// The adjugate (transposed cofactor matrix) of a 3×3 matrix: `M adj(M) = det(M) I`.
pub(crate) fn adjugate(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let c =
        |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    [
        [c(1, 2, 1, 2), -c(0, 2, 1, 2), c(0, 1, 1, 2)],
        [-c(1, 2, 0, 2), c(0, 2, 0, 2), -c(0, 1, 0, 2)],
        [c(1, 2, 0, 1), -c(0, 2, 0, 1), c(0, 1, 0, 1)],
    ]
}

/// The real roots `t` of the constraint quartic along `line`, each polished by Newton's method
/// on the directly evaluated function. `tau` sets the scale of the interpolation nodes.
fn constraint_roots(line: &Line, tau: f64) -> Vec<f64> {
    let nodes = [-1.0, -0.5, 0.0, 0.5, 1.0];
    let values = nodes.map(|u| line.constraint(tau * u));
    let Some(coef) = poly::interpolate(&nodes, &values) else {
        return Vec::new();
    };
    let deriv = poly::derivative(&coef);
    poly::real_roots(&coef)
        .into_iter()
        .map(|u| {
            let mut u = u;
            let mut f = line.constraint(tau * u);
            for _ in 0..8 {
                let d = poly::eval(&deriv, u);
                if !(d != 0.0) || !d.is_finite() {
                    break;
                }
                let next = u - f / d;
                let fnext = line.constraint(tau * next);
                if !(fnext.abs() < f.abs()) {
                    break;
                }
                u = next;
                f = fnext;
            }
            tau * u
        })
        .filter(|t| t.is_finite())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adjugate_times_matrix_is_det_identity() {
        let m = [[2.0, 0.3, -0.1], [0.3, 1.5, 0.2], [-0.1, 0.2, 1.1]];
        let adj = adjugate(&m);
        let d = det3(&m);
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|k| m[i][k] * adj[k][j]).sum();
                assert!((p - if i == j { d } else { 0.0 }).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn constraint_vanishes_on_a_model_quadric() {
        let model = ErrorModel {
            scale: [1.01, 0.99, 1.003],
            theta: [0.02, -0.01, 0.004],
            offset: [0.03, -0.02, 0.01],
        };
        let q = model.quadric();
        let line = Line {
            base: q.c,
            dir: [0.0; 10],
        };
        assert!(line.constraint(0.0).abs() < 1e-15);
    }
}
