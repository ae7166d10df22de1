//! The temperature-dependent model `Bm = A(θ(T)) K(T) (Bt + b(T))` (docs/model.md, "Temperature").
//!
//! With `ΔT = T − T0`, T the probe's own temperature (°C) and T0 a reference temperature:
//!
//! ```text
//! K(T) = diag(kᵢ (1 + αᵢ ΔT))      α: 1/°C, relative
//! b(T) = b + β ΔT                  β: nT/°C, in the true frame
//! θ(T) = θ + γ ΔT                  γ: rad/°C (`thermal-full` only; zero for `thermal`)
//! ```
//!
//! At each temperature the model is an ordinary [`ErrorModel`] ([`ThermalModel::at`]), so the
//! inverse is the static one's, `Bt = L(T) Bm − b(T)`.

use serde::{Deserialize, Serialize};

use crate::mat3::Vec3;
use crate::model::ErrorModel;
use crate::parameters::ModelKind;

/// The number of parameters of the `thermal-full` kind: `k, θ, b, α, β, γ`.
const FULL_COUNT: usize = ModelKind::ThermalFull.count();

/// A fluxgate whose scale factors, offsets and (optionally) angles move linearly with its
/// temperature.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThermalModel {
    /// The static model at the reference temperature `t0_c`.
    pub at_t0: ErrorModel,
    /// The reference temperature T0, °C.
    pub t0_c: f64,
    /// `α`: the relative change of each scale factor per °C (1/°C).
    pub scale_per_c: Vec3,
    /// `β`: the change of each offset per °C, nT/°C (true frame).
    pub offset_nt_per_c: Vec3,
    /// `γ`: the change of each non-orthogonality angle per °C, rad/°C (zero for `thermal`).
    pub theta_rad_per_c: Vec3,
}

impl ThermalModel {
    /// The model with no temperature dependence: `at_t0` at every temperature.
    pub fn constant(at_t0: ErrorModel, t0_c: f64) -> Self {
        ThermalModel {
            at_t0,
            t0_c,
            scale_per_c: [0.0; 3],
            offset_nt_per_c: [0.0; 3],
            theta_rad_per_c: [0.0; 3],
        }
    }

    /// The static model at temperature `t_c` (°C).
    pub fn at(&self, t_c: f64) -> ErrorModel {
        let dt = t_c - self.t0_c;
        let m = &self.at_t0;
        ErrorModel {
            scale: std::array::from_fn(|i| m.scale[i] * (1.0 + self.scale_per_c[i] * dt)),
            theta: std::array::from_fn(|i| m.theta[i] + self.theta_rad_per_c[i] * dt),
            offset: std::array::from_fn(|i| m.offset[i] + self.offset_nt_per_c[i] * dt),
        }
    }

    /// Forward model: what the sensor reads, nT, for the true field `bt` (nT) at `t_c` (°C).
    pub fn measure(&self, bt: &Vec3, t_c: f64) -> Vec3 {
        self.at(t_c).measure(bt)
    }

    /// Inverse model: the true field, nT, behind a reading `bm` (nT) taken at `t_c` (°C).
    pub fn correct(&self, bm: &Vec3, t_c: f64) -> Vec3 {
        self.at(t_c).correct(bm)
    }

    /// The parameters of `kind` in its order (`k, θ, b, α, β`, and `γ` for `thermal-full`).
    pub fn to_params(&self, kind: ModelKind) -> Vec<f64> {
        let n = kind.count();
        let mut p = self.at_t0.to_params().to_vec();
        p.extend(self.scale_per_c);
        p.extend(self.offset_nt_per_c);
        p.extend(self.theta_rad_per_c);
        p.truncate(n);
        p
    }

    /// The inverse of [`ThermalModel::to_params`] (`γ` zero for `thermal`); `None` when `p`
    /// does not have `kind`'s count.
    pub fn from_params(kind: ModelKind, p: &[f64], t0_c: f64) -> Option<Self> {
        if p.len() != kind.count() {
            return None;
        }
        let three =
            |at: usize| -> Vec3 { p.get(at..at + 3).map_or([0.0; 3], |s| [s[0], s[1], s[2]]) };
        let n = ErrorModel::N_PARAMETERS;
        Some(ThermalModel {
            at_t0: ErrorModel::from_params(p[..n].try_into().ok()?),
            t0_c,
            scale_per_c: three(n),
            offset_nt_per_c: three(n + 3),
            theta_rad_per_c: three(n + 6),
        })
    }

