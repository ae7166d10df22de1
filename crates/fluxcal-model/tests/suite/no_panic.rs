//! The model's public functions on any numbers, NaN, ∞ and 1e300 included: results may be NaN or
//! errors, never a panic.

use fluxcal_model::linalg::{det3, upper_inverse, upper_t_solve};
use fluxcal_model::{ErrorModel, Quadric};
use proptest::prelude::*;

/// Ordinary values and the awkward ones a file can hold.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e5..1e5f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
        1 => Just(0.0),
        1 => any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn the_model_never_panics(p in prop::array::uniform9(any_f64()), v in prop::array::uniform3(any_f64())) {
        let m = ErrorModel::from_params(&p);
        let _ = m.validate();
        let _ = (m.measure(&v), m.correct(&v), m.correct_with_jacobian(&v), m.measured_centre());
        let _ = (m.paper_l(), m.sensitivity_matrix(), m.correction_matrix());
        let q = m.quadric();
        let _ = (q.eval(&v), q.cholesky_upper(), q.constraint_residual());
        let _ = ErrorModel::from_quadric(&q);
        let l = m.correction_matrix();
        let _ = ErrorModel::from_correction(&l, v);
        let _ = ErrorModel::from_sensitivity(&m.sensitivity_matrix(), v);
        let _ = (det3(&l), upper_inverse(&l), upper_t_solve(&l, &v));
    }

    #[test]
    fn any_quadric_never_panics(c in prop::array::uniform10(any_f64())) {
        let q = Quadric { c };
        let _ = (q.cholesky_upper(), q.constraint_residual(), ErrorModel::from_quadric(&q));
    }
}