    /// The corrected field `Bt = L(T) Bm − b(T)` and its derivatives with respect to the
    /// eighteen parameters `k, θ, b, α, β, γ` (`jac[i][j] = ∂Bt_i / ∂p_j`; the `thermal` kind
    /// uses the first fifteen columns).
    pub fn correct_with_jacobian(&self, bm: &Vec3, t_c: f64) -> (Vec3, [[f64; FULL_COUNT]; 3]) {
        let dt = t_c - self.t0_c;
        let (bt, j) = self.at(t_c).correct_with_jacobian(bm);
        let n = ErrorModel::N_PARAMETERS;
        let mut jac = [[0.0; FULL_COUNT]; 3];
        for (out, row) in jac.iter_mut().zip(&j) {
            for a in 0..3 {
                // k(T) = k (1 + α ΔT): ∂/∂k = (1 + α ΔT) ∂/∂k(T), ∂/∂α = k ΔT ∂/∂k(T).
                out[a] = row[a] * (1.0 + self.scale_per_c[a] * dt);
                out[n + a] = row[a] * self.at_t0.scale[a] * dt;
                // θ(T) = θ + γ ΔT, b(T) = b + β ΔT.
                out[3 + a] = row[3 + a];
                out[n + 6 + a] = row[3 + a] * dt;
                out[6 + a] = row[6 + a];
                out[n + 3 + a] = row[6 + a] * dt;
            }
        }
        (bt, jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn truth() -> ThermalModel {
        ThermalModel {
            at_t0: ErrorModel {
                scale: [1.00566, 0.999516, 1.002954],
                theta: [0.026, -0.0014, 0.0035],
                offset: [130.242, 45.845, 20.39],
            },
            t0_c: 20.0,
            scale_per_c: [28e-6, -12e-6, 35e-6],
            offset_nt_per_c: [0.3, -0.05, 0.45],
            theta_rad_per_c: [2e-6, -1e-6, 3e-6],
        }
    }

    #[test]
    fn at_t0_it_is_the_static_model() {
        let m = truth();
        assert_eq!(m.at(m.t0_c), m.at_t0);
        let bt = [21_000.0, -30_000.0, 33_000.0];
        let (a, b) = (m.measure(&bt, 20.0), m.at_t0.measure(&bt));
        assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-9));
    }

    #[test]
    // Exact values copied, not computed: equality is the point.
    #[allow(clippy::float_cmp)]
    fn the_parameters_round_trip_in_the_kinds_order() {
        let m = truth();
        let p = m.to_params(ModelKind::ThermalFull);
        assert_eq!(p.len(), 18);
        assert!((p[9] - 28e-6).abs() < 1e-18 && (p[12] - 0.3).abs() < 1e-15);
        assert!((p[15] - 2e-6).abs() < 1e-18);
        let back = ThermalModel::from_params(ModelKind::ThermalFull, &p, m.t0_c).unwrap();
        assert_eq!(back, m);
        let p15 = m.to_params(ModelKind::Thermal);
        assert_eq!(p15.len(), 15);
        let back = ThermalModel::from_params(ModelKind::Thermal, &p15, m.t0_c).unwrap();
        assert_eq!(back.theta_rad_per_c, [0.0; 3]);
        assert!(ThermalModel::from_params(ModelKind::Thermal, &p, m.t0_c).is_none());
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = truth();
        let bm = [31_000.0, -12_000.0, 40_500.0];
        for t_c in [-5.0, 20.0, 41.5] {
            let (_, jac) = m.correct_with_jacobian(&bm, t_c);
            let p = m.to_params(ModelKind::ThermalFull);
            for j in 0..18 {
                // Steps sized to each parameter's scale: relative, angle, nT, per °C.
                let h = [1e-7, 1e-7, 1e-3, 1e-9, 1e-4, 1e-9][j / 3];
                let (mut up, mut dn) = (p.clone(), p.clone());
                up[j] += h;
                dn[j] -= h;
                let at = |q: &[f64]| {
                    ThermalModel::from_params(ModelKind::ThermalFull, q, m.t0_c)
                        .unwrap()
                        .correct(&bm, t_c)
                };
                let (fu, fd) = (at(&up), at(&dn));
                for i in 0..3 {
                    let fdiff = (fu[i] - fd[i]) / (2.0 * h);
                    let tol = 1e-5 * fdiff.abs().max(1.0);
                    assert!(
                        (fdiff - jac[i][j]).abs() < tol,
                        "T {t_c}: ∂Bt{i}/∂p{j}: {} vs {fdiff}",
                        jac[i][j]
                    );
                }
            }
        }
    }

    proptest! {
        #[test]
        fn correct_inverts_measure_at_any_temperature(
            bx in -60_000.0..60_000.0f64,
            by in -60_000.0..60_000.0f64,
            bz in -60_000.0..60_000.0f64,
            t_c in -40.0..80.0f64,
            alpha in -50e-6..50e-6f64,
            beta in -1.0..1.0f64,
            gamma in -1e-5..1e-5f64,
        ) {
            let mut m = truth();
            m.scale_per_c = [alpha, -alpha, 0.5 * alpha];
            m.offset_nt_per_c = [beta, 0.3 * beta, -beta];
            m.theta_rad_per_c = [gamma, -gamma, 0.2 * gamma];
            let bt = [bx, by, bz];
            let back = m.correct(&m.measure(&bt, t_c), t_c);
            for i in 0..3 {
                prop_assert!((back[i] - bt[i]).abs() < 1e-8 * (1.0 + bt[i].abs()));
            }
            let forward = m.measure(&m.correct(&bt, t_c), t_c);
            for i in 0..3 {
                prop_assert!((forward[i] - bt[i]).abs() < 1e-8 * (1.0 + bt[i].abs()));
            }
        }
    }
}
